"""``acu replay PULSE``: a crash test over CAN into the emulated module (in-process on the
virtual bus by default; ``--no-node`` to drive an ``acu node`` in another process)."""

from __future__ import annotations

import json

from can_replay.bus import add_bus_arguments, bus_config
from can_replay.inject import parse_inject
from can_replay.secoc import load_key
from can_replay.session import ReplayOptions, replay_log, replay_pulse
from sensing.calibration import load_calibration
from sensing.io import classify_replay_input

from .run import add_input_arguments, load_input_pulse

LOG_SUFFIXES = (".blf", ".asc", ".trc", ".log", ".csv", ".mf4")


def register(sub) -> None:
    p = sub.add_parser(
        "replay", help="replay a pulse (or a python-can log) over CAN into the module"
    )
    p.add_argument(
        "pulse", help="library name, crash-test file, or a python-can log (.blf .asc .trc .log)"
    )
    add_bus_arguments(p)
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--realtime", action="store_true", help="paced at the module rate (default)")
    mode.add_argument(
        "--fast", action="store_true", help="as fast as possible, flow-controlled, lossless"
    )
    p.add_argument("--speed", type=float, default=1.0, help="speed factor for --realtime")
    p.add_argument("--lead-in-ms", type=float, default=0.0, help="idle samples before the pulse")
    p.add_argument("--loops", type=int, default=1)
    p.add_argument(
        "--inject",
        metavar="SPEC",
        help="faults: drop=N,dup=N,crc=N,counter_freeze=MS,stuck=MS,delay=N:MS,at=MS",
    )
    p.add_argument(
        "--log", metavar="FILE.blf", help="write the bus traffic (BLF, ASC, ... by suffix)"
    )
    p.add_argument(
        "--no-node", action="store_true", help="only send; an `acu node` elsewhere decides"
    )
    p.add_argument("--calibration", metavar="FILE.toml")
    p.add_argument("--belted", action="store_true")
    p.add_argument("--json", action="store_true")
    p.add_argument("--edr-out", metavar="IMAGE", help="write the node's EDR memory image")
    p.add_argument(
        "--secoc-key",
        metavar="FILE",
        help="authenticated sample frames (SecOC-style AES-128 CMAC and freshness value, CAN FD): "
        "the sender signs and the node verifies with the 128-bit key in FILE (16 bytes or 32 hex "
        "digits); default: unauthenticated frames",
    )
    add_input_arguments(p, channel_flags=("--input-channel",))  # -c/--channel is the bus's
    p.set_defaults(func=run)


def run(args) -> int:
    cal = load_calibration(args.calibration)
    cfg = bus_config(args)
    key = load_key(args.secoc_key) if args.secoc_key else None
    # by content, not suffix: a .csv may be a pulse or a python-can log
    if classify_replay_input(args.pulse) == "log":
        out = replay_log(args.pulse, cfg, cal, realtime=not args.fast, secoc_key=key)
    else:
        opts = ReplayOptions(
            realtime=not args.fast,
            speed=args.speed,
            lead_in_ms=args.lead_in_ms,
            loops=args.loops,
            inject=parse_inject(args.inject),
            fd=bool(cfg.get("fd")),
            log_path=args.log,
            node=not args.no_node,
            edr_out=args.edr_out,
            secoc_key=key,
        )
        pulse = load_input_pulse(
            args, "replay", read_as="taken as a crash-pulse file by its content, not a CAN log"
        )
        out = replay_pulse(pulse, cal, cfg, opts, belted=args.belted)
    if args.json:
        print(json.dumps(out, indent=1, default=str))
        return 0
    c = out["can"]
    f = lambda v: "-" if v is None else f"{v:.1f}"  # noqa: E731
    print(
        f"{out['pulse']}: {'DEPLOY' if out['deployed'] else 'no deploy'}; first stage {f(out['ttf_ms'])} ms, "
        f"RTTF {f(out['rttf_ms'])} ms"
    )
    print(
        f"  bus {c.get('interface')}:{c.get('channel')} ({c.get('mode')}): sent {c['frames_sent']}, "
        f"received {c.get('frames_received')}, lost {c.get('frames_lost')}, CRC errors {c.get('crc_errors')}, "
        f"counter errors {c.get('counter_errors')}"
    )
    lat = c.get("lateness_us") or {}
    if lat.get("p50") is not None:  # paced replay only: --fast sends as fast as the bus takes
        print(
            f"  send lateness p50/p99/max {lat['p50']}/{lat['p99']}/{lat['max']} us; "
            f"decision latency p99 {c['decision_latency_us'].get('p99')} us"
        )
    for fl in out.get("faults", []):
        print(f"  FAULT {fl['channel']}: {fl['fault']} at {f(fl['t_ms'])} ms: never fired on")
    if c.get("log"):
        print(f"  bus log written to {c['log']}")
    return 0
