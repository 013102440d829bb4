"""The CDR-style EDR report: no Python literals on the page, CDR signs, mph, maximum delta-V,
both occupants, ignition cycles at event and at download, tool version and calibration hash.

The page is read as a user reads it: its visible text and its tables (parsed here with the
standard library's HTML parser, not with the report's own code)."""

from __future__ import annotations

import base64
import json
import re
import struct
from html.parser import HTMLParser
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

import acu.commands.edr as edr_cmd
from acu.cli import main
from acu.edr_report import (
    event_json,
    html_report,
    image_report,
    read_download_record,
    text_report,
    write_download_record,
)
from firmware_model.edr import EdrStore
from firmware_model.edr.record import (
    FLAG_COMPLETE,
    FLAG_DEPLOYMENT,
    FLAG_LOCKED,
    FLAG_R160,
    NOT_RECORDED,
    RECORD_SIZE,
    EventRecord,
)
from firmware_model.edr.storage import HEADER_SIZE
from firmware_model.runner import record_pulse, sample_for_module
from sensing import library_pulse
from sensing.calibration import load_calibration
from sensing.conditioning import condition
from sensing.kinematics import delta_v

KMH_PER_MPH = 1.609344  # restated: 1 mph = 0.44704 m/s


# ---- reading the page -------------------------------------------------------------------------


class _Page(HTMLParser):
    """Visible text, tables (rows of cell texts), and every attribute of the page."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.text: list[str] = []
        self.tables: list[list[list[str]]] = []
        self.attrs: list[tuple[str, str, str]] = []
        self._skip = 0
        self._stack: list[list[list[str]]] = []
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        self.attrs += [(tag, k, v or "") for k, v in attrs]
        if tag in ("style", "script", "title"):
            self._skip += 1
        elif tag == "table":
            self._stack.append([])
        elif tag == "tr" and self._stack:
            self._stack[-1].append([])
        elif tag in ("td", "th") and self._stack:
            self._cell = []
        elif tag == "img":
            self.text.append(dict(attrs).get("alt") or "")

    def handle_endtag(self, tag):
        if tag in ("style", "script", "title"):
            self._skip -= 1
        elif tag == "table" and self._stack:
            self.tables.append(self._stack.pop())
        elif tag in ("td", "th") and self._cell is not None and self._stack:
            self._stack[-1][-1].append(" ".join("".join(self._cell).split()))
            self._cell = None

    def handle_data(self, data):
        if self._skip:
            return
        self.text.append(data)
        if self._cell is not None:
            self._cell.append(data)

    @property
    def visible(self) -> str:
        return " ".join(" ".join(self.text).split())

    def table_with(self, header: str) -> list[list[str]]:
        (t,) = [t for t in self.tables if t and header in t[0]]  # a header cell, exactly
        return t

    def kv(self) -> dict[str, str]:
        """Every two-cell row of every table: label -> value."""
        return {r[0]: r[1] for t in self.tables for r in t if len(r) == 2}


def _page(path: Path) -> _Page:
    p = _Page()
    p.feed(path.read_text(encoding="utf-8"))
    return p


def _mph_text(kmh: float) -> str:
    s = f"{kmh / KMH_PER_MPH:.1f}"
    return "0.0" if float(s) == 0 else s


# ---- images -----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cal():
    return load_calibration()


@pytest.fixture(scope="module")
def frontal(tmp_path_factory, cal):
    """A real recording: frontal-30mph through the firmware into an image; (image, t0 index)."""
    img = tmp_path_factory.mktemp("edr") / "frontal.img"
    _, _, t0 = record_pulse(library_pulse("frontal-30mph"), cal, EdrStore(img, fsync=False))
    return img, t0


SYNTH = dict(
    event_id=1,
    flags=FLAG_LOCKED | FLAG_DEPLOYMENT | FLAG_COMPLETE | FLAG_R160,
    dv_long_dkmh=[0, 21, 63, 118, 190, 262, 331, 387, 405, 398] + [395] * 6 + [NOT_RECORDED] * 10,
    dv_lat_dkmh=[0, -5, -14, -30, -52, -71, -83, -87, -86, -85] + [-85] * 6 + [NOT_RECORDED] * 10,
    max_dv_long_dkmh=412,
    t_max_dv_long=163,  # samples at 2 kHz: 81.5 ms
    max_dv_lat_dkmh=-87,
    t_max_dv_lat=141,  # 70.5 ms
    t_pretensioner=19,  # 9.5 ms
    t_first=34,  # 17.0 ms
    t_second=91,  # 45.5 ms
    precrash_speed=[5632] * 10 + [5590],  # 56.32 km/h, 55.90 at 0 s
    precrash_accel=[40] * 10 + [0],  # 20 %, 0 % at 0 s
    precrash_brake=[0] * 9 + [1, 1],
    ignition_at_crash=77,
    belt_driver=1,
    belt_passenger=1,
    warning_lamp=0,
    r160_accel_g=[min(50, 2 * i) for i in range(126)],
)


@pytest.fixture()
def synthetic(tmp_path):
    """A hand-made record with known values: lateral delta-V, both belts buckled, three stages."""
    img = tmp_path / "synthetic.img"
    EdrStore(img, fsync=False).write_record(0, EventRecord(**SYNTH))
    return img


def _html(tmp_path: Path, img: Path, *extra: str) -> Path:
    out = tmp_path / f"{img.stem}.html"
    assert main(["edr", "show", str(img), "--html", str(out), *extra]) == 0
    return out


# ---- the page reads as a report, not as Python -------------------------------------------------


def test_html_has_no_python_literals_or_identifiers(frontal, synthetic, tmp_path, capsys):
    for img in (frontal[0], synthetic):
        out = _html(tmp_path, img, "--calibration", "default")
        raw = out.read_text(encoding="utf-8")
        assert raw.startswith("<!doctype html>")
        text = _page(out).visible
        for word in ("True", "False", "None", "nan", "first_stage", "second_stage", "_ms", "_kmh"):
            assert not re.search(rf"(?<![A-Za-z_]){word}(?![A-Za-z_])", text), (img.name, word)
        # booleans as Yes/No, stages by name
        kv = _page(out).kv()
        assert (
            kv["Deployment event"] == "Yes" and kv["Record locked (cannot be overwritten)"] == "Yes"
        )
        assert kv["Air bag warning lamp on at -1.0 s"] == "No"
        assert "first stage" in text and "second stage" in text and "pretensioner" in text
    capsys.readouterr()


def test_html_is_self_contained(frontal, tmp_path, capsys):
    page = _page(_html(tmp_path, frontal[0]))
    srcs = [v for tag, k, v in page.attrs if tag == "img" and k == "src"]
    assert srcs, "the report has its delta-V figure"
    for s in srcs:
        assert s.startswith("data:image/png;base64,")
        assert base64.b64decode(s.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    for tag, k, v in page.attrs:
        assert not re.match(r"\s*(https?:|//)", v), (tag, k, v)
        assert not re.search(r"url\(\s*['\"]?(https?:|//)", v), (tag, k, v)
    capsys.readouterr()


# ---- CDR sign, mph ------------------------------------------------------------------------------


def test_frontal_longitudinal_delta_v_is_negative_with_the_note(frontal, tmp_path, capsys):
    img, _ = frontal
    (e,) = image_report(img)["events"]
    assert max(v for v in e["delta_v_long_kmh"] if v is not None) > 40  # recorded positive
    page = _page(_html(tmp_path, img))
    rows = [r for r in page.table_with("longitudinal delta-V") if len(r) == 5 and r[0].isdigit()]
    assert [int(r[0]) for r in rows] == list(range(0, 260, 10))
    for r, v in zip(rows, e["delta_v_long_kmh"], strict=True):
        if v is None:
            assert r[1] == r[2] == "-"
            continue
        assert float(r[2]) == pytest.approx(-v, abs=0.05)
        if v >= 0.1:
            assert r[2].startswith("-") and r[1].startswith("-")
    assert "negative for a frontal impact" in page.visible
    assert "Sign convention" in page.visible
    capsys.readouterr()


def test_mph_is_kmh_over_1_609344_as_shown(frontal, synthetic, tmp_path, capsys):
    for img in (frontal[0], synthetic):
        page = _page(_html(tmp_path, img))
        rows = [
            r for r in page.table_with("longitudinal delta-V") if len(r) == 5 and r[0].isdigit()
        ]
        for r in rows:
            for mph_cell, kmh_cell in ((r[1], r[2]), (r[3], r[4])):
                if kmh_cell == "-":
                    assert mph_cell == "-"
                else:  # the km/h shown is the recorded 0.1 km/h value: mph follows exactly
                    assert mph_cell == _mph_text(float(kmh_cell)), r
        pre = [r for r in page.table_with("speed, vehicle indicated") if len(r) == 5]
        pre = [r for r in pre if re.fullmatch(r"-?\d+\.\d", r[0])]
        assert pre
        for r in pre:  # speed recorded at 0.01 km/h, shown to 0.1: mph within the rounding
            assert float(r[1]) == pytest.approx(float(r[2]) / KMH_PER_MPH, abs=0.051)
    # the JSON carries mph beside km/h, same signs
    e = image_report(synthetic)["events"][0]
    assert e["max_delta_v_long_mph"] == pytest.approx(41.2 / KMH_PER_MPH, abs=0.005)
    for kmh, mph in zip(e["delta_v_long_kmh"], e["delta_v_long_mph"], strict=True):
        assert (kmh is None and mph is None) or mph == pytest.approx(kmh / KMH_PER_MPH, abs=0.005)
    capsys.readouterr()


# ---- maximum delta-V --------------------------------------------------------------------------


def _raw_max(img: Path, copy: str) -> tuple[int, int, int, int, int]:
    """(max long, its time, max lat, its time, fs) read from the image's bytes with the record
    layout restated here (49 CFR 563 element order of firmware_model/edr/record.py)."""
    blob = img.read_bytes()
    o = 2 * HEADER_SIZE + "AB".index(copy) * RECORD_SIZE  # slot 1
    head, dv, mx = struct.calcsize("<6sHIIIBBB"), struct.calcsize("<26h26h"), "<hHhH"
    m = struct.unpack_from(mx, blob, o + head + dv)
    pre = struct.calcsize("<201H201B201B")
    stages = struct.calcsize("<HHHH")
    misc = struct.unpack_from("<HHBBBBH", blob, o + head + dv + struct.calcsize(mx) + stages + pre)
    return (*m, misc[-1])


def test_max_delta_v_and_time_match_the_recorded_series(frontal, cal, tmp_path, capsys):
    img, t0 = frontal
    (e,) = image_report(img)["events"]
    mx_long, t_long, mx_lat, t_lat, fs = _raw_max(img, e["copy"])
    page = _page(_html(tmp_path, img))
    table = page.table_with("axis")
    rows = {r[0]: r for r in table}
    # what the page shows is the record's value, CDR sign, mph beside it, and its time
    assert rows["longitudinal"][2] == f"{-mx_long / 10:.1f}"
    assert rows["longitudinal"][1] == _mph_text(-mx_long / 10)
    assert float(rows["longitudinal"][3]) == pytest.approx(1000 * t_long / fs, abs=0.05)
    assert float(rows["lateral"][2]) == pytest.approx(mx_lat / 10, abs=0.05)
    assert float(rows["lateral"][3]) == pytest.approx(1000 * t_lat / fs, abs=0.05)
    assert "not recorded by this module" in rows["resultant"][1]
    # second computation 1: the recorded 10 ms series brackets the maximum and its time
    series = np.array([np.nan if v is None else v for v in e["delta_v_long_kmh"]])
    assert np.nanmax(series) <= mx_long / 10 + 0.05
    assert mx_long / 10 - np.nanmax(series) <= 1.0  # a plateau: the table reaches the maximum
    first_near = 10 * int(np.nanargmax(series >= mx_long / 10 - 1.0))
    assert first_near - 10 <= 1000 * t_long / fs <= first_near + 10
    # second computation 2: the float reference from the conditioned pulse (Part 563 accuracy)
    pulse = library_pulse("frontal-30mph")
    sp = sample_for_module(pulse, cal)
    c = condition(pulse, 60)
    k0 = c.t0_index + int(round((e["wake_sample"] - t0) * 1000.0 / sp.fs_hz * c.fs_hz / 1000.0))
    ref = delta_v(c.x_g[k0:], c.fs_hz)[: int(0.3 * c.fs_hz)] * 3.6
    assert mx_long / 10 == pytest.approx(ref.max(), rel=0.10, abs=1.0)
    plateau = ref >= ref.max() - 0.5
    t_ref = np.argmax(ref) / c.fs_hz * 1000
    assert abs(1000 * t_long / fs - t_ref) <= 3.0 or plateau[int(t_long * c.fs_hz / fs)]
    # the glance strip says the same
    assert f"{_mph_text(-mx_long / 10)} mph" in page.visible
    assert f"[{-mx_long / 10:.1f} km/h] at {1000 * t_long / fs:.1f} ms" in page.visible
    capsys.readouterr()


def test_synthetic_record_every_value_shown(synthetic, tmp_path, capsys):
    page = _page(_html(tmp_path, synthetic))
    rows = {r[0]: r for r in page.table_with("axis")}
    assert rows["longitudinal"][1:] == ["-25.6", "-41.2", "81.5"]
    assert rows["lateral"][1:] == [_mph_text(-8.7), "-8.7", "70.5"]
    stages = {r[0]: r for r in page.table_with("stage")}
    assert stages["pretensioner"][1] == "9.5 ms"
    assert stages["first stage"][1] == "17.0 ms"
    assert stages["second stage"][1] == "45.5 ms"
    assert stages["pretensioner"][2] == "not recorded by this module"  # the passenger column
    kv = page.kv()
    assert kv["Driver safety belt buckled at -1.0 s"] == "Yes"
    assert kv["Passenger safety belt buckled at -1.0 s"] == "Yes"
    assert kv["Ignition cycles at event"] == "77 cycles"
    assert kv["Ignition cycles at download"].startswith("not known")
    assert kv["Calibration"].startswith("not stored in the record")
    pre = [r for r in page.table_with("speed, vehicle indicated") if len(r) == 5]
    assert pre[-1] == ["0.0", _mph_text(55.9), "55.9", "0.0", "On"]
    assert pre[2] == ["-4.0", _mph_text(56.32), "56.3", "20.0", "Off"]
    assert "126 points at 500 Hz" in page.visible  # the R160 acceleration, with its figure
    assert len([v for t, k, v in page.attrs if t == "img" and k == "src"]) == 2
    capsys.readouterr()


@pytest.mark.parametrize(
    ("dkmh", "shown"), [(125, "13"), (135, "14"), (-125, "-13"), (124, "12"), (-5, "-1"), (4, "0")]
)
def test_the_text_report_rounds_the_delta_v_table_half_away_from_zero(dkmh, shown):
    """A stored 12.5 km/h printed 12 and 13.5 printed 14 (Python's half to even; helper 39):
    the text and the JSON disagreed by up to 0.5 km/h."""
    from acu.edr_report import whole_kmh

    assert whole_kmh(dkmh / 10.0) == shown


def test_stage_that_did_not_fire_and_incomplete_record(tmp_path, capsys):
    img = tmp_path / "nd.img"
    rec = EventRecord(
        **{**SYNTH, "flags": 0, "t_pretensioner": 0xFFFF, "t_first": 0xFFFF, "t_second": 0xFFFF}
    )
    EdrStore(img, fsync=False).write_record(0, rec)
    page = _page(_html(tmp_path, img))
    stages = {r[0]: r for r in page.table_with("stage")}
    assert stages["first stage"][1] == "did not deploy"
    kv = page.kv()
    assert kv["Deployment event"] == "No" and kv["Record locked (cannot be overwritten)"] == "No"
    assert kv["Complete file recorded"].startswith("No: INCOMPLETE")
    assert "(so far: record incomplete)" in page.visible
    capsys.readouterr()


# ---- tool version, calibration hash, ignition cycles at download -------------------------------


def test_tool_version_and_calibration_hash_shown(frontal, cal, tmp_path, capsys):
    f = tmp_path / "cal.toml"
    f.write_text(cal.to_toml())
    out = _html(tmp_path, frontal[0], "--calibration", str(f))
    page = _page(out)
    try:
        version = metadata.version("acu-emulator")
    except metadata.PackageNotFoundError:
        version = "0.1.0+checkout"
    kv = page.kv()
    assert kv["Reported with"] == f"acu (acu-emulator) {version}"
    assert kv["Calibration sha256"] == cal.sha256()
    assert kv["Calibration"].startswith(f"{cal.name} (given with --calibration {f}")
    capsys.readouterr()
    assert main(["edr", "show", str(frontal[0]), "--json", "--calibration", str(f)]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["calibration"]["sha256"] == cal.sha256() and rep["calibration_in_record"] is False
    assert rep["tool_version"] == version
    # a calibration that cannot be read is exit status 2, one line
    assert main(["edr", "show", str(frontal[0]), "--calibration", str(tmp_path / "no.toml")]) == 2
    assert "no.toml" in capsys.readouterr().err


def test_ignition_cycles_at_download(synthetic, tmp_path, capsys):
    assert read_download_record(synthetic) is None
    write_download_record(synthetic, {"module": "ACU-EMU", "ignition_cycles_at_download": 4321})
    rep = image_report(synthetic)
    assert rep["ignition_cycles_at_download"] == 4321
    assert rep["events"][0]["ignition_cycles_at_download"] == 4321
    assert "at crash 77, at download 4321" in text_report(rep)
    kv = _page(_html(tmp_path, synthetic)).kv()
    assert kv["Ignition cycles at download"] == "4321 cycles"
    assert kv["Ignition cycles at event"] == "77 cycles"
    assert kv["Module identification"] == "ACU-EMU"
    # the option overrides; out of range is exit status 2
    kv = _page(_html(tmp_path, synthetic, "--ignition-at-download", "4400")).kv()
    assert kv["Ignition cycles at download"] == "4400 cycles"
    with pytest.raises(SystemExit) as ex:  # argparse: usage and one error line
        main(["edr", "show", str(synthetic), "--ignition-at-download", "70000"])
    assert ex.value.code == 2 and "outside 0 .. 65535" in capsys.readouterr().err
    # fewer cycles at download than at the event: the count only goes up, so it is refused
    assert main(["edr", "show", str(synthetic), "--ignition-at-download", "76"]) == 2
    err = capsys.readouterr().err
    assert "below the 77" in err and err.count("\n") == 1
    # a record that describes other bytes (the image was written since) is ignored, with a warning
    EdrStore(synthetic, fsync=False).write_record(1, EventRecord(**{**SYNTH, "event_id": 2}))
    assert read_download_record(synthetic) is None
    assert image_report(synthetic)["ignition_cycles_at_download"] is None
    capsys.readouterr()


def test_edr_read_writes_the_download_record(synthetic, tmp_path, capsys, monkeypatch):
    image = synthetic.read_bytes()

    def fake_download(bus, out):
        Path(out).write_bytes(image)
        return {"module": "ACU-EMU", "bytes": len(image), "out": str(out),
                "ignition_cycles_at_download": 1240}  # fmt: skip

    monkeypatch.setattr(edr_cmd, "download_image", fake_download)
    out = tmp_path / "dl.img"
    assert main(["edr", "read", "-i", "virtual", "-c", "edr-report", "--out", str(out)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert Path(info["download_record"]) == Path(f"{out}.download.json")
    assert main(["edr", "show", str(out), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["events"][0]["ignition_cycles_at_download"] == 1240
    assert rep["download"]["module"] == "ACU-EMU"


# ---- keys kept, slot states kept --------------------------------------------------------------


OLD_EVENT_KEYS = {
    "event_number", "event_id", "locked", "deployment", "complete", "memory_full_at_capture",
    "multi_event", "time_from_event_1_ms", "delta_v_long_kmh", "delta_v_lat_kmh",
    "max_delta_v_long_kmh", "time_max_delta_v_ms", "max_delta_v_lat_kmh",
    "time_max_delta_v_lat_ms", "time_to_pretensioner_ms", "time_to_first_stage_ms",
    "time_to_second_stage_ms", "precrash", "belt_driver_buckled_at_minus_1s",
    "belt_passenger_buckled_at_minus_1s", "warning_lamp_at_minus_1s", "faults_during_event",
    "ignition_cycles_at_crash", "ignition_cycles_at_download", "r160_accel_g_500hz",
    "wake_sample",
}  # fmt: skip
OLD_REPORT_KEYS = {
    "image", "header", "events_seen", "events_not_recorded_memory_full", "slots",
    "incomplete_copies", "events", "data_lost", "problems", "data_limitations",
}  # fmt: skip


def test_json_keys_are_kept(synthetic):
    rep = image_report(synthetic)
    assert OLD_REPORT_KEYS <= set(rep)
    (e,) = rep["events"]
    assert OLD_EVENT_KEYS | {"slot", "copy", "newest_copy"} <= set(e)
    assert e["max_delta_v_long_kmh"] == 41.2 and e["delta_v_long_kmh"][8] == 40.5  # as recorded
    assert e["time_to_first_stage_ms"] == 17.0
    assert set(event_json(EventRecord(**SYNTH))) <= set(e)
    json.dumps(rep)


def test_slot_states_and_data_lost_on_the_page(synthetic, tmp_path):
    blob = bytearray(synthetic.read_bytes())
    # slot 1 written once (copy A): flip it, then write slot 2 twice (A then B) and flip B
    blob[2 * HEADER_SIZE + 100] ^= 1
    p = tmp_path / "damaged.img"
    p.write_bytes(bytes(blob))
    store = EdrStore(p, fsync=False)
    for eid in (2, 3):
        store.write_record(1, EventRecord(**{**SYNTH, "event_id": eid, "flags": FLAG_COMPLETE}))
    blob = bytearray(p.read_bytes())
    blob[2 * HEADER_SIZE + 3 * RECORD_SIZE + 40] ^= 4  # slot 2 copy B: the newest write
    p.write_bytes(bytes(blob))
    rep = image_report(p)
    out = tmp_path / "damaged.html"
    html_report(rep, out)
    page = _page(out)
    states = {r[0]: r[1] for r in page.table_with("copies A / B")}
    assert states["slot 1"] == "only copy corrupt"
    assert states["slot 2"] == "corrupt copy"
    assert states["slot 3"] == "erased"
    assert "DATA LOST:" in page.visible and "OLDER COPY" in page.visible
    assert rep["data_lost"]


# ---- a speed the module was not given ------------------------------------------------------------


def test_a_pulse_without_an_impact_speed_records_the_speed_not_available(tmp_path, cal, capsys):
    """A crash file that states no impact speed: the pre-crash speed is "not available" in the
    record (0xFFFF, as on the bus) and in every report, never 0 km/h (helper 28: the record said
    the vehicle stood still at 0 km/h). A pulse with its speed keeps it."""
    from firmware_model.edr.record import SPEED_NOT_AVAILABLE
    from firmware_model.runner import vehicle_signals

    p = library_pulse("frontal-30mph")
    nameless = p.__class__(
        p.accel_g,
        p.fs_hz,
        p.meta.__class__(name="no-speed", source="test", kind="test"),
        t0_index=p.t0_index,
        channel_names=p.channel_names,
    )
    assert nameless.meta.impact_speed_kmh is None
    img = tmp_path / "nospeed.img"
    record_pulse(nameless, cal, EdrStore(img, fsync=False))
    (rec,) = EdrStore(img).records()
    assert rec.precrash_speed and set(rec.precrash_speed) == {SPEED_NOT_AVAILABLE}
    assert main(["edr", "show", str(img), "--json"]) == 0
    (ev,) = json.loads(capsys.readouterr().out)["events"]
    assert ev["precrash"]["speed_kmh"] == [None] * len(rec.precrash_speed)
    assert main(["edr", "show", str(img)]) == 0
    text = capsys.readouterr().out
    assert "pre-crash speed km/h (-5.0 .. 0 s): " + " ".join(["n/a"] * 11) in text
    page = _html(tmp_path, img).read_text()
    assert "not available" in page and ">0.0</" not in page.split("Pre-crash")[-1][:2000]
    # the library pulse, 30 mph: 48.3 km/h on the bus and in the record
    assert vehicle_signals(p, False)["VehicleSpeed"] == pytest.approx(48.28, abs=0.01)
    img2 = tmp_path / "speed.img"
    record_pulse(p, cal, EdrStore(img2, fsync=False))
    assert set(EdrStore(img2).records()[0].precrash_speed) == {4828}


def test_speed_not_available_on_the_bus_is_not_a_moving_vehicle(cal):
    from can_replay import codec
    from can_replay.node import FirmwareNode
    from can_replay.offline import CollectBus
    from firmware_model.edr.record import SPEED_NOT_AVAILABLE_KMH

    node = FirmwareNode(CollectBus(), cal)
    for kmh, refused in ((SPEED_NOT_AVAILABLE_KMH, None), (0.0, None), (5.0, "vehicle moving")):
        node.vehicle = codec.decode_message(
            codec.ID_VEHICLE, codec.encode_message(codec.ID_VEHICLE, 1, VehicleSpeed=kmh)
        )
        assert node.reset_refusal() == refused


@pytest.mark.parametrize(
    "name", ["side-mdb-54kmh", "side-pole-32kmh", "side-iihs-50kmh", "side-car-50kmh"]
)
def test_a_side_impact_s_struck_vehicle_records_its_own_speed_not_the_barrier_s(name):
    """The struck vehicle stands (FMVSS 214, IIHS) or rides a carrier sideways (the pole
    test): its speedometer reads 0, the barrier's speed is the impact speed (the EDR recorded
    the MDB's 54 km/h as the struck car's pre-crash speed; helper 32)."""
    from firmware_model.runner import vehicle_signals
    from sensing.analysis import get_pulse

    p = get_pulse(name)
    assert p.meta.impact_speed_kmh > 30.0
    assert vehicle_signals(p, False)["VehicleSpeed"] == 0.0
