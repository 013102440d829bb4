"""Range-checked argparse types for the matrix, sweep and audit options.

A bad value is an argparse error (exit status 2, naming the option); never a silent ``0 samples``
or a traceback deep in a worker pool.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

MAX_WORKERS = 256  # beyond this a "worker count" is a typo, not a machine
MAX_SAMPLES = 1_000_000
SCALE_RANGE = (0.1, 10.0)  # threshold scale factors: 0 switches every path off, 100 is a typo


def int_in(lo: int, hi: int) -> Callable[[str], int]:
    """An argparse ``type`` accepting integers in ``lo .. hi``."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"must be {lo} .. {hi}, got {v}")
        return v

    parse.__name__ = "integer"  # argparse names the type in its messages
    return parse


def scale_grid(text: str) -> tuple[float, ...]:
    """``--threshold-grid 0.9,1,1.1``: finite factors within ``SCALE_RANGE``, at least one."""
    out = []
    for part in text.split(","):
        try:
            v = float(part)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {part.strip()!r}") from None
        if not math.isfinite(v) or not SCALE_RANGE[0] <= v <= SCALE_RANGE[1]:
            raise argparse.ArgumentTypeError(
                f"each factor must be {SCALE_RANGE[0]} .. {SCALE_RANGE[1]}, got {part.strip()!r}"
            )
        out.append(v)
    return tuple(dict.fromkeys(out))  # a repeated factor would double-count its samples


workers = int_in(1, MAX_WORKERS)
samples = int_in(1, MAX_SAMPLES)
