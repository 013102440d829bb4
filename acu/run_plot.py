"""``acu run --plot F.png|F.svg``: what the firmware did, from its own trace in physical units.

Four panels on one time axis (ms from the crash's time zero): corrected acceleration with the
wake-up and safing-armed moments, delta-V, occupant free-flight displacement with the 127 mm
(5 in) line, and every path's metric over its threshold (1.0 = fires) with each crossing. The
fire time (solid) and the RTTF (dashed) are drawn on every panel and named in the legend with
their values, so they stay apart even when the margin is small.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from firmware_model.engine import TRACE_FIELDS  # noqa: E402
from firmware_model.runner import Run  # noqa: E402
from firmware_model.trace import path_ratios, physical, time_ms  # noqa: E402

TRAVEL_MM = 127.0  # the 5 in of the 5 in - 30 ms rule (sensing.kinematics.required_time_to_fire)
FIRE_STYLE = {"color": "tab:red", "ls": "-", "lw": 1.6}
RTTF_STYLE = {"color": "black", "ls": (0, (5, 3)), "lw": 1.3}
SECOND_STYLE = {"color": "tab:red", "ls": ":", "lw": 1.4}


def plot_run(run: Run, path: str | Path, result: dict) -> None:
    """Write the figure of ``run`` (a ``run_pulse(..., trace=True)``) to ``path``."""
    ic = run.int_calibration
    t = time_ms(run.trace, run.sampled.t0_index, ic.fs_hz)
    _, phys = physical(run.trace, ic)
    col = {n: phys[:, j] for j, n in enumerate(TRACE_FIELDS)}
    ratios = path_ratios(run.trace, ic)
    ttf, rttf = result.get("ttf_ms"), result.get("rttf_ms")
    wake, armed = result.get("wakeup_ms"), (result.get("safing") or {}).get("t_ms")
    end = _end_ms(t, ttf, rttf)
    keep = (t >= -10.0) & (t <= end)
    t = t[keep]
    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    ax_a, ax_v, ax_d, ax_r = axes
    ax_a.plot(t, col["a"][keep], color="tab:blue", lw=1.0, label="acceleration (corrected) [g]")
    ax_a.set_ylabel("deceleration [g]")
    if wake is not None:
        ax_a.axvline(wake, color="tab:green", ls=":", lw=1.2, label=f"wake-up {wake:.1f} ms")
    if armed is not None:
        ax_a.axvline(
            armed, color="tab:purple", ls="-.", lw=1.2, label=f"safing armed {armed:.1f} ms"
        )
    ax_v.plot(t, col["dv"][keep], color="tab:orange", lw=1.2, label="delta-V [km/h]")
    ax_v.set_ylabel("delta-V [km/h]")
    ax_d.plot(t, col["d"][keep], color="tab:brown", lw=1.2, label="occupant displacement [mm]")
    travel_mm = TRAVEL_MM
    ax_d.axhline(travel_mm, color="gray", ls="--", lw=1.0, label=f"{travel_mm:.0f} mm (5 in)")
    reach = np.flatnonzero(col["d"][keep] >= travel_mm)
    if reach.size:
        ax_d.plot(t[reach[0]], travel_mm, "v", color="gray", ms=7)
        ax_d.annotate(
            f"firmware's own free flight: 127 mm at {t[reach[0]]:.1f} ms",
            (t[reach[0]], travel_mm),
            xytext=(-8, 8),
            textcoords="offset points",
            ha="right",
            fontsize=8,
        )
    ax_d.set_ylabel("free flight [mm]")
    ax_d.set_ylim(0, max(travel_mm * 1.3, float(np.nanmax(col["d"][keep], initial=0.0)) * 1.05))
    for name, r in ratios.items():
        rk = r[keep]
        # the dot is where the path's own condition (c_<path>) first held: a path may need
        # more than its metric (sts: a plateau first), so the ratio's crossing is not the fire
        hit = np.flatnonzero(col[f"c_{name}"][keep] > 0)
        t_path = ((result.get("paths") or {}).get(name) or {}).get("t_ms")
        when = " does not fire" if t_path is None else f" fires {t_path:.1f} ms"
        if t_path is not None and t_path > t[-1]:
            when += " (after the plot's end)"
        (line,) = ax_r.plot(t, rk, lw=1.1, label=name + when)
        if hit.size:
            ax_r.plot(t[hit[0]], min(rk[hit[0]], 1.95), "o", color=line.get_color(), ms=6)
    ax_r.axhline(1.0, color="gray", ls="--", lw=1.0, label="threshold")
    ax_r.set_ylabel("metric / threshold")
    ax_r.set_title(
        "each path's metric over its threshold (dot: the path's condition holds)", fontsize=8
    )
    ax_r.set_ylim(0, 2.0)
    ax_r.set_xlabel("time from time zero [ms]")
    for ax in axes:
        if ttf is not None:
            ax.axvline(ttf, **FIRE_STYLE, label=f"fire (first stage) {ttf:.1f} ms")
        if rttf is not None:
            ax.axvline(rttf, **RTTF_STYLE, label=f"RTTF {rttf:.1f} ms")
        second = (result.get("stages") or {}).get("second")
        if second is not None and second <= t[-1]:
            ax.axvline(second, **SECOND_STYLE, label=f"second stage {second:.1f} ms")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=7, ncol=2)
    margin = result.get("margin_ms")
    verdict = "DEPLOY" if result.get("deployed") else "no deploy"
    lat = result.get("lateral") or {}
    if lat.get("deployed") and not result.get("deployed"):
        # the traces drawn are the frontal module's: say who fired (helper 28: a side crash's
        # figure said "no deploy")
        verdict = "DEPLOY by the lateral module (frontal: no deploy)"
    sub = f"margin {margin:.1f} ms" if margin is not None else "no margin (no fire or no RTTF)"
    fig.suptitle(f"{result.get('pulse')}: {verdict} ({result.get('belt')}), {sub}", fontsize=11)
    fig.tight_layout()
    fig.savefig(str(path), dpi=100)
    plt.close(fig)


def _end_ms(t: np.ndarray, ttf: float | None, rttf: float | None) -> float:
    marks = [v for v in (ttf, rttf) if v is not None]
    return float(min(t[-1], max(60.0, 1.6 * max(marks)) if marks else 150.0))
