"""A channel the file states as already filtered is not filtered again, and that is said.

Helper 33: a CSV exported at CFC60 under ``Accel X (m/s^2) CFC60`` was filtered at CFC60 once
more: 10146's 45.4 g peak read 43.8, labelled CFC60. ISO/TS 13499 RED B's filter classes
(position 16 of a channel code) are restated here, as the importer reads them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sensing.analysis import get_pulse, summarise
from sensing.conditioning import condition, filter_notes, remove_pretrigger_bias
from sensing.errors import PulseFormatError
from sensing.filters import cfc_filter
from sensing.io import load_pulse
from sensing.io.filter_class import from_iso_code, from_mme_field, from_name, one_statement
from sensing.pulse import PulseMeta

CLASSES = (60.0, 180.0, 600.0, 1000.0)

# RED B 1.6.2 "Filter Class": the character, the band it states (inf: unfiltered, None:
# unknown); "V" (video), "X" (constant) and "?" state no band at all
RED_B = {
    "0": math.inf,
    "P": math.inf,
    "A": 1000.0,
    "E": 1000.0,
    "B": 600.0,
    "F": 600.0,
    "C": 180.0,
    "G": 180.0,
    "D": 60.0,
    "H": 60.0,
    "L": 20.0,
    "1": 60.0,
    "Q": 60.0,
    "S": None,
    "2": None,
    "3": None,
}


@pytest.mark.parametrize(("char", "band"), sorted(RED_B.items()))
def test_an_iso_code_s_filter_class_is_red_b_s(char, band):
    said = from_iso_code(f"10TUNL000000ACX{char}")
    assert said is not None and said.cfc == band
    assert repr(char) in said.source


@pytest.mark.parametrize(
    "code", ["10TUNL000000ACXV", "10TUNL000000ACXX", "10TUNL000000ACX?", "10TUNL000000ACX", ""]
)
def test_a_code_that_states_no_band_states_nothing(code):
    assert from_iso_code(code) is None


def test_a_16_character_word_that_is_no_measured_quantity_is_no_code():
    # "VEHICLEACCELXYZD" is 16 characters, its dimension ("XY") no acceleration, rate or pressure
    assert from_name("VEHICLEACCELXYZD") is None


@pytest.mark.parametrize(
    ("name", "band"),
    [
        ("Accel X (m/s^2) CFC60", 60.0),
        ("accel_x_ms2_cfc60", 60.0),
        ("accel_x_cfc_180", 180.0),
        ("Accel X CFC 600 [g]", 600.0),
        ("ax CFC-1000", 1000.0),
        ("accel_x [g]", None),
        ("accel_xcfc60", None),  # no word of its own
        ("10SILLLE0000ACXD [g]", 60.0),
    ],
)
def test_a_cfc_word_in_a_name_states_its_class(name, band):
    said = from_name(name)
    assert (said.cfc if said else None) == band


def test_two_cfc_words_in_one_name_state_an_unknown_band():
    said = from_name("accel_x_cfc60_cfc180")
    assert said is not None and said.cfc is None


def test_the_mme_header_field_states_a_class_or_none():
    assert from_mme_field("180").cfc == 180.0
    assert from_mme_field("0").cfc == math.inf
    assert from_mme_field("NOVALUE") is None
    assert from_mme_field("") is None
    assert from_mme_field("sixty").cfc is None


def test_two_sources_that_disagree_are_named_together():
    said = one_statement(from_iso_code("10TUNL000000ACXD"), from_mme_field("180"))
    assert isinstance(said, str) and "CFC60" in said and "CFC180" in said
    same = one_statement(from_iso_code("10TUNL000000ACXD"), from_mme_field("60"))
    assert same.cfc == 60.0


# ---- conditioning ---------------------------------------------------------------------------


def _stated(pulse, band):
    from dataclasses import replace

    return replace(pulse, meta=replace(pulse.meta, filtered=(("x", band),)))


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(CLASSES), st.sampled_from((None, *CLASSES)))
def test_property_a_stated_channel_is_filtered_only_to_a_narrower_class(band, asked):
    """Stated CFC ``band``, asked ``asked``: the channel is left as it is (bias removed) where
    its band is the asked one or narrower, else filtered to the asked class as any channel."""
    p = _stated(get_pulse("frontal-35mph"), band)
    got = condition(p, asked).x_g
    if asked is None or band <= asked:
        want = remove_pretrigger_bias(p).x_g
    else:
        want = condition(get_pulse("frontal-35mph"), asked).x_g
    assert np.array_equal(got, want)
    notes = filter_notes(p, asked)
    assert len(notes) == 1 and notes[0].startswith(f"X: CFC{band:g} in the file")
    if asked is not None and band > asked:
        assert f"filtered to CFC{asked:g}" in notes[0]
    elif asked is not None and band < asked:
        assert "narrower" in notes[0]


def test_an_unstated_channel_is_filtered_as_before():
    p = get_pulse("frontal-35mph")
    assert p.meta.filtered == ()
    assert filter_notes(p, 60) == []
    assert not np.array_equal(condition(p, 60).x_g, remove_pretrigger_bias(p).x_g)


def test_an_unknown_band_is_filtered_as_if_raw():
    p = _stated(get_pulse("frontal-35mph"), None)
    assert np.array_equal(condition(p, 60).x_g, condition(get_pulse("frontal-35mph"), 60).x_g)


# ---- end to end -----------------------------------------------------------------------------


def _csv(path, pulse, label, a_g):
    t = pulse.time_s
    lines = [f"time [s],{label}"] + [f"{ti:.6f},{v:.6f}" for ti, v in zip(t, a_g, strict=True)]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_cfc60_export_reads_the_peak_of_the_raw_record(tmp_path):
    """The library's 35 mph crash exported at CFC60 by a lab: read under a CFC60 name, its
    figures are the raw record's; under a plain name, filtered twice, its peak is lower."""
    raw = get_pulse("frontal-35mph")
    exported = cfc_filter(raw.x_g, raw.fs_hz, 60)
    # the export's figures: its bias removed (the zero-phase filter moved some of the crash
    # before time zero), no filter more
    want = summarise(raw.with_accel(exported[np.newaxis, :], channel_names=("x",)), None)
    stated = summarise(load_pulse(_csv(tmp_path / "a.csv", raw, "Accel X (g) CFC60", exported)))
    twice = summarise(load_pulse(_csv(tmp_path / "b.csv", raw, "Accel X (g)", exported)))
    assert stated["peak_g"] == pytest.approx(want["peak_g"], abs=0.01)
    assert stated["rttf_ms"] == pytest.approx(want["rttf_ms"], abs=0.1)
    assert twice["peak_g"] < want["peak_g"] - 0.1  # the silent loss this guards against
    assert stated["filter_notes"] == ["X: CFC60 in the file, not filtered again"]
    assert twice["filter_notes"] == []


def test_acu_show_and_run_say_the_file_s_filter(tmp_path, capsys):
    from acu.cli import main

    raw = get_pulse("frontal-35mph")
    f = _csv(tmp_path / "a.csv", raw, "Accel X (g) CFC60", cfc_filter(raw.x_g, raw.fs_hz, 60))
    main(["show", str(f), "--cfc", "180"])
    out = capsys.readouterr().out
    assert "filter            X: CFC60 in the file, not filtered again: its band is narrower" in out
    main(["run", str(f)])
    out = capsys.readouterr().out
    assert "X: filtered to CFC60 in the file (its name 'Accel X (g) CFC60')" in out


def _mme(tmp_path, code, frequency_class=None):
    root = tmp_path / "T1"
    (root / "Channel").mkdir(parents=True)
    f = "{:<28s}:{}".format
    (root / "T1.mme").write_text(
        "\n".join([f("Data format edition number", "1.6"), f("Test number", "T1")]) + "\n"
    )
    (root / "Channel" / "T1.chn").write_text(
        "\n".join([f("Number of channels", "1"), f("Name of channel 001", code)]) + "\n"
    )
    raw = get_pulse("frontal-35mph")
    header = [
        f("Channel code", code),
        f("Unit", "g"),
        f("Time of first sample", f"{-raw.t0_index / raw.fs_hz:.6f}"),
        f("Sampling interval", f"{1.0 / raw.fs_hz:.8f}"),
        f("Number of samples", str(raw.n_samples)),
    ]
    if frequency_class is not None:
        header.append(f("Channel frequency class", frequency_class))
    values = [f"{-v:.6f}" for v in cfc_filter(raw.x_g, raw.fs_hz, 60)]
    (root / "Channel" / "T1.001").write_text("\n".join(header + values) + "\n")
    return root / "T1.mme"


def test_an_mme_channel_coded_cfc60_is_not_filtered_again(tmp_path):
    p = load_pulse(_mme(tmp_path, "10TUNL000000ACXD", "60"))
    assert p.meta.filtered == (("x", 60.0),)
    as_exported = summarise(p, None)["peak_g"]
    assert summarise(p)["peak_g"] == pytest.approx(as_exported, abs=1e-9)
    # the same channel coded "P" (prefiltered above CFC1000: raw here) is filtered, and lower
    (tmp_path / "T1").rename(tmp_path / "T1-d")
    raw_coded = load_pulse(_mme(tmp_path, "10TUNL000000ACXP"))
    assert raw_coded.meta.filtered == ()
    assert summarise(raw_coded)["peak_g"] < as_exported - 0.1


def test_an_mme_channel_whose_code_and_header_disagree_is_refused(tmp_path):
    with pytest.raises(PulseFormatError, match="two different filters.*CFC60.*CFC180"):
        load_pulse(_mme(tmp_path, "10TUNL000000ACXD", "180"))


def test_an_mme_special_filter_is_read_as_raw_and_said(tmp_path):
    p = load_pulse(_mme(tmp_path, "10TUNL000000ACXS"))
    assert p.meta.filtered == (("x", None),)
    assert any("its band is unknown" in n for n in p.meta.notes)


def test_generated_pulses_state_no_filter():
    assert PulseMeta("x").filtered == ()
