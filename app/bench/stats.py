"""Summary figures of timings, and writing a benchmark's figures as JSON."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np


def percentiles_us(seconds: Any) -> dict[str, float]:
    """(n,) durations [s] -> their count n and median, mean, p90, p99 and max [us] (NaN for none)."""
    us = 1e6 * np.asarray(seconds, dtype=np.float64)
    if us.size == 0:
        return {"n": 0} | dict.fromkeys(("median_us", "mean_us", "p90_us", "p99_us", "max_us"), math.nan)
    return {
        "n": int(us.size),
        "median_us": float(np.median(us)),
        "mean_us": float(us.mean()),
        "p90_us": float(np.percentile(us, 90)),
        "p99_us": float(np.percentile(us, 99)),
        "max_us": float(us.max()),
    }


def write_json(path: Path | None, result: dict) -> None:
    """Write result to path as indented JSON and say so (nothing when path is None: no --json)."""
    if path is not None:
        path.write_text(json.dumps(result, indent=2))
        print(f"wrote {path}")
