"""One module per ``acu`` subcommand, each with ``register(subparsers)`` and ``run(args)``."""

from . import pulses, show, summary

COMMANDS = [pulses, show, summary]
