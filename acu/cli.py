"""``acu``: the command line. One thin module per subcommand in ``acu.commands``.

Exit status: 0 success, 1 a verdict failed (a matrix case, or data lost in an EDR image),
2 bad input or environment: a file, key or option that cannot be used, a missing optional
dependency (the message names the extra to install), a module that does not answer, a file or
folder that cannot be read or written. Errors are one line on stderr, never a traceback.

Logging: library code says what it has to say through module loggers (``logging.getLogger(
__name__)``) and never prints; this module decides what is shown. Warnings and errors are
``acu: warning: ...`` lines on stderr by default; ``-v`` adds INFO, ``-vv`` DEBUG (with the
traceback of a logged exception). Other libraries' loggers (python-can, udsoncan) stay at
WARNING.
"""

from __future__ import annotations

import argparse
import logging
import sys

from sensing.errors import AcuError

from .commands import COMMANDS

LIBRARY_LOGGERS = ("sensing", "firmware_model", "can_replay", "acu")
LEVELS = (logging.WARNING, logging.INFO, logging.DEBUG)  # by the number of -v


class _StderrHandler(logging.Handler):
    """``acu: warning: ...`` on the stderr of the moment (a test's capture, a redirected one)."""

    def __init__(self, verbosity: int) -> None:
        super().__init__()
        self.verbosity = verbosity

    def emit(self, record: logging.LogRecord) -> None:
        if getattr(record, "acu_shown", False):  # a command showed it already (its own words)
            return
        try:
            text = f"acu: {record.levelname.lower()}: {record.getMessage()}"
            if record.exc_info and self.verbosity >= 2:
                text += "\n" + logging.Formatter().formatException(record.exc_info)
            sys.stderr.write(text + "\n")
        except Exception:  # logging must not raise into the library: the standard handling
            self.handleError(record)


_handler: _StderrHandler | None = None


def configure_logging(verbosity: int = 0) -> None:
    """Show the library's log records on stderr: WARNING and above, INFO with ``-v``, DEBUG
    with ``-vv``. Replaces what a previous call installed (``main`` may run more than once in
    one process)."""
    global _handler
    root = logging.getLogger()
    if _handler is not None:
        root.removeHandler(_handler)
    _handler = _StderrHandler(verbosity)
    root.addHandler(_handler)
    level = LEVELS[min(max(verbosity, 0), len(LEVELS) - 1)]
    for name in LIBRARY_LOGGERS:
        logging.getLogger(name).setLevel(level)


def reset_logging() -> None:
    """Undo ``configure_logging`` (the end of ``main``)."""
    global _handler
    if _handler is not None:
        logging.getLogger().removeHandler(_handler)
        _handler = None
    for name in LIBRARY_LOGGERS:
        logging.getLogger(name).setLevel(logging.NOTSET)


class DefaultsFormatter(argparse.HelpFormatter):
    """Every option's help shows its default (python's ``ArgumentDefaultsHelpFormatter`` also
    prints ``(default: False)`` for flags and ``None`` for unset options: noise, left out)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if (
            "%(default)" not in text
            and "default" not in text
            and action.default not in (None, False, argparse.SUPPRESS)
            and action.option_strings
            and action.nargs != 0
        ):
            text += " (default: %(default)s)"
        return text


_GIVEN = "_acu_options_given"  # the single-valued options given so far in this parse


class _StoreOnce(argparse._StoreAction):
    """A single-valued option given twice is an error, not the last one taken: ``--calibration
    a.toml ... --calibration b.toml`` ran on b alone and said nothing (a command line built up
    from a script's defaults and a user's own options does this)."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        given = getattr(namespace, _GIVEN, None)
        if given is None:
            given = {}
            setattr(namespace, _GIVEN, given)
        if self.dest in given:
            parser.error(
                f"argument {'/'.join(self.option_strings) or self.dest}: given twice "
                f"({given[self.dest]} {_shown(getattr(namespace, self.dest))} and "
                f"{option_string} {_shown(values)}); give it once"
            )
        given[self.dest] = option_string
        super().__call__(parser, namespace, values, option_string)


def _shown(v) -> str:
    """A parsed value as typed: nargs values space-separated, a parsed list comma-separated."""
    if isinstance(v, list):
        return " ".join(map(_shown, v))
    if isinstance(v, tuple):
        return ",".join(map(_shown, v))
    return f"{v:g}" if isinstance(v, float) else str(v)


class AcuParser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", DefaultsFormatter)
        super().__init__(*args, **kwargs)
        self.register("action", None, _StoreOnce)
        self.register("action", "store", _StoreOnce)

    def parse_known_args(self, args=None, namespace=None):  # type: ignore[override]
        ns, extras = super().parse_known_args(args, namespace)
        if hasattr(ns, _GIVEN):
            delattr(ns, _GIVEN)
        return ns, extras


class _VersionAction(argparse.Action):
    """``--version``: computed when asked for (it loads the shipped calibration for its hash)."""

    def __init__(
        self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None
    ):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        from .version import version_text

        print(version_text())
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    parser = AcuParser(prog="acu", description="Air bag control unit emulator")
    parser.add_argument(
        "--version",
        action=_VersionAction,
        help="the tool's version, every algorithm path's version, the shipped calibration's "
        "sha256, then exit",
    )
    parser.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=0,
        help="say more on stderr: -v what the library does (INFO), -vv everything (DEBUG)",
    )
    sub = parser.add_subparsers(
        dest="command", required=True, metavar="COMMAND", parser_class=AcuParser
    )
    for module in COMMANDS:
        module.register(sub)
    return parser


def os_error_message(e: OSError) -> str:
    """``PermissionError(13, ..., '/x/y')`` as ``/x/y: Permission denied``: the file and why."""
    names = [str(n) for n in (e.filename, e.filename2) if n is not None]
    why = e.strerror or str(e) or type(e).__name__
    return f"{' -> '.join(names)}: {why}" if names else why


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    configure_logging(args.verbose)
    try:
        return _run(args)
    finally:
        reset_logging()


def _run(args) -> int:
    try:
        return int(args.func(args) or 0)
    except AcuError as e:
        print(f"acu {args.command}: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # `acu pulses | head`
        return 0
    except OSError as e:
        # the environment, not the input: a folder we may not write, a file we may not read, a
        # full disk. Named in one line; the commands do not each need their own try/except.
        print(f"acu {args.command}: error: {os_error_message(e)}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
