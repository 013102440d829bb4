"""Issue 12, "Done when": every numeric option of ``run``, ``replay``, ``matrix``, ``sweep`` (and
``show``) and every ``--inject`` value, fed NaN, inf, negatives, zero and huge values, exits 0, 1
or 2 with no traceback; a value outside the option's domain is exit 2 with one line naming it.

The domains are restated here, not read from the code under test. ``acu run`` has no numeric
option (its inputs are files and choices, covered in test_hostile_inputs.py). The commands that
would then run for minutes on a huge valid value (a sweep of a million samples, ten thousand
replay loops) are stopped right after their own validation: the property is about what the
command accepts, and everything up to the run itself is real (``can_replay.session.checked_stream`` and
opening the bus).
"""

from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from acu.cli import main

NUMBERS = st.one_of(
    st.sampled_from(
        [
            "nan",
            "NaN",
            "inf",
            "-inf",
            "-1",
            "0",
            "-0",
            "1e308",
            "1e309",
            "1e30",
            "123456789012345678901234567890",
            "0.0001",
            "1",
            "2.5",
            "0x10",
            "",
            " 5",
            "1_000",
        ]
    ),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(10**25), 10**25).map(str),
)


class Accepted(Exception):
    """The command validated its options and would now run."""


def _num(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def _int(text: str) -> int | None:
    try:
        return int(text)
    except ValueError:
        return None


# option -> (argv prefix, domain check on the text)
DOMAINS = {
    ("replay", "--speed"): lambda t: (v := _num(t)) is not None and 0 < v <= 1000,
    ("replay", "--lead-in-ms"): lambda t: (v := _num(t)) is not None and 0 <= v <= 600_000,
    ("replay", "--loops"): lambda t: (v := _int(t)) is not None and 1 <= v <= 10_000,
    ("replay", "--bitrate"): lambda t: (v := _int(t)) is not None and 5_000 <= v <= 1_000_000,
    ("replay", "--data-bitrate"): lambda t: (v := _int(t)) is not None and 5_000 <= v <= 8_000_000,
    ("matrix", "--workers"): lambda t: (v := _int(t)) is not None and 1 <= v <= 256,
    ("sweep", "--samples"): lambda t: (v := _int(t)) is not None and 1 <= v <= 1_000_000,
    ("sweep", "--workers"): lambda t: (v := _int(t)) is not None and 1 <= v <= 256,
    ("sweep", "--threshold-grid"): lambda t: (
        (v := _num(t)) is not None and math.isfinite(v) and 0.1 <= v <= 10
    ),
    ("show", "--cfc"): None,  # realisability depends on the file's rate: checked below
}
INJECT = {
    "drop": lambda t: (v := _int(t)) is not None and 0 <= v <= 10_000_000,
    "dup": lambda t: (v := _int(t)) is not None and 0 <= v <= 10_000_000,
    "crc": lambda t: (v := _int(t)) is not None and 0 <= v <= 10_000_000,
    "counter_freeze": lambda t: (v := _num(t)) is not None and 0 <= v <= 3_600_000,
    "stuck": lambda t: (v := _num(t)) is not None and 0 <= v <= 3_600_000,
    "at": lambda t: (v := _num(t)) is not None and 0 <= v <= 3_600_000,
    "every": lambda t: (v := _num(t)) is not None and (v == 0 or 0.5 <= v <= 3_600_000),
}


@pytest.fixture(autouse=True)
def _stop_before_running(monkeypatch):
    import acu.commands.matrix as m
    import acu.commands.replay as r
    import acu.commands.sweep as s
    from can_replay.session import checked_stream

    def replay(pulse, cal, cfg, opts, belted=False):
        checked_stream(pulse, cal, opts)
        from can_replay.bus import open_bus

        open_bus(**cfg).shutdown()
        raise Accepted

    def stop(*a, **k):
        raise Accepted

    monkeypatch.setattr(r, "replay_pulse", replay)
    monkeypatch.setattr(s, "run_sweep", stop)
    monkeypatch.setattr(m, "run_matrix", stop)


def _run(argv, capsys) -> tuple[int | str, str]:
    try:
        code = main(argv)
    except Accepted:
        code = "accepted"
    except SystemExit as e:  # argparse: exit 2 after its usage and error lines
        code = e.code
    err = capsys.readouterr().err
    return code, err


def _check(code, err, in_domain: bool | None, what: str) -> None:
    assert "Traceback" not in err, err
    assert code in (0, 1, 2, "accepted"), (what, code, err)
    if in_domain is False:
        assert code == 2, f"{what}: accepted a value outside its domain"
        said = [ln for ln in err.splitlines() if "error" in ln]
        assert len(said) == 1, err
    if in_domain is True:
        assert code in (0, 1, "accepted"), (what, err)


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(option=st.sampled_from(sorted(DOMAINS)), value=NUMBERS)
def test_numeric_options_exit_cleanly(option, value, capsys):
    cmd, flag = option
    argv = {
        "replay": ["replay", "frontal-30mph", "--fast", "--channel", "numeric"],
        "matrix": ["matrix"],
        "sweep": ["sweep"],
        "show": ["show", "frontal-30mph"],
    }[cmd]
    if flag == "--data-bitrate":
        argv = [*argv, "--fd"]
    if flag == "--speed":  # it paces a real-time replay: with --fast it is refused
        argv = [a for a in argv if a != "--fast"]
    code, err = _run([*argv, f"{flag}={value}"], capsys)
    domain = DOMAINS[option]
    in_domain = None if domain is None else domain(value.strip() if value else value)
    if flag == "--cfc" and code == "accepted":
        v = float(value)
        assert math.isfinite(v) and v > 0
    if value.strip() != value or "_" in value:  # Python's int() takes these; either is fine
        in_domain = None
    _check(code, err, in_domain, f"{cmd} {flag}={value!r}")


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(key=st.sampled_from(sorted(INJECT) + ["delay_n", "delay_ms"]), value=NUMBERS)
def test_inject_values_exit_cleanly(key, value, capsys):
    if key == "delay_n":
        spec, in_domain = f"delay={value}:1", INJECT["drop"](value.strip())
    elif key == "delay_ms":
        v = _num(value)
        spec, in_domain = f"delay=1:{value}", v is not None and 0 <= v <= 1000
    else:
        spec, in_domain = f"{key}={value}", INJECT[key](value.strip())
    if key in ("drop", "dup", "crc", "delay_n", "at", "stuck", "counter_freeze") and in_domain:
        in_domain = None  # in range, but it may not fit the stream: exit 2 is right then too
    if "," in value or value.strip() != value or "_" in value:
        in_domain = None
    argv = ["replay", "frontal-30mph", "--fast", "--channel", "inject", "--inject", spec]
    code, err = _run(argv, capsys)
    _check(code, err, in_domain, f"--inject {spec!r}")


@pytest.mark.parametrize("unpaced", ["--fast", "--ignore-timestamps"])
def test_speed_with_an_unpaced_replay_is_refused(unpaced, capsys):
    """helper 36: --speed with --fast was ignored without a word."""
    code, err = _run(["replay", "frontal-30mph", unpaced, "--speed", "4"], capsys)
    assert code == 2 and f"--speed 4 paces a real-time replay; {unpaced}" in err


@pytest.mark.parametrize("bus", [["-i", "socketcan"], ["-c", "vcan0"], ["--fd"], ["-b", "500000"]])
def test_bus_options_on_a_matrix_without_over_can_are_refused(bus, capsys):
    """helper 36: they were ignored, the matrix run in process as if no bus had been named."""
    code, err = _run(["matrix", *bus], capsys)
    assert code == 2 and "bus options are for --over-can" in err
    assert _run(["matrix", "--over-can", *bus], capsys)[0] == "accepted"


@pytest.mark.parametrize("opt", [["--fast-replay"], ["-i", "socketcan"], ["--fd"]])
def test_replay_options_on_an_audit_without_over_can_are_refused(opt, tmp_path, capsys):
    """helper 36: acu audit --fast-replay without --over-can was ignored."""
    code, err = _run(["audit", "--out", str(tmp_path), *opt], capsys)
    assert code == 2 and "for --over-can" in err
