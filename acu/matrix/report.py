"""Matrix reports in a folder: JSON, Markdown, a self-contained HTML page with figures, JUnit XML.
Every report names the tool version, the calibration's hash and the algorithm versions."""

from __future__ import annotations

import base64
import datetime as dt
import html
import io
import json
from importlib import metadata
from pathlib import Path
from xml.sax.saxutils import escape as _xml_escape

import numpy as np

from firmware_model.result import algorithm_versions
from sensing.calibration import Calibration

from .run import FAILURES, case_pulse
from .spec import Case, MatrixSpec


def tool_version() -> str:
    try:
        return metadata.version("acu-emulator")
    except metadata.PackageNotFoundError:  # running from a checkout without install
        return "0.1.0+checkout"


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
    paths = {
        "json": out / "matrix.json",
        "markdown": out / "matrix.md",
        "junit": out / "junit.xml",
        "html": out / "matrix.html",
    }
    paths["json"].write_text(
        json.dumps({"meta": meta, "cases": results, "summary": summ}, indent=1, default=float)
    )
    paths["markdown"].write_text(markdown(meta, results, summ))
    paths["junit"].write_text(junit(meta, results))
    paths["html"].write_text(html_page(meta, spec, cal, results, summ, figures))
    return paths


def markdown(meta: dict, results: list[dict], summ: dict) -> str:
    lines = [
        f"# Matrix `{meta['matrix']}`: {'PASS' if summ['passed'] else 'FAIL'}",
        "",
        f"Tool {meta['tool_version']}, calibration `{meta['calibration']}` sha256 `{meta['calibration_sha256'][:16]}`, "
        f"mode {meta['mode']}, {meta['generated_utc']}.",
        "",
        "Verdicts: " + ", ".join(f"{k} {v}" for k, v in sorted(summ["verdicts"].items())),
        "",
        "| case | kind | expected | deployed | TTF ms | required ms | margin ms | verdict |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(
            f"| {r['name']} | {r['kind']} | {r['expected']} | {'yes' if r['deployed'] else 'no'} | "
            f"{_fmt(r['ttf_ms'])} | {_fmt(r['required_ms'])} | {_fmt(r['margin_ms'])} | {r['verdict']} |"
        )
    if meta["skipped"]:
        lines += ["", "Skipped: " + "; ".join(meta["skipped"])]
    lines += [
        "",
        "Algorithm versions: "
        + ", ".join(f"{k} {v}" for k, v in meta["algorithm_versions"].items()),
    ]
    return "\n".join(lines) + "\n"


def escape(text: str) -> str:
    """For an XML attribute value in double quotes: saxutils.escape alone leaves ``"`` as is,
    and a case named ``a"b`` would break the JUnit file."""
    return _xml_escape(text, {'"': "&quot;"})


def junit(meta: dict, results: list[dict]) -> str:
    fails = sum(r["verdict"] in FAILURES for r in results)
    parts = [
        f'<?xml version="1.0" encoding="utf-8"?>\n<testsuite name="acu-matrix-{escape(meta["matrix"])}" '
        f'tests="{len(results)}" failures="{fails}" errors="0" skipped="{len(meta["skipped"])}">',
        f'  <properties><property name="calibration_sha256" value="{meta["calibration_sha256"]}"/>'
        f'<property name="tool_version" value="{escape(meta["tool_version"])}"/></properties>',
    ]
    for r in results:
        parts.append(f'  <testcase classname="{escape(r["kind"])}" name="{escape(r["name"])}">')
        if r["verdict"] in FAILURES:
            msg = f"{r['verdict']}: expected {r['expected']}, TTF {_fmt(r['ttf_ms'])} ms, required {_fmt(r['required_ms'])} ms"
            parts.append(f'    <failure type="{r["verdict"]}" message="{escape(msg)}"/>')
        parts.append("  </testcase>")
    parts.append("</testsuite>\n")
    return "\n".join(parts)


def _png(fig) -> str:
    from acu.plots import plt

    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=80)
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode()


def _case_figures(spec: MatrixSpec, results: list[dict]) -> str:
    from acu.plots import plt
    from sensing.conditioning import condition

    by_name = {c.name: c for c in spec.cases}
    n = len(results)
    cols = 6
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(15, 2.0 * rows), squeeze=False)
    for ax, r in zip(axes.flat, results, strict=False):
        p = condition(case_pulse(by_name[r["name"]]), 60)
        t = p.time_s * 1000.0
        keep = (t >= -10) & (t <= 150)
        ax.plot(t[keep], p.x_g[keep], lw=0.7)
        if r["required_ms"] is not None:
            ax.axvline(r["required_ms"], color="tab:red", ls="--", lw=0.8)
        if r["ttf_ms"] is not None:
            ax.axvline(r["ttf_ms"], color="tab:green", lw=0.8)
        ax.set_title(
            f"{r['name']} [{r['verdict']}]",
            fontsize=7,
            color="tab:red" if r["verdict"] in FAILURES else "black",
        )
        ax.tick_params(labelsize=6)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    return _png(fig)


def _margin_figure(results: list[dict]) -> str:
    from acu.plots import plt

    fig, ax = plt.subplots(figsize=(8, 4))
    kinds = sorted(
        {r["kind"] for r in results if r["expected"] == "must-fire" and r["margin_ms"] is not None}
    )
    for k in kinds:
        pts = sorted(
            (r["speed_kmh"], r["margin_ms"])
            for r in results
            if r["kind"] == k and r["margin_ms"] is not None and r["speed_kmh"]
        )
        if pts:
            ax.plot(*zip(*pts, strict=True), "o-", label=k)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xlabel("impact speed [km/h]")
    ax.set_ylabel("margin to RTTF [ms] (negative = late)")
    ax.legend(fontsize=7)
    ax.set_title("Must-fire margin against speed, by kind")
    return _png(fig)


def _dbc_figure(cal: Calibration, spec: MatrixSpec, results: list[dict]) -> str:
    """Cases placed on the eBIT and safing damage boundary curves as equivalent square pulses:
    level = mean deceleration up to the maximum delta-V, delta-V = its maximum."""
    from acu.plots import plt
    from sensing.analysis import summarise
    from sensing.bit import BallInTubeSensor, dbc_closed_form

    th = cal.unbelted
    crash = BallInTubeSensor.from_calibration(th.bit_dv_kmh / 3.6, th.bit_bias_g, 2000.0)
    safing = BallInTubeSensor.from_calibration(cal.safing.dv_kmh / 3.6, cal.safing.bias_g, 2000.0)
    levels = np.geomspace(min(crash.bias_g, safing.bias_g) + 0.05, 150, 200)
    fig, ax = plt.subplots(figsize=(7, 5))
    for label, s in (("eBIT path", crash), ("safing", safing)):
        lv = levels[levels > s.bias_g]
        # the heavy-damping closed form: at c/m = 2000 1/s the simulated boundary is within 2 %
        # of it (tests/test_algorithms.py), and it costs nothing to draw
        ax.plot(dbc_closed_form(s, lv), lv, lw=1.5, label=f"{label} boundary")
    by_name = {c.name: c for c in spec.cases}
    for r in results:
        s = summarise(case_pulse(by_name[r["name"]]))
        dv = s["delta_v_max_kmh"] / 3.6
        t = max(s["t_delta_v_max_ms"], 1.0) / 1000.0
        level = dv / t / 9.80665
        ax.plot(
            dv,
            level,
            "o" if r["deployed"] else "x",
            color="tab:red" if r["deployed"] else "tab:gray",
            ms=4,
        )
        ax.annotate(r["name"], (dv, level), fontsize=5)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("delta-V [m/s]")
    ax.set_ylabel("equivalent square-pulse level [g]")
    ax.legend(fontsize=7)
    ax.set_title("Ball-in-tube damage boundary curves; cases (o fired, x not)")
    return _png(fig)


def html_page(
    meta: dict, spec: MatrixSpec, cal: Calibration, results: list[dict], summ: dict, figures: bool
) -> str:
    rows = "".join(
        f"<tr class='{'fail' if r['verdict'] in FAILURES else ''}'><td>{html.escape(r['name'])}</td><td>{r['kind']}</td>"
        f"<td>{r['expected']}</td><td>{'yes' if r['deployed'] else 'no'}</td><td>{_fmt(r['ttf_ms'])}</td>"
        f"<td>{_fmt(r['required_ms'])}</td><td>{_fmt(r['margin_ms'])}</td><td>{r['verdict']}</td></tr>"
        for r in results
    )
    figs = ""
    if figures:
        figs = (
            f"<h2>Every case: pulse (CFC60), first stage (green), required time (red)</h2><img src='data:image/png;base64,{_case_figures(spec, results)}'>"
            f"<h2>Margin against speed</h2><img src='data:image/png;base64,{_margin_figure(results)}'>"
            f"<h2>Damage boundary curves</h2><img src='data:image/png;base64,{_dbc_figure(cal, spec, results)}'>"
        )
    return (
        f"<!doctype html><html><head><meta charset='utf-8'><title>ACU matrix {html.escape(meta['matrix'])}</title>"
        "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}td,th{border:1px solid #aaa;padding:2px 6px}"
        "tr.fail{background:#fdd}img{max-width:100%}</style></head><body>"
        f"<h1>Matrix {html.escape(meta['matrix'])}: {'PASS' if summ['passed'] else 'FAIL'}</h1>"
        f"<p>Tool {meta['tool_version']}; calibration <code>{html.escape(meta['calibration'])}</code> sha256 <code>{meta['calibration_sha256']}</code>; "
        f"mode {meta['mode']}; {meta['generated_utc']}</p>"
        f"<p>Verdicts: {', '.join(f'{k} {v}' for k, v in sorted(summ['verdicts'].items()))}</p>"
        "<table><tr><th>case</th><th>kind</th><th>expected</th><th>deployed</th><th>TTF ms</th><th>required ms</th><th>margin ms</th><th>verdict</th></tr>"
        f"{rows}</table>{figs}<p>Algorithm versions: {html.escape(json.dumps(meta['algorithm_versions']))}</p>"
        f"<p>Skipped: {html.escape('; '.join(meta['skipped']) or 'none')}</p></body></html>"
    )


__all__ = ["Case", "write_reports"]
