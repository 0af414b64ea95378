"""Memory of the mapper process over a long run: is it flat?

A `handmap mapper` maps a `handmap glove` stream (default 1000 Hz) for `seconds`; this process
counts the commands and samples the mapper's resident set size (RSS, from /proc) every
`sample_every_s`. The first `warmup_fraction` of the run (allocator pools and Zenoh buffers
filling up: about 3 MB in the first 30 s at 1000 Hz here) is not judged; after it, the memory is
called flat when it grew by at most `flat_mb` from the start of the judged window to its end.
"""

from __future__ import annotations

import logging
import math
import re
import tempfile
import threading
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from app.bench.children import ChildError, Children, free_port
from app.bench.latency import json_ready, wait_ready_to_map
from app.errors import HandmapError
from app.transport.codec import DecodeError, decode_joints
from app.transport.keys import Keys
from app.transport.session import SessionConfig, open_session

log = logging.getLogger("app.bench.soak")
MB = 1024.0 * 1024.0


@dataclass(frozen=True)
class SoakConfig:
    """How long and how hard the soak runs, and what counts as flat."""

    seconds: float = 600.0  # length of the run [s]
    rate_hz: float = 1000.0  # glove rate [Hz]
    sample_every_s: float = 1.0  # RSS sampling period [s]
    warmup_fraction: float = 0.25  # first part of the run, not judged (pools fill up in the first ~30 s)
    flat_mb: float = 2.0  # largest growth over the judged window still called flat [MB]

    def __post_init__(self) -> None:
        if not self.seconds > 0 or not 0 < self.rate_hz <= 10_000 or not self.sample_every_s > 0:
            raise HandmapError(f"soak: seconds > 0, 0 < rate_hz <= 10000 and sample_every_s > 0 expected, got {self}")


class _Counter:
    """Counts commands and distinct seqs in the Zenoh callback (constant memory)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.count = 0
        self.last_seq = -1
        self.out_of_order = 0

    def __call__(self, sample: Any) -> None:
        try:
            seq = decode_joints(sample.payload.to_bytes()).seq
        except DecodeError:
            return
        with self.lock:
            self.count += 1
            if seq <= self.last_seq:
                self.out_of_order += 1
            self.last_seq = seq


def soak_benchmark(config: SoakConfig | None = None, log_dir: Path | None = None) -> dict[str, Any]:
    """Run the soak; returns RSS samples and the verdict (JSON-ready). Raises ChildError."""
    config = config or SoakConfig()
    keys = Keys("handmap_bench/soak")
    mapper_port = free_port()
    endpoint = f"tcp/127.0.0.1:{mapper_port}"
    with tempfile.TemporaryDirectory(prefix="handmap-soak-") as tmp:
        folder = Path(log_dir or tmp)
        session = open_session(SessionConfig(connect=(endpoint,)))
        counter = _Counter()
        subscriber = session.declare_subscriber(keys.robot_command, counter)
        try:
            with Children(folder) as children:
                mapper = children.handmap(
                    "mapper", "mapper", "--engaged", "--listen", endpoint, "--prefix", keys.prefix, "--hand", keys.hand
                )
                wait_ready_to_map(session, keys, mapper)
                glove = children.handmap(
                    "glove", "glove", "--connect", endpoint, "--prefix", keys.prefix, "--hand", keys.hand,
                    "--rate", f"{config.rate_hz:g}", "--duration", f"{config.seconds:g}", "--motion", "random",
                )  # fmt: skip
                samples: list[tuple[float, float]] = []
                t0 = time.monotonic()
                while glove.alive():  # (not after: the glove's leaving is no part of the steady state)
                    samples.append((time.monotonic() - t0, mapper.rss_bytes() / MB))
                    time.sleep(config.sample_every_s)
                m = re.search(r"stopped after (\d+) messages", glove.log())
                if not m:
                    raise ChildError(f"the glove did not report its count: {glove.tail()}")
                published = int(m.group(1))
                time.sleep(0.5)
                mapper_alive = mapper.alive()
        finally:
            subscriber.undeclare()
            session.close()
    return _verdict(config, samples, published, counter, mapper_alive)


def _verdict(
    config: SoakConfig, samples: list[tuple[float, float]], published: int, counter: _Counter, alive: bool
) -> dict[str, Any]:
    t = np.array([s[0] for s in samples])
    rss = np.array([s[1] for s in samples])
    warm = config.warmup_fraction * config.seconds
    judged = t >= min(warm, float(t[-1]) if len(t) else 0.0)
    tj, rj = t[judged], rss[judged]
    slope = float(np.polyfit(tj, rj, 1)[0]) * 60.0 if len(tj) >= 3 else math.nan
    growth = float(rj[-1] - rj[0]) if len(rj) else math.nan
    return json_ready(
        {
            "config": asdict(config),
            "published": published,
            "commands": counter.count,
            "lost": published - counter.count,
            "out_of_order": counter.out_of_order,
            "mapper_alive": alive,
            "rss_mb": [[round(float(a), 2), round(float(b), 2)] for a, b in samples],
            "rss_start_mb": float(rss[0]) if len(rss) else math.nan,
            "rss_judged_start_mb": float(rj[0]) if len(rj) else math.nan,
            "rss_end_mb": float(rss[-1]) if len(rss) else math.nan,
            "rss_max_mb": float(rss.max()) if len(rss) else math.nan,
            "growth_mb": growth,
            "slope_mb_per_min": slope,
            "flat": bool(growth <= config.flat_mb),
        }
    )


def _num(x: float | None, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def format_soak(result: dict[str, Any]) -> str:
    """Two lines: the run and the memory verdict."""
    c, r = result["config"], result
    return (
        f"soak {c['seconds']:g} s at {c['rate_hz']:g} Hz: {r['published']} glove samples, "
        f"{r['commands']} commands ({r['lost']} without one), mapper alive: {r['mapper_alive']}\n"
        f"mapper RSS {_num(r['rss_start_mb'], '.1f')} MB at start, {_num(r['rss_judged_start_mb'], '.1f')} MB "
        f"after the warm-up, {_num(r['rss_end_mb'], '.1f')} MB at the end (max {_num(r['rss_max_mb'], '.1f')}); "
        f"growth {_num(r['growth_mb'], '+.2f')} MB, slope {_num(r['slope_mb_per_min'], '+.3f')} MB/min: "
        f"{'flat' if r['flat'] else 'NOT flat'} (<= {c['flat_mb']:g} MB)"
    )
