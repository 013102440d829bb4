"""``acu``: the command line. One thin module per subcommand in ``acu.commands``.

Exit status: 0 success, 1 a verdict failed (matrix), 2 bad input (the message says what).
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


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
