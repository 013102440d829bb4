"""The reliability campaign in one command: fuzzed decoders, bus faults, sensor faults, a soak,
and power loss during recording. Writes docs/reliability.md (the results table) and prints it.

    python tools/reliability.py            # long form: 10 min soak, 200 kills (make reliability)
    python tools/reliability.py --short    # the short form (run by the test suite)

Every check counts what it tried and what survived; anything lost or mis-decided is a failure
and the exit status is non-zero.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import resource
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tools"))

import can  # noqa: E402
import numpy as np  # noqa: E402

from can_replay import codec  # noqa: E402
from can_replay.errors import FrameError  # noqa: E402
from can_replay.inject import parse_inject  # noqa: E402
from can_replay.node import FirmwareNode  # noqa: E402
from can_replay.replayer import Replayer, sample_schedule  # noqa: E402
from can_replay.session import ReplayOptions, replay_pulse  # noqa: E402
from firmware_model.edr.record import FLAG_COMPLETE, FLAG_LOCKED  # noqa: E402
from firmware_model.edr.storage import EdrStore  # noqa: E402
from firmware_model.engine import ReferenceEngine  # noqa: E402
from firmware_model.intcal import to_int_calibration  # noqa: E402
from firmware_model.runner import run_pulse, sample_for_module, stream_of  # noqa: E402
from sensing import library_pulse  # noqa: E402
from sensing.calibration import load_calibration  # noqa: E402
from sensing.errors import PulseDataError, PulseFormatError  # noqa: E402
from sensing.sensor import central_only  # noqa: E402

CAL = load_calibration()
ROWS: list[dict] = []


def row(
    category: str, check: str, tried: int, survived: int, lost: int = 0, note: str = ""
) -> None:
    ROWS.append(
        {
            "category": category,
            "check": check,
            "tried": tried,
            "survived": survived,
            "lost": lost,
            "ok": survived == tried and lost == 0,
            "note": note,
        }
    )


# ---- 1. fuzzing ---------------------------------------------------------------------------------


def fuzz(n: int, tmp: Path) -> None:
    from sensing.io import load_pulse

    rng = random.Random(1)
    seeds = {
        "csv": b"time_s,accel_g\n-0.001,0.1\n0,0.2\n0.001,0.3\n",
        "ev5 channel": b"-0.0005\t0.1\n0.0\t0.2\n0.0005\t0.3\n",
        "can sample frame": codec.encode_sample(5, 5, 100, -100),
        "can fd frame": codec.encode_samples_fd(5, 5, [1, 2], [3, 4]),
    }

    def mutate(b: bytes) -> bytes:
        b = bytearray(b)
        for _ in range(rng.randint(1, 6)):
            op = rng.random()
            if op < 0.4 and b:
                b[rng.randrange(len(b))] = rng.randrange(256)
            elif op < 0.7:
                b.insert(rng.randrange(len(b) + 1), rng.randrange(256))
            elif b:
                del b[rng.randrange(len(b))]
        return bytes(b)

    (tmp / "v00001.EV5").write_text(
        "----- TEST -----\nV5|T|P|D|L|C|R|NCA|VTB|CON|DRY|22|OTH|OTH|40.0\n"
        "----- INSTRUMENTATION -----\n1|1|AC|NA|T|XG|SEC|G'S|1|M|D|1|1|40|-1|1|500|AM|P|X\n"
    )
    for name, seed in seeds.items():
        ok = 0
        for _ in range(n):
            data = mutate(seed)
            t = time.perf_counter()
            try:
                if name == "csv":
                    (tmp / "f.csv").write_bytes(data)
                    load_pulse(tmp / "f.csv")
                elif name == "ev5 channel":
                    (tmp / "v00001.001").write_bytes(data)
                    load_pulse(tmp / "v00001.001")
                elif name == "can sample frame":
                    codec.decode_sample(data)
                else:
                    codec.decode_samples_fd(data)
            except (PulseFormatError, PulseDataError, FrameError):
                pass
            except Exception as e:  # an undocumented error: a finding
                print(f"fuzz {name}: {type(e).__name__}: {e}", file=sys.stderr)
                continue
            if time.perf_counter() - t < 2.0:
                ok += 1
        row("fuzz", f"{name} (mutated bytes)", n, ok)


# ---- 2. bus faults ---------------------------------------------------------------------------------


def _replay(name: str, inject: str | None = None, channel: str = "rel") -> dict:
    return replay_pulse(
        library_pulse(name),
        CAL,
        {"interface": "virtual", "channel": channel},
        ReplayOptions(realtime=False, inject=parse_inject(inject)),
    )


def bus_faults(repeat: int) -> None:
    ref = run_pulse(library_pulse("frontal-35mph"), CAL).result
    scenarios = [
        ("burst loss 20 frames in the crash", "drop=20", "safe"),
        ("burst loss after the decision", "drop=50,at=60", "same"),
        ("duplicated frames", "dup=10", "same"),
        ("out-of-order (delayed) frames", "delay=4:3", "safe"),
        ("CRC errors", "crc=10", "safe"),
        ("alive counter frozen", "counter_freeze=10", "safe"),
        ("every other frame lost", "drop=1,every=1", "safe"),
    ]
    for label, spec, want in scenarios:
        ok = 0
        for _ in range(repeat):
            out = _replay("frontal-35mph", spec)
            if want == "same":
                ok += out["deployed"] and out["ttf_ms"] == ref.ttf_ms
            else:
                ok += (not out["deployed"]) and any(f["channel"] == "x" for f in out["faults"])
        row(
            "bus",
            f"{label} ({spec}): {'decision unchanged' if want == 'same' else 'safe state, flagged, no fire'}",
            repeat,
            ok,
        )
    # counter wrap: the 16-bit sample counter runs through 65535 during a crash (central sample
    # frames only, no variant coding: the module decides central-only, so compare with that)
    p35 = library_pulse("frontal-35mph")
    ref_central = run_pulse(central_only(p35), CAL).result
    ok = 0
    for _ in range(repeat):
        node = FirmwareNode(_NullBus(), CAL)
        sp = sample_for_module(library_pulse("frontal-35mph"), CAL)
        cx, cy = stream_of(sp)
        start = 65536 - 60
        for k, (x, y) in enumerate(zip(cx.tolist(), [0] * len(cx), strict=True)):
            c = (start + k) & 0xFFFF
            node.on_message_received(
                can.Message(
                    arbitration_id=codec.ID_SAMPLE,
                    data=codec.encode_sample(c, c, x, y),
                    is_extended_id=False,
                )
            )
        r = node.result(start + sp.t0_index)  # the firmware's index is the sample counter
        ok += r.ttf_ms == ref_central.ttf_ms and node.counts["frames_lost"] == 0
    row("bus", "sample and alive counters wrap mid-crash: decision unchanged", repeat, ok)
    # wrong DLC, bus error frames, foreign-ID flood
    ok = lost = 0
    for _ in range(repeat):
        out, counts = _flooded()
        ok += out == ref.ttf_ms and counts["foreign_ids"] > 0 and counts["bus_errors"] > 0
        lost += counts["frames_lost"]
    row(
        "bus",
        "foreign-ID flood (~5,000 frames/s) + error frames + wrong-DLC frames: decision unchanged, counted",
        repeat,
        ok,
        lost,
    )
    # ENOBUFS on send: retry policy
    ok = 0
    for _ in range(repeat):
        bus = _FlakyBus()
        sp = sample_for_module(library_pulse("frontal-30mph"), CAL)
        sched = sample_schedule(*stream_of(sp), sp.fs_hz)
        st = Replayer(bus, realtime=False).play(sched)
        ok += st.frames_sent == len(sched) and st.send_errors == 0 and bus.refused > 0
    row("bus", "ENOBUFS on send: retried, nothing lost", repeat, ok)
    # bus restart: the receiver's bus errors out for 20 ms of frames, then recovers
    ok = 0
    for _ in range(repeat):
        node = FirmwareNode(_NullBus(), CAL)
        sp = sample_for_module(library_pulse("frontal-35mph"), CAL)
        cx, cy = stream_of(sp)
        for k, x in enumerate(cx.tolist()):
            if sp.t0_index + 5 <= k < sp.t0_index + 45:
                node.on_error(can.CanOperationError("bus off"))
                continue
            node.on_message_received(
                can.Message(
                    arbitration_id=codec.ID_SAMPLE,
                    data=codec.encode_sample(k, k, x, 0),
                    is_extended_id=False,
                )
            )
        r = node.result(sp.t0_index)
        ok += (
            (not r.deployed)
            and node.counts["bus_errors"] == 40
            and node.counts["frames_lost"] == 40
        )
    row("bus", "bus off and restart mid-crash: loss counted, safe state, no fire", repeat, ok)


class _NullBus:
    def send(self, msg):
        pass


class _FlakyBus:
    """Refuses every 50th send once (ENOBUFS), like a full SocketCAN queue."""

    def __init__(self) -> None:
        self.n = 0
        self.refused = 0

    def send(self, msg):
        self.n += 1
        if self.n % 50 == 0:
            self.refused += 1
            raise can.CanOperationError("[Errno 105] No buffer space available")


def _flooded():
    ch = f"flood{random.random()}"
    stop = threading.Event()

    def flood():
        foreign = can.Message(arbitration_id=0x123, data=b"\x01" * 8, is_extended_id=False)
        err = can.Message(is_error_frame=True)
        bad = can.Message(arbitration_id=codec.ID_VEHICLE, data=b"\x01\x02", is_extended_id=False)
        with can.Bus(interface="virtual", channel=ch) as b:
            i = 0
            while not stop.is_set():
                b.send(foreign)
                if i % 50 == 0:
                    b.send(err)
                    b.send(bad)
                i += 1
                time.sleep(0.0002)

    t = threading.Thread(target=flood, daemon=True)
    t.start()
    try:
        out = replay_pulse(
            library_pulse("frontal-35mph"),
            CAL,
            {"interface": "virtual", "channel": ch},
            ReplayOptions(realtime=True),
        )
    finally:
        stop.set()
        t.join()
    return out["ttf_ms"], out["can"]["node"]


# ---- 3. sensor faults ---------------------------------------------------------------------------


def sensor_faults(repeat: int) -> None:
    ic = to_int_calibration(CAL)
    sp = sample_for_module(library_pulse("frontal-35mph"), CAL)
    cx, cy = stream_of(sp)
    cy = np.zeros_like(cx) if cy is None else cy
    t0 = sp.t0_index
    ref = ReferenceEngine(ic).run(cx, cy)

    def run(x, y):
        return ReferenceEngine(ic).run(x, y)

    cases = []
    x = cx.copy()
    x[t0 + 3 :] = 2047
    cases.append(("open circuit (all ones: positive rail)", x, cy, "x", "saturation"))
    x = cx.copy()
    x[t0 + 3 :] = -2048
    cases.append(("short to the negative rail", x, cy, "x", "saturation"))
    x = np.concatenate([np.zeros(40, np.int64), np.full(300, 60, np.int64)])
    cases.append(("stuck-at while decelerating", x, np.zeros_like(x), "x", "stuck"))
    y = cy.copy()
    y[10:] = 2047
    cases.append(("lateral channel dead (of two): x keeps working", cx, y, "y", "saturation"))
    for label, x, y, ch, fault in cases:
        ok = 0
        for _ in range(repeat):
            r = run(x, y)
            flagged = any(f["channel"] == ch and f["fault"] == fault for f in r.faults)
            if ch == "y":
                ok += flagged and r.fire_index == ref.fire_index
            else:
                ok += flagged and not r.deployed
        row(
            "sensor",
            f"{label}: flagged, warning lamp, {'decision unchanged' if ch == 'y' else 'never fired on'}",
            repeat,
            ok,
        )
    # offset drift while asleep, then the crash: the tracker follows, the decision stands
    ok = 0
    for _ in range(repeat):
        n = 20000
        drift = np.round(np.linspace(0, 0.5 / ic.lsb_g, n)).astype(np.int64)  # 0.5 g over 10 s
        x = np.concatenate([drift, cx + drift[-1]])
        r = run(x, np.zeros_like(x))
        ok += r.deployed and abs((r.fire_index - n) - ref.fire_index) <= 1
    row(
        "sensor",
        "offset drift 0.5 g over 10 s before the crash: decision within one sample",
        repeat,
        ok,
    )
    # noise burst on a quiet vehicle
    ok = 0
    rng = np.random.default_rng(5)
    for _ in range(repeat):
        x = np.zeros(2000, np.int64)
        x[500:520] = np.clip(np.round(rng.normal(0, 20 / ic.lsb_g, 20)), -2048, 2047)
        ok += not run(x, np.zeros_like(x)).deployed
    row("sensor", "10 ms noise burst of 20 g rms on a vehicle at rest: no fire", repeat, ok)


# ---- 4. soak ------------------------------------------------------------------------------------


def _rss_kb() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def soak(seconds: float) -> dict:
    """Rough road and door slams at 2 kHz, real time, over the virtual bus into the node."""
    rough = stream_of(sample_for_module(library_pulse("rough-road"), CAL))[0]
    slam = stream_of(sample_for_module(library_pulse("door-slam"), CAL))[0]
    block = np.concatenate([rough, slam, rough, slam])
    ch = "soak"
    threads_before, fds_before = threading.active_count(), len(os.listdir("/proc/self/fd"))
    # lifetimes in with blocks: the buses shut down last, after both notifiers stopped
    with (
        can.Bus(interface="virtual", channel=ch) as tx,
        can.Bus(interface="virtual", channel=ch) as rx,
    ):
        node = FirmwareNode(rx, CAL, watch_timeouts=True)
        # the tester side reads what the module sends (status frames), as a test bench does; an
        # unread virtual bus keeps every frame sent to it in its queue
        from can_replay.session import RemoteWatcher

        watcher = RemoteWatcher()
        with (
            can.Notifier(rx, [node], timeout=0.05),
            can.Notifier(tx, [watcher], timeout=0.05),
        ):
            rep = Replayer(tx, realtime=True)
            n_total = int(seconds * 2000)
            sent = 0
            chunk = 4000  # 2 s of frames per schedule, counters continue
            rss0 = None
            threads_running = 0
            t_start = time.time()
            while sent < n_total:
                k = np.arange(sent, sent + chunk)
                xs = block[k % block.size]
                sched = sample_schedule(xs, None, 2000.0)
                for i, s in enumerate(sched):  # continue the counters across chunks
                    c = sent + i
                    s.msg.data = bytearray(codec.encode_sample(c, c, int(xs[i]), 0))
                rep.play(sched)
                sent += chunk
                if rss0 is None and sent >= 2 * chunk:  # after warm-up
                    rss0 = _rss_kb()
                threads_running = max(threads_running, threading.active_count())
            time.sleep(0.2)
    rss1 = _rss_kb()
    threads_after, fds_after = threading.active_count(), len(os.listdir("/proc/self/fd"))
    out = {
        "seconds": round(time.time() - t_start, 1),
        "frames": sent,
        "received": node.counts["frames_received"],
        "lost": node.counts["frames_lost"],
        "inadvertent": int(node.engine.fired_k >= 0),
        "rss_growth_mb": round(((rss1 - (rss0 or rss1)) / 1024.0), 2),
        "threads_before_during_after": [threads_before, threads_running, threads_after],
        "thread_growth": threads_after - threads_before,
        "fd_growth": fds_after - fds_before,
        "decision_latency_us": node.latency.summary(),
    }
    ok = (
        out["inadvertent"] == 0
        and out["lost"] == 0
        and out["received"] == sent
        and out["rss_growth_mb"] < 10
        and out["thread_growth"] <= 0
        and out["fd_growth"] <= 0
    )
    row(
        "soak",
        f"{out['seconds']} s rough road + door slams at 2 kHz (virtual bus, node thread): "
        f"0 inadvertent, 0 lost, RSS growth {out['rss_growth_mb']} MB, threads {out['thread_growth']:+d}, fds {out['fd_growth']:+d}",
        sent,
        out["received"] if ok else 0,
        out["lost"],
        json.dumps(out["decision_latency_us"]),
    )
    return out


# ---- 5. power loss ---------------------------------------------------------------------------------


def power_loss(kills: int, tmp: Path) -> None:
    img = tmp / "pl.bin"
    writer = ROOT / "tests" / "node_writer.py"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    rng = random.Random(7)
    locked_ref: dict = {}
    survived = half = 0
    for _ in range(kills):
        p = subprocess.Popen(
            [sys.executable, str(writer), str(img)], stdout=subprocess.PIPE, env=env
        )
        if not locked_ref:
            assert p.stdout.readline().strip() == b"ready"
        else:
            time.sleep(rng.uniform(0.3, 1.5))  # import + a random share of the replays
        p.send_signal(signal.SIGKILL)
        p.wait()
        store = EdrStore(img)
        slots = store.slots()
        good = True
        for i, s in enumerate(slots):
            half += s.incomplete_copies
            r = s.record
            if r is None:
                continue
            if r.has(FLAG_LOCKED):
                key = (i, r.event_id)
                blob = r.dv_long_dkmh, r.t_first
                if key in locked_ref and r.has(FLAG_COMPLETE):
                    good &= locked_ref[key] == blob
                if r.has(FLAG_COMPLETE):
                    locked_ref.setdefault(key, blob)
        # the first locked record, once complete, must stay exactly as it was
        survived += good and any(s.record is not None and s.record.has(FLAG_LOCKED) for s in slots)
    row(
        "power loss",
        f"kill -9 of the recording node at random points ({half} half-written copies detected, never presented)",
        kills,
        survived,
    )


# ---- the table ------------------------------------------------------------------------------------


def write_table(path: Path, args, extra: dict) -> None:
    lines = [
        "# Reliability campaign",
        "",
        f"Produced by `python tools/reliability.py{' --short' if args.short else ''}` on "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; calibration sha256 `{CAL.sha256()[:16]}`.",
        "",
        "| category | check | tried | survived | lost | result |",
        "|---|---|---|---|---|---|",
    ]
    for r in ROWS:
        lines.append(
            f"| {r['category']} | {r['check']} | {r['tried']} | {r['survived']} | {r['lost']} | {'ok' if r['ok'] else 'FAIL'} |"
        )
    lines += [
        "",
        "Known limits (not faults of the campaign): a channel shorted to its zero-g code reads like a vehicle at",
        "rest; the front end cannot tell them apart, and during a crash such a channel reads as no crash (no fire:",
        "the safe direction). The soak runs the node as a thread in the replayer's process: python-can's `virtual`",
        "bus is in-process only; the vcan form (`make test-vcan`) runs `acu node` as its own process.",
        "",
    ]
    if extra.get("soak"):
        lines += ["Soak details: `" + json.dumps(extra["soak"]) + "`", ""]
    lines += hostile_section(extra.get("hostile", []))
    path.write_text("\n".join(lines))


HOSTILE_HEADING = "## Hostile inputs"


def hostile_section(rows: list[dict]) -> list[str]:
    lines = [
        HOSTILE_HEADING,
        "",
        "Each probe is one worst case of an input class (issue 12), run for real by",
        "`tools/hostile.py`; the outcome is what a user sees. The suite's property tests",
        "(`tests/test_hostile_*.py`) cover the classes around these examples.",
        "",
        "| area | probe | wanted | outcome | result |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['area']} | {r['probe']} | {r['wanted']} | {r['outcome']} | "
            f"{'ok' if r['ok'] else 'FAIL'} |"
        )
    return [*lines, ""]


def hostile_only(out: Path, rows: list[dict]) -> None:
    """Replace the hostile-inputs section of an existing report (the rest is kept)."""
    text = out.read_text() if out.exists() else "# Reliability campaign\n\n"
    head = text.split(HOSTILE_HEADING)[0].rstrip("\n") + "\n\n"
    out.write_text(head + "\n".join(hostile_section(rows)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--short", action="store_true")
    ap.add_argument("--soak-minutes", type=float, default=10.0)
    ap.add_argument("--kills", type=int, default=200)
    ap.add_argument("--out", default=str(ROOT / "docs" / "reliability.md"))
    ap.add_argument(
        "--hostile-only",
        action="store_true",
        help="run only the hostile-inputs probes and replace that section of --out",
    )
    args = ap.parse_args(argv)
    import tempfile

    from hostile import run_all

    tmp = Path(tempfile.mkdtemp())
    hostile_rows = run_all(tmp)
    out = Path(args.out)
    if args.hostile_only:
        out.parent.mkdir(parents=True, exist_ok=True)
        hostile_only(out, hostile_rows)
        print("\n".join(hostile_section(hostile_rows)))
        return 0 if all(r["ok"] for r in hostile_rows) else 1
    repeat = 1 if args.short else 3
    fuzz(100 if args.short else 2000, tmp)
    bus_faults(repeat)
    sensor_faults(repeat)
    s = soak(10.0 if args.short else args.soak_minutes * 60)
    power_loss(10 if args.short else args.kills, tmp)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_table(out, args, {"soak": s, "hostile": hostile_rows})
    print(out.read_text())
    return 0 if all(r["ok"] for r in ROWS + hostile_rows) else 1


if __name__ == "__main__":
    sys.exit(main())
