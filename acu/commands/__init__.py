"""One module per ``acu`` subcommand, each with ``register(subparsers)`` and ``run(args)``."""

from . import dbc, pulses, show, summary

COMMANDS = [pulses, show, summary, dbc]
