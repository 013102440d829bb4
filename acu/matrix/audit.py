"""Timing audit of every deployment: TTF against the required time per stage, which path fired
first and by how much, the margin distribution, and (over CAN) the latency budget from the
deciding sample to the deploy frame on the bus."""

from __future__ import annotations

import numpy as np


def audit(results: list[dict]) -> dict:
    rows = []
    for r in results:
        if not r["deployed"]:
            continue
        fired = sorted((v["t_ms"], k) for k, v in r["paths"].items() if v["fired"])
        first_path, lead = None, None
        if fired:
            first_path = fired[0][1]
            lead = None if len(fired) < 2 else fired[1][0] - fired[0][0]
        row = {
            "case": r["name"],
            "expected": r["expected"],
            "verdict": r["verdict"],
            "required_ms": r["required_ms"],
            "stages_ms": r["stages"],
            "margin_ms": r["margin_ms"],
            "first_path": first_path,
            "lead_over_next_path_ms": lead,
            "paths_ms": {k: v["t_ms"] for k, v in r["paths"].items()},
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
    return {"deployments": rows, "margin_distribution_ms": dist, "first_path_counts": firsts}


def audit_markdown(a: dict) -> str:
    f = lambda v: "-" if v is None else f"{v:.1f}"  # noqa: E731
    lines = [
        "# Timing audit",
        "",
        "| case | verdict | first stage | second | pretensioner | required | margin | first path | lead ms | latency p99 us | deploy frame us |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for x in a["deployments"]:
        lat = x.get("latency_us", {})
        s = x["stages_ms"]
        lines.append(
            f"| {x['case']} | {x['verdict']} | {f(s['first'])} | {f(s['second'])} | {f(s['pretensioner'])} | "
            f"{f(x['required_ms'])} | {f(x['margin_ms'])} | {x['first_path']} | {f(x['lead_over_next_path_ms'])} | "
            f"{f(lat.get('sample_to_decision_p99'))} | {f(lat.get('deciding_frame_to_deploy_frame'))} |"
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
    return "\n".join(lines) + "\n"
