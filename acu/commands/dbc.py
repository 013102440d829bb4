"""``acu dbc``: the ball-in-tube damage boundary curves of a crash and a safing sensor."""

from __future__ import annotations

import json

import numpy as np

from sensing.bit import BallInTubeSensor, damage_boundary_curve, dbc_closed_form


def register(sub) -> None:
    p = sub.add_parser("dbc", help="ball-in-tube damage boundary curves (crash and safing sensors)")
    p.add_argument("--bias-g", type=float, default=5.0)
    p.add_argument("--damping-per-s", type=float, default=2000.0)
    p.add_argument("--travel-mm", type=float, default=3.0)
    p.add_argument("--safing-bias-g", type=float, default=2.0)
    p.add_argument("--safing-travel-mm", type=float, default=1.0)
    p.add_argument("--plot", metavar="FILE.png")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)


def run(args) -> int:
    crash = BallInTubeSensor(args.bias_g, args.damping_per_s, args.travel_mm)
    safing = BallInTubeSensor(args.safing_bias_g, args.damping_per_s, args.safing_travel_mm)
    levels = np.array([6, 8, 10, 15, 20, 30, 50, 80, 120], dtype=float)
    rows = {
        "levels_g": levels.tolist(),
        "crash_dv_mps": damage_boundary_curve(crash, levels).tolist(),
        "crash_closed_form_dv_mps": dbc_closed_form(crash, levels).tolist(),
        "safing_dv_mps": damage_boundary_curve(safing, levels).tolist(),
        "crash_dv_cal_mps": crash.dv_cal_mps,
        "safing_dv_cal_mps": safing.dv_cal_mps,
    }
    if args.plot:
        from acu.plots import plot_dbc

        plot_dbc([("crash sensor", crash), ("safing sensor", safing)], args.plot)
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    print(f"{'level g':>8s} {'crash m/s':>10s} {'closed form':>12s} {'safing m/s':>11s}")
    for A, c, f, s in zip(
        levels,
        rows["crash_dv_mps"],
        rows["crash_closed_form_dv_mps"],
        rows["safing_dv_mps"],
        strict=True,
    ):
        print(f"{A:8.0f} {c:10.2f} {f:12.2f} {s:11.2f}")
    if args.plot:
        print(f"plot written to {args.plot}")
    return 0
