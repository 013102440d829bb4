"""One module per ``acu`` subcommand, each with ``register(subparsers)`` and ``run(args)``."""

from . import dbc, edr, node, pulses, replay, run, show, summary

COMMANDS = [pulses, show, run, replay, node, edr, summary, dbc]
