"""One factory for transports: the replayer and the node never branch on the bus type.

Bus options follow python-can's conventions: ``can.cli.add_bus_arguments`` on the command line,
then python-can's own config files (``~/can.conf``, ``can.ini``) and environment variables
(``CAN_INTERFACE``, ``CAN_CHANNEL``, ``CAN_BITRATE``) for whatever is not given. Without any of
those the embedded default is python-can's in-process ``virtual`` interface on channel ``acu``.
"""

from __future__ import annotations

import argparse
import logging
import os

import can
import can.cli

from .errors import BusConfigError

log = logging.getLogger(__name__)

DEFAULT_INTERFACE = "virtual"
DEFAULT_CHANNEL = "acu"


BUS_DEFAULTS = {
    "interface": "python-can's configuration, else the virtual bus",
    "channel": "python-can's configuration, else the virtual bus's acu channel",
    "fd": "off, unless python-can's configuration turns it on",
}
BUS_DEFAULT = "python-can's configuration, else the interface's own"


def add_bus_arguments(parser: argparse.ArgumentParser) -> None:
    """python-can's bus options (``can.cli.add_bus_arguments``), each help saying its default:
    python-can leaves them unset, and then its configuration or ours (the virtual bus) decides."""
    known = {a.dest for a in parser._actions}
    can.cli.add_bus_arguments(parser)
    for a in parser._actions:
        if a.dest not in known and a.help and "(default" not in a.help:
            why = BUS_DEFAULTS.get(a.dest, BUS_DEFAULT)
            a.help = f"{a.help.rstrip('. ')} (default: {why})"


# the bus options' destinations (python-can's ``add_bus_arguments``) and their flags
BUS_OPTIONS = {
    "channel": "--channel",
    "interface": "--interface",
    "bitrate": "--bitrate",
    "fd": "--fd",
    "data_bitrate": "--data-bitrate",
    "timing": "--timing",
    "bus_kwargs": "--bus-kwargs",
}


def bus_options_given(namespace: argparse.Namespace) -> list[str]:
    """The bus options on a command line (an unset one is None, ``--fd`` False): a command
    that runs on a bus only with ``--over-can`` refuses them without it."""
    return [f for d, f in BUS_OPTIONS.items() if getattr(namespace, d, None) not in (None, False)]


def _configured() -> bool:
    if os.environ.get("CAN_INTERFACE"):
        return True
    try:
        cfg = can.util.load_config()
    except Exception as e:  # a broken user config is python-can's message to give
        log.debug("python-can configuration not read (%s): the virtual bus is the default", e)
        return False
    return bool(cfg.get("interface"))


def bus_config(namespace: argparse.Namespace | None = None, **overrides) -> dict:
    """The keyword arguments for ``can.Bus``: CLI values, else python-can config, else virtual."""
    cfg: dict = {}
    if namespace is not None:
        for key in ("interface", "channel", "bitrate", "fd", "data_bitrate", "can_filters"):
            if key in namespace and getattr(namespace, key) is not None:
                cfg[key] = getattr(namespace, key)
        cfg.update(getattr(namespace, "bus_kwargs", None) or {})
    cfg.update({k: v for k, v in overrides.items() if v is not None})
    _check_rates(cfg)
    if "interface" not in cfg and not _configured():
        cfg["interface"] = DEFAULT_INTERFACE
        cfg.setdefault("channel", DEFAULT_CHANNEL)
    return cfg


BITRATE_RANGE = (5_000, 1_000_000)  # classic CAN (ISO 11898-1): 5 kbit/s .. 1 Mbit/s
DATA_BITRATE_RANGE = (5_000, 8_000_000)  # CAN FD data phase: up to 8 Mbit/s in practice


def _check_rates(cfg: dict) -> None:
    """Bit rates are plausible integers (the virtual bus would take any number silently)."""
    for key, (lo, hi) in (("bitrate", BITRATE_RANGE), ("data_bitrate", DATA_BITRATE_RANGE)):
        v = cfg.get(key)
        if v is None:
            continue
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise BusConfigError(
                f"--{key.replace('_', '-')} {v}: must be an integer from {lo} to {hi} bit/s"
            )


def open_bus(**config) -> can.BusABC:
    """``can.Bus(**config)`` with a clear error naming what was asked for."""
    try:
        return can.Bus(**config)
    except (can.CanError, OSError, ValueError, ImportError) as e:
        raise BusConfigError(f"cannot open CAN bus {config}: {e}") from e
