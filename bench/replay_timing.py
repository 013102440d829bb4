"""Benchmark: send lateness of our paced replayer against python-can's ``MessageSync`` on the
same frames in the same run, decision latency, and lossless fast-replay throughput.

Both senders put the same sample frames on a python-can ``virtual`` bus with the firmware node
listening (in-process, as ``acu replay`` runs). Lateness of a frame = the moment it is handed to
``bus.send`` minus its scheduled time from the start (the ideal absolute schedule). Targets
(issue 5): ours p99 <= 100 us and max <= 1 ms at 2 kHz, and p99 at least 4x lower than
MessageSync's; decision latency p99 <= 1 ms; fast replay >= 20,000 frames/s with zero loss.
``sender_alone_*``: our sender with no node thread in the process, which shows how much of the
lateness is the node's share of the interpreter (GIL) rather than the pacing.
Last line: a JSON object.
"""

from __future__ import annotations

import contextlib
import gc
import json
import sys
import time
from pathlib import Path

import can
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from can_replay.node import FirmwareNode  # noqa: E402
from can_replay.replayer import Replayer, sample_schedule  # noqa: E402
from can_replay.session import warm_up  # noqa: E402
from firmware_model.runner import sample_for_module, stream_of  # noqa: E402
from sensing.calibration import load_calibration  # noqa: E402
from sensing.library import library_pulse  # noqa: E402

SECONDS = 5.0


@contextlib.contextmanager
def _node_on_bus(cal, channel):
    """A sender bus and a node on the same virtual channel; the notifier stops first, then the
    buses shut down."""
    with (
        can.Bus(interface="virtual", channel=channel) as tx,
        can.Bus(interface="virtual", channel=channel) as rx,
    ):
        node = FirmwareNode(rx, cal, watch_timeouts=True)
        with can.Notifier(rx, [node], timeout=0.05):
            yield tx, node


def _frames(cal, fs):
    sp = sample_for_module(
        library_pulse("rough-road"), cal
    )  # no deployment: the node runs all along
    cx, cy = stream_of(sp)
    loops = int(np.ceil(SECONDS * fs / len(cx)))
    return sample_schedule(cx, cy, fs, loops=loops)[: int(SECONDS * fs)]


def ours(cal, fs):
    with _node_on_bus(cal, f"ours{fs}") as (tx, node):
        warm_up(cal)
        time.sleep(0.05)
        st = Replayer(tx, realtime=True).play(_frames(cal, fs))
        time.sleep(0.1)
        return st.lateness.summary(), node.latency.summary(), node.counts["frames_lost"]


def sender_alone(cal, fs):
    """Our sender with no node thread in the process: what the pacing itself achieves."""
    with (
        can.Bus(interface="virtual", channel=f"alone{fs}") as tx,
        can.Bus(interface="virtual", channel=f"alone{fs}"),  # the receiving end, unread
    ):
        return Replayer(tx, realtime=True).play(_frames(cal, fs)).lateness.summary()


def message_sync(cal, fs):
    sched = _frames(cal, fs)
    msgs = []
    for s in sched:
        m = s.msg
        m.timestamp = s.due_s
        msgs.append(m)
    late = []
    with _node_on_bus(cal, f"ms{fs}") as (tx, _node):
        warm_up(cal)
        time.sleep(0.05)
        gc.disable()  # the same advantage ours has
        it = iter(can.MessageSync(msgs, timestamps=True))
        t_start = time.perf_counter()  # MessageSync takes its own start at the first next()
        for m in it:
            t = time.perf_counter()
            late.append((t - (t_start + m.timestamp)) * 1e6)
            tx.send(m)
        gc.enable()
        time.sleep(0.1)
    a = np.maximum(np.asarray(late), 0.0)
    return {
        "p50": float(np.percentile(a, 50)),
        "p99": float(np.percentile(a, 99)),
        "max": float(a.max()),
    }


def fast_throughput(cal):
    with _node_on_bus(cal, "fast") as (tx, node):
        sched = _frames(cal, 2000.0) * 3
        warm_up(cal)
        rep = Replayer(tx, realtime=False, flow=lambda: node.processed)
        st = rep.play(sched)
        t_end = time.time() + 10
        while node.processed < st.frames_sent and time.time() < t_end:
            time.sleep(0.001)
        return st.frames_sent / st.wall_s, node.counts["frames_lost"], st.frames_sent


def main() -> None:
    cal = load_calibration()
    o2, dec2, lost2 = ours(cal, 2000.0)
    m2 = message_sync(cal, 2000.0)
    o4, _, lost4 = ours(cal, 4000.0)
    m4 = message_sync(cal, 4000.0)
    fps, lost_fast, n_fast = fast_throughput(cal)
    alone = sender_alone(cal, 2000.0)
    out = {
        "ours_p50_us_2khz": o2["p50"],
        "ours_p99_us_2khz": o2["p99"],
        "ours_max_us_2khz": o2["max"],
        "messagesync_p50_us_2khz": round(m2["p50"], 1),
        "messagesync_p99_us_2khz": round(m2["p99"], 1),
        "messagesync_max_us_2khz": round(m2["max"], 1),
        "ours_p99_us_4khz": o4["p99"],
        "ours_max_us_4khz": o4["max"],
        "messagesync_p99_us_4khz": round(m4["p99"], 1),
        "messagesync_max_us_4khz": round(m4["max"], 1),
        "p99_ratio_messagesync_over_ours_2khz": round(m2["p99"] / max(o2["p99"], 1.0), 1),
        "decision_latency_p50_us": dec2["p50"],
        "decision_latency_p99_us": dec2["p99"],
        "decision_latency_max_us": dec2["max"],
        "fast_frames_per_s": round(fps),
        "fast_frames_lost": lost_fast,
        "fast_frames": n_fast,
        "realtime_frames_lost": lost2 + lost4,
        "seconds_per_run": SECONDS,
        "sender_alone_p99_us_2khz": alone["p99"],
        "sender_alone_max_us_2khz": alone["max"],
    }
    print(
        f"2 kHz lateness  ours p99 {o2['p99']} us max {o2['max']} us | MessageSync p99 {m2['p99']:.0f} us max {m2['max']:.0f} us"
    )
    print(
        f"4 kHz lateness  ours p99 {o4['p99']} us max {o4['max']} us | MessageSync p99 {m4['p99']:.0f} us max {m4['max']:.0f} us"
    )
    print(f"decision latency p50/p99/max {dec2['p50']}/{dec2['p99']}/{dec2['max']} us")
    print(f"fast replay {fps:.0f} frames/s, lost {lost_fast} of {n_fast}")
    print(
        f"sender alone (no node thread in the process) 2 kHz p99 {alone['p99']} us max {alone['max']} us"
    )
    print(json.dumps(out))


if __name__ == "__main__":
    main()
