"""The EDR's lateral elements against independent figures: the vehicle roll angle against the
rollover simulation's true angle, the UN R160 lateral acceleration against the pulse's.

Limits restated (49 CFR 563 Table III, vehicle roll angle): range +/-1080 deg, accuracy +/-10 %,
resolution 10 deg; 10 Hz from -1.0 s to +6.0 s. Checked here: every point the record holds,
inside the pulse's data and not marked a lower bound, is within max(10 deg, 10 % of the true
angle) of the simulation's angle at that sample; a point marked a lower bound (the gyro was on its
+/-300 deg/s rail: ``EventRecord.roll_rail``) never reads more than the true magnitude plus the
resolution; no point is taken after the data end (``Recorder.roll_data``). The module's angle starts at 0 at power-up: a vehicle that is tilted at power-up (the
FMVSS 208 dolly's 23 deg) is recorded relative to that attitude, as the module knows it.
UN R160 acceleration: accuracy +/-10 % of the accelerometer's full range (the central module's
+/-120 g: 12 g), resolution 1 g, 500 Hz from time zero to 250 ms.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from acu.edr_report import image_report
from firmware_model.edr import EdrStore
from firmware_model.edr.record import ROLL_NO_RAIL, ROLL_POINTS, EventRecord, crc_ok, unpack
from firmware_model.runner import record_pulse
from sensing.analysis import get_pulse
from sensing.calibration import load_calibration

RESOLUTION_DEG = 10.0
ACCURACY = 0.10


@pytest.fixture(scope="module")
def cal():
    return load_calibration()


def _recorded_vs_true(name, cal, tmp_path):
    """Per event: (recorded deg, true deg, inside the data, lower-bound flags) at each point."""
    p = get_pulse(name)
    img = tmp_path / f"{name}.bin"
    _, _, t0 = record_pulse(p, cal, EdrStore(img))
    true = np.asarray(p.extra["roll_angle_deg"], dtype=float)
    out = []
    for e in image_report(img)["events"]:
        roll = e["lateral"]["roll_angle"]
        t_s = np.asarray(roll["t_s"])
        rec = np.array([np.nan if v is None else v for v in roll["deg"]])
        # the record's time zero is engine sample wake_sample; the pulse's is engine sample t0
        idx = e["wake_sample"] + np.round(t_s * p.fs_hz).astype(int) - t0 + p.t0_index
        # no point after the data end: the samples there are the module at rest, not the vehicle
        assert np.all(idx < true.size), name
        inside = (idx >= 0) & np.isfinite(rec)
        bound = np.zeros(rec.size, dtype=bool)
        if roll["lower_bound_from_point"] is not None:
            bound[roll["lower_bound_from_point"] :] = True
        out.append((rec, true[np.clip(idx, 0, true.size - 1)], inside, bound, roll))
    return p, out


@pytest.mark.parametrize(
    "name", ["roll-curb-28kmh", "roll-soil-40kmh", "roll-ramp-70kmh", "roll-embankment-60deg"]
)
def test_recorded_roll_angle_is_within_table_iii_of_the_true_angle(cal, tmp_path, name):
    _, events = _recorded_vs_true(name, cal, tmp_path)
    assert events, "a rollover is recorded"
    for rec, true, inside, bound, roll in events:
        assert roll["lower_bound_from_point"] is None  # these rolls stay within the gyro's range
        ok = inside & ~bound
        assert ok.sum() >= 20  # -1.0 s to +1.0 s at least: the record runs past 300 ms
        tol = np.maximum(RESOLUTION_DEG, ACCURACY * np.abs(true[ok]))
        assert np.all(np.abs(rec[ok] - true[ok]) <= tol), (rec[ok] - true[ok]).round(1)
        assert np.abs(true[ok]).max() > 40  # a real roll, not a level vehicle


def test_a_roll_faster_than_the_gyro_is_marked_a_lower_bound(cal, tmp_path):
    p, events = _recorded_vs_true("roll-dolly-48kmh", cal, tmp_path)
    tilt = float(np.asarray(p.extra["roll_angle_deg"])[0])  # on the dolly at power-up
    assert abs(tilt) > 20
    assert np.abs(np.asarray(p.channel("roll_rate_dps"))).max() > 300  # beyond the rail
    first = events[0]
    rec, true, inside, bound, roll = first
    assert roll["lower_bound_from_point"] is not None
    # before the rail: the true angle less the attitude at power-up, within Table III
    ok = inside & ~bound
    rel = true[ok] - tilt
    assert np.all(np.abs(rec[ok] - rel) <= np.maximum(RESOLUTION_DEG, ACCURACY * np.abs(rel)))
    for rec, true, inside, bound, _ in events:
        lb = inside & bound
        assert lb.any()
        assert np.all(np.abs(rec[lb]) <= np.abs(true[lb] - tilt) + RESOLUTION_DEG)
    from acu.edr_report import _roll_text

    assert "a lower bound (the roll-rate sensor was on its rail" in _roll_text(roll)


def test_the_lower_bound_starts_at_the_first_point_after_the_gyro_railed(cal, tmp_path):
    """Independently of the recorder: the module's gyro codes on a rail (the lateral front
    end's limits), the first one's engine sample, and each record's first grid point at or
    after it (a point taken at the railed sample itself integrated it)."""
    from firmware_model.lateral import LateralEngine, to_lateral_int_calibration
    from firmware_model.runner import lateral_streams, sample_for_module

    p = get_pulse("roll-dolly-48kmh")
    img = tmp_path / "d.bin"
    _, _, t0 = record_pulse(p, cal, EdrStore(img))
    sp = sample_for_module(p, cal)
    streams, fitted = lateral_streams(sp)
    lic = to_lateral_int_calibration(cal)
    fe = LateralEngine(lic, fitted).fe["gyro"]
    g = np.asarray(streams["gyro"])
    railed = np.flatnonzero((g <= fe.cmin) | (g >= fe.cmax))
    assert railed.size
    first_rail = (t0 - sp.t0_index) + int(railed[0])  # engine sample: lead-in, then the data
    events = image_report(img)["events"]
    assert len(events) >= 2
    for e in events:
        roll = e["lateral"]["roll_angle"]
        ks = e["wake_sample"] + np.round(np.asarray(roll["t_s"]) * lic.fs_hz).astype(int)
        after = np.flatnonzero(ks >= first_rail)
        assert roll["lower_bound_from_point"] == int(after[0]), e["event_number"]


@given(
    roll=st.lists(st.integers(-10800, 10800), min_size=1, max_size=ROLL_POINTS),
    rail=st.one_of(st.just(ROLL_NO_RAIL), st.integers(0, ROLL_POINTS - 1)),
)
def test_property_roll_rail_round_trips(roll, rail):
    blob = EventRecord(event_id=3, roll_ddeg=roll, roll_rail=rail).pack()
    assert crc_ok(blob)
    back = unpack(blob)
    assert back.roll_ddeg == roll and back.roll_rail == rail


def test_r160_lateral_acceleration_is_the_side_crash_s_central_y(cal, tmp_path):
    from firmware_model.runner import sample_for_module

    p = get_pulse("side-mdb-54kmh")
    img = tmp_path / "side.bin"
    _, _, t0 = record_pulse(p, cal, EdrStore(img), r160=True)
    (e, *_) = image_report(img)["events"]
    lat = np.asarray(e["r160_lat_accel_g_500hz"])
    assert lat.size == 126 and lat.dtype.kind == "i"
    # the module's own samples of Y (sensor model: range, anti-alias, quantisation), at the
    # record's 500 Hz points from its time zero
    sp = sample_for_module(p, cal)
    y_g = np.asarray(sp.counts[sp.channel_names.index("y")], float) * sp.lsb_g
    k = e["wake_sample"] - t0 + sp.t0_index + 4 * np.arange(lat.size)
    inside = k < y_g.size  # the pulse ends before 250 ms: after it the vehicle is at rest
    assert inside.sum() >= 50
    ref = y_g[k[inside]]
    full_range_g = 120.0
    err = lat[inside] - ref
    assert np.all(np.abs(err) <= 0.10 * full_range_g)
    assert np.all(np.abs(err) <= 0.5 + 1e-9), err  # in fact: rounding to 1 g, nothing more
    assert lat.min() <= -15  # struck on the left: pushed right, -Y; peak about -18 g
    text = image_report(img)["events"][0]
    assert text["r160_accel_g_500hz"]  # the longitudinal beside it


@pytest.mark.parametrize("name, by", [("side-pole-32kmh", "door"), ("side-pole-24kmh", "side")])
def test_the_record_says_which_path_fired_a_side_bag(cal, tmp_path, name, by):
    """EDR format 5: the 32 km/h pole's thorax bag and curtain were fired by the door path, the
    24 km/h pole's by the B-pillar path (its door never arms); the record and its report say
    so, with the door sensors among the recorded channels."""
    img = tmp_path / "side.bin"
    record_pulse(get_pulse(name), cal, EdrStore(img))
    (e,) = image_report(img)["events"]
    lat = e["lateral"]
    assert lat["fired_by"]["thorax_left"] == lat["fired_by"]["curtain_left"] == by
    assert lat["fired_by"]["thorax_right"] is None
    assert {"door_left", "door_right"} <= set(lat["channels"])


@pytest.mark.parametrize("command", ["run", "replay"])
def test_every_record_a_dolly_rollover_writes_is_named(tmp_path, capsys, command):
    """A dolly rollover writes three records (helper 28: ``--edr-out`` named only the last, and
    ``acu replay --edr-out`` said nothing of what it wrote); each is named by slot and event id,
    in the line and in the JSON, and they are the records ``acu edr`` reads back."""
    import json

    from acu.cli import main

    img = tmp_path / "dolly.img"
    fast = ["--fast"] if command == "replay" else []
    assert main([command, "roll-dolly-48kmh", *fast, "--edr-out", str(img), "--json"]) == 0
    edr = json.loads(capsys.readouterr().out)["edr"]
    slots = enumerate(EdrStore(img).slots(), start=1)
    stored = {(i, s.record.event_id) for i, s in slots if s.record is not None}
    assert edr["stored"] and {(r["slot"], r["event_id"]) for r in edr["records"]} == stored
    assert len(stored) == 3
    assert edr["message"] == (
        f"3 EDR records written to {img} (slot 1: event id 1; slot 2: event id 2; slot 3: event "
        f"id 3; acu edr show {img})"
    )


def test_replay_edr_out_without_an_in_process_module_is_refused(tmp_path, capsys):
    from acu.cli import main

    img = tmp_path / "x.img"
    assert main(["replay", "frontal-35mph", "--fast", "--no-node", "--edr-out", str(img)]) == 2
    assert "with --no-node the module is elsewhere" in capsys.readouterr().err
    assert not img.exists()


@pytest.mark.parametrize(
    "name", ["roll-dolly-48kmh", "side-mdb-54kmh", "frontal-30mph", "pole-20mph"]
)
def test_the_maximum_delta_v_is_within_end_of_event_plus_30_ms(tmp_path, name):
    """Part 563 Table III: maximum delta-V over 0-300 ms or 0 to end of event + 30 ms,
    whichever is shorter. The delta-V table is kept to end of event + 30 ms, so its last
    recorded point bounds the maximum's time (a dolly rollover's event 1 recorded 32.3 km/h
    at 286 ms from a second impulse, its table stopping at 70 ms; helper 32)."""
    from firmware_model.edr.record import NOT_RECORDED
    from firmware_model.runner import record_pulse
    from sensing.analysis import get_pulse
    from sensing.calibration import load_calibration

    store = EdrStore(tmp_path / "e.img", fsync=False)
    record_pulse(get_pulse(name), load_calibration(), store)
    records = store.records()
    assert records
    for r in records:
        fs = 2000.0
        kept = [i for i, v in enumerate(r.dv_lat_dkmh) if v != NOT_RECORDED]
        if len(kept) == len(r.dv_lat_dkmh):
            continue  # the table ran to 250 ms: the 300 ms bound holds
        bound_ms = (kept[-1] + 1) * 10.0  # end of event + 30 ms lies before the next point
        for t in (r.t_max_dv_lat, r.t_max_dv_long):
            assert 1000.0 * t / fs < bound_ms, (r.event_id, t, kept)
