"""Start-up time of `handmap demo`: seconds until the dashboard serves HTTP and until the first robot
command is on Zenoh, from a cold cache and from a warm one.

Each repeat makes a fresh temporary folder for the two caches a first start fills: numba's compiled
kernels (`NUMBA_CACHE_DIR`) and handmap's normalization bounds (`HANDMAP_CACHE_DIR`). The cold run
starts `handmap demo` (free ports, no browser) on the empty folder, the warm run starts it again on
what the cold run left there; the user's own caches are neither read nor touched. This process
connects a Zenoh session to the demo's, polls the page over HTTP and records, from the moment the
child is started: the first HTTP answer, the first `robot/command` sample and the first
`mapper/metrics` message in each start-up phase of the mapper (app/mapping/node.py, `phase`).
"""

from __future__ import annotations

import logging
import tempfile
import threading
import time
import urllib.error
import urllib.request
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from app.bench.children import Children, free_port
from app.errors import HandmapError
from app.transport.codec import DecodeError
from app.transport.keys import Keys
from app.transport.metrics import decode_metrics
from app.transport.session import SessionConfig, open_session

log = logging.getLogger("app.bench.startup")
POLL_S = 0.05  # HTTP and progress polling period [s]


@dataclass(frozen=True)
class StartupConfig:
    """How many cold/warm pairs to run and how long one start may take."""

    repeats: int = 1  # cold + warm pairs, each on a fresh cache folder
    timeout_s: float = 300.0  # longest wait for one start to serve and command [s]

    def __post_init__(self) -> None:
        if not 1 <= self.repeats <= 20 or not self.timeout_s > 0:
            raise HandmapError(f"startup bench: 1 <= repeats <= 20 and timeout_s > 0 expected, got {self}")


class _FirstSeen:
    """When (seconds after t0) the first command and the first metrics of each mapper phase arrived."""

    def __init__(self, t0: float) -> None:
        self.t0 = t0
        self.lock = threading.Lock()
        self.command_s: float | None = None
        self.phases: dict[str, float] = {}

    def on_command(self, sample: Any) -> None:
        with self.lock:
            if self.command_s is None:
                self.command_s = time.monotonic() - self.t0

    def on_metrics(self, sample: Any) -> None:
        try:
            phase = decode_metrics(sample.payload.to_bytes()).phase
        except DecodeError:
            return
        with self.lock:
            if phase is not None and phase not in self.phases:
                self.phases[phase] = time.monotonic() - self.t0


def _serves(url: str) -> bool:
    try:
        with urllib.request.urlopen(url, timeout=1.0) as answer:
            return bool(answer.status == 200)
    except (OSError, urllib.error.URLError):
        return False


def startup_run(children: Children, name: str, cache: Path, timeout_s: float) -> dict[str, Any]:
    """One `handmap demo` start with its caches in `cache`: the seconds until it served HTTP and until
    its first robot command (None: not within timeout_s), and when each mapper phase was first seen."""
    keys, http_port, zenoh_port = Keys(), free_port(), free_port()
    endpoint = f"tcp/127.0.0.1:{zenoh_port}"
    env = {"NUMBA_CACHE_DIR": str(cache / "numba"), "HANDMAP_CACHE_DIR": str(cache / "handmap")}
    session = open_session(SessionConfig(connect=(endpoint,)))
    try:
        t0 = time.monotonic()
        seen = _FirstSeen(t0)
        subscribers = [
            session.declare_subscriber(keys.robot_command, seen.on_command),
            session.declare_subscriber(keys.mapper_metrics, seen.on_metrics),
        ]
        demo = children.handmap(name, "demo", "--port", str(http_port), "--listen", endpoint, env=env)
        url, http_s = f"http://127.0.0.1:{http_port}/", None
        while time.monotonic() - t0 < timeout_s and demo.alive():
            if http_s is None and _serves(url):
                http_s = time.monotonic() - t0
            with seen.lock:
                commanded = seen.command_s is not None
            if http_s is not None and commanded:
                break
            time.sleep(POLL_S)
        if not demo.alive():
            log.error("startup bench: the demo exited early: %s", demo.tail())
        demo.stop()
        for subscriber in subscribers:
            subscriber.undeclare()
    finally:
        session.close()
    with seen.lock:
        return {"http_s": http_s, "command_s": seen.command_s, "phases": dict(seen.phases), "log": str(demo.log_path)}


def startup_benchmark(config: StartupConfig | None = None) -> dict[str, Any]:
    """Cold and warm starts of `handmap demo` (JSON-ready); logs stay in a temporary folder, named in the result."""
    config = config or StartupConfig()
    log_dir = Path(tempfile.mkdtemp(prefix="handmap-startup-"))
    runs: list[dict[str, Any]] = []
    with Children(log_dir) as children:
        for repeat in range(config.repeats):
            with tempfile.TemporaryDirectory(prefix="handmap-startup-cache-") as tmp:
                for kind in ("cold", "warm"):
                    run = startup_run(children, f"demo-{kind}-{repeat}", Path(tmp), config.timeout_s)
                    runs.append({"kind": kind, "repeat": repeat, **run})
                    log.info("%s", format_run(runs[-1]))
    return {"config": asdict(config), "runs": runs, "logs": str(log_dir)}


def _s(value: float | None) -> str:
    return "  -  " if value is None else f"{value:5.1f}"


def format_run(run: dict[str, Any]) -> str:
    """One line per start: the two figures [s] and the phases in the order they were seen."""
    phases = ", ".join(f"{p} {t:.1f}" for p, t in sorted(run["phases"].items(), key=lambda item: item[1]))
    return (
        f"startup {run['kind']:<4}  page served {_s(run['http_s'])} s  first robot command {_s(run['command_s'])} s"
        + (f"  (mapper phases first seen at [s]: {phases})" if phases else "")
    )


def format_startup(result: dict[str, Any]) -> str:
    """Every run, then where the demos' logs are."""
    lines = [format_run(run) for run in result["runs"]]
    return "\n".join([*lines, f"logs: {result['logs']}"])
