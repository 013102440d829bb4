"""Matrix reports in a folder: JSON, Markdown, a self-contained HTML page with figures, JUnit XML.

Every report names the tool version, the calibration's name and sha256 and the algorithm
versions (``report_meta``). The HTML pages (this one, ``acu audit``'s and ``acu sweep``'s) are
jinja2 templates in ``acu/templates`` rendered with autoescape on (``render``): a case named
``<script>`` is text, never markup; figures are inline ``data:`` PNGs, nothing is fetched.
Markdown cells and headings escape what would change the table (``mdtext``). JUnit is written
with ElementTree, which escapes; characters XML 1.0 cannot carry at all
(control characters) are written as ``\\x01`` escapes (``xml_text``).

How close a case that did not fire came (``closeness``) is read from the firmware itself: each
case runs once more through the fast engine with its trace on, and each path's integer metric is
divided by the integer threshold it was compared with, at the samples where a fire was possible.
"""

from __future__ import annotations

import datetime as dt
import json
import math
import re
import xml.etree.ElementTree as ET
from functools import lru_cache
from pathlib import Path

import numpy as np

from firmware_model.result import algorithm_versions
from firmware_model.trace import RATIOS, path_ratios  # noqa: F401  (RATIOS: the table, read here too)
from sensing.calibration import Calibration

from ..outputs import sample_time
from ..version import tool_version
from .audit import first_path
from .mdtext import md_cell, md_code, md_row
from .run import FAILURES, case_pulse
from .spec import Case, MatrixSpec

KMH_PER_MPH = 1.609344


def report_meta(spec: MatrixSpec, cal: Calibration, mode: str) -> dict:
    return {
        "tool": "acu",
        "tool_version": tool_version(),
        "matrix": spec.name,
        "mode": mode,
        "calibration": cal.name,
        "calibration_sha256": cal.sha256(),
        "algorithm_versions": algorithm_versions(),
        "generated_utc": dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "skipped": list(spec.skipped),
    }


def _fmt(v, f=".1f"):
    return "-" if v is None else format(v, f)


# ---- how close a case came: from the firmware's trace ----------------------------------------
# metric / threshold per sample (firmware_model.trace.RATIOS), 1 = the path's condition is met
# (sensing.calibrate.closeness is the float form the calibration search maximises).


def closeness(trace: np.ndarray, fields: tuple[str, ...], ic, t0_index: int) -> dict:
    """Peak metric/threshold ratio of each enabled path over the samples where a fire was
    possible (awake, safing armed, the guard open, the data valid), from a firmware trace.

    :param trace: the engine's trace (one row per sample, columns ``fields``).
    :param ic: the ``IntCalibration`` the run used (its thresholds and path switches).
    :returns: ``peak`` and ``path`` (the closest path, None where no sample allowed a fire),
        ``t_ms`` (when, from time zero), ``paths`` (name -> peak ratio, None when disabled or
        not in ``RATIOS``), ``possible_samples`` (how many samples allowed a fire).
    """
    col = {n: i for i, n in enumerate(fields)}
    ok = (trace[:, col["awake"]] > 0) & (trace[:, col["armed"]] > 0)
    ok &= (trace[:, col["blocked"]] == 0) & (trace[:, col["valid"]] > 0)
    rows = trace[ok]
    ratios = path_ratios(rows, ic, fields) if rows.size else {}
    paths: dict[str, float | None] = {}
    best = (None, None, None)
    for name in (n[2:] for n in fields if n.startswith("c_")):
        r = ratios.get(name)
        if r is None:  # disabled, without a ratio, or no sample allowed a fire
            paths[name] = None
            continue
        k = int(np.argmax(r))
        paths[name] = round(float(r[k]), 4)
        if best[0] is None or paths[name] > best[0]:
            best = (paths[name], name, (int(rows[k, col["k"]]) - t0_index) * 1000.0 / ic.fs_hz)
    return {
        "peak": best[0],
        "path": best[1],
        "t_ms": best[2],
        "paths": paths,
        "possible_samples": int(ok.sum()),
    }


def case_details(spec: MatrixSpec, cal: Calibration, results: list[dict]) -> list[dict]:
    """Per result: the pulse's kinematics for the figures, and one firmware run of the case with
    the trace on (fast engine, the matrix's sampling): wake-up time and closeness. ``agrees``
    says the traced run decided as the matrix run did (over CAN the node ran it)."""
    from acu.plots import kinematics
    from firmware_model.engine import TRACE_FIELDS
    from firmware_model.runner import run_pulse

    by_name = {c.name: c for c in spec.cases}
    out = []
    for r in results:
        case: Case = by_name[r["name"]]
        pulse = case_pulse(case)
        run = run_pulse(pulse, cal, belted=case.belt == "belted", engine="fast", trace=True)
        res = run.result
        if r.get("lateral") is not None:
            out.append(lateral_details(pulse, run, r, cal))
            continue
        same_ttf = (res.ttf_ms is None) == (r["ttf_ms"] is None) and (
            res.ttf_ms is None or math.isclose(res.ttf_ms, r["ttf_ms"], abs_tol=1e-6)
        )
        out.append(
            {
                "kinematics": kinematics(pulse),
                "wakeup_ms": res.ms_from_t0(res.wake_index),
                "closeness": closeness(run.trace, TRACE_FIELDS, run.int_calibration, res.t0_index),
                "agrees": res.deployed == r["deployed"] and same_ttf,
            }
        )
    return out


def lateral_details(pulse, run, r: dict, cal: Calibration) -> dict:
    """A side or rollover case's figure data and closeness (from the lateral trace): the side
    paths' window delta-V over its threshold, the rollover's roll rate over its critical rate,
    over the samples where safing allowed a fire; a fitted door sensor's path, its held rise
    over its arming rise (``firmware_model.lateral.ratios``: the satellite's confirmation it
    also asks is not in it, so a door slam's closeness is the door's own)."""
    from acu.plots import lateral_kinematics
    from firmware_model.lateral.engine import TRACE_COLUMNS
    from firmware_model.lateral.intcal import to_lateral_int_calibration
    from firmware_model.lateral.ratios import door_peak

    lic = run.lateral_int_calibration or to_lateral_int_calibration(cal)
    tr = run.lateral_trace
    col = {n: i for i, n in enumerate(TRACE_COLUMNS)}
    ratios: dict[str, tuple[float, int] | None] = {}
    possible = np.zeros(len(tr), bool)
    for side, s_col, safe_col in (("left", "sum_l", "safe_l"), ("right", "sum_r", "safe_r")):
        ok = tr[:, col[safe_col]] > 0
        possible |= ok
        ratios[f"side_{side}"] = _peak(tr[ok, col[s_col]] / lic.side_thr, tr[ok, col["k"]])
    # the rollover's ratio where a lookup was made (the rate at the floor or above)
    ok = (tr[:, col["roll_safe"]] > 0) & (tr[:, col["roll_thr"]] > 0)
    possible |= ok
    rate = np.abs(tr[ok, col["p"]]) / np.maximum(tr[ok, col["roll_thr"]], 1)
    ratios["rollover"] = _peak(rate, tr[ok, col["k"]])
    for side in ("left", "right"):
        if run.lateral.fitted.get(f"door_{side}") and lic.door_on:
            ratios[f"door_{side}"] = door_peak(tr, lic, side)
    best = max((v for v in ratios.values() if v is not None), default=None, key=lambda v: v[0])
    best_name = next((n for n, v in ratios.items() if v is best), None) if best else None
    lat = run.lateral
    same = (lat.deployed or run.result.deployed) == r["deployed"]
    return {
        "kinematics": lateral_kinematics(pulse),
        "wakeup_ms": None,
        "closeness": {
            "peak": None if best is None else round(best[0], 4),
            "path": best_name,
            "t_ms": None if best is None else lat.ms_from_t0(best[1]),
            "paths": {n: None if v is None else round(v[0], 4) for n, v in ratios.items()},
            "possible_samples": int(possible.sum()),
        },
        "agrees": same,
    }


def _peak(values: np.ndarray, ks: np.ndarray) -> tuple[float, int] | None:
    if values.size == 0:
        return None
    i = int(np.argmax(values))
    return float(values[i]), int(ks[i])


def _required_is_own(r: dict) -> bool:
    """The required time is the pulse's own (its RTTF, or a side or rollover model's), not one
    the matrix gives."""
    return r.get("required_source", "rttf") != "matrix" and (
        r.get("required_source") is not None or r["required_ms"] == r.get("rttf_ms")
    )


def table_rows(results: list[dict], details: list[dict]) -> list[dict]:
    """The matrix table, one row per case, as every report shows it."""
    rows = []
    for i, (r, d) in enumerate(zip(results, details, strict=True), start=1):
        path, _ = first_path(r["paths"])
        kmh = r.get("speed_kmh") or None  # an abuse event's 0 is "no impact speed", not 0 km/h
        rows.append(
            {
                "n": i,
                "name": r["name"],
                "kind": r["kind"],
                "expected": r["expected"],
                "belt": r.get("belt", "unbelted"),
                "speed_kmh": kmh,
                "speed_mph": None if kmh is None else kmh / KMH_PER_MPH,
                "deployed": r["deployed"],
                "fallback_decided": bool(r.get("fallback_decided")),
                "first_path": path,
                "ttf_ms": r["ttf_ms"],
                "ttf_wakeup_ms": r.get("ttf_wakeup_ms"),
                "wakeup_ms": d["wakeup_ms"],
                "rttf_ms": r.get("rttf_ms"),
                "required_ms": r["required_ms"],
                "required_is_rttf": _required_is_own(r),
                "required_source": r.get("required_source"),
                "margin_ms": r["margin_ms"],
                "required_margin_ms": r.get("required_margin_ms"),
                "verdict": r["verdict"],
                "unjudged_note": r.get("unjudged_note"),
                "failed": r["verdict"] in FAILURES,
                # how close it came only means something where it did not fire
                "closeness": None if r["deployed"] else d["closeness"],
                "trace_agrees": d["agrees"],
            }
        )
    return rows


FALLBACK_NOTE = (
    "the first stage fired on the central-only fallback "
    "calibration (no upfront satellite in the input, or its fault latched at or before the "
    "fire), which also fires some low-speed crashes the module with its satellite keeps quiet "
    "(docs/calibration.md, the @central rows)."
)


def deployed_text(row: dict) -> str:
    """The table's deployed cell: a fire the fallback decided says so (as ``acu run``'s
    caution)."""
    if not row["deployed"]:
        return "no"
    return "yes (central-only fallback)" if row.get("fallback_decided") else "yes"


def verdict_text(row: dict) -> str:
    """The verdict, with why where a must-fire case that fired could not be judged."""
    note = row.get("unjudged_note")
    return f"{row['verdict']} ({note})" if note else row["verdict"]


def _closeness_text(c: dict | None) -> str:
    if c is None:
        return "-"
    if c["peak"] is None:
        return "no fire possible"
    return f"{c['peak']:.2f} {c['path']}"


# ---- the reports ------------------------------------------------------------------------------


def write_reports(
    out: str | Path,
    spec: MatrixSpec,
    cal: Calibration,
    results: list[dict],
    summ: dict,
    mode: str,
    figures: bool = True,
) -> dict[str, Path]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    meta = report_meta(spec, cal, mode)
    details = case_details(spec, cal, results)
    rows = table_rows(results, details)
    paths = {
        "json": out / "matrix.json",
        "markdown": out / "matrix.md",
        "junit": out / "junit.xml",
        "html": out / "matrix.html",
    }
    table = [{k: v for k, v in row.items() if k != "failed"} for row in rows]
    paths["json"].write_text(
        json.dumps(
            {"meta": meta, "cases": results, "summary": summ, "table": table},
            indent=1,
            default=float,
        ),
        encoding="utf-8",
    )
    paths["markdown"].write_text(markdown(meta, rows, summ), encoding="utf-8")
    paths["junit"].write_text(junit(meta, results), encoding="utf-8")
    page = html_page(meta, spec, cal, results, summ, figures, details=details)
    paths["html"].write_text(page, encoding="utf-8")
    return paths


def markdown(meta: dict, rows: list[dict], summ: dict) -> str:
    """The matrix report as Markdown. Every name or note from the spec or calibration goes
    through ``md_cell`` / ``md_code``: one cell, one line (helper 36: a case name with ``|``
    added cells, a calibration name with newlines wrote its own PASS heading)."""
    lines = [
        f"# Matrix {md_code(meta['matrix'])}: {'PASS' if summ['passed'] else 'FAIL'}",
        "",
        f"Tool {meta['tool_version']}, calibration {md_code(meta['calibration'])} sha256 `{meta['calibration_sha256'][:16]}`, "
        f"mode {md_cell(meta['mode'])}, {meta['generated_utc']}.",
        "",
        "Verdicts: " + ", ".join(f"{k} {v}" for k, v in sorted(summ["verdicts"].items())),
        "",
        "| case | kind | expected | km/h | mph | belt | deployed | first path | TTF ms | TTF from wake-up ms "
        "| RTTF ms | required ms | margin ms | margin needed ms | closest (not fired) | verdict |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            md_row(
                r["name"],
                r["kind"],
                r["expected"],
                _fmt(r["speed_kmh"]),
                _fmt(r["speed_mph"]),
                r["belt"],
                deployed_text(r),
                r["first_path"] or "-",
                sample_time(r["ttf_ms"]),
                sample_time(r["ttf_wakeup_ms"]),
                _fmt(r["rttf_ms"]),
                _fmt(r["required_ms"]),
                _fmt(r["margin_ms"], ".2f"),
                _fmt(r["required_margin_ms"], ".2f"),
                _closeness_text(r["closeness"]),
                verdict_text(r),
            )
        )
    if meta["skipped"]:
        lines += ["", "Skipped: " + "; ".join(md_cell(s) for s in meta["skipped"])]
    if any(r["fallback_decided"] for r in rows):
        lines += ["", f"Deployed yes (central-only fallback): {FALLBACK_NOTE}"]
    lines += [
        "",
        "Closest (not fired): the highest metric/threshold ratio of any path where a fire was "
        "possible (awake, safing armed, guard open), from the firmware's trace; 1 would fire.",
        "",
        "Algorithm versions: "
        + ", ".join(f"{k} {v}" for k, v in meta["algorithm_versions"].items()),
    ]
    return "\n".join(lines) + "\n"


# XML 1.0 Char: tab, newline, carriage return, and the rest from U+0020 (no surrogates, no U+FFFE/F)
_NOT_XML = re.compile("[^\t\n\r\u0020-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")


def xml_text(value) -> str:
    """``value`` as text XML 1.0 can hold: ElementTree escapes ``& < > "`` but writes a control
    character as it is, and no XML reader accepts that file; those become ``\\x01`` escapes."""
    return _NOT_XML.sub(lambda m: m.group().encode("unicode_escape").decode("ascii"), str(value))


def junit(meta: dict, results: list[dict]) -> str:
    """One ``<testsuite>``: a ``<testcase>`` per case (``<failure>`` for a failed verdict, its
    numbers in ``<system-out>``), a skipped optional case as ``<skipped message=...>``, and the
    tool version, calibration and algorithm versions as properties."""
    fails = sum(r["verdict"] in FAILURES for r in results)
    skipped = meta["skipped"]
    suite = ET.Element(
        "testsuite",
        name=xml_text(f"acu-matrix-{meta['matrix']}"),
        tests=str(len(results) + len(skipped)),
        failures=str(fails),
        errors="0",
        skipped=str(len(skipped)),
        timestamp=meta["generated_utc"].rstrip("Z"),
    )
    props = ET.SubElement(suite, "properties")
    for k in ("tool", "tool_version", "matrix", "mode", "calibration", "calibration_sha256"):
        ET.SubElement(props, "property", name=k, value=xml_text(meta[k]))
    for k, v in meta["algorithm_versions"].items():
        ET.SubElement(props, "property", name=f"algorithm_version.{k}", value=xml_text(v))
    for r in results:
        tc = ET.SubElement(
            suite, "testcase", classname=xml_text(r["kind"]), name=xml_text(r["name"])
        )
        numbers = (
            f"expected {r['expected']}, deployed {deployed_text(r)}, "
            f"TTF {sample_time(r['ttf_ms'])} ms, required {_fmt(r['required_ms'])} ms, "
            f"margin {_fmt(r['margin_ms'], '.2f')} ms"
            + (
                ""
                if r.get("required_margin_ms") is None
                else f" (needed {_fmt(r['required_margin_ms'], '.2f')})"
            )
            + f", verdict {verdict_text(r)}"
        )
        if r["verdict"] in FAILURES:
            f = ET.SubElement(
                tc, "failure", type=r["verdict"], message=xml_text(f"{r['verdict']}: {numbers}")
            )
            f.text = xml_text(f"case {r['name']}: {numbers}")
        ET.SubElement(tc, "system-out").text = xml_text(numbers)
    for s in skipped:
        # the spec's message is "<name>: <file> not found (optional case skipped)"
        name = s.partition(": ")[0]
        tc = ET.SubElement(suite, "testcase", classname="skipped", name=xml_text(name))
        ET.SubElement(tc, "skipped", message=xml_text(s))
    ET.indent(suite)
    return (
        '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(suite, encoding="unicode") + "\n"
    )


# ---- HTML ---------------------------------------------------------------------------------------


@lru_cache(maxsize=1)
def _environment():
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.PackageLoader("acu", "templates"),
        autoescape=True,  # every page: a name is text, whatever it contains
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    env.filters["num"] = _fmt
    env.filters["sample_time"] = sample_time
    env.filters["closeness"] = _closeness_text
    env.filters["deployed_text"] = deployed_text
    env.filters["verdict_text"] = verdict_text
    return env


def render(template: str, meta: dict, **context) -> str:
    """An HTML page from ``acu/templates/<template>``: the shared header (``meta``: tool version,
    calibration name and sha256, algorithm versions) and the page's own ``context``."""
    return _environment().get_template(template).render(meta=meta, **context)


def matrix_figures(
    spec: MatrixSpec, cal: Calibration, results: list[dict], details: list[dict]
) -> dict:
    """The matrix page's figures as data URIs: ``cases`` (one per result, in order),
    ``margin`` with its data, ``dbc`` with its curves and numbered points."""
    from acu import plots

    drawer = plots.CaseFigure()
    try:
        cases = []
        for r, d in zip(results, details, strict=True):
            req_is_rttf = _required_is_own(r)
            cases.append(
                plots.data_uri(
                    drawer.render(
                        r["name"],
                        r["verdict"],
                        d["kinematics"],
                        d["wakeup_ms"],
                        r["ttf_ms"],
                        r["required_ms"],
                        req_is_rttf,
                    )
                )
            )
    finally:
        drawer.close()
    margin = plots.margin_series(results)
    dbc = dbc_figure_data(cal, any(r.get("belt") == "belted" for r in results))
    points = plots.dbc_points(
        [(r["name"], d["kinematics"], r["deployed"]) for r, d in zip(results, details, strict=True)]
    )
    return {
        "cases": cases,
        "margin": {"uri": plots.data_uri(plots.margin_figure(margin)), "data": margin},
        "dbc": {
            "uri": plots.data_uri(plots.png(plots.dbc_figure(dbc, points), dpi=plots.DBC_DPI)),
            "data": dbc,
            "points": points,
        },
    }


def dbc_figure_data(cal: Calibration, with_belted: bool = False) -> dict:
    """The damage boundary curves of the matrix figure: the eBIT path's (unbelted; belted too
    where a case is belted) and the safing integrator's, from ``cal``. ``acu dbc`` draws the
    same curves from the same calibration."""
    from acu import plots

    crash, safing = plots.bit_sensors(cal, belted=False)
    sensors = [("eBIT path (unbelted)", crash), ("safing", safing)]
    if with_belted:
        sensors.insert(1, ("eBIT path (belted)", plots.bit_sensors(cal, belted=True)[0]))
    return plots.dbc_data(sensors)


def html_page(
    meta: dict,
    spec: MatrixSpec,
    cal: Calibration,
    results: list[dict],
    summ: dict,
    figures: bool,
    details: list[dict] | None = None,
) -> str:
    details = details if details is not None else case_details(spec, cal, results)
    rows = table_rows(results, details)
    figs = matrix_figures(spec, cal, results, details) if figures else None
    return render(
        "matrix.html.j2",
        meta,
        summary=summ,
        rows=rows,
        figures=figs,
        fallback_note=f"Deployed yes (central-only fallback): {FALLBACK_NOTE}",
        title=f"ACU matrix {meta['matrix']}",
    )


__all__ = [
    "Case",
    "closeness",
    "dbc_figure_data",
    "html_page",
    "junit",
    "markdown",
    "render",
    "report_meta",
    "table_rows",
    "tool_version",
    "write_reports",
    "xml_text",
]
