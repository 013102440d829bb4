"""matplotlib figures (Agg backend: no screen needed) and the data behind them.

Every figure of the reports is drawn from the return value of a plain function (``kinematics``,
``margin_series``, ``bit_sensors`` + ``dbc_data``, ``dbc_points``), so that a test can check what
a figure shows without reading pixels, and so that ``acu dbc --plot`` and the matrix report draw
one damage boundary from one calibration. Units are km/h, g, ms and mm throughout. Figures are
PNG at a small dpi with no metadata (matplotlib writes its web address into the file otherwise),
for pages that must be self-contained.
"""

from __future__ import annotations

import base64
import io
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.transforms import Bbox  # noqa: E402

from sensing.conditioning import condition, remove_pretrigger_bias, x_from_rest  # noqa: E402
from sensing.kinematics import G0, cumulative_integral, delta_v  # noqa: E402
from sensing.pulse import Pulse  # noqa: E402
from sensing.sensor import DOOR_CHANNELS  # noqa: E402

KMH_PER_MPH = 1.609344
TRAVEL_MM = 127.0  # the 5 in of the 5 in - 30 ms rule
DPI = 72
CASE_DPI = 84  # the case figures are small: a little sharper than the rest
DBC_DPI = 90  # ~45 numbered points: the numbers must stay legible
FIRE = dict(color="tab:green", ls="-", lw=1.6)
REQUIRED = dict(color="tab:red", ls="--", lw=1.3)
WAKE = dict(color="tab:purple", ls=":", lw=1.3)


def png(fig, dpi: int = DPI, close: bool = True) -> bytes:
    """The figure as PNG bytes, without the ``Software`` text chunk (a URL)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    if close:
        plt.close(fig)
    return buf.getvalue()


def data_uri(png_bytes: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png_bytes).decode("ascii")


def plain(text: str, limit: int = 48) -> str:
    """A name as figure text: ``$`` escaped (matplotlib would read ``$...$`` as mathtext),
    non-printable characters as ``?``, a long name cut with an ellipsis."""
    s = "".join(ch if ch.isprintable() else "?" for ch in str(text))
    if len(s) > limit:
        s = s[: limit - 1] + "\u2026"
    return s.replace("$", r"\$")


def _fmt(v, f: str = ".1f") -> str:
    return "-" if v is None else format(v, f)


# ---- one case ---------------------------------------------------------------------------------


def kinematics(pulse: Pulse, cfc: float | None = 60, pre_ms: float = 10.0) -> dict:
    """The longitudinal pulse as the case figures show it, from ``pre_ms`` before first contact.

    Conditioned like ``sensing.analysis.summarise`` (pre-trigger bias removed, CFC ``cfc``);
    delta-V [km/h] and the unbelted occupant's free-flight displacement [mm] are the integrals
    the RTTF is read from (``sensing.conditioning.RestedX``: from the rest before time zero).

    :returns: ``t_ms``, ``a_g``, ``dv_kmh``, ``d_mm`` (arrays of one length), and
        ``delta_v_max_kmh``, ``t_delta_v_max_ms`` (the square-pulse equivalent's inputs).
    """
    rest = x_from_rest(pulse, cfc)
    fs = pulse.fs_hz
    pre = min(pulse.t0_index, int(round(pre_ms * fs / 1000.0)))
    a = rest.x_g[rest.n_before - pre :]
    dv = rest.delta_v_mps(pre) * 3.6
    d = rest.displacement_m(pre) * 1000.0
    k = int(np.argmax(dv[pre:]))
    return {
        "t_ms": np.arange(-pre, a.size - pre) * (1000.0 / fs),
        "a_g": a,
        "dv_kmh": dv,
        "d_mm": d,
        "delta_v_max_kmh": float(dv[pre + k]),
        "t_delta_v_max_ms": 1000.0 * k / fs,
    }


def _held_to(v: np.ndarray, n: int) -> np.ndarray:
    """``v`` cut or extended to ``n`` samples, its last value held (a trace from time zero
    beside channels that run longer)."""
    return v[:n] if v.size >= n else np.concatenate([v, np.full(n - v.size, v[-1])])


def lateral_kinematics(pulse: Pulse, pre_ms: float = 10.0) -> dict:
    """A side or rollover pulse as the case figures show it (the keys of ``kinematics``, and
    the labels of its panels). Side: the struck side's satellite, inboard-positive, its
    delta-V, and the door's intrusion towards the occupant against the 120 mm gap. Rollover:
    the lateral acceleration, the roll rate (deg/s) and the roll angle against theta_c."""
    fs = pulse.fs_hz
    t0 = pulse.t0_index
    pre = min(t0, int(round(pre_ms * fs / 1000.0)))
    n = pulse.n_samples - t0
    zeros = np.zeros(pre)
    t_ms = np.arange(-pre, n) * (1000.0 / fs)
    if "struck_side" in pulse.extra:
        side = pulse.extra["struck_side"]
        sign = -1.0 if side == "left" else 1.0
        a = sign * np.asarray(pulse.channel(f"sat_{side}"))[t0 - pre :]
        dv = np.concatenate([zeros, np.cumsum(a[pre:]) / fs * G0 * 3.6])
        intr = np.asarray(pulse.extra["intrusion_m"]) * 1000.0
        d = np.concatenate([zeros, _held_to(intr, n)])
        labels = {
            "a_label": f"{side} B-pillar satellite, inboard",
            "a_unit": "accel. [g]",
            "v_label": "satellite delta-V",
            "v_unit": "delta-V [km/h]",
            "d_label": "door intrusion",
            "d_unit": "intrusion\n[mm]",
            "d_line": 120.0,
            "d_line_label": "120 mm gap",
        }
    else:
        a = np.asarray(pulse.channel("y"))[t0 - pre :]
        dv = np.asarray(pulse.channel("roll_rate_dps"))[t0 - pre :]
        roll = np.abs(np.asarray(pulse.extra["roll_angle_deg"], dtype=float))
        if roll.size == pulse.n_samples:
            roll = roll[t0:]
        d = np.concatenate([zeros, _held_to(roll, n)])
        labels = {
            "a_label": "lateral acceleration (Y)",
            "a_unit": "accel. [g]",
            "v_label": "roll rate",
            "v_unit": "roll rate\n[deg/s]",
            "d_label": "roll angle",
            "d_unit": "|roll|\n[deg]",
            "d_line": float(pulse.extra["stability_angle_deg"]),
            "d_line_label": "stability angle",
        }
    k = int(np.argmax(dv))
    return {
        "t_ms": t_ms,
        "a_g": a,
        "dv_kmh": dv,
        "d_mm": d,
        "delta_v_max_kmh": float(dv[k]),
        "t_delta_v_max_ms": float(t_ms[k]),
        **labels,
    }


def _events_window(kin: dict, marks: list[float | None]) -> float:
    """Right edge of a case figure [ms]: past every marker and the 127 mm point, 60 ms at least."""
    hit = np.flatnonzero(kin["d_mm"] >= kin.get("d_line", TRAVEL_MM))
    t127 = float(kin["t_ms"][hit[0]]) if hit.size else None
    last = max([m for m in [*marks, t127] if m is not None] + [0.0])
    # 300 ms at most, unless a marker is later (a soil-trip rollover fires at 355 ms: a figure
    # that ends before its fire hides it)
    last_mark = max([m for m in marks if m is not None] + [0.0])
    cap = max(300.0, 1.15 * last_mark + 5.0)
    return float(min(kin["t_ms"][-1], cap, max(60.0, 1.15 * last + 5.0)))


class CaseFigure:
    """The small three-panel figure of one case (deceleration, delta-V, occupant travel against
    time), built once and redrawn for each case: a new figure per case costs three times as
    much, and 47 cases must render in a few seconds."""

    def __init__(self) -> None:
        fig, axes = plt.subplots(
            3, 1, sharex=True, figsize=(5.0, 4.9), dpi=CASE_DPI, height_ratios=(1.4, 1.0, 1.0)
        )
        fig.subplots_adjust(left=0.14, right=0.97, top=0.78, bottom=0.10, hspace=0.12)
        self.fig, self.axes = fig, axes
        ax_a, ax_v, ax_d = axes
        (self.la,) = ax_a.plot([], [], color="tab:blue", lw=1.0, label="deceleration, CFC60")
        (self.lv,) = ax_v.plot([], [], color="tab:orange", lw=1.2, label="delta-V")
        (self.ld,) = ax_d.plot([], [], color="tab:brown", lw=1.2, label="occupant travel")
        self.l127 = ax_d.axhline(TRAVEL_MM, color="k", ls="-.", lw=0.8, label="127 mm (5 in)")
        (self.p127,) = ax_d.plot([], [], "o", color="k", ms=4)
        ax_a.axhline(0, color="0.6", lw=0.6)
        ax_a.set_ylabel("decel. [g]", fontsize=8)
        ax_v.set_ylabel("delta-V [km/h]", fontsize=8)
        ax_d.set_ylabel("occupant\ntravel [mm]", fontsize=8)
        ax_d.set_xlabel("time from first contact [ms]", fontsize=8)
        for ax in axes:
            ax.tick_params(labelsize=7)
            ax.grid(True, lw=0.3, alpha=0.6)
        self.marks = {
            key: [ax.axvline(0.0, **style) for ax in axes]
            for key, style in (("wake", WAKE), ("fire", FIRE), ("required", REQUIRED))
        }
        handles = [self.la, self.lv, self.ld, self.marks["wake"][0], self.marks["fire"][0]]
        handles += [self.marks["required"][0], ax_d.get_lines()[1]]
        self.legend = fig.legend(
            handles=handles,
            labels=[h.get_label() for h in handles],
            loc="upper center",
            bbox_to_anchor=(0.5, 0.935),
            ncol=3,
            fontsize=7,
            frameon=False,
            handlelength=2.2,
        )
        self.title = fig.suptitle("", fontsize=9, y=0.995)
        self.notes: list = []

    def render(
        self,
        name: str,
        verdict: str,
        kin: dict,
        wake_ms: float | None,
        ttf_ms: float | None,
        required_ms: float | None,
        required_is_rttf: bool = True,
    ) -> bytes:
        """PNG of one case (times in ms from first contact, None: no such event).
        ``required_is_rttf``: the required time is the pulse's RTTF (else one the matrix gives);
        the dot on the 127 mm line is where the occupant reaches it (RTTF + 30 ms)."""
        t, ax_a, ax_v, ax_d = kin["t_ms"], *self.axes
        line_at = kin.get("d_line", TRAVEL_MM)  # a lateral case's gap or stability angle
        self.l127.set_ydata([line_at, line_at])
        ax_a.set_ylabel(kin.get("a_unit", "decel. [g]"), fontsize=8)
        ax_v.set_ylabel(kin.get("v_unit", "delta-V [km/h]"), fontsize=8)
        ax_d.set_ylabel(kin.get("d_unit", "occupant\ntravel [mm]"), fontsize=8)
        x1 = _events_window(kin, [wake_ms, ttf_ms, required_ms])
        keep = t <= x1
        for line, y in ((self.la, kin["a_g"]), (self.lv, kin["dv_kmh"]), (self.ld, kin["d_mm"])):
            line.set_data(t[keep], y[keep])
        for ax, y, floor in ((ax_a, kin["a_g"], -2.0), (ax_v, kin["dv_kmh"], 0.0)):
            lo, hi = min(floor, float(y[keep].min())), float(y[keep].max())
            ax.set_ylim(lo - 0.05 * (hi - lo + 1), hi + 0.15 * (hi - lo + 1))
        d_top = float(kin["d_mm"][keep].max())
        ax_d.set_ylim(0, min(max(1.6 * line_at, 1.08 * d_top), 3.2 * line_at))
        ax_a.set_xlim(float(t[0]), x1)
        hit = np.flatnonzero(kin["d_mm"] >= line_at)
        self.p127.set_data(t[hit[:1]], kin["d_mm"][hit[:1]])
        lateral = "d_line" in kin
        if lateral:
            req_label = "required (model)" if required_is_rttf else "required (matrix)"
        else:
            req_label = "required (RTTF)" if required_is_rttf else "required (matrix)"
        texts = [
            kin.get("a_label", "deceleration, CFC60"),
            kin.get("v_label", "delta-V"),
            kin.get("d_label", "occupant travel"),
            "no wake-up" if wake_ms is None else f"wake-up {wake_ms:.1f} ms",
            ("no fire" if ttf_ms is None else f"fire {ttf_ms:.1f} ms")
            if lateral
            else ("no fire" if ttf_ms is None else f"fire (1st stage) {ttf_ms:.1f} ms"),
            ("no required time" if lateral else "no required time (never 127 mm)")
            if required_ms is None
            else f"{req_label} {required_ms:.1f} ms",
            kin.get("d_line_label", "127 mm (5 in)"),
        ]
        for text, label in zip(self.legend.get_texts(), texts, strict=True):
            text.set_text(label)
        for key, x in (("wake", wake_ms), ("fire", ttf_ms), ("required", required_ms)):
            for line in self.marks[key]:
                line.set_visible(x is not None)
                if x is not None:
                    line.set_xdata([x, x])
        # a side or rollover case's required time is its model's, not an RTTF (helper 32)
        self._annotate(ttf_ms, required_ms, "req." if lateral or not required_is_rttf else "RTTF")
        self.title.set_text(f"{plain(name)} [{verdict}]")
        self.title.set_color(
            "tab:red" if verdict in ("late", "missed", "inadvertent", "unjudged") else "k"
        )
        return png(self.fig, dpi=CASE_DPI, close=False)

    def _annotate(self, ttf_ms: float | None, required_ms: float | None, req: str) -> None:
        """Short labels at the top of the deceleration panel, each on the outer side of its line
        (the earlier one to its left, the later one to its right): they cannot meet however
        small the margin, and the two lines differ in colour and dash besides."""
        for n in self.notes:
            n.remove()
        marks = [
            (x, lab, st["color"])
            for x, lab, st in ((ttf_ms, "fire", FIRE), (required_ms, req, REQUIRED))
            if x is not None
        ]
        marks.sort(key=lambda m: m[0])
        self.notes = []
        for i, (x, lab, color) in enumerate(marks):
            left = len(marks) == 2 and i == 0
            self.notes.append(
                self.axes[0].annotate(
                    lab,
                    xy=(x, 1.0),
                    xycoords=("data", "axes fraction"),
                    xytext=(-3 if left else 3, -3),
                    textcoords="offset points",
                    ha="right" if left else "left",
                    va="top",
                    fontsize=7,
                    color=color,
                    bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.85),
                )
            )

    def close(self) -> None:
        plt.close(self.fig)


# ---- margin against speed -------------------------------------------------------------------


def margin_series(results: list[dict]) -> dict:
    """What the margin figure plots: must-fire cases only (a may-fire case that fires late is
    no failure, and would read as one), one series per kind of test.

    A library kind (per belt) is one family over speed and is joined by a line; a crash-test
    file is a test of its own and stays a lone point (NHTSA 10146 at 57 km/h and 7292 at 113 km/h
    are different vehicles: a line between them would be a trend that does not exist).

    :returns: ``series`` (each ``label``, ``kind``, ``belt``, ``joined``, ``points`` as
        ``(speed_kmh, margin_ms, case)`` sorted by speed), ``missed`` (must-fire cases without a
        fire: no margin to plot) and ``no_speed`` (must-fire cases without an impact speed).
    """
    groups: dict[tuple, dict] = {}
    missed, no_speed = [], []
    for r in results:
        if r["expected"] != "must-fire":
            continue
        if r["margin_ms"] is None:
            missed.append(r["name"])
            continue
        if not r.get("speed_kmh"):
            no_speed.append(r["name"])
            continue
        if r["kind"] == "crash-test":
            key, label, joined = ("test", r["name"]), f"{r['name']} (crash test)", False
        else:
            belt = r.get("belt", "unbelted")
            key, joined = ("kind", r["kind"], belt), True
            label = r["kind"] + (", belted" if belt == "belted" else "")
        g = groups.setdefault(
            key,
            {
                "label": label,
                "kind": r["kind"],
                "mode": crash_mode(r["kind"]),
                "belt": r.get("belt"),
                "joined": joined,
                "points": [],
            },
        )
        g["points"].append((float(r["speed_kmh"]), float(r["margin_ms"]), r["name"]))
    series = list(groups.values())
    for s in series:
        s["points"].sort()
    series.sort(key=lambda s: (not s["joined"], s["label"]))
    return {"series": series, "missed": missed, "no_speed": no_speed}


# the crash modes' panels of the margin figure, in this order, and what their margin is to
MODE_PANELS = {
    "frontal": "frontal: to the RTTF (5 in - 30 ms)",
    "side": "side: to the side model's required time",
    "rollover": "rollover: to the static stability angle's time",
}


def crash_mode(kind: str) -> str:
    """The crash mode of a case's kind (a crash-test file is judged on its frontal decision)."""
    if kind.startswith("roll"):
        return "rollover"
    if kind.startswith("side"):
        return "side"
    return "frontal"


def margin_figure(data: dict) -> bytes:
    """One panel per crash mode in the data, each on its own scale: a rollover's margin of
    hundreds of ms beside a frontal one of a few squashed the frontal margins to a line at 0."""
    modes = [m for m in MODE_PANELS if any(s.get("mode", "frontal") == m for s in data["series"])]
    modes = modes or ["frontal"]
    fig, axes = plt.subplots(
        len(modes), 1, figsize=(8.6, 1.0 + 3.4 * len(modes)), dpi=DPI, squeeze=False
    )
    lone_markers = iter("DsP^vX*")
    for ax, mode in zip(axes[:, 0], modes, strict=True):
        series = [s for s in data["series"] if s.get("mode", "frontal") == mode]
        for s in series:
            x, y, _ = zip(*s["points"], strict=True)
            if s["joined"]:
                ax.plot(x, y, "o-", ms=4, lw=1.2, label=plain(s["label"]))
            else:
                ax.plot(x, y, next(lone_markers, "D"), ms=6, ls="none", label=plain(s["label"]))
        ax.axhline(0, color="k", lw=0.9)
        lo = min([p[1] for s in series for p in s["points"]] + [0.0])
        ax.axhspan(min(lo * 1.2, -1.0), 0, color="tab:red", alpha=0.08, label="late (margin < 0)")
        ax.set_xlabel("impact speed [km/h]", fontsize=8)
        ax.set_ylabel("margin [ms]")
        ax.set_title(MODE_PANELS[mode], fontsize=9, loc="left")
        top = ax.secondary_xaxis(
            "top", functions=(lambda k: k / KMH_PER_MPH, lambda m: m * KMH_PER_MPH)
        )
        top.set_xlabel("impact speed [mph]", fontsize=7)
        top.tick_params(labelsize=7)
        ax.grid(True, lw=0.3, alpha=0.6)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    fig.suptitle(
        "Must-fire cases: margin = required time - TTF, by crash mode and kind of test",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    return png(fig)


# ---- damage boundary curves ---------------------------------------------------------------------


def bit_sensors(cal, belted: bool = False, damping_per_s: float = 2000.0):
    """The crash path's electronic ball-in-tube and the safing integrator of ``cal`` as
    ``BallInTubeSensor``\\ s: bias and calibration delta-V from the calibration; ``damping_per_s``
    sets only the travel of the equivalent physical ball (the firmware integrates, it has no
    damping), so the closed-form boundary does not depend on it."""
    from sensing.bit import BallInTubeSensor

    th = cal.thresholds(belted)
    crash = BallInTubeSensor.from_calibration(th.bit_dv_kmh / 3.6, th.bit_bias_g, damping_per_s)
    safing = BallInTubeSensor.from_calibration(
        cal.safing.dv_kmh / 3.6, cal.safing.bias_g, damping_per_s
    )
    return crash, safing


def dbc_data(sensors: list[tuple[str, object]], n: int = 120, top_g: float = 200.0) -> dict:
    """The damage boundary curves the figures draw: for each ``(label, BallInTubeSensor)``, the
    heavy-damping closed form ``dV = dV_cal A / (A - bias)`` (the firmware's eBIT integrator
    exactly; the simulated ball is within 2 % at c/m = 2000 1/s, tests/test_algorithms.py) in
    km/h over square-pulse levels from just above the bias to ``top_g``."""
    from sensing.bit import dbc_closed_form

    curves = []
    for label, s in sensors:
        # from 0.1 % above the bias (where the boundary is far off to the right) upward
        levels = s.bias_g + np.geomspace(1e-3 * s.bias_g + 1e-3, top_g - s.bias_g, n)
        curves.append(
            {
                "label": label,
                "bias_g": float(s.bias_g),
                "travel_mm": float(s.travel_mm),
                "damping_per_s": float(s.damping_per_s),
                "dv_cal_kmh": float(s.dv_cal_mps * 3.6),
                "levels_g": levels.tolist(),
                "dv_kmh": (dbc_closed_form(s, levels) * 3.6).tolist(),
            }
        )
    return {"curves": curves}


def dbc_points(cases: list[tuple[str, dict, bool]]) -> list[dict]:
    """Cases as equivalent square pulses, numbered in matrix order: delta-V = the pulse's
    maximum delta-V, level = mean deceleration up to it (``(name, kinematics, deployed)`` in).
    A case without a positive delta-V has no place on log axes: ``level_g`` None; nor has a
    side or rollover case (its panels are a satellite's or a roll rate: not the frontal
    damage boundary's axes), which keeps its number."""
    out = []
    for i, (name, kin, fired) in enumerate(cases, start=1):
        dv = kin["delta_v_max_kmh"]
        t_s = max(kin["t_delta_v_max_ms"], 1.0) / 1000.0
        level = dv / 3.6 / t_s / G0 if dv > 0.05 and "d_line" not in kin else None
        out.append({"n": i, "name": name, "dv_kmh": dv, "level_g": level, "fired": bool(fired)})
    return out


def _place_labels(ax, xy: np.ndarray, texts: list[str], fontsize: float = 6.5) -> list:
    """Numbers beside their points without overlapping each other, any marker or the axes'
    edge: each takes the first free spot on rings of growing radius around its point (a
    greedy search, densest points first); a grey leader line joins a label set further out."""
    fig = ax.figure
    px = fig.dpi / 72.0
    pts = ax.transData.transform(xy)
    frame = ax.get_window_extent(fig.canvas.get_renderer())
    m = 3.0 * px
    taken = [Bbox.from_bounds(x - m, y - m, 2 * m, 2 * m) for x, y in pts]
    crowd = [int(np.sum(np.hypot(*(pts - p).T) < 30 * px)) for p in pts]
    out = []
    for i in sorted(range(len(texts)), key=lambda i: -crowd[i]):
        w = (0.62 * fontsize * len(texts[i]) + 2.0) * px
        h = 1.15 * fontsize * px
        best, best_hits = None, None
        for radius in (6, 9, 13, 18, 24, 31, 40):
            for k in range(12):
                ang = math.pi / 4 + k * math.pi / 6
                dx, dy = radius * math.cos(ang), radius * math.sin(ang)
                cx, cy = pts[i][0] + dx * px, pts[i][1] + dy * px
                box = Bbox.from_bounds(cx - w / 2, cy - h / 2, w, h)
                inside = frame.contains(box.x0, box.y0) and frame.contains(box.x1, box.y1)
                hits = sum(box.overlaps(b) for b in taken) + (0 if inside else 99)
                if best_hits is None or hits < best_hits:
                    best, best_hits = (dx, dy, box, radius), hits
                if hits == 0:
                    break
            if best_hits == 0:
                break
        dx, dy, box, radius = best
        taken.append(box)
        lead = dict(arrowstyle="-", lw=0.5, color="0.45", shrinkA=0, shrinkB=2)
        out.append(
            ax.annotate(
                texts[i],
                xy=tuple(xy[i]),
                xytext=(dx, dy),
                textcoords="offset points",
                ha="center",
                va="center",
                fontsize=fontsize,
                arrowprops=lead if radius > 9 else None,
            )
        )
    return out


def dbc_figure(data: dict, points: list[dict] | None = None, simulated: list[dict] | None = None):
    """The damage boundary figure: curves of ``dbc_data``, cases of ``dbc_points`` as numbered
    markers (the page lists the numbers), ``simulated``: optional physical-ball points
    (``label``, ``levels_g``, ``dv_kmh``). Returns the figure (``png`` turns it into bytes)."""
    fig, ax = plt.subplots(figsize=(8.4, 6.0), dpi=DBC_DPI)
    fig.subplots_adjust(left=0.09, right=0.97, top=0.94, bottom=0.18)
    styles = iter(({"color": "tab:blue", "lw": 1.8}, {"color": "tab:olive", "lw": 1.8, "ls": "--"}))
    for c in data["curves"]:
        st = next(styles, {"lw": 1.4, "ls": "-."})
        ax.plot(
            c["dv_kmh"],
            c["levels_g"],
            label=f"{c['label']}: {c['dv_cal_kmh']:.1f} km/h above {c['bias_g']:.1f} g",
            **st,
        )
    for s, marker in zip(simulated or [], "+x1234", strict=False):
        ax.plot(s["dv_kmh"], s["levels_g"], marker, ms=7, color="k", label=s["label"])
    placed = [p for p in (points or []) if p["level_g"] is not None]
    xs = [p["dv_kmh"] for p in placed] + [v for c in data["curves"] for v in (c["dv_cal_kmh"],)]
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(max(0.2, 0.7 * min(xs)), 1.5 * max(xs + [60.0]))
    ys = [p["level_g"] for p in placed]
    ax.set_ylim(
        0.8 * min(ys + [c["bias_g"] for c in data["curves"]] + [2.0]), 1.3 * max(ys + [100.0])
    )
    for fired, style in (
        (True, dict(color="tab:red", marker="o")),
        (False, dict(color="0.35", marker="o", mfc="white")),
    ):
        sel = [p for p in placed if p["fired"] is fired]
        if sel:
            ax.plot(
                [p["dv_kmh"] for p in sel],
                [p["level_g"] for p in sel],
                ls="none",
                ms=4.5,
                label="case, fired" if fired else "case, not fired",
                **style,
            )
    if placed:
        xy = np.array([(p["dv_kmh"], p["level_g"]) for p in placed])
        _place_labels(ax, xy, [str(p["n"]) for p in placed])
    ax.set_xlabel("delta-V of the equivalent square pulse [km/h]")
    ax.set_ylabel("square-pulse level [g]")
    ax.grid(True, which="both", lw=0.3, alpha=0.5)
    ax.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2, frameon=False)
    title = "Damage boundary curves (a path closes right of its curve)"
    ax.set_title(title + ("; numbers: cases" if placed else ""), fontsize=10)
    return fig


def plot_dbc(data: dict, path: str, points=None, simulated=None) -> None:
    """``dbc_figure`` to a file (``acu dbc --plot``; the format from its suffix)."""
    fig = dbc_figure(data, points, simulated)
    fig.savefig(path, dpi=100)
    plt.close(fig)


# ---- acu show --plot ---------------------------------------------------------------------------


def plot_pulse(
    pulse: Pulse, summary: dict, path: str, cfc: float | None = 60, ttf_ms: float | None = None
) -> None:
    p = condition(pulse, cfc)
    t_ms = p.time_s * 1000.0
    a = p.x_g
    dv = x_from_rest(pulse, cfc).delta_v_mps() * 3.6  # the RTTF's: from the rest before t0
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.plot(
        t_ms,
        a,
        color="tab:blue",
        lw=1.0,
        label=f"deceleration (CFC{cfc:g}) [g]" if cfc else "deceleration [g]",
    )
    ax.set_xlabel("time from first contact [ms]")
    ax.set_ylabel("deceleration [g]")
    ax2 = ax.twinx()
    ax2.plot(t_ms[p.t0_index :], dv, color="tab:orange", lw=1.2, label="delta-V [km/h]")
    ax2.set_ylabel("delta-V [km/h]")
    if summary.get("rttf_ms") is not None:
        ax.axvline(summary["rttf_ms"], label=f"RTTF {summary['rttf_ms']:.1f} ms", **REQUIRED)
    if ttf_ms is not None:
        ax.axvline(ttf_ms, label=f"TTF {ttf_ms:.1f} ms", **FIRE)
    ax.set_xlim(t_ms[0], min(t_ms[-1], 200.0))
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="upper right", fontsize=8)
    ax.set_title(plain(summary["name"], 80))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def lateral_series(pulse: Pulse, cfc: float | None = 60) -> dict:
    """What ``acu show --plot`` draws for a pulse without X, from time zero less 10 ms: each
    lateral acceleration (bias removed, CFC ``cfc``; g, Y positive to the left), the
    satellites' and Y's delta-V (km/h), the door pressures (kPa above ambient, unfiltered), the
    roll rate (deg/s) and its integral (deg)."""
    fs, t0 = pulse.fs_hz, pulse.t0_index
    pre = min(t0, int(round(0.010 * fs)))
    p = condition(pulse, cfc)
    t_ms = np.arange(-pre, pulse.n_samples - t0) * (1000.0 / fs)
    out: dict = {"t_ms": t_ms, "accel_g": {}, "dv_kmh": {}}
    for name in ("y", "z", "sat_left", "sat_right"):
        if name in pulse.channel_names:
            a = np.asarray(p.channel(name))[t0 - pre :]
            out["accel_g"][name] = a
            if name != "z":  # a vertical specific force integrates gravity (``summarise_lateral``)
                out["dv_kmh"][name] = np.concatenate([np.zeros(pre), delta_v(a[pre:], fs) * 3.6])
    if "roll_rate_dps" in pulse.channel_names:
        # bias removed, unfiltered: the summary's roll (``summarise_lateral``)
        rest = remove_pretrigger_bias(pulse)
        rate = np.asarray(rest.channel("roll_rate_dps"), dtype=float)[t0 - pre :]
        r = rate[pre:]
        angle = cumulative_integral(r, fs)
        out["roll_rate_dps"] = rate
        out["roll_deg"] = np.concatenate([np.zeros(pre), angle])
    doors = {
        n: np.asarray(pulse.channel(n), dtype=float)[t0 - pre :]
        for n in DOOR_CHANNELS
        if n in pulse.channel_names
    }
    out["door_kpa"] = doors
    return out


def plot_lateral_pulse(pulse: Pulse, summary: dict, path: str, cfc: float | None = 60) -> None:
    """``acu show --plot`` of a side-impact or rollover pulse: accelerations, delta-V, and the
    roll rate with its angle, in panels over one time axis (from ``lateral_series``)."""
    s = lateral_series(pulse, cfc)
    roll = "roll_rate_dps" in s
    panels = [("accel_g", "acceleration [g]")]
    if not roll:  # over a roll, Y integrates gravity as the body turns: no velocity change
        panels.append(("dv_kmh", "delta-V [km/h]"))
    panels.append(("door_kpa", "door pressure [kPa]"))
    panels = [pn for pn in panels if s[pn[0]]]
    n = len(panels) + (1 if roll else 0)
    fig, axes = plt.subplots(n, 1, figsize=(8, 2.3 * n + 0.6), sharex=True, squeeze=False)
    colors = {
        "y": "tab:blue",
        "z": "tab:gray",
        "sat_left": "tab:red",
        "sat_right": "tab:green",
        "door_left": "tab:red",
        "door_right": "tab:green",
    }
    t = s["t_ms"]
    for ax, (key, label) in zip(axes[:, 0], panels, strict=False):
        for name, v in s[key].items():
            # dashed and on top: the far satellite often reads what the central Y reads
            style = dict(ls="--", lw=1.4, zorder=3) if name == "y" else dict(lw=1.0)
            ax.plot(t, v, color=colors[name], label=name, **style)
        ax.set_ylabel(label)
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.legend(fontsize=7.5, loc="upper right")
        ax.grid(True, color="0.9")
    if roll:
        ax = axes[-1, 0]
        ax.plot(t, s["roll_rate_dps"], color="tab:purple", lw=1.0, label="roll rate [deg/s]")
        ax.set_ylabel("roll rate [deg/s]")
        ax2 = ax.twinx()
        ax2.plot(t, s["roll_deg"], color="tab:orange", lw=1.2, label="roll angle [deg]")
        ax2.set_ylabel("roll angle [deg]")
        if summary.get("stability_angle_deg") is not None:
            sign = -1.0 if summary.get("roll_direction") == "left" else 1.0
            ax2.axhline(sign * summary["stability_angle_deg"], label="theta_c", **REQUIRED)
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, fontsize=7.5, loc="upper left")
        ax.grid(True, color="0.9")
    req = summary.get("required_time_ms")
    for ax in axes[:, 0]:
        if req is not None:
            ax.axvline(req, **REQUIRED)
    axes[0, 0].set_title(
        plain(summary["name"], 60)
        + (f"  (required time {req:.1f} ms)" if req is not None else "")
        + "  Y positive to the left",
        fontsize=9,
    )
    axes[-1, 0].set_xlabel("time from first contact [ms]")
    axes[-1, 0].set_xlim(t[0], min(t[-1], 200.0 if not roll else t[-1]))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
