"""``acu pulses``: the pulse library."""

from __future__ import annotations

import json

from sensing.library import LIBRARY


def register(sub) -> None:
    p = sub.add_parser("pulses", help="list the library's crash and abuse pulses")
    p.add_argument("--json", action="store_true", help="print a JSON list")
    p.add_argument(
        "--multimass",
        action="store_true",
        help="also the multi-mass model's pulses (vehicle families, front/rear-loaded, "
        "vehicle-to-vehicle, the NHTSA fits): names mm-...",
    )
    p.add_argument(
        "--lateral",
        action="store_true",
        help="also the side-impact and rollover pulses of the lateral module: names side-... "
        "and roll-...",
    )
    p.set_defaults(func=run)


def rows(multimass: bool = False, lateral: bool = False) -> list[dict]:
    out = [
        {
            "name": e.name,
            "kind": e.kind,
            "speed_kmh": e.speed_kmh,
            "expected": e.expected,
            "source": f"library:{e.kind}",
        }
        for e in LIBRARY.values()
    ]
    if multimass:
        from sensing.multimass_library import MULTIMASS

        out += [
            {
                "name": e.name,
                "kind": e.kind,
                "speed_kmh": e.speed_kmh,
                "expected": e.expected,
                "source": "multimass",
            }
            for e in MULTIMASS.values()
        ]
    if lateral:
        from sensing.rollover_library import ROLLOVER_LIBRARY
        from sensing.side_impact import SIDE_LIBRARY

        for src, lib in (("side", SIDE_LIBRARY), ("rollover", ROLLOVER_LIBRARY)):
            out += [
                {
                    "name": e.name,
                    "kind": e.kind,
                    "speed_kmh": e.speed_kmh,
                    "expected": e.expected,
                    "source": src,
                }
                for e in lib.values()
            ]
    return out


def run(args) -> int:
    data = rows(args.multimass, args.lateral)
    if args.json:
        print(json.dumps(data, indent=1))
        return 0
    w = max(22, *(len(r["name"]) for r in data))
    k = max(22, *(len(r["kind"]) for r in data))
    print(f"{'name':{w}s} {'kind':{k}s} {'km/h':>7s}  expected")
    for r in data:
        print(f"{r['name']:{w}s} {r['kind']:{k}s} {r['speed_kmh']:7.1f}  {r['expected']}")
    return 0
