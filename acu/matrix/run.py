"""Running a matrix: every case through the fast engine (locally in processes, or on a Dask
cluster, in batches), or through the replayer and node over CAN; a verdict per case.

Verdicts: ``pass`` (must-fire fired no later than its required time, or must-not-fire did not
fire), ``late``, ``missed``, ``inadvertent``, ``may-fire`` (reported, never a failure).
The required time is the case's ``required_ms`` or else the 5 in - 30 ms RTTF of the pulse.
"""

from __future__ import annotations

import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

from sensing.calibration import Calibration, load_calibration
from sensing.errors import AcuError

from .spec import Case, MatrixSpec, required_margin_ms

# "unjudged": a must-fire case that fired with no required time to judge its timing by (its
# record ends before the occupant travels 127 mm, and the matrix gives none), or that fired
# before its time zero (no crash is sensed before first contact: the record's time zero is
# not first contact, and every time from it is wrong): never a pass
FAILURES = ("late", "thin", "missed", "inadvertent", "unjudged")
DASK_EXTRA = "pip install acu-emulator[dask]"


class SchedulerError(AcuError):
    """``--scheduler``: Dask is not installed, or the scheduler cannot be reached."""


def connect_scheduler(address: str):
    """A ``distributed.Client`` for ``address``; a missing Dask or an unreachable or malformed
    address is a ``SchedulerError`` naming the extra to install or the address. The connect
    timeout is Dask's ``distributed.comm.timeouts.connect`` (30 s unless configured)."""
    try:
        from distributed import Client
    except ImportError:
        raise SchedulerError(
            f"--scheduler {address}: Dask is not installed ({DASK_EXTRA})"
        ) from None
    try:
        return Client(address)
    except (OSError, ValueError, TypeError) as e:
        # OSError: refused or timed out; ValueError: no port, unknown scheme
        raise SchedulerError(f"--scheduler {address}: cannot connect: {e}") from None


def case_pulse(case: Case):
    from sensing.io import load_pulse
    from sensing.library import LIBRARY, library_pulse

    if case.pulse is not None and case.pulse in LIBRARY:
        p = library_pulse(case.pulse, **case.params)
    elif case.pulse is not None:  # a multi-mass pulse or an approximation (checked by the spec)
        from sensing.analysis import get_pulse

        p = get_pulse(case.pulse)
    else:
        # the importer's option, not a negation after it: a file that needs it would fail the
        # importer's polarity check first, and the importer negates what J211 negates, never a
        # pressure ("inverted": the other of the format's own convention)
        p = load_pulse(
            case.file_path(), polarity=None if case.polarity == "file" else case.polarity
        )
    meta = replace(p.meta, name=case.name, expected=case.expected)
    return p.with_accel(p.accel_g, meta=meta)


def verdict(
    expected: str,
    deployed: bool,
    ttf_ms: float | None,
    required_ms: float | None,
    margin_ms_min: float | None = None,
) -> str:
    """``thin``: fired by the required time but with less than ``margin_ms_min`` to spare (a
    failure where the matrix asks for a margin)."""
    if expected == "may-fire":
        return "may-fire"
    if expected == "must-not-fire":
        return "inadvertent" if deployed else "pass"
    if not deployed or ttf_ms is None:  # a lateral case that fired only another output
        return "missed"
    if required_ms is None or ttf_ms < 0:
        return "unjudged"
    if required_ms is not None and ttf_ms > required_ms:
        return "late"
    if (
        margin_ms_min is not None
        and required_ms is not None
        and required_ms - ttf_ms < margin_ms_min - 1e-9
    ):
        return "thin"
    return "pass"


def before_time_zero_note(ttf_ms: float) -> str:
    return (
        f"fired {-ttf_ms:.1f} ms before time zero: no crash is sensed before first contact, so "
        "the record's time zero is not first contact and no time from it can be judged"
    )


def case_result(case: Case, decision: dict, rttf_ms: float | None, speed_kmh) -> dict:
    required = case.required_ms if case.required_ms is not None else rttf_ms
    lat = decision.get("lateral_decision")
    if lat is not None and case.required_ms is None:
        required = lat["required_ms"]  # the side or rollover model's, not the 5 in - 30 ms rule
    ttf = decision["ttf_ms"] if lat is None else lat["ttf_ms"]
    deployed = decision["deployed"] if lat is None else lat["deployed"]
    need = required_margin_ms(required) if case.margin else None
    source = "matrix" if case.required_ms is not None else ("model" if lat is not None else "rttf")
    v = verdict(case.expected, deployed, ttf, required, need)
    if lat is not None:
        from .lateral import lateral_verdict  # the firmware is imported where a case runs

        v = lateral_verdict(v, lat)
    else:
        from .lateral import file_case_verdict

        lat_fired = bool((decision.get("lateral") or {}).get("deployed"))
        deployed, v = file_case_verdict(case.expected, deployed, v, lat_fired)
    return {
        "name": case.name,
        "kind": case.kind,
        "expected": case.expected,
        "belt": case.belt,
        "speed_kmh": speed_kmh,
        "deployed": deployed,
        "ttf_ms": ttf,
        "rttf_ms": rttf_ms,
        "required_ms": required,
        "required_source": source,  # rttf (5 in - 30 ms), model (side / rollover), matrix
        "margin_ms": None if ttf is None or required is None else round(required - ttf, 3),
        "required_margin_ms": None if need is None else round(need, 3),
        "verdict": v,
        # why a must-fire case that fired could not be judged (the record's end)
        "unjudged_note": (
            before_time_zero_note(ttf)
            if ttf is not None and ttf < 0
            else (decision.get("rttf_note") or "no required time")
        )
        if v == "unjudged"
        else None,
        "lateral": decision.get("lateral"),
        "sensing": decision.get("sensing"),
        # the first stage fired on the central-only fallback calibration (its caution)
        "fallback_decided": bool(decision.get("fallback_decided")),
        "stages": decision["stages"],
        "paths": decision["paths"],
        "ttf_wakeup_ms": decision.get("ttf_wakeup_ms"),
        "faults": decision.get("faults", []),
    }


def run_batch(cases: list[dict], cal_dict: dict) -> list[dict]:
    """One task: many cases through the fast engine. Picklable in and out (processes, Dask)."""
    from firmware_model.fast import FastEngine
    from firmware_model.intcal import to_int_calibration
    from firmware_model.lateral import to_lateral_int_calibration
    from firmware_model.runner import (
        frontal_rttf,
        run_lateral,
        sample_for_module,
        stream_of,
        upfront_of,
    )
    from sensing.calibration import calibration_from_dict

    from .lateral import is_lateral, lateral_decision, lateral_run

    cal = calibration_from_dict(cal_dict)
    engines = {
        b: FastEngine(to_int_calibration(cal, b == "belted")) for b in ("unbelted", "belted")
    }
    lic = to_lateral_int_calibration(cal)
    out = []
    for cd in cases:
        case = Case(**cd)
        p = case_pulse(case)
        sp = sample_for_module(p, cal)
        cx, cy = stream_of(sp)
        r = engines[case.belt].run(cx, cy, t0_index=sp.t0_index, counts_u=upfront_of(sp))
        rttf, rttf_note = frontal_rttf(p)
        d = r.to_json(case.name, rttf, "fast")
        d["rttf_note"] = rttf_note
        if is_lateral(case.pulse):
            lat = lateral_run(sp, lic)
            d["lateral"] = lat.to_json()
            d["lateral_decision"] = lateral_decision(p, lat, r.deployed)
        else:
            # a crash-test file with side satellites, a gyro or door sensors: the lateral
            # module runs on them as in the vehicle (judged in ``case_result``)
            got = run_lateral(sp, lic)
            d["lateral"] = None if got is None else got[0].to_json()
        out.append(case_result(case, d, rttf, p.meta.impact_speed_kmh))
    return out


def _batches(cases: list[Case], n: int) -> list[list[dict]]:
    size = max(1, -(-len(cases) // n))
    return [[c.to_dict() for c in cases[i : i + size]] for i in range(0, len(cases), size)]


def resolve_calibration(spec: MatrixSpec, override: str | None) -> Calibration:
    name = override or spec.calibration
    return load_calibration(None if name in (None, "default") else name)


def run_matrix(
    spec: MatrixSpec,
    cal: Calibration,
    workers: int = 1,
    scheduler: str | None = None,
    over_can: bool = False,
    bus: dict | None = None,
    progress: bool = False,
    paced: bool = False,
) -> list[dict]:
    """Every case of ``spec``. Over CAN, ``paced`` replays each at the module rate (the
    latencies are then the module's; a fast replay's include frames queued ahead of the node)."""
    cases = list(spec.cases)
    if over_can:
        return _run_over_can(
            cases, cal, bus or {"interface": "virtual", "channel": "acu-matrix"}, progress, paced
        )
    cal_dict = cal.to_dict()
    if scheduler:
        with connect_scheduler(scheduler) as client:
            batches = _batches(cases, max(8, 2 * sum(client.nthreads().values())))
            futures = client.map(run_batch, batches, [cal_dict] * len(batches), pure=False)
            results = [r for part in client.gather(futures) for r in part]
    elif workers > 1:
        batches = _batches(cases, 4 * workers)
        with ProcessPoolExecutor(max_workers=workers) as ex:
            parts = ex.map(run_batch, batches, [cal_dict] * len(batches))
            results = [
                r for part in _progress(parts, len(batches), progress, "batches") for r in part
            ]
    else:
        results = []
        for b in _progress(_batches(cases, len(cases)), len(cases), progress, "cases"):
            results += run_batch(b, cal_dict)
    return results


def _progress(it, total: int, on: bool, unit: str):
    """A tqdm bar on stderr over ``it`` when ``on`` (the commands pass: stderr is a terminal)."""
    if not on:
        return it
    from tqdm import tqdm

    return tqdm(it, total=total, unit=unit, file=sys.stderr, leave=False)


def _run_over_can(
    cases: list[Case], cal: Calibration, bus: dict, progress: bool, paced: bool = False
) -> list[dict]:
    from can_replay.session import ReplayOptions, replay_pulse

    from .lateral import is_lateral, lateral_decision_of

    out = []
    for case in _progress(cases, len(cases), progress, "cases"):
        p = case_pulse(case)
        d = replay_pulse(p, cal, bus, ReplayOptions(realtime=paced), belted=case.belt == "belted")
        if is_lateral(case.pulse):
            if d.get("lateral") is None:  # the node must have run its lateral module
                raise RuntimeError(f"{case.name}: the module over CAN returned no lateral decision")
            d["lateral_decision"] = lateral_decision_of(p, d["lateral"], d["deployed"])
        r = case_result(case, d, d["rttf_ms"], p.meta.impact_speed_kmh)
        r["can"] = {
            k: d["can"].get(k)
            for k in (
                "frames_sent",
                "frames_lost",
                "crc_errors",
                "decision_latency_us",
                "deploy_latency_us",
            )
        }
        out.append(r)
    return out


def summary(results: list[dict]) -> dict:
    counts: dict[str, int] = {}
    for r in results:
        counts[r["verdict"]] = counts.get(r["verdict"], 0) + 1
    fails = [r["name"] for r in results if r["verdict"] in FAILURES]
    mf = [
        r["margin_ms"]
        for r in results
        if r["expected"] == "must-fire" and r["margin_ms"] is not None
    ]
    return {
        "cases": len(results),
        "verdicts": counts,
        "failed": fails,
        "passed": not fails,
        "min_margin_ms": min(mf) if mf else None,
    }
