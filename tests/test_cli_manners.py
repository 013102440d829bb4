"""CLI manners (issue 13, item 6): ``--version``, help text on every option with its default,
the exit-code table of the README."""

from __future__ import annotations

import argparse

import pytest

from acu.cli import build_parser, main
from acu.version import tool_version
from firmware_model.result import algorithm_versions
from sensing.calibration import load_calibration


def _subparsers():
    """Every (sub)command's parser by its full name, nested ones included (``edr show``)."""
    p = build_parser()
    out = {}

    def walk(parser, prefix):
        for a in parser._actions:
            if isinstance(a, argparse._SubParsersAction):
                for name, sp in a.choices.items():
                    out[f"{prefix}{name}".strip()] = sp
                    walk(sp, f"{prefix}{name} ")

    walk(p, "")
    return p, out


def test_version_names_tool_algorithms_and_calibration_hash(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert f"acu {tool_version()}" in out
    for name, v in algorithm_versions().items():
        assert f"{name} {v}" in out
    from firmware_model.lateral.result import LATERAL_VERSION

    assert f"lateral (side, door, rollover) {LATERAL_VERSION}" in out
    assert load_calibration().sha256() in out


def test_every_option_of_every_command_has_help():
    p, commands = _subparsers()
    missing = [
        f"acu {name} {'/'.join(a.option_strings)}"
        for name, sp in commands.items()
        for a in sp._actions
        if a.option_strings and not (a.help or "").strip() and a.dest != "help"
    ]
    assert missing == []


def test_every_option_that_takes_a_value_says_its_default():
    """Every option with a value (not a flag) says what happens without it: its default, or
    "default: none" / "required"."""
    _, commands = _subparsers()
    missing = []
    for name, sp in commands.items():
        fmt = sp._get_formatter()
        for a in sp._actions:
            if not a.option_strings or a.nargs == 0 or a.dest == "help":
                continue
            shown = fmt._expand_help(a) if a.help else ""
            if "default" not in shown and "required" not in shown:
                missing.append(f"acu {name} {'/'.join(a.option_strings)}")
    assert missing == []


def _a_value(a: argparse.Action) -> list[str]:
    """Values the option's own parsing takes (its first choice, or a number, or a word)."""
    if a.choices:
        return [str(next(iter(a.choices)))]
    n = 1 if a.nargs in (None, "?") else 2 if a.nargs == 2 else 1
    return ["1"] * n


def test_every_single_valued_option_given_twice_is_refused(capsys):
    """``--calibration a.toml --calibration b.toml`` ran on b and said nothing; every option
    of every command that takes one value (not a flag, not a list it appends to) refuses a
    second one, naming both, with exit 2."""
    _, commands = _subparsers()
    checked = 0
    for name, sp in commands.items():
        if any(isinstance(a, argparse._SubParsersAction) for a in sp._actions):
            continue  # a command group (``edr``): its subcommands are checked
        for a in sp._actions:
            if not a.option_strings or a.nargs == 0 or not isinstance(a, argparse._StoreAction):
                continue
            opt, value = a.option_strings[-1], _a_value(a)
            argv = [*name.split(), opt, *value, opt, *value]
            with pytest.raises(SystemExit) as e:
                main(argv)
            err = capsys.readouterr().err
            assert e.value.code == 2, argv
            assert f"given twice ({opt} 1" in err or f"given twice ({opt} {value[0]}" in err, (
                argv,
                err,
            )
            assert f"and {opt} " in err and e.value.code == 2
            checked += 1
    assert checked >= 60  # the commands' value options (75 today)


def test_exit_codes(tmp_path, capsys):
    """0 success, 1 a verdict failed, 2 bad input (README's table)."""
    assert main(["pulses"]) == 0
    assert main(["run", str(tmp_path / "missing.csv")]) == 2
    with pytest.raises(SystemExit) as e:  # argparse's own usage errors are 2 as well
        main(["run"])
    assert e.value.code == 2


SMALL_SPEC = """
[matrix]
name = "tiny"
[[case]]
name = "frontal-30mph"
pulse = "frontal-30mph"
expected = "must-fire"
[[case]]
name = "hammer"
pulse = "hammer"
expected = "must-not-fire"
"""


@pytest.mark.parametrize("tty", [True, False])
def test_progress_bars_on_a_terminal_only(tmp_path, capsys, monkeypatch, tty):
    """audit and sweep show a tqdm bar on stderr when it is a terminal, nothing otherwise."""
    import sys

    spec = tmp_path / "tiny.toml"
    spec.write_text(SMALL_SPEC)
    monkeypatch.setattr(sys.stderr, "isatty", lambda: tty, raising=False)
    assert main(["audit", str(spec), "--out", str(tmp_path / "a"), "--no-figures"]) == 0
    err_audit = capsys.readouterr().err
    assert main(["sweep", str(spec), "--samples", "2", "--out", str(tmp_path / "s")]) in (0, 1)
    err_sweep = capsys.readouterr().err
    for err, unit in ((err_audit, "cases"), (err_sweep, "batches")):
        assert (unit in err and "%|" in err) == tty, err
