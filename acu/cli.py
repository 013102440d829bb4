"""``acu``: the command line. One thin module per subcommand in ``acu.commands``.

Exit status: 0 success, 1 a verdict failed (a matrix case, or data lost in an EDR image),
2 bad input or environment: a file, key or option that cannot be used, a missing optional
dependency (the message names the extra to install), a module that does not answer, a file or
folder that cannot be read or written. Errors are one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import sys

from sensing.errors import AcuError

from .commands import COMMANDS


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="acu", description="Air bag control unit emulator")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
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
