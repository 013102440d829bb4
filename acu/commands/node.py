"""``acu node``: the emulated module as its own process on a CAN bus (e.g. SocketCAN vcan0).

Decisions go to standard output (or ``--log-json``) as JSON lines; a summary line at exit.
Runs until SIGINT/SIGTERM, or ``--idle-exit`` seconds without a sample frame after the first.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import threading
import time

import can

from can_replay.bus import add_bus_arguments, bus_config, open_bus
from can_replay.node import FirmwareNode
from can_replay.secoc import load_key
from can_replay.uds import UdsServer
from sensing.calibration import load_calibration


def idle_seconds(text: str) -> float:
    """``--idle-exit S``: a finite number of seconds above 0. A negative S ended the node at
    its first frame, mid-event (frontal-30mph read 'no deploy'), NaN never ended it (helper 36).
    :raises argparse.ArgumentTypeError: anything else (argparse: exit 2 naming the option)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number of seconds, got {text!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds > 0, got {text!r}")
    return v


idle_seconds.__name__ = "seconds"  # argparse names the type in its messages


def register(sub) -> None:
    p = sub.add_parser("node", help="run the emulated module as a CAN node")
    add_bus_arguments(p)
    p.add_argument("--calibration", metavar="FILE.toml", help="default: the shipped calibration")
    belt = p.add_mutually_exclusive_group()
    belt.add_argument(
        "--belted",
        dest="belted",
        action="store_const",
        const=True,
        default=None,
        help="belted thresholds, whatever the bus says (default: the driver's belt as "
        "VEHICLE_STATE says before the first sample, unbelted without one)",
    )
    belt.add_argument(
        "--unbelted",
        dest="belted",
        action="store_const",
        const=False,
        help="unbelted thresholds, whatever the bus says",
    )
    p.add_argument("--log-json", metavar="FILE", help="JSON lines (default: standard output)")
    p.add_argument(
        "--idle-exit",
        type=idle_seconds,
        default=None,
        metavar="S",
        help="exit after S idle seconds, S > 0 (default: none, run until a signal)",
    )
    p.add_argument(
        "--edr",
        metavar="IMAGE",
        help="EDR memory image (created if absent); read it with `acu edr read` (default: none, "
        "no EDR)",
    )
    p.add_argument(
        "--r160", action="store_true", help="EDR: also record UN R160 post-crash acceleration"
    )
    p.add_argument(
        "--ready-file",
        metavar="FILE",
        help="touch FILE once listening (for scripts; default: none)",
    )
    p.add_argument(
        "--secoc-key",
        metavar="FILE",
        help="accept only authenticated sample frames (ACC_SAMPLES_FD_AUTH, and the lateral "
        "sensors' LAT_SAMPLES_FD_AUTH) verified with the AES-128 key in FILE (16 bytes or 32 "
        "hex digits); default: E2E-protected frames",
    )
    p.add_argument(
        "--security-key",
        metavar="FILE",
        help="UDS SecurityAccess level-1 secret (16 bytes or 32 hex digits); default: the "
        "published development secret",
    )
    p.set_defaults(func=run)


def run(args) -> int:
    cal = load_calibration(args.calibration)
    cfg = bus_config(args)
    with open_bus(**cfg) as bus:  # shut down last, after the summary
        out = open(args.log_json, "a") if args.log_json else sys.stdout
        recorder = None
        if args.edr:
            from firmware_model.edr import Recorder
            from firmware_model.edr.storage import EdrStore

            recorder = Recorder(EdrStore(args.edr), cal, r160=args.r160)
        key = load_key(args.secoc_key) if args.secoc_key else None
        secret = load_key(args.security_key) if args.security_key else None
        node = FirmwareNode(
            bus, cal, args.belted, log=out, watch_timeouts=True, recorder=recorder, secoc_key=key
        ).start()
        stop = threading.Event()
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
        try:
            # the notifier stops when this block ends, and stops the module thread with it:
            # from there this thread owns the module
            with can.Notifier(bus, [node], timeout=0.05) as notifier:
                node.uds = UdsServer(bus, notifier, node, secret=secret).start()
                try:
                    _serve(args, cfg, node, out, stop)
                finally:
                    node.uds.stop()
        finally:
            node.stop()
            if recorder is not None:
                recorder.flush()
            t0 = node.time_zero_sample
            lat = node.lateral_result(t0 or 0)
            summary = {
                "event": "summary",
                "result": node.result(t0 or 0).to_json("node", None, "reference"),
                "time_zero": time_zero_text(t0, node.time_zero_ignored),
                "belt_source": node.belt_source,
                "lateral": None if lat is None else lat.to_json(),
                "can": node.can_stats(),
            }
            out.write(json.dumps(summary, default=str) + "\n")
            out.flush()
    return 0


def time_zero_text(t0_sample: int | None, later_markers: int = 0) -> str:
    """What the summary's times (every ``*_ms`` from time zero) are measured from;
    ``later_markers``: time-zero frames at other samples after the first since power-up (a
    second replay into a module that was not power-cycled: its times are not from its own
    first contact, and the module's decisions are those of one power-up)."""
    if t0_sample is None:
        return (
            "sample counter 0 of the stream: no TEST_EVENT time-zero frame reached the node, so "
            "the times are not from first contact"
        )
    text = f"first contact: the TEST_EVENT time-zero frame, at the module's sample {t0_sample}"
    if later_markers:
        text += (
            f"; {later_markers} later time-zero frame(s) at other samples were ignored: the "
            "times are from the first one since power-up, not from a later replay's first "
            "contact (restart the node between replays, or power-cycle it with UDS ECUReset)"
        )
    return text


def _serve(args, cfg: dict, node: FirmwareNode, out, stop: threading.Event) -> None:
    """Say the node listens, then wait for a signal or ``--idle-exit``."""
    out.write(json.dumps({"event": "listening", "bus": {k: str(v) for k, v in cfg.items()}}) + "\n")
    out.flush()
    if args.ready_file:
        open(args.ready_file, "w").close()
    while not stop.is_set():
        time.sleep(0.05)
        if (
            args.idle_exit is not None
            and node.last_rx_wall
            and time.time() - node.last_rx_wall > args.idle_exit
        ):
            break
