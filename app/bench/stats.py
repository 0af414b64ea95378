"""Summary figures of timings."""

from __future__ import annotations

import numpy as np


def percentiles_us(seconds: np.ndarray) -> dict[str, float]:
    """(n,) durations [s] -> their count and median, p90, p99 and max [us] (all 0 for none)."""
    us = 1e6 * np.asarray(seconds, dtype=float)
    n = len(us)
    if not n:
        us = np.zeros(1)
    return {
        "cycles": n,
        "median_us": float(np.median(us)),
        "p90_us": float(np.percentile(us, 90)),
        "p99_us": float(np.percentile(us, 99)),
        "max_us": float(us.max()),
    }
