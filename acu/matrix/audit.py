"""Timing audit of every deployment: TTF against the required time per stage, which path fired
first and by how much, the margin distribution, and (over CAN) the latency budget from the
deciding sample to the deploy frame on the bus."""

from __future__ import annotations

import numpy as np

from .mdtext import md_cell, md_row


def first_path(paths: dict) -> tuple[str | None, float | None]:
    """The path whose condition held first (``paths``: a result's ``{name: {fired, t_ms}}``) and
    its lead over the next one (ms; None when only one fired). Paths that held at the same
    sample are named together, ``mwa+sts``, with a lead of 0."""
    fired = sorted((v["t_ms"], k) for k, v in paths.items() if v["fired"] and v["t_ms"] is not None)
    if not fired:
        return None, None
    t0 = fired[0][0]
    first = [k for t, k in fired if t == t0]
    later = [t for t, _ in fired if t != t0]
    if len(first) > 1:
        return "+".join(first), 0.0
    return first[0], (later[0] - t0) if later else None


def audit(results: list[dict]) -> dict:
    """Every deployment's timing; with ``failed`` (every case whose verdict fails, as the
    matrix's: ``acu audit`` exits 1 on one) and ``failed_not_deployed`` (a missed must-fire
    case has no deployment to time, and was left out of the audit without a word)."""
    from .run import FAILURES

    rows = []
    missing = [
        {"case": r["name"], "expected": r["expected"], "verdict": r["verdict"]}
        for r in results
        if not r["deployed"] and r["verdict"] in FAILURES
    ]
    failed = [r["name"] for r in results if r["verdict"] in FAILURES]
    for r in results:
        if not r["deployed"]:
            continue
        path, lead = first_path(r["paths"])
        lat = r.get("lateral")
        if lat is not None and lat["deployed"]:
            # the lateral module's paths, when it fired (a frontal fire in a lateral case is
            # an inadvertent one, and stays in the frontal columns)
            fired = {
                "side_left": {
                    "fired": lat["side"]["left"] is not None,
                    "t_ms": lat["side"]["left"],
                },
                "side_right": {
                    "fired": lat["side"]["right"] is not None,
                    "t_ms": lat["side"]["right"],
                },
                "rollover": {"fired": lat["rollover_ms"] is not None, "t_ms": lat["rollover_ms"]},
            }
            for side in ("left", "right"):  # a result from before the door path has no "door"
                t = lat.get("door", {}).get(side)
                fired[f"door_{side}"] = {"fired": t is not None, "t_ms": t}
            path, lead = first_path({**r["paths"], **fired})
        row = {
            "case": r["name"],
            "expected": r["expected"],
            "verdict": r["verdict"],
            "required_ms": r["required_ms"],
            "stages_ms": r["stages"],
            "margin_ms": r["margin_ms"],
            "ttf_wakeup_ms": r.get("ttf_wakeup_ms"),
            "first_path": path,
            "lead_over_next_path_ms": lead,
            "paths_ms": {k: v["t_ms"] for k, v in r["paths"].items()},
            "lateral_outputs_ms": None if lat is None else dict(lat["outputs"]),
        }
        if "can" in r:
            c = r["can"]
            row["latency_us"] = {
                "sample_to_decision_p50": (c.get("decision_latency_us") or {}).get("p50"),
                "sample_to_decision_p99": (c.get("decision_latency_us") or {}).get("p99"),
                "deciding_frame_to_deploy_frame": c.get("deploy_latency_us"),
            }
        rows.append(row)
    m = np.array(
        [
            x["margin_ms"]
            for x in rows
            if x["margin_ms"] is not None and x["expected"] == "must-fire"
        ]
    )
    firsts: dict[str, int] = {}
    for x in rows:
        if x["first_path"]:
            firsts[x["first_path"]] = firsts.get(x["first_path"], 0) + 1
    dist = None
    if m.size:
        dist = {
            "n": int(m.size),
            "min": float(m.min()),
            "p5": float(np.percentile(m, 5)),
            "p50": float(np.percentile(m, 50)),
            "max": float(m.max()),
            "late": int(np.sum(m < 0)),
        }
    return {
        "deployments": rows,
        "margin_distribution_ms": dist,
        "first_path_counts": firsts,
        "failed": failed,
        "failed_not_deployed": missing,
    }


def audit_markdown(a: dict) -> str:
    """The audit as Markdown; case names through ``md_cell`` (one cell, one line)."""
    f = lambda v: "-" if v is None else f"{v:.1f}"  # noqa: E731
    lines = [
        "# Timing audit",
        "",
        "| case | verdict | first stage | second | pretensioner | lateral outputs | required | margin | first path | lead ms | latency p99 us | deploy frame us |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for x in a["deployments"]:
        lat = x.get("latency_us", {})
        s = x["stages_ms"]
        lo = x.get("lateral_outputs_ms") or {}
        lateral = ", ".join(f"{k} {f(v)}" for k, v in lo.items() if v is not None) or "-"
        lines.append(
            md_row(
                x["case"],
                x["verdict"],
                f(s["first"]),
                f(s["second"]),
                f(s["pretensioner"]),
                lateral,
                f(x["required_ms"]),
                f(x["margin_ms"]),
                x["first_path"],
                f(x["lead_over_next_path_ms"]),
                f(lat.get("sample_to_decision_p99")),
                f(lat.get("deciding_frame_to_deploy_frame")),
            )
        )
    d = a["margin_distribution_ms"]
    if d:
        lines += [
            "",
            f"Must-fire margin: n {d['n']}, min {d['min']:.1f}, p5 {d['p5']:.1f}, median {d['p50']:.1f}, "
            f"max {d['max']:.1f} ms; late {d['late']}.",
        ]
    lines += [
        "",
        "First path to fire: " + ", ".join(f"{k} {v}" for k, v in a["first_path_counts"].items()),
    ]
    if a["failed_not_deployed"]:
        lines += [
            "",
            "Failed without a deployment: "
            + ", ".join(f"{md_cell(x['case'])} ({x['verdict']})" for x in a["failed_not_deployed"]),
        ]
    failed = ", ".join(md_cell(c) for c in a["failed"])
    lines += ["", f"FAILED: {failed}" if a["failed"] else "No case failed."]
    return "\n".join(lines) + "\n"


def _hist(ax, values: list[float], xlabel: str, title: str, zero_line: bool = False) -> None:
    from matplotlib.ticker import MaxNLocator

    v = [x for x in values if x is not None]
    if v:
        ax.hist(
            v, bins=min(20, max(5, len(v) // 2)), color="tab:blue", alpha=0.8, edgecolor="white"
        )
    else:
        ax.text(0.5, 0.5, "no data", transform=ax.transAxes, ha="center", va="center", color="0.5")
    if zero_line:  # the margin's zero in view, whatever the data: late is to its left
        ax.axvline(0, color="tab:red", ls="--", lw=1.2, label="0: late to the left")
        lo, hi = ax.get_xlim()
        ax.set_xlim(min(lo, -0.1 * (hi - lo)), max(hi, 1.0))
        ax.legend(fontsize=7)
    ax.set_xlabel(xlabel, fontsize=8)
    ax.set_ylabel("deployments", fontsize=8)
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))  # counts
    ax.set_title(title, fontsize=9)
    ax.tick_params(labelsize=7)
    ax.grid(True, lw=0.3, alpha=0.6)


def audit_figure(a: dict) -> bytes:
    """The timing distributions of an audit as one PNG: must-fire margin, TTF from wake-up,
    first path, lead over the next path, and over CAN the latency budget."""
    from matplotlib.ticker import MaxNLocator

    from acu.plots import DPI, plt, png

    rows = a["deployments"]
    can = any("latency_us" in x for x in rows)
    fig, axes = plt.subplots(3 if can else 2, 2, figsize=(10, 9.6 if can else 6.6), dpi=DPI)
    ax = axes.flat
    mf = [x["margin_ms"] for x in rows if x["expected"] == "must-fire"]
    _hist(ax[0], mf, "margin = required time - TTF [ms]", "Must-fire margin", zero_line=True)
    _hist(
        ax[1],
        [x["ttf_wakeup_ms"] for x in rows],
        "TTF from wake-up [ms]",
        "Decision time after wake-up",
    )
    counts = a["first_path_counts"]
    if counts:
        ax[2].bar(list(counts), list(counts.values()), color="tab:green")
    ax[2].set_xlabel("first path to fire", fontsize=8)
    ax[2].set_ylabel("deployments", fontsize=8)
    ax[2].set_title("Which path decided first", fontsize=9)
    ax[2].yaxis.set_major_locator(MaxNLocator(integer=True))
    ax[2].tick_params(labelsize=7)
    _hist(
        ax[3],
        [x["lead_over_next_path_ms"] for x in rows],
        "lead over the next path [ms]",
        "Lead of the first path",
    )
    if can:
        lat = [x.get("latency_us", {}) for x in rows]
        _hist(
            ax[4],
            [v.get("sample_to_decision_p99") for v in lat],
            "sample to decision, p99 [us]",
            "Node decision latency (p99 per case)",
        )
        _hist(
            ax[5],
            [v.get("deciding_frame_to_deploy_frame") for v in lat],
            "deciding frame to deploy frame [us]",
            "Deploy frame latency on the bus",
        )
    fig.tight_layout()
    return png(fig)


def audit_html(a: dict, meta: dict, figures: bool = True) -> str:
    """The audit as a self-contained HTML page (``acu audit --out``: audit.html)."""
    from acu.matrix.report import render
    from acu.plots import data_uri

    figure = data_uri(audit_figure(a)) if figures else None
    return render(
        "audit.html.j2", meta, audit=a, figure=figure, title=f"ACU timing audit {meta['matrix']}"
    )
