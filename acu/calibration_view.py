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


# a threshold's integer rounding is reported from this relative change on (most are ~1e-6)
REPORTED_ROUNDING = 1e-3


def realised(cal: Calibration) -> list[dict]:
    """The values the module holds otherwise than the file says (``{key, requested,
    realised, unit}``): every duration on its sample grid (``Calibration.samples``; a key whose
    range starts at 0 may round to none), the leak time on its power of two, and any threshold
    whose integer differs by ``REPORTED_ROUNDING`` or more, each belt's. ``show`` printed 5.8 s
    for a leak the module ran as 8.192 s, 1 ms for an STS gap it ran as 0 (helper 36)."""
    from firmware_model.intcal import to_int_calibration
    from firmware_model.lateral import to_lateral_int_calibration

    d, fs = cal.to_dict(), cal.module.fs_hz
    out = []
    for k, spec in schema().items():
        if spec.unit != "ms":
            continue
        v = float(_value(d, k))
        n = cal.delay_samples(v) if spec.lo == 0 else cal.samples(v)
        got = n * 1000.0 / fs
        if abs(got - v) > 1e-9 * max(1.0, abs(v)):
            out.append({"key": k, "requested": v, "realised": got, "unit": "ms"})
    seen = set()
    ints = [to_int_calibration(cal, b) for b in (False, True)]
    for r in (*ints[0].rounding, *ints[1].rounding, *to_lateral_int_calibration(cal).rounding):
        if r.key in seen or abs(r.relative_change) < REPORTED_ROUNDING:
            continue
        seen.add(r.key)
        unit = schema()[r.key].unit if r.key in schema() else ""
        out.append({"key": r.key, "requested": r.requested, "realised": r.realised, "unit": unit})
    return out


def realised_lines(items: list[dict]) -> list[str]:
    if not items:
        return []
    lines = ["the module holds these otherwise (its sample grid, its integer formats):"]
    for r in items:
        rel = "" if r["requested"] == 0 else f" ({(r['realised'] / r['requested'] - 1):+.1%})"
        lines.append(
            f"  {r['key']} {r['requested']:g} -> {r['realised']:.6g} {r['unit']}{rel}".rstrip()
        )
    return lines


def changed_keys(a: Calibration, b: Calibration) -> list[dict]:
    """The keys whose value differs, with their unit: ``{key, unit, old, new}``. The name is
    one: it is in the file and its sha256, and a name-only change read '0 keys changed' beside
    two different sha256 (helper 36)."""
    da, db = a.to_dict(), b.to_dict()
    out = []
    if a.name != b.name:
        out.append({"key": "name", "unit": "-", "old": a.name, "new": b.name})
    for k, s in schema().items():
        old, new = _value(da, k), _value(db, k)
        if old != new:
            out.append({"key": k, "unit": s.unit, "old": old, "new": new})
    return out


def only_named(keys: list[dict]) -> bool:
    """Only the name changed: no decision can differ, so the matrix need not run."""
    return bool(keys) and all(k["key"] == "name" for k in keys)


def _path_times(r: dict) -> dict:
    return {p: v.get("t_ms") for p, v in (r.get("paths") or {}).items()}


def _lateral_times(r: dict) -> dict:
    return dict((r.get("lateral") or {}).get("outputs") or {})


# what counts as a change of a case, beside its verdict and margin: a stage time (the second
# stage no longer firing on frontal-35mph with stage2_dv_kmh 200 was '0 cases changed', helper
# 36) and a lateral output's time: what the module does. A path that crossed at another time
# without deciding anything is shown beside a changed case, not counted as one (a lower MWA
# table moves the MWA crossing of a crash RED and FEW decide: not a change of that case)
_ASPECTS = (
    ("verdict", lambda r: r["verdict"]),
    ("margin", lambda r: r["margin_ms"]),
    ("stages", lambda r: dict(r.get("stages") or {})),
    ("lateral", _lateral_times),
)


def case_change(x: dict, y: dict) -> dict | None:
    """What differs between one case's two results (None: nothing):
    ``{name, changed, verdict, margin_ms, ttf_ms, stages_ms, paths_ms, lateral_ms}`` with
    ``[a, b]`` pairs and ``changed`` the aspects that moved."""
    changed = [what for what, get in _ASPECTS if get(x) != get(y)]
    if not changed:
        return None
    return {
        "name": x["name"],
        "changed": changed,
        "verdict": [x["verdict"], y["verdict"]],
        "margin_ms": [x["margin_ms"], y["margin_ms"]],
        "ttf_ms": [x["ttf_ms"], y["ttf_ms"]],
        "stages_ms": [dict(x.get("stages") or {}), dict(y.get("stages") or {})],
        "paths_ms": [_path_times(x), _path_times(y)],
        "lateral_ms": [_lateral_times(x), _lateral_times(y)],
    }


def matrix_changes(a: Calibration, b: Calibration, workers: int = 1) -> list[dict]:
    """The default matrix (fast engine) with both calibrations: the cases whose verdict,
    margin, stage times or lateral output times changed (``case_change``)."""
    from acu.matrix.run import run_matrix
    from acu.matrix.spec import load_spec

    spec = load_spec(None)
    ra = run_matrix(spec, a, workers=workers)
    rb = run_matrix(spec, b, workers=workers)
    out = []
    for x, y in zip(ra, rb, strict=True):
        c = case_change(x, y)
        if c is not None:
            out.append(c)
    return out


def timing_lines(c: dict) -> list[str]:
    """The stage, lateral and path times of a changed case that moved, ``old -> new`` ms."""
    f = lambda v: "-" if v is None else f"{v:.1f}"  # noqa: E731
    out = []
    for what, key in (("stages", "stages_ms"), ("paths", "paths_ms"), ("lateral", "lateral_ms")):
        old, new = c[key]
        moved = [
            f"{n} {f(old.get(n))} -> {f(new.get(n))}"
            for n in dict.fromkeys([*old, *new])
            if old.get(n) != new.get(n)
        ]
        if moved:
            out.append(f"{what}: {', '.join(moved)} ms")
    return out
