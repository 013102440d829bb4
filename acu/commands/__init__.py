"""One module per ``acu`` subcommand, each with ``register(subparsers)`` and ``run(args)``."""

from . import (
    audit,
    calibration,
    dbc,
    edr,
    matrix,
    node,
    pulses,
    replay,
    run,
    show,
    summary,
    sweep,
)

COMMANDS = [pulses, show, run, replay, node, edr, matrix, sweep, audit, summary, dbc, calibration]
