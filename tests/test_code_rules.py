"""Rules of the code, checked on the source (issue 14, item 5):

* no exception swallowed silently: an ``except:``, ``except Exception`` or ``except
  BaseException`` (alone or in a tuple) whose body only passes (``pass``, ``...``, a docstring)
  is a condition nobody hears of; log it, count it, or catch what is meant;
* the CLI decides what the library's log records look like: ``acu: warning: ...`` on stderr by
  default, INFO with ``-v``, DEBUG with ``-vv``.
"""

from __future__ import annotations

import ast
import logging
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("sensing", "firmware_model", "can_replay", "acu", "tools")
BROAD = {"Exception", "BaseException"}


def _sources():
    for pkg in PACKAGES:
        yield from sorted((ROOT / pkg).rglob("*.py"))


def _is_broad(node: ast.expr | None) -> bool:
    if node is None:  # a bare except:
        return True
    if isinstance(node, ast.Tuple):
        return any(_is_broad(e) for e in node.elts)
    name = node.attr if isinstance(node, ast.Attribute) else getattr(node, "id", None)
    return name in BROAD


def _only_passes(body: list[ast.stmt]) -> bool:
    return all(
        isinstance(s, ast.Pass) or (isinstance(s, ast.Expr) and isinstance(s.value, ast.Constant))
        for s in body
    )


def silent_handlers(source: str, name: str = "<src>") -> list[str]:
    out = []
    for node in ast.walk(ast.parse(source, name)):
        if isinstance(node, ast.ExceptHandler) and _is_broad(node.type) and _only_passes(node.body):
            out.append(f"{name}:{node.lineno}")
    return out


@pytest.mark.parametrize(
    "src, silent",
    [
        ("try:\n    f()\nexcept Exception:\n    pass\n", True),
        ("try:\n    f()\nexcept:\n    pass\n", True),
        ("try:\n    f()\nexcept BaseException as e:\n    ...\n", True),
        ("try:\n    f()\nexcept (ValueError, Exception):\n    'ignored'\n", True),
        ("try:\n    f()\nexcept builtins.Exception:\n    pass\n", True),
        ("try:\n    f()\nexcept ValueError:\n    pass\n", False),  # what is meant, named
        ("try:\n    f()\nexcept Exception as e:\n    log.warning('%s', e)\n", False),
        ("try:\n    f()\nexcept Exception:\n    raise\n", False),
    ],
)
def test_the_scan_itself(src, silent):
    assert bool(silent_handlers(src)) is silent


def test_no_exception_is_swallowed_silently_in_the_package_code():
    found = []
    files = list(_sources())
    assert len(files) > 50  # the scan sees the packages
    for path in files:
        found += silent_handlers(path.read_text(), str(path.relative_to(ROOT)))
    assert not found, f"silent broad except: {found}"


# ---- the CLI's logging ---------------------------------------------------------------------------


def test_cli_shows_library_warnings_as_acu_warning_lines(capsys):
    from acu import cli

    cli.configure_logging(0)
    try:
        logging.getLogger("can_replay.node").warning("bus off %d", 3)
        logging.getLogger("firmware_model.x").info("not shown")
        try:
            raise ValueError("boom")
        except ValueError:
            logging.getLogger("sensing.io").exception("failed")
    finally:
        cli.reset_logging()
    err = capsys.readouterr().err
    assert err.splitlines() == ["acu: warning: bus off 3", "acu: error: failed"]  # no traceback


@pytest.mark.parametrize(
    "verbosity, level",
    [(0, logging.WARNING), (1, logging.INFO), (2, logging.DEBUG), (5, logging.DEBUG)],
)
def test_verbose_sets_the_library_level(verbosity, level, capsys):
    from acu import cli

    cli.configure_logging(verbosity)
    try:
        for name in cli.LIBRARY_LOGGERS:
            assert logging.getLogger(name).getEffectiveLevel() == level
        logging.getLogger("can_replay.session").debug("detail")
    finally:
        cli.reset_logging()
    assert ("acu: debug: detail" in capsys.readouterr().err) is (level == logging.DEBUG)


def test_vv_shows_the_traceback_of_a_logged_exception(capsys):
    from acu import cli

    cli.configure_logging(2)
    try:
        try:
            raise ValueError("boom")
        except ValueError:
            logging.getLogger("can_replay.node").exception("failed")
    finally:
        cli.reset_logging()
    err = capsys.readouterr().err
    assert err.startswith("acu: error: failed\n") and "ValueError: boom" in err


def test_verbose_flag_is_parsed_before_the_command():
    from acu.cli import build_parser

    p = build_parser()
    assert p.parse_args(["-vv", "pulses"]).verbose == 2
    assert p.parse_args(["pulses"]).verbose == 0


def test_a_warning_a_command_showed_itself_is_not_said_twice(capsys):
    from acu import cli
    from sensing.io import reporting_warnings

    cli.configure_logging(0)
    try:
        with reporting_warnings(
            lambda m: print(f"acu run: warning: {m}", file=__import__("sys").stderr)
        ):
            logging.getLogger("sensing.io.csv").warning("odd column")
    finally:
        cli.reset_logging()
    assert capsys.readouterr().err.splitlines() == ["acu run: warning: odd column"]
