"""One module per ``acu`` subcommand, each with ``register(subparsers)`` and ``run(args)``."""

from . import dbc, node, pulses, replay, run, show, summary

COMMANDS = [pulses, show, run, replay, node, summary, dbc]
