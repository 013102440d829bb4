"""One module per ``acu`` subcommand, each with ``register(subparsers)`` and ``run(args)``."""

from . import dbc, pulses, run, show, summary

COMMANDS = [pulses, show, run, summary, dbc]
