"""What ``acu show --algorithms`` reports: each path against its threshold, and the decision."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from firmware_model.result import sensing_mode
from sensing.analysis import summarise
from sensing.calibrate import CLOSENESS_PATHS, path_closeness
from sensing.calibration import load_calibration
from sensing.discriminator import Decision, discriminate_pulse
from sensing.paths import path_names
from sensing.pulse import Pulse
from sensing.stiffening import HELD_REASONS


def decision_dict(d: Decision, rttf_ms: float | None) -> dict:
    ttf = d.ttf_ms
    return {
        "belt": "belted" if d.belted else "unbelted",
        "deployed": d.deployed,
        "ttf_ms": ttf,
        "ttf_wakeup_ms": d.ms_from_wake(d.fire_index),
        "rttf_ms": rttf_ms,
        "margin_ms": None if (ttf is None or rttf_ms is None) else rttf_ms - ttf,
        "stages": {k: d.ms_from_t0(v) for k, v in d.stages.items()},
        "paths": {
            p: {"fired": d.paths[p] is not None, "t_ms": d.ms_from_t0(d.paths[p])}
            for p in path_names()
        },
        "safing": {"armed": d.safing_index is not None, "t_ms": d.ms_from_t0(d.safing_index)},
        "wakeup_ms": d.ms_from_t0(d.wake_index),
        "faults": list(d.faults),
        # the float reference models no satellite faults: a satellite channel is a healthy one
        "upfront": (up := "healthy" if "corr_u_g" in d.traces else "not fitted"),
        "sensing": sensing_mode(up),
    }


def algorithms_report(
    pulse: Pulse,
    calibration: str | None,
    belted: bool,
    plot: str | None,
    cfc: float | None = 60,
) -> dict:
    """The decision and each path against its threshold; its RTTF is the summary's, at the
    same ``cfc`` (two RTTFs on one screen, 13.5 and 13.9 ms, otherwise; helper 38)."""
    cal = load_calibration(calibration)
    d = discriminate_pulse(pulse, cal, belted)
    out = decision_dict(d, summarise(pulse, cfc)["rttf_ms"])
    closest = path_closeness(d, cal.thresholds(belted), cal)
    for name, p in out["paths"].items():
        # how near a path came, where a fire was possible (the search's closeness: 1 is the
        # threshold): what tells an engineer a "not crossed" path was 0.95 or 0.1 away
        p["enabled"] = cal.section(name).enabled
        if name not in CLOSENESS_PATHS:
            continue  # a registered path the closeness has no measure for
        r, k = closest.get(name, (None, -1))
        p["closest_ratio"] = None if r is None else round(r, 3)
        p["closest_t_ms"] = d.ms_from_t0(k) if k >= 0 else None
    # where the STS rough-road gate held the event, and why: a plateau and a stiff level above
    # their thresholds with no crossing would otherwise read as a wrong panel
    held = np.nan_to_num(d.traces.get("sts_held", np.zeros(0)), nan=0.0)
    if "sts" in out["paths"] and held.size:
        if d.fire_index is not None:  # what held it up to the decision, not after
            held = held[: d.fire_index + 1]
        codes = sorted({int(c) for c in np.unique(held) if c > 0})
        sts = out["paths"]["sts"]
        sts["held_by"] = [HELD_REASONS[c] for c in codes]
        sts["held_ms"] = float(np.count_nonzero(held > 0) * 1000.0 / d.fs_hz)
        if codes and "closest_ratio" in sts and not sts["fired"]:
            # how near it came had the gate been open: a crash it held shows it would cross
            traces = {**d.traces, "sts_held": np.zeros_like(d.traces["sts_held"])}
            r, k = path_closeness(replace(d, traces=traces), cal.thresholds(belted), cal)["sts"]
            sts["ungated_ratio"] = round(r, 3)
            sts["ungated_t_ms"] = d.ms_from_t0(k) if k >= 0 else None
    blocked = (d.traces["guard_excess_g"] > d.traces["guard_limit_g"]) & (d.traces["awake"] > 0)
    out["abuse_blocked_ms"] = float(np.count_nonzero(blocked) * 1000.0 / d.fs_hz)
    out["calibration"] = {"name": cal.name, "sha256": cal.sha256()}
    if plot:
        plot_algorithms(d, out, cal, pulse.meta.name, plot)
    return out


def plot_algorithms(d: Decision, out: dict, cal, name: str, path: str) -> None:
    from acu.plots import plt

    t = (np.arange(d.traces["corr_g"].size) - d.t0_index) * 1000.0 / d.fs_hz
    th = cal.thresholds(d.belted)
    tr = d.traces
    panels = [
        (
            "acceleration [g]",
            [("sample", tr["corr_g"]), ("MWA", tr["mwa_g"]), ("MWA threshold", tr["mwa_thr_g"])],
        ),
        (
            "RED: dv^2/2 - k d [J/kg]",
            [("metric", tr["red_j_per_kg"]), ("e0", np.full_like(t, th.red_e0_j_per_kg))],
        ),
        (
            "FEW PRD [kW/(kg s)]",
            [
                ("metric", tr["prd_kw_per_kg_s"]),
                ("threshold", np.full_like(t, th.few_prd_kw_per_kg_s)),
            ],
        ),
        (
            "eBIT / delta-V [km/h]",
            [
                ("eBIT", tr["bit_kmh"]),
                ("eBIT threshold", np.full_like(t, th.bit_dv_kmh)),
                ("delta-V", tr["dv_kmh"]),
            ],
        ),
        (
            "STS: plateau / stiff / rise [g]",
            [
                ("plateau", tr["sts_plateau_g"]),
                ("plateau threshold", np.full_like(t, th.sts_plateau_g)),
                ("stiff", tr["sts_short_g"]),
                ("stiff threshold", np.full_like(t, th.sts_stiff_g)),
                # asked only where the satellite judges (fitted, healthy, UFS on)
                *(
                    [("rise", tr["sts_rise_g"]), ("rise threshold", np.full_like(t, th.sts_rise_g))]
                    if "corr_u_g" in tr and cal.ufs.enabled
                    else []
                ),
            ],
        ),
        (
            "UFS / central dV [km/h]" + ("" if "corr_u_g" in tr else " (no upfront channel)"),
            [
                ("satellite window delta-V", tr["ufs_dv_kmh"]),
                ("UFS threshold", np.full_like(t, th.ufs_dv_kmh)),
                ("central delta-V", tr["dv_kmh"]),
                ("central gate", np.full_like(t, th.ufs_min_dv_kmh)),
            ],
        ),
        ("guard excess [g]", [("excess", tr["guard_excess_g"]), ("limit", tr["guard_limit_g"])]),
    ]
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 15), sharex=True)
    for ax, (label, series) in zip(axes, panels, strict=True):
        for lab, y in series:
            ax.plot(t, y, lw=1.0, label=lab)
        if label.startswith("STS") and "sts_held" in tr:  # where the rough-road gate held it
            held = np.nan_to_num(tr["sts_held"]) > 0
            if held.any():
                ax.fill_between(
                    t, 0, 1, where=held, transform=ax.get_xaxis_transform(), color="tab:gray",
                    alpha=0.2, label="rough-road gate held",
                )  # fmt: skip
        ax.set_ylabel(label, fontsize=8)
        ax.legend(fontsize=7, loc="upper left")
        if out["rttf_ms"] is not None:
            ax.axvline(out["rttf_ms"], color="tab:red", ls="--", lw=0.8)
        if out["ttf_ms"] is not None:
            ax.axvline(out["ttf_ms"], color="tab:green", lw=0.8)
    axes[-1].set_xlabel("time from first contact [ms] (red dashed: RTTF, green: first stage)")
    hi = max(150.0, (out["ttf_ms"] or 0) + 50)
    axes[-1].set_xlim(t[0], min(t[-1], hi))
    axes[0].set_title(f"{name}: {'DEPLOY' if out['deployed'] else 'no deploy'} ({out['belt']})")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
