"""Fixed-memory latency statistics: a 1-us histogram up to 20 ms (plus overflow), so a soak of
hours does not grow memory the way a list of samples would."""

from __future__ import annotations

import numpy as np

HIST_US = 20_000


class LatencyHistogram:
    def __init__(self) -> None:
        self.counts = np.zeros(HIST_US + 1, dtype=np.int64)
        self.n = 0
        self.max_us = 0.0

    def add(self, us: float) -> None:
        i = int(us) if us > 0 else 0
        self.counts[i if i < HIST_US else HIST_US] += 1
        self.n += 1
        if us > self.max_us:
            self.max_us = us

    def percentile(self, q: float) -> float | None:
        if self.n == 0:
            return None
        c = np.cumsum(self.counts)
        return float(np.searchsorted(c, q / 100.0 * self.n))

    def summary(self) -> dict:
        return {
            "p50": self.percentile(50),
            "p99": self.percentile(99),
            "max": None if self.n == 0 else round(self.max_us, 1),
            "n": self.n,
        }
