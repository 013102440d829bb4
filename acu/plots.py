"""matplotlib figures (Agg backend: no screen needed)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from sensing.conditioning import condition  # noqa: E402
from sensing.kinematics import delta_v  # noqa: E402
from sensing.pulse import Pulse  # noqa: E402


def plot_pulse(
    pulse: Pulse, summary: dict, path: str, cfc: float | None = 60, ttf_ms: float | None = None
) -> None:
    p = condition(pulse, cfc)
    t_ms = p.time_s * 1000.0
    a = p.x_g
    dv = delta_v(p.from_time_zero(), p.fs_hz) * 3.6
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.plot(
        t_ms,
        a,
        color="tab:blue",
        lw=1.0,
        label=f"deceleration (CFC{cfc:g}) [g]" if cfc else "deceleration [g]",
    )
    ax.set_xlabel("time from first contact [ms]")
    ax.set_ylabel("g")
    ax2 = ax.twinx()
    ax2.plot(t_ms[p.t0_index :], dv, color="tab:orange", lw=1.2, label="delta-V [km/h]")
    ax2.set_ylabel("km/h")
    if summary.get("rttf_ms") is not None:
        ax.axvline(
            summary["rttf_ms"], color="tab:red", ls="--", label=f"RTTF {summary['rttf_ms']:.1f} ms"
        )
    if ttf_ms is not None:
        ax.axvline(ttf_ms, color="tab:green", ls="-", label=f"TTF {ttf_ms:.1f} ms")
    ax.set_xlim(t_ms[0], min(t_ms[-1], 200.0))
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="upper right", fontsize=8)
    ax.set_title(summary["name"])
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_dbc(sensors, path: str, points=None) -> None:
    """Damage boundary curves (delta-V against square-pulse level) of BallInTubeSensors;
    ``points``: optional (delta_v_mps, level_g, label, fired) to place cases on the plane."""
    import numpy as np

    from sensing.bit import damage_boundary_curve, dbc_closed_form

    levels = np.geomspace(5.5, 150, 40)
    fig, ax = plt.subplots(figsize=(7, 5))
    for label, s in sensors:
        ax.plot(damage_boundary_curve(s, levels), levels, lw=1.5, label=f"{label} (simulated)")
        ax.plot(dbc_closed_form(s, levels), levels, ls=":", lw=1.0, label=f"{label} closed form")
    for dv, g, lab, fired in points or []:
        ax.plot(dv, g, "o" if fired else "x", color="tab:red" if fired else "tab:gray", ms=4)
        ax.annotate(lab, (dv, g), fontsize=6)
    ax.set_xlabel("delta-V of the square pulse [m/s]")
    ax.set_ylabel("level [g]")
    ax.set_yscale("log")
    ax.set_xlim(0, 25)
    ax.legend(fontsize=8)
    ax.set_title("Ball-in-tube damage boundary curves (closes to the right of a curve)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
