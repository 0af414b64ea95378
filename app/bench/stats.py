"""Summary figures of timings, and writing a benchmark's figures as JSON."""

from __future__ import annotations

import json
from pathlib import Path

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


def write_json(path: Path | None, result: dict) -> None:
    """Write result to path as indented JSON and say so (nothing when path is None: no --json)."""
    if path is not None:
        path.write_text(json.dumps(result, indent=2))
        print(f"wrote {path}")
