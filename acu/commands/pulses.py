"""``acu pulses``: the pulse library."""

from __future__ import annotations

import json

from sensing.library import LIBRARY


def register(sub) -> None:
    p = sub.add_parser("pulses", help="list the library's crash and abuse pulses")
    p.add_argument("--json", action="store_true", help="print a JSON list")
    p.set_defaults(func=run)


def rows() -> list[dict]:
    return [
        {
            "name": e.name,
            "kind": e.kind,
            "speed_kmh": e.speed_kmh,
            "expected": e.expected,
            "source": f"library:{e.kind}",
        }
        for e in LIBRARY.values()
    ]


def run(args) -> int:
    data = rows()
    if args.json:
        print(json.dumps(data, indent=1))
        return 0
    print(f"{'name':22s} {'kind':22s} {'km/h':>7s}  expected")
    for r in data:
        print(f"{r['name']:22s} {r['kind']:22s} {r['speed_kmh']:7.1f}  {r['expected']}")
    return 0
