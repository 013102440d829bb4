"""``acu calibration show [F] | validate F | diff A B``: for calibration engineers.

* ``show``: every key of the file (default: the shipped one) with value, unit, range and doc;
* ``validate``: exit 0 when valid, 2 with the key named when not (as every command), the
  firmware's integer conversions (frontal per belt, lateral) included;
* ``diff``: the changed keys with units (the name too), old -> new; then the default matrix run
  with both (fast engine) and the cases whose verdict, margin, stage or lateral output times
  changed (with the path times that moved).
"""

from __future__ import annotations

import json

from acu.calibration_view import (
    changed_keys,
    matrix_changes,
    only_named,
    realised,
    realised_lines,
    rows,
    timing_lines,
)
from acu.matrix import options
from sensing.calibration import load_calibration


def register(sub) -> None:
    p = sub.add_parser("calibration", help="show, validate or diff calibration files")
    cmds = p.add_subparsers(dest="calibration_command", required=True, metavar="ACTION")
    s = cmds.add_parser("show", help="every key: value, unit, range, doc")
    s.add_argument("file", nargs="?", help="calibration TOML (default: the shipped one)")
    s.add_argument("--json", action="store_true", help="as JSON on stdout")
    s.set_defaults(func=run_show)
    v = cmds.add_parser("validate", help="exit 0 when valid, 2 naming the bad key")
    v.add_argument("file")
    v.set_defaults(func=run_validate)
    d = cmds.add_parser("diff", help="changed keys, and the matrix cases they change")
    d.add_argument("a", help="calibration TOML ('default': the shipped one)")
    d.add_argument("b", help="calibration TOML ('default': the shipped one)")
    d.add_argument("--no-matrix", action="store_true", help="only the changed keys")
    d.add_argument("--workers", type=options.workers, default=1, help="matrix worker processes")
    d.add_argument("--json", action="store_true", help="as JSON on stdout")
    d.set_defaults(func=run_diff)


def _load(name: str | None):
    return load_calibration(None if name in (None, "default") else name)


def _range(r: list) -> str:
    return "true/false" if isinstance(r[0], bool) else f"{r[0]:g} .. {r[1]:g}"


def run_show(args) -> int:
    cal = _load(args.file)
    table = rows(cal)
    held = realised(cal)
    if args.json:
        out = {"name": cal.name, "sha256": cal.sha256(), "keys": table, "realised": held}
        print(json.dumps(out, indent=1))
        return 0
    print(f"calibration {cal.name}  sha256 {cal.sha256()}")
    w = max(len(r["key"]) for r in table)
    for r in table:
        print(
            f"{r['key']:{w}s}  {json.dumps(r['value']):>24s} {r['unit']:10s} "
            f"[{_range(r['range'])}]  {r['doc']}"
        )
    for line in realised_lines(held):
        print(line)
    return 0


def run_validate(args) -> int:
    cal = load_calibration(args.file)  # a CalibrationError names the key; the CLI exits 2
    # and what the firmware's integer formats cannot hold (FirmwareConfigError is one too):
    # the frontal conversion per belt and the lateral module's, as every run converts them
    # (helper 36: lat10k.toml validated, then acu matrix failed on the lateral conversion)
    from firmware_model.intcal import to_int_calibration
    from firmware_model.lateral import to_lateral_int_calibration

    for belted in (False, True):
        to_int_calibration(cal, belted)
    to_lateral_int_calibration(cal)
    print(f"{args.file}: valid ({cal.name}, sha256 {cal.sha256()})")
    for line in realised_lines(realised(cal)):
        print(line)
    return 0


def run_diff(args) -> int:
    a, b = _load(args.a), _load(args.b)
    keys = changed_keys(a, b)
    skip = args.no_matrix or not keys or only_named(keys)
    cases = [] if skip else matrix_changes(a, b, args.workers)
    if args.json:
        out = {"a": args.a, "b": args.b, "changed_keys": keys}
        if not args.no_matrix:
            out["changed_cases"] = cases
        print(json.dumps(out, indent=1))
        return 0
    print(f"{len(keys)} keys changed ({args.a} -> {args.b})")
    for k in keys:
        print(f"  {k['key']} [{k['unit']}]: {json.dumps(k['old'])} -> {json.dumps(k['new'])}")
    if args.no_matrix or not keys:
        return 0
    if only_named(keys):
        print("default matrix: not run (only the name changed: no decision can differ)")
        return 0
    f = lambda v: "-" if v is None else f"{v:.1f}"  # noqa: E731
    print(
        f"default matrix: {len(cases)} cases changed verdict, margin, stage or lateral output times"
    )
    for c in cases:
        (va, vb), (ma, mb) = c["verdict"], c["margin_ms"]
        print(f"  {c['name']:22s} {va} -> {vb}   margin {f(ma)} -> {f(mb)} ms")
        for line in timing_lines(c):
            print(f"  {'':22s} {line}")
    return 0
