"""``acu replay PULSE``: a crash test over CAN into the emulated module (in-process on the
virtual bus by default; ``--no-node`` to drive an ``acu node`` in another process)."""

from __future__ import annotations

import json
import sys

from acu.outputs import sample_time
from can_replay.bus import add_bus_arguments, bus_config
from can_replay.errors import ReplayOptionError
from can_replay.inject import parse_inject
from can_replay.logreplay import replay_log
from can_replay.secoc import load_key
from can_replay.session import ReplayOptions, replay_pulse
from sensing.calibration import load_calibration
from sensing.io import classify_replay_input

from .run import add_input_arguments, fallback_caveat, load_input_pulse


def register(sub) -> None:
    p = sub.add_parser(
        "replay", help="replay a pulse (or a python-can log) over CAN into the module"
    )
    p.add_argument(
        "pulse", help="library name, crash-test file, or a python-can log (.blf .asc .trc .log)"
    )
    add_bus_arguments(p)
    mode = p.add_mutually_exclusive_group()
    mode.add_argument(
        "--realtime",
        action="store_true",
        help="paced at the module rate, or a log's own timestamps (the default)",
    )
    mode.add_argument(
        "--fast", action="store_true", help="as fast as the node takes frames, lossless"
    )
    mode.add_argument(
        "--ignore-timestamps",
        action="store_true",
        help="a log's timestamps ignored (python-can player's option): the same as --fast",
    )
    p.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="time factor of the paced replay, above 0 up to 1000 (default: %(default)s)",
    )
    p.add_argument(
        "--lead-in-ms",
        type=float,
        default=0.0,
        help="idle samples before the pulse, ms (default: %(default)s)",
    )
    p.add_argument(
        "--loops", type=int, default=1, help="copies of the pulse, 1 .. 10000 (default: 1)"
    )
    p.add_argument(
        "--inject",
        metavar="SPEC",
        help="faults: drop=N,dup=N,crc=N,counter_freeze=MS,stuck=MS,delay=N:MS,ufs_drop=N,"
        "lat_drop=N,door_drop=N,at=MS,every=MS (default: none)",
    )
    p.add_argument(
        "--log",
        metavar="FILE",
        help="write the bus traffic as python-can writes it, by suffix: .blf .asc .log "
        "(candump) .trc .csv .mf4 (needs the mf4 extra); sent frames marked Tx, stamped by "
        "the bus (default: none)",
    )
    p.add_argument(
        "--no-node", action="store_true", help="only send; an `acu node` elsewhere decides"
    )
    p.add_argument("--calibration", metavar="FILE.toml", help="default: the shipped calibration")
    p.add_argument(
        "--belted",
        action="store_true",
        help="belted occupant (default: unbelted; a bus log: the belt its VEHICLE_STATE "
        "frames carry)",
    )
    p.add_argument("--json", action="store_true", help="the result as JSON on stdout")
    p.add_argument(
        "--edr-out", metavar="IMAGE", help="write the node's EDR memory image (default: none)"
    )
    p.add_argument(
        "--secoc-key",
        metavar="FILE",
        help="authenticated sample frames (SecOC-style AES-128 CMAC and freshness value, CAN FD): "
        "the sender signs and the node verifies with the 128-bit key in FILE (16 bytes or 32 hex "
        "digits); default: unauthenticated frames",
    )
    p.add_argument(
        "--realtime-priority",
        action="store_true",
        help="run the replay under SCHED_FIFO with memory locked (mlockall) where the host "
        "permits it; where not, a warning says why and the replay runs at normal priority",
    )
    add_input_arguments(p, channel_flags=("--input-channel",))  # -c/--channel is the bus's
    p.set_defaults(func=run)


def _or_dash(v) -> str:
    return "-" if v is None else str(v)


def _print_lateral(out: dict, f) -> None:
    """The lateral module's decision (side impact, rollover), as ``acu run`` gives it."""
    lat = out.get("lateral")
    c = out["can"]
    if lat is None:
        if c.get("lat_frames_received"):
            print(
                f"  lateral: {c['lat_frames_received']} LAT frame(s) received, no lateral "
                "deployment (a remote module reports only its deploy frames)"
            )
        return
    fired = [
        f"{o} {f(t)} ({lat['fired_by'][o] or '?'})"
        for o, t in lat["outputs"].items()
        if t is not None
    ]
    req = lat.get("required_ms")
    print(
        f"  lateral: {', '.join(fired) or 'no deploy'}"
        + (f"; roll direction {lat['roll_direction']}" if lat.get("roll_direction") else "")
        + ("" if req is None else f"; required time {req:.1f} ms")
    )
    if c.get("lat_missing"):
        print(
            f"  lateral sensors: {c.get('lat_frames_received')} frame(s) received, "
            f"{c['lat_missing']} sample(s) without a usable lateral frame"
        )
    if c.get("door_missing"):
        print(
            f"  door sensors: {c.get('door_frames_received')} frame(s) received, "
            f"{c['door_missing']} sample(s) without a usable door frame"
        )
    for fl in lat.get("faults", []):
        print(
            f"  FAULT lateral {fl['channel']}: {fl['fault']} at {f(fl['t_ms'])} ms "
            "(never fired on from there)"
        )


def run(args) -> int:
    priority = None
    if args.realtime_priority:
        from can_replay.realtime import enable_realtime

        done, refused = enable_realtime()
        for why in refused:
            print(f"acu replay: warning: --realtime-priority: {why}", file=sys.stderr)
        priority = {"granted": done, "refused": refused}
    if args.speed != 1.0 and (args.fast or args.ignore_timestamps):
        # the paced replay's time factor means nothing to an unpaced one (helper 36: ignored)
        flag = "--fast" if args.fast else "--ignore-timestamps"
        raise ReplayOptionError(
            f"--speed {args.speed:g} paces a real-time replay; {flag} sends as fast as the "
            "node takes frames: give one of them"
        )
    cal = load_calibration(args.calibration)
    cfg = bus_config(args)
    key = load_key(args.secoc_key) if args.secoc_key else None
    edr_before = None
    if args.edr_out:
        if args.no_node:
            raise ReplayOptionError(
                f"--edr-out {args.edr_out}: the EDR is the in-process module's; with --no-node "
                "the module is elsewhere (give that acu node --edr IMAGE)"
            )
        from acu.edr_report import edr_snapshot

        edr_before = edr_snapshot(args.edr_out)
    # by content, not suffix: a .csv may be a pulse or a python-can log
    if classify_replay_input(args.pulse) == "log":
        pulse_only = [
            flag
            for flag, given in (
                ("--inject", args.inject),
                ("--lead-in-ms", args.lead_in_ms),
                ("--loops", args.loops != 1),
            )
            if given
        ]
        if pulse_only:
            raise ReplayOptionError(
                f"{', '.join(pulse_only)}: for a pulse, not a bus log ({args.pulse} is replayed "
                "as it was recorded)"
            )
        out = replay_log(
            args.pulse,
            cfg,
            cal,
            realtime=not (args.fast or args.ignore_timestamps),
            speed=args.speed,
            secoc_key=key,
            belted=True if args.belted else None,
            node=not args.no_node,
            edr_out=args.edr_out,
            log_path=args.log,
        )
    else:
        opts = ReplayOptions(
            realtime=not (args.fast or args.ignore_timestamps),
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
        if args.edr_out:
            from .run import refuse_edr_of_a_cut_record

            refuse_edr_of_a_cut_record(pulse, args.edr_out)
        out = replay_pulse(pulse, cal, cfg, opts, belted=args.belted)
    # which calibration decided (with --no-node the remote module's own did: not known here)
    out["calibration"] = (
        {"name": cal.name, "sha256": cal.sha256()}
        if not args.no_node
        else {"name": None, "sha256": None, "note": "decided by the remote module's own"}
    )
    # "deployed" is the frontal first stage's; this, whether the module fired anything (as
    # ``acu run --json`` says it)
    lat = out.get("lateral")
    out["module_deployed"] = bool(out.get("deployed")) or bool(
        isinstance(lat, dict) and lat.get("deployed")
    )
    if priority is not None:
        out["can"]["realtime_priority"] = priority
    if args.edr_out:  # what the recording did (a full memory stores nothing)
        from acu.edr_report import recording_outcome

        out["edr"] = recording_outcome(args.edr_out, edr_before)
    if args.json:
        print(json.dumps(out, indent=1, default=str))
        return 0
    c = out["can"]
    f = lambda v: "-" if v is None else f"{v:.1f}"  # noqa: E731
    head = "DEPLOY" if out["deployed"] else "no deploy"
    if not out["deployed"] and (out.get("lateral") or {}).get("deployed"):
        head = "DEPLOY (lateral module; frontal: no deploy)"
    ttf = sample_time(out["ttf_ms"])
    print(f"{out['pulse']}: {head}; first stage {ttf} ms, RTTF {f(out['rttf_ms'])} ms")
    if out.get("rttf_note"):
        print(f"  {out['rttf_note']}")
    if out.get("ttf_ms") is not None and out["ttf_ms"] < 0:
        from acu.matrix.run import before_time_zero_note

        print(f"  caution: {before_time_zero_note(out['ttf_ms'])}")
    print(
        f"  bus {c.get('interface')}:{c.get('channel')} ({c.get('mode')}): sent {c['frames_sent']}, "
        f"received {c.get('frames_received')}, lost {c.get('frames_lost')}, CRC errors {c.get('crc_errors')}, "
        f"counter errors {c.get('counter_errors')}"
    )
    node = c.get("node") or {}
    if c.get("secoc") and node:
        # a frame rejected by SecOC is a missing sample: say why samples went missing
        print(
            f"  SecOC: MAC errors {node.get('mac_errors')}, stale or repeated (freshness) "
            f"{node.get('freshness_errors')}, unauthenticated {node.get('unauthenticated')} "
            f"central / {node.get('lat_unauthenticated')} lateral"
        )
    lat = c.get("lateness_us") or {}
    if lat.get("p50") is not None:  # paced replay only: --fast sends as fast as the bus takes
        print(
            f"  send lateness p50/p99/max {lat['p50']}/{lat['p99']}/{lat['max']} us; "
            f"decision latency p99 {_or_dash(c['decision_latency_us'].get('p99'))} us"
        )
        stalls = c.get("stalls") or {}
        if stalls.get("count"):
            print(
                f"  host stalls over 1 ms: {stalls['count']}, longest "
                f"{stalls['longest_us'] / 1000:.1f} ms (the schedule resumed on time after each)"
            )
    if out.get("sensing"):  # an in-process node's result (a remote one reports no sensing)
        print(f"  sensing: {out['sensing']}")
        caution = fallback_caveat(out)
        if caution:
            print(caution)
    _print_lateral(out, f)
    if c.get("ufs_missing"):
        print(
            f"  upfront satellite: {c.get('ufs_frames_received')} frame(s) received, "
            f"{c['ufs_missing']} sample(s) without a usable satellite value"
        )
    if out.get("time_reference"):
        print(f"  times from the log's {out['time_reference']}")
    for fl in out.get("faults", []):
        if fl["channel"] == "u":
            print(
                f"  FAULT u (upfront satellite): {fl['fault']} at {f(fl['t_ms'])} ms "
                "(the UFS path never fired on it: central-only from there)"
            )
        else:
            print(f"  FAULT {fl['channel']}: {fl['fault']} at {f(fl['t_ms'])} ms: never fired on")
    if c.get("log"):
        print(f"  bus log written to {c['log']}")
    if out.get("edr"):
        print(f"  {out['edr']['message']}")
    return 0
