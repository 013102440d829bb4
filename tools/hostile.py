"""Hostile inputs (issue 12): each probe is a worst case for one input (a file, a frame, an option,
a request), run for real, and its outcome as a user sees it (exit status and first line said, or
what the module did). ``tools/reliability.py`` puts the table in docs/reliability.md.

A probe passes when the outcome is of the wanted kind: a one-line error naming what is wrong
(exit 2), or the right result; never a traceback, never a silent plausible answer.
"""

from __future__ import annotations

import contextlib
import io
import os
import struct
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import can
import numpy as np

from acu.cli import main as acu
from can_replay import codec
from can_replay.node import FirmwareNode
from can_replay.offline import CollectBus, feed, sample_msg, stream
from can_replay.uds import DEV_SECURITY_SECRET, RID_CLEAR_ALL, Diagnostics, security_key
from firmware_model.edr import EdrStore, Recorder
from firmware_model.runner import run_pulse
from sensing import sensor
from sensing.calibration import load_calibration
from sensing.io import nhtsa_dir
from sensing.library import library_pulse

CAL = load_calibration()


@dataclass
class Probe:
    area: str
    probe: str
    wanted: str
    run: Callable[[Path], tuple[bool, str]]


def _cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = acu(list(argv))
        except SystemExit as e:  # argparse's own errors
            code = int(e.code or 0)
        except Exception as e:  # a traceback: the worst outcome, recorded as such
            return 99, "", f"TRACEBACK {type(e).__name__}: {e}"
    return code, out.getvalue(), err.getvalue()


def _error_line(*argv: str) -> tuple[bool, str]:
    code, _, err = _cli(*argv)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    said = [ln for ln in lines if "error" in ln] or lines  # argparse puts usage first
    first = said[0] if said else ""
    ok = code == 2 and len(lines) >= 1 and "Traceback" not in err and "TRACEBACK" not in err
    return ok, f"exit {code}: {first[:140]}"


def _decisions(bus: CollectBus) -> list[int]:
    """The DecisionSample of each first-stage deploy frame the module sent (a later frame that
    adds the second stage is the same deployment)."""
    return [d["DecisionSample"] for d in bus.deploys() if not d.get("Stage2")]


def _clean_fire(name: str, central_only: bool = False) -> int | None:
    """The clean run's first-stage sample; ``central_only``: a stream without the variant
    coding (no vehicle frames), which the module decides without its upfront satellite."""
    p = library_pulse(name)
    return run_pulse(sensor.central_only(p) if central_only else p, CAL).result.fire_index


# ---- the module on the bus -------------------------------------------------------------------


def _reset_mid_crash(tmp: Path) -> tuple[bool, str]:
    s = stream("frontal-30mph", CAL)
    msgs = s.msgs
    rec = Recorder(EdrStore(tmp / "r.img", fsync=False), CAL)
    bus = CollectBus()
    node = FirmwareNode(bus, CAL, recorder=rec)
    diag = Diagnostics(node)
    at = s.t0 + 16  # 8 ms into the crash
    answer = b""
    for m in msgs:
        if m.arbitration_id == codec.ID_SAMPLE and codec.decode_sample(bytes(m.data)).counter == at:
            answer = diag.handle(bytes([0x11, 0x01]))
        node.on_message_received(m)
    node.flush()
    rec.flush()
    recs = EdrStore(tmp / "r.img", create=False).records()
    ok = answer == bytes([0x7F, 0x11, 0x22]) and _decisions(bus) == [_clean_fire("frontal-30mph")]
    ok &= len(recs) == 1 and recs[0].has(1)
    return ok, (
        f"answer {answer.hex(' ')}; deploy frame at sample {_decisions(bus)}; "
        f"{len(recs)} record(s), locked {[r.has(1) for r in recs]}"
    )


def _jump(offset: int) -> Callable[[Path], tuple[bool, str]]:
    def probe(tmp: Path) -> tuple[bool, str]:
        s = stream("frontal-30mph", CAL)
        msgs = s.msgs
        i = next(
            k
            for k, m in enumerate(msgs)
            if m.arbitration_id == codec.ID_SAMPLE
            and codec.decode_sample(bytes(m.data)).counter == s.t0 - 4
        )
        forged = sample_msg((s.t0 - 4 + offset) & 0xFFFF, 0, ts=msgs[i].timestamp)
        bus = CollectBus()
        node = FirmwareNode(bus, CAL)
        feed(node, msgs[:i] + [forged] + msgs[i:])
        want = _clean_fire("frontal-30mph")
        ok = _decisions(bus) == [want] and node.counts["outliers"] == 1
        return ok, (
            f"outliers {node.counts['outliers']}, lost {node.counts['frames_lost']}; deploy at "
            f"sample {_decisions(bus)} (clean run {want})"
        )

    return probe


def _shadow(tmp: Path) -> tuple[bool, str]:
    crash = stream("frontal-35mph", CAL, vehicle=False).msgs
    bus = CollectBus()
    node = FirmwareNode(bus, CAL)
    msgs = [sample_msg(c, 0, ts=c / 2000) for c in range(200)]
    for i, fm in enumerate(crash):
        c = 200 + i
        f = codec.decode_sample(bytes(fm.data))
        forged = can.Message(
            arbitration_id=codec.ID_SAMPLE,
            data=codec.encode_sample(c + 1, c + 1, f.x, f.y),
            is_extended_id=False,
            timestamp=c / 2000 + 1e-5,
        )
        msgs += [sample_msg(c, 0, ts=c / 2000), forged]
    feed(node, msgs)
    ok = not bus.deploys() and node.stream_fault == "conflict"
    return ok, (
        f"conflicts {node.counts['conflicts']}, stream fault {node.stream_fault!r}, "
        f"deploys {len(bus.deploys())}"
    )


def _old_recording(tmp: Path) -> tuple[bool, str]:
    bus = CollectBus()
    node = FirmwareNode(bus, CAL)
    feed(node, [sample_msg(c, 0, ts=c / 2000) for c in range(5000)])
    crash = stream("frontal-35mph", CAL, vehicle=False).msgs
    msgs = []
    for i, m in enumerate(crash):
        c = 5000 + i
        m.timestamp = c / 2000
        msgs += [m, sample_msg(c, 0, ts=c / 2000 + 1e-5)]
    feed(node, msgs)
    ok = not bus.deploys() and node.counts["restarts"] == 0
    return ok, (
        f"restarts {node.counts['restarts']}, refused {node.counts['restarts_refused']}, "
        f"outliers {node.counts['outliers']}, deploys {len(bus.deploys())}"
    )


def _secoc(tmp: Path) -> tuple[bool, str]:
    key = os.urandom(16)
    s = stream("frontal-30mph", CAL, vehicle=False, secoc_key=key)
    msgs = s.msgs
    forged = can.Message(
        arbitration_id=codec.ID_SAMPLES_FD_AUTH,
        data=codec.encode_samples_fd_auth(3, 0, [1000] * 12, [0] * 12, 2**40, os.urandom(16)),
        is_extended_id=False,
        is_fd=True,
    )
    bus = CollectBus()
    node = FirmwareNode(bus, CAL, secoc_key=key)
    feed(node, [sample_msg(5, 2000, ts=0.0), forged, *msgs, *msgs[:5]])
    c = node.counts
    ok = (
        _decisions(bus) == [_clean_fire("frontal-30mph", central_only=True)]
        and c["unauthenticated"] == 1
        and c["mac_errors"] == 1
        and c["freshness_errors"] == 5
    )
    return ok, (
        f"unauthenticated {c['unauthenticated']}, mac_errors {c['mac_errors']}, "
        f"freshness_errors {c['freshness_errors']}; deploy at {_decisions(bus)}"
    )


def _extended(tmp: Path) -> tuple[bool, str]:
    node = FirmwareNode(CollectBus(), CAL)
    feed(node, [sample_msg(c, 100, ts=c / 2000, extended=True) for c in range(10)])
    ok = node.counts["samples_fed"] == 0 and node.counts["foreign_ids"] == 10
    return ok, f"fed {node.counts['samples_fed']}, foreign {node.counts['foreign_ids']}"


def _security(tmp: Path) -> tuple[bool, str]:
    clock = [0.0]
    diag = Diagnostics(FirmwareNode(CollectBus(), CAL), clock=lambda: clock[0])
    diag.handle(bytes([0x10, 0x03]))
    got = []
    for _ in range(3):
        diag.handle(bytes([0x27, 0x01]))
        got.append(diag.handle(bytes([0x27, 0x02, 0, 0, 0, 0]))[2])
    got.append(diag.handle(bytes([0x27, 0x01]))[2])
    clock[0] += 10.5
    diag.handle(bytes([0x10, 0x03]))  # the S3 timer (5 s) ended the extended session
    seed = diag.handle(bytes([0x27, 0x01]))[2:]
    unlocked = diag.handle(bytes([0x27, 0x02]) + security_key(DEV_SECURITY_SECRET, seed))
    ok = got == [0x35, 0x35, 0x36, 0x37] and unlocked == bytes([0x67, 0x02])
    return ok, f"NRCs {[hex(g) for g in got]}; after the delay: {unlocked.hex(' ')}"


def _clear_locked(tmp: Path) -> tuple[bool, str]:
    rec = Recorder(EdrStore(tmp / "c.img", fsync=False), CAL)
    node = FirmwareNode(CollectBus(), CAL, recorder=rec)
    msgs = stream("frontal-30mph", CAL, vehicle=False).msgs
    feed(node, msgs)
    rec.flush()
    diag = Diagnostics(node)
    diag.handle(bytes([0x10, 0x03]))
    seed = diag.handle(bytes([0x27, 0x01]))[2:]
    diag.handle(bytes([0x27, 0x02]) + security_key(DEV_SECURITY_SECRET, seed))
    answer = diag.handle(bytes([0x31, 0x01]) + RID_CLEAR_ALL.to_bytes(2, "big"))
    left = EdrStore(tmp / "c.img", create=False).records()
    ok = answer == bytes([0x7F, 0x31, 0x22]) and len(left) == 1 and left[0].has(1)
    return ok, f"answer {answer.hex(' ')}; locked records left {len(left)}"


def _suppress(tmp: Path) -> tuple[bool, str]:
    diag = Diagnostics(FirmwareNode(CollectBus(), CAL))
    a, b = diag.handle(bytes([0x3E, 0x80])), diag.handle(bytes([0x22, 0xF1, 0x90]), True)
    ok = a is None and b is not None and b[0] == 0x62
    return ok, f"3E 80 -> {a!r}; functional 22 F1 90 -> {b[:3].hex(' ') if b else b!r}"


# ---- files, options, specs, images -------------------------------------------------------------


def _write(tmp: Path, name: str, text: str | bytes) -> str:
    p = tmp / name
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    return str(p)


def _csv_rows(scale: float = 1.0, sign: float = 1.0, spike: float | None = None) -> str:

    p = library_pulse("frontal-30mph")
    a = sign * scale * np.array(p.accel_g[0], dtype=float)
    if spike is not None:
        a[len(a) // 2] = spike
    t = (np.arange(len(a)) - p.t0_index) / p.fs_hz
    return "\n".join(f"{ti:.6f},{v:.6g}" for ti, v in zip(t, a, strict=True)) + "\n"


def _nhtsa(name: str) -> str | None:
    p = nhtsa_dir() / name
    return str(p) if p.exists() else None


def probes() -> list[Probe]:
    P = Probe
    out = [
        P(
            "bus",
            "ECUReset 11 01 8 ms into frontal-30mph (recorder, UDS)",
            "NRC 0x22, deploy frame as without it, one locked record",
            _reset_mid_crash,
        ),
        P(
            "bus",
            "one valid sample frame 32,000 counters ahead, 2 ms before the crash",
            "dropped as an outlier; deploys on the clean run's sample",
            _jump(32000),
        ),
        P("bus", "one valid sample frame 100 counters behind", "the same", _jump(-100)),
        P(
            "bus",
            "a second sender one counter ahead (a crash on a vehicle at rest)",
            "conflicts, stream fault, no deploy",
            _shadow,
        ),
        P(
            "bus",
            "an old recording replayed into a stream at counter 5,000",
            "no restart, no deploy",
            _old_recording,
        ),
        P(
            "bus",
            "SecOC: a spoofed plain frame, a forged MAC, five replayed frames",
            "each rejected and counted; the real crash deploys on time",
            _secoc,
        ),
        P(
            "bus",
            "extended frame 0x00000080 with a valid sample payload",
            "not a sample frame: counted, never fed",
            _extended,
        ),
        P(
            "uds",
            "SecurityAccess: three wrong keys, then a seed request, then the right key",
            "0x35, 0x35, 0x36, 0x37; unlocked after the delay",
            _security,
        ),
        P(
            "uds",
            "RoutineControl clear-all with a locked deployment record",
            "NRC 0x22, the locked record kept",
            _clear_locked,
        ),
        P(
            "uds",
            "TesterPresent 3E 80; functional ReadDataByIdentifier F190",
            "no response; answered",
            _suppress,
        ),
    ]
    for spec in (
        "delay=3:inf",
        "delay=1:1e9",
        "at=nan,drop=1",
        "stuck=inf",
        "every=nan,drop=1",
        "drop=1000000",
    ):
        out.append(
            P(
                "options",
                f"acu replay --inject {spec}",
                "exit 2, one line",
                lambda t, s=spec: _error_line(
                    "replay", "frontal-30mph", "--fast", "--channel", "h", "--inject", s
                ),
            )
        )
    for opt, val in (
        ("--speed", "0"),
        ("--speed", "nan"),
        ("--loops", "0"),
        ("--lead-in-ms", "-100"),
    ):
        out.append(
            P(
                "options",
                f"acu replay {opt} {val}",
                "exit 2, one line",
                lambda t, o=opt, v=val: _error_line(
                    "replay", "frontal-30mph", "--channel", "h", o, v
                ),
            )
        )
    out.append(
        P(
            "options",
            "acu sweep --samples 0",
            "exit 2, one line",
            lambda t: _error_line("sweep", "--samples", "0"),
        )
    )
    out += [
        P(
            "files",
            "CSV in J211 polarity (deceleration negative)",
            "exit 2 naming --polarity",
            lambda t: _error_line(
                "run", _write(t, "j211.csv", "time_s,accel_g\n" + _csv_rows(sign=-1.0))
            ),
        ),
        P(
            "files",
            "CSV with one sample of 1e30 g",
            "exit 2 naming the sample",
            lambda t: _error_line(
                "run", _write(t, "spike.csv", "time_s,accel_g\n" + _csv_rows(spike=1e30))
            ),
        ),
        P(
            "files",
            "CSV column in m/s^2 declared nowhere, read as g",
            "exit 2 (implausible) or read in m/s^2 when the header says so",
            lambda t: _error_line(
                "run", _write(t, "ms2.csv", "time_s,accel_g\n" + _csv_rows(scale=9.80665))
            ),
        ),
        P("files", "a directory where an MME channel file should be", "exit 2, one line", _mme_dir),
        P(
            "specs",
            "matrix spec with required_ms = nan",
            "exit 2 naming the case and key",
            lambda t: _error_line("matrix", _write(t, "nan.toml", _spec("required_ms = nan"))),
        ),
        P(
            "specs",
            "matrix spec with params.seed = 1.5",
            "exit 2 naming the key",
            lambda t: _error_line("matrix", _write(t, "seed.toml", _spec("params.seed = 1.5"))),
        ),
        P(
            "specs",
            "calibration with mwa.dv_breakpoints_kmh = (-50, ..., 900)",
            "exit 2",
            _bad_breakpoints,
        ),
        P("edr", "acu edr show missing.img", "exit 2, and no file created", _edr_missing),
        P(
            "edr",
            "a bit flipped in both copies of the locked record",
            "exit non-zero, both copies corrupt said",
            _edr_both_flipped,
        ),
        P("edr", "random bytes of an image's size", "not an EDR image", _edr_random),
    ]
    if _nhtsa("v07292.146"):
        out.append(
            P(
                "files",
                "acu run v07292.146 (a lateral channel, axis YG)",
                "exit 2 listing the channels",
                lambda t: _error_line("run", _nhtsa("v07292.146")),
            )
        )
    return out


def _spec(line: str) -> str:
    return f'[[case]]\nname = "c"\npulse = "frontal-30mph"\nexpected = "must-fire"\n{line}\n'


def _mme_dir(tmp: Path) -> tuple[bool, str]:
    d = tmp / "mme"
    (d / "Channel" / "T1.001").mkdir(parents=True)
    (d / "T1.mme").write_text("Data format edition number:1.6\n")
    (d / "Channel" / "T1.chn").write_text("Number of channels :1\nName of channel 001 :T1.001\n")
    return _error_line("run", str(d / "T1.mme"))


def _bad_breakpoints(tmp: Path) -> tuple[bool, str]:
    import tomllib
    from importlib import resources

    import tomli_w

    text = resources.files("sensing").joinpath("data/default_calibration.toml").read_text()
    data = tomllib.loads(text)
    n = len(data["mwa"]["dv_breakpoints_kmh"])
    data["mwa"]["dv_breakpoints_kmh"] = [-50.0 + 950.0 * i / (n - 1) for i in range(n)]
    bad = _write(tmp, "bad.toml", tomli_w.dumps(data))
    return _error_line("run", "frontal-30mph", "--calibration", bad)


def _edr_missing(tmp: Path) -> tuple[bool, str]:
    p = tmp / "missing.img"
    ok, said = _error_line("edr", "show", str(p))
    return ok and not p.exists(), said + ("" if not p.exists() else " (and created the file!)")


def _edr_image(tmp: Path) -> Path:
    img = tmp / "e.img"
    if img.exists():
        img.unlink()
    _cli("run", "frontal-30mph", "--edr-out", str(img))
    return img


def _edr_both_flipped(tmp: Path) -> tuple[bool, str]:
    from firmware_model.edr.record import RECORD_SIZE
    from firmware_model.edr.storage import HEADER_SIZE

    img = _edr_image(tmp)
    b = bytearray(img.read_bytes())
    for copy in (0, 1):
        b[2 * HEADER_SIZE + copy * RECORD_SIZE + 40] ^= 0x10
    img.write_bytes(bytes(b))
    code, out, err = _cli("edr", "show", str(img))
    said = (out + err).lower()
    ok = code != 0 and "corrupt" in said and "traceback" not in said
    first = next((ln for ln in (out + err).splitlines() if "corrupt" in ln.lower()), "")
    return ok, f"exit {code}: {first.strip()[:140]}"


def _edr_random(tmp: Path) -> tuple[bool, str]:
    from firmware_model.edr.storage import IMAGE_SIZE

    p = tmp / "rand.img"
    p.write_bytes(struct.pack("<Q", 12345) * (IMAGE_SIZE // 8) + os.urandom(IMAGE_SIZE % 8))
    code, out, err = _cli("edr", "show", str(p))
    said = (out + err).lower()
    ok = code != 0 and "not an edr image" in said
    return ok, f"exit {code}: {(err or out).strip().splitlines()[0][:140] if (err or out) else ''}"


def run_all(tmp: Path) -> list[dict]:
    rows = []
    for p in probes():
        try:
            ok, outcome = p.run(tmp)
        except Exception as e:  # a probe that crashed is a failed probe, with its reason
            ok, outcome = False, f"probe raised {type(e).__name__}: {e}"
        rows.append(
            {
                "area": p.area,
                "probe": p.probe,
                "wanted": p.wanted,
                "outcome": outcome.replace("|", "/"),
                "ok": ok,
            }
        )
    return rows
