"""What ``acu calibration show|validate|diff`` report: every key with its unit, range and doc
(read from the schema, ``sensing.calibration.schema``), and what changing keys does to the
default matrix."""

from __future__ import annotations

from sensing.calibration import Calibration, schema


def _value(d: dict, key: str):
    node = d
    for part in key.split("."):
        node = node[part]
    return node


def rows(cal: Calibration) -> list[dict]:
    """One row per key of the file: key, value, unit, range, doc."""
    d = cal.to_dict()
    return [
        {"key": k, "value": _value(d, k), "unit": s.unit, "range": list(s.range), "doc": s.doc}
        for k, s in schema().items()
    ]


def changed_keys(a: Calibration, b: Calibration) -> list[dict]:
    """The keys whose value differs, with their unit: ``{key, unit, old, new}``."""
    da, db = a.to_dict(), b.to_dict()
    out = []
    for k, s in schema().items():
        old, new = _value(da, k), _value(db, k)
        if old != new:
            out.append({"key": k, "unit": s.unit, "old": old, "new": new})
    return out


def matrix_changes(a: Calibration, b: Calibration, workers: int = 1) -> list[dict]:
    """The default matrix (fast engine) with both calibrations: the cases whose verdict or
    margin changed, ``{name, verdict: [a, b], margin_ms: [a, b], ttf_ms: [a, b]}``."""
    from acu.matrix.run import run_matrix
    from acu.matrix.spec import load_spec

    spec = load_spec(None)
    ra = run_matrix(spec, a, workers=workers)
    rb = run_matrix(spec, b, workers=workers)
    out = []
    for x, y in zip(ra, rb, strict=True):
        if x["verdict"] != y["verdict"] or x["margin_ms"] != y["margin_ms"]:
            out.append(
                {
                    "name": x["name"],
                    "verdict": [x["verdict"], y["verdict"]],
                    "margin_ms": [x["margin_ms"], y["margin_ms"]],
                    "ttf_ms": [x["ttf_ms"], y["ttf_ms"]],
                }
            )
    return out
