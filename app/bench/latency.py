"""Glove-to-command latency through real Zenoh sessions in separate processes on loopback.

Processes: this one is the sink (it listens and records every message with its arrival time), a
`handmap mapper` and a raw relay (`app/bench/relay.py`) each listen on their own port and connect
to the sink, and for each rate and path a `handmap glove --rate R --duration S` connects to the
mapper or the relay and to the sink. All clocks are the one machine's `time.time()`.

For each rate (default 100, 500, 1000 Hz), two runs of `seconds` each (after `warmup_s`, not
counted, while links and routes come up):

- `raw` run: glove -> relay -> sink. The sink also gets the glove's samples directly: the raw
  one-way latency (one hop). The relay forwards each payload in its Zenoh callback, padded to the
  size of a command: the raw latency of the pipeline's path (two hops).
- `pipeline` run: glove -> mapper -> sink, the real thing (and again the one-way samples).

Latency of a sample = arrival time at the sink - the glove's `stamp` (taken just before it
encodes and puts). The pipeline splits into stages with the timestamps the messages carry:
`glove -> mapper` (t_received - glove stamp: encode, put, transport, the mapper's Zenoh callback),
`hand-over` (t_published - t_received - map: decode, mailbox, the loop thread waking up),
`map` (the Mapper's cycle time from mapper/metrics) and `mapper -> sink` (arrival - t_published:
encode, put, transport). Lost = glove seqs (after the warm-up) with no command at the sink.

Target (issue 4): pipeline p99 <= 2 x raw relay p99 + mapping p99, and no lost commands at 1000 Hz:
every command the mapper publishes reaches the sink. Glove samples a newer one superseded in the
mapper's newest-wins mailbox before its loop took them (by design: app/ARCHITECTURE.md, "Threads") have no command;
they are counted (`superseded`) and are part of the lost samples by seq.
"""

from __future__ import annotations

import json
import logging
import math
import os
import re
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from app.bench.children import Child, ChildError, Children, free_port
from app.bench.stats import percentiles_us
from app.errors import HandmapError
from app.transport.codec import DecodeError, decode_joints, encode_joints
from app.transport.keys import Keys
from app.transport.presence import watch_presence
from app.transport.session import COMMAND, Session, SessionConfig, open_session, put

log = logging.getLogger("app.bench.latency")

STARTUP_S = 240.0  # longest wait for a child to come up [s] (a cold start compiles the kernels: minutes under load)
TAIL_S = 3.0  # longest wait for the last messages after the glove has ended [s]
PATHS = ("raw", "pipeline")
TARGET = (
    "pipeline p99 <= 2 x raw relay p99 + mapping p99; no lost commands at 1000 Hz (every command the mapper "
    "publishes reaches the sink; glove samples superseded in its newest-wins mailbox are reported apart)"
)


@dataclass(frozen=True)
class LatencyConfig:
    """What the latency benchmark runs."""

    rates_hz: tuple[float, ...] = (100.0, 500.0, 1000.0)  # glove rates, one pair of runs each
    seconds: float = 30.0  # counted seconds of each run
    warmup_s: float = 0.5  # first seconds of each run, not counted
    motion: str = "pinch_power"  # the glove's synthetic motion
    pad_bytes: int = 40  # the relay's padding: a command carries two stamps where a glove sample has one

    def __post_init__(self) -> None:
        if not self.rates_hz or not all(0 < r <= 10_000 for r in self.rates_hz):
            raise HandmapError(f"rates_hz: expected rates in (0, 10000] Hz, e.g. 100 500 1000, got {self.rates_hz}")
        if not self.seconds > 0 or not self.warmup_s >= 0:
            raise HandmapError(f"seconds must be > 0 and warmup_s >= 0, got {self.seconds}, {self.warmup_s}")


def _endpoint(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


class Sink:
    """Records (arrival time, payload) of every message on some keys; the Zenoh callback only appends."""

    def __init__(self, session: Session, keys: list[str]) -> None:
        self._lock = threading.Lock()
        self._got: dict[str, list[tuple[float, bytes]]] = {k: [] for k in keys}
        self._subscribers = [session.declare_subscriber(k, self._callback(k)) for k in keys]

    def _callback(self, key: str) -> Callable[[Any], None]:
        def on_sample(sample: Any) -> None:
            item = (time.time(), sample.payload.to_bytes())
            with self._lock:
                self._got[key].append(item)

        return on_sample

    def take(self, key: str) -> list[tuple[float, bytes]]:
        """Everything recorded on key since the last take (and forget it)."""
        with self._lock:
            got, self._got[key] = self._got[key], []
        return got

    def clear(self) -> None:
        for key in self._got:
            self.take(key)

    def count(self, key: str) -> int:
        with self._lock:
            return len(self._got[key])

    def last(self, key: str) -> bytes | None:
        """The newest payload on key, if any."""
        with self._lock:
            got = self._got[key]
            return got[-1][1] if got else None

    def close(self) -> None:
        for s in self._subscribers:
            s.undeclare()


def _joint_records(raw: list[tuple[float, bytes]]) -> list[tuple[float, Any, int]]:
    """(arrival, message, size) for every decodable joint message."""
    out = []
    for t, payload in raw:
        try:
            out.append((t, decode_joints(payload), len(payload)))
        except DecodeError:
            log.warning("latency: an undecodable message on a bench key (%d bytes)", len(payload))
    return out


def _glove_counts(text: str) -> tuple[int, int, int]:
    """(published, last seq, overruns) from a `handmap glove` log."""
    m = re.search(r"stopped after (\d+) messages \(last seq (-?\d+), (\d+) overruns\)", text)
    if not m:
        raise ChildError(f"the glove did not report its count: {text[-400:]}")
    return int(m.group(1)), int(m.group(2)), int(m.group(3))


def wait_ready_to_map(session: Session, keys: Keys, mapper: Child) -> None:
    """Wait until a `handmap mapper` child holds its `mapper/ready` liveliness token (its kernel compiled, its
    bounds at hand: it maps what it gets); raises ChildError when it exits first or after STARTUP_S."""
    ready = threading.Event()
    watcher = watch_presence(session, keys.mapper_ready, lambda present: ready.set() if present else ready.clear())
    try:
        deadline = time.monotonic() + STARTUP_S
        while not ready.wait(0.05):
            if not mapper.alive() or time.monotonic() > deadline:
                raise ChildError(f"the mapper was not ready to map within {STARTUP_S:g} s: {mapper.tail()}")
    finally:
        watcher.undeclare()


def _last_metrics(raw: list[tuple[float, bytes]]) -> dict[str, Any] | None:
    for _, payload in reversed(raw):
        try:
            return dict(json.loads(payload))
        except ValueError:
            continue
    return None


class LatencyBench:
    """The processes and the sink of one benchmark; `run(rate, path)` does one measured run."""

    def __init__(self, config: LatencyConfig, children: Children, session: Session, sink_port: int) -> None:
        self.config, self.children, self.session, self.sink_port = config, children, session, sink_port
        self.keys = {"raw": Keys("handmap_bench/raw"), "pipeline": Keys("handmap_bench/pipeline")}
        self.listen = {path: free_port() for path in PATHS}
        watched = [k for keys in self.keys.values() for k in (keys.glove_joints, keys.robot_command)]
        self.sink = Sink(session, [*watched, self.keys["pipeline"].mapper_metrics])
        self.metrics_before: dict[str, Any] | None = None

    def start(self) -> None:
        """Start the mapper and the relay and wait until both answer through the sink."""
        sink = ["--connect", _endpoint(self.sink_port)]
        pipe, raw = self.keys["pipeline"], self.keys["raw"]
        self.mapper = self.children.handmap(
            # engaged for good: the glove is silent between runs, longer than the stale disengage's 3 s
            "mapper", "mapper", "--engaged", "--disengage-after", "0", "--listen", _endpoint(self.listen["pipeline"]),
            *sink, "--prefix", pipe.prefix, "--hand", pipe.hand,
        )  # fmt: skip
        self.relay = self.children.start(
            "relay", "app.bench.relay", "--listen", _endpoint(self.listen["raw"]), *sink,
            "--in-key", raw.glove_joints, "--out-key", raw.robot_command, "--pad", str(self.config.pad_bytes),
        )  # fmt: skip
        wait_ready_to_map(self.session, pipe, self.mapper)
        probe = encode_joints(np.zeros(20), stamp=time.time(), seq=0)
        self._wait_for(lambda: self._echoes(raw, probe), self.relay, "the relay's echo")
        self.sink.clear()

    def _echoes(self, keys: Keys, probe: bytes) -> bool:
        put(self.session, keys.glove_joints, probe, COMMAND)
        deadline = time.monotonic() + 0.3
        while time.monotonic() < deadline:
            if self.sink.count(keys.robot_command):
                return True
            time.sleep(0.01)
        return False

    @staticmethod
    def _wait_for(ready: Callable[[], bool], child: Child, what: str) -> None:
        deadline = time.monotonic() + STARTUP_S
        while not ready():
            if not child.alive() or time.monotonic() > deadline:
                raise ChildError(f"no answer from {what} within {STARTUP_S:g} s: {child.tail()}")
            time.sleep(0.05)

    def run(self, rate_hz: float, path: str) -> dict[str, Any]:
        """One glove run at rate_hz through `path` ("raw" or "pipeline"); returns its figures."""
        keys = self.keys[path]
        cfg = self.config
        self.sink.clear()
        if path == "pipeline":
            self.metrics_before = _last_metrics(self._wait_metrics())
        glove = self.children.handmap(
            f"glove-{path}-{rate_hz:g}", "glove", "--connect", f"{_endpoint(self.listen[path])},"
            f"{_endpoint(self.sink_port)}", "--prefix", keys.prefix, "--hand", keys.hand, "--rate", f"{rate_hz:g}",
            "--duration", f"{cfg.warmup_s + cfg.seconds:g}", "--motion", cfg.motion,
        )  # fmt: skip
        glove.wait(cfg.warmup_s + cfg.seconds + STARTUP_S)
        published, last, overruns = _glove_counts(glove.log())
        glove.stop()
        deadline = time.monotonic() + TAIL_S
        while time.monotonic() < deadline:  # the tail of the stream
            newest = self.sink.last(keys.robot_command)
            if newest is not None and decode_joints(newest).seq >= last:
                break
            time.sleep(0.02)
        time.sleep(0.3)  # the last metrics (batched)
        direct = _joint_records(self.sink.take(keys.glove_joints))
        out = _joint_records(self.sink.take(keys.robot_command))
        metrics_raw = self.sink.take(self.keys["pipeline"].mapper_metrics) if path == "pipeline" else []
        return self._figures(rate_hz, path, published, last, overruns, direct, out, metrics_raw)

    def _wait_metrics(self) -> list[tuple[float, bytes]]:
        """The mapper's status messages of the last half second (it sends them while idle)."""
        time.sleep(0.5)
        return self.sink.take(self.keys["pipeline"].mapper_metrics)

    def _figures(
        self,
        rate_hz: float,
        path: str,
        published: int,
        last: int,
        overruns: int,
        direct: list[tuple[float, Any, int]],
        out: list[tuple[float, Any, int]],
        metrics_raw: list[tuple[float, bytes]],
    ) -> dict[str, Any]:
        cfg = self.config
        first = math.ceil(cfg.warmup_s * rate_hz)  # seqs before this are the warm-up
        counted = max(0, last + 1 - first)
        one_way = [t - m.stamp for t, m, _ in direct if m.seq >= first]
        result: dict[str, Any] = {
            "rate_hz": rate_hz,
            "path": path,
            "load_average_1min": os.getloadavg()[0],  # other work on the machine spoils the tail
            "published": published,
            "counted": counted,
            "achieved_hz": counted / cfg.seconds,
            "glove_overruns": overruns,
            "one_way": percentiles_us(one_way)
            | {"lost": counted - len({m.seq for _, m, _ in direct if m.seq >= first})},
            "bytes": {
                "glove": float(np.mean([n for _, _, n in direct])) if direct else math.nan,
                "out": float(np.mean([n for _, _, n in out])) if out else math.nan,
            },
        }
        mine = [(t, m) for t, m, _ in out if m.seq >= first]
        seqs = [m.seq for _, m in mine]
        lost = counted - len(set(seqs))
        duplicates = len(seqs) - len(set(seqs))
        if path == "raw":
            result["relay"] = percentiles_us([t - m.stamp for t, m in mine]) | {"lost": lost, "duplicates": duplicates}
            return result
        cycle_us: dict[int, float] = {}
        for _, payload in metrics_raw:
            m = json.loads(payload)
            if "seq" in m:
                cycle_us[int(m["seq"])] = float(m["cycle_us"])
        total = [t - m.extra["glove_stamp"] for t, m in mine]
        hop1 = [m.extra["t_received"] - m.extra["glove_stamp"] for _, m in mine]
        inside = [(m.stamp - m.extra["t_received"], m.seq) for _, m in mine]
        mapped = [1e-6 * cycle_us[s] for _, s in inside if s in cycle_us]
        hand_over = [dt - 1e-6 * cycle_us[s] for dt, s in inside if s in cycle_us]
        hop2 = [t - m.stamp for t, m in mine]
        after = _last_metrics(metrics_raw)
        before = self.metrics_before
        counters: dict[str, Any] = {}
        commands: dict[str, Any] = {}
        if after is not None:  # the mapper's own counters over this run (all of it, warm-up included)
            g1, g0 = after["glove"], (before or {}).get("glove", {})
            counters = {k: int(g1[k]) - int(g0.get(k, 0)) for k in ("received", "taken", "dropped", "rejected")}
            failures = int(after["map_failures"]) - int((before or {}).get("map_failures", 0))
            published_commands = counters["taken"] - failures
            commands = {"published": published_commands, "received": len(out), "lost": published_commands - len(out)}
        result["pipeline"] = percentiles_us(total) | {
            "lost": lost,  # counted glove seqs without a command at the sink
            "duplicates": duplicates,
            "mapper": counters,  # received / taken / dropped (superseded: newest wins) / rejected glove samples
            "commands": commands,  # every command the mapper published, and how many reached the sink
        }
        result["stages"] = {
            "glove_to_mapper": percentiles_us(hop1),
            "hand_over": percentiles_us(hand_over),
            "map": percentiles_us(mapped),
            "mapper_to_sink": percentiles_us(hop2),
        }
        return result


def _summary(rate_hz: float, raw: dict[str, Any], pipe: dict[str, Any]) -> dict[str, Any]:
    relay_p99, pipe_p99 = raw["relay"]["p99_us"], pipe["pipeline"]["p99_us"]
    map_p99 = pipe["stages"]["map"]["p99_us"]
    budget = 2.0 * relay_p99 + map_p99
    lost = pipe["pipeline"]["lost"]
    commands_lost = pipe["pipeline"]["commands"].get("lost", -1)
    ok = bool(pipe_p99 <= budget) and (rate_hz < 1000 or commands_lost == 0)
    return {
        "rate_hz": rate_hz,
        "one_way_p99_us": raw["one_way"]["p99_us"],
        "relay_p99_us": relay_p99,
        "pipeline_p99_us": pipe_p99,
        "map_p99_us": map_p99,
        "overhead_p99_us": pipe_p99 - relay_p99,
        "budget_p99_us": budget,
        "lost_samples": lost,
        "superseded": pipe["pipeline"]["mapper"].get("dropped", -1),
        "commands_lost": commands_lost,
        "met": ok,
    }


def latency_benchmark(config: LatencyConfig | None = None, log_dir: Path | None = None) -> dict[str, Any]:
    """Run the benchmark (about 2 x (seconds + warm-up + ~2 s) per rate); returns JSON-ready figures.

    log_dir: where the children's logs go (default: a temporary folder, removed afterwards).
    Raises ChildError (naming the log) when a child does not come up or end.
    """
    config = config or LatencyConfig()
    with tempfile.TemporaryDirectory(prefix="handmap-latency-") as tmp:
        folder = Path(log_dir or tmp)
        sink_port = free_port()
        session = open_session(SessionConfig(listen=(_endpoint(sink_port),)))
        try:
            with Children(folder) as children:
                bench = LatencyBench(config, children, session, sink_port)
                try:
                    bench.start()
                    runs = []
                    for rate in config.rates_hz:
                        for path in PATHS:
                            log.info("latency: %s at %g Hz for %g s", path, rate, config.seconds)
                            runs.append(bench.run(rate, path))
                finally:
                    bench.sink.close()
        finally:
            session.close()
    summary = [_summary(r["rate_hz"], r, p) for r, p in zip(runs[0::2], runs[1::2], strict=True)]
    return json_ready(
        {
            "config": asdict(config),
            "target": TARGET,
            "runs": runs,
            "summary": summary,
            "met": all(s["met"] for s in summary),
        }
    )


def json_ready(obj: Any) -> Any:
    """obj with every NaN or infinity replaced by None (strict JSON has neither)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_ready(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_ready(v) for v in obj]
    return obj


def _us(x: float | None) -> str:
    return "      -" if x is None or not math.isfinite(x) else f"{x:7.0f}"


def format_latency(result: dict[str, Any]) -> str:
    """The benchmark's table: per rate, one-way / relay / pipeline, the stages, and the target."""
    cfg = result["config"]
    lines = [
        f"latency over Zenoh on loopback, separate processes, {cfg['seconds']:g} s per run after a "
        f"{cfg['warmup_s']:g} s warm-up; microseconds",
        f"{'rate':>6s} {'path':22s} {'samples':>8s} {'p50':>7s} {'p99':>7s} {'max':>7s} {'lost':>5s} {'load':>5s}",
    ]
    runs = result["runs"]
    for raw, pipe, s in zip(runs[0::2], runs[1::2], result["summary"], strict=True):
        rate = f"{raw['rate_hz']:g} Hz"
        rows = [
            ("raw one-way (1 hop)", raw["one_way"]),
            ("raw relay (2 hops)", raw["relay"]),
            ("pipeline (2 hops+map)", pipe["pipeline"]),
        ]
        for i, (name, st) in enumerate(rows):
            load = (raw if i < 2 else pipe)["load_average_1min"]
            lines.append(
                f"{rate if i == 0 else '':>6s} {name:22s} {st['n']:8d} {_us(st['median_us'])} {_us(st['p99_us'])} "
                f"{_us(st['max_us'])} {st['lost']:5d} {load:5.1f}"
            )
        stages = pipe["stages"]
        lines.append(
            f"{'':6s}   stages p50/p99: glove->mapper {_us(stages['glove_to_mapper']['median_us']).strip()}/"
            f"{_us(stages['glove_to_mapper']['p99_us']).strip()}, hand-over "
            f"{_us(stages['hand_over']['median_us']).strip()}/{_us(stages['hand_over']['p99_us']).strip()}, map "
            f"{_us(stages['map']['median_us']).strip()}/{_us(stages['map']['p99_us']).strip()}, mapper->sink "
            f"{_us(stages['mapper_to_sink']['median_us']).strip()}/{_us(stages['mapper_to_sink']['p99_us']).strip()}"
        )
        mapper = pipe["pipeline"].get("mapper", {})
        lines.append(
            f"{'':6s}   overhead p99 {_us(s['overhead_p99_us']).strip()} us (pipeline - relay); target: pipeline "
            f"p99 {_us(s['pipeline_p99_us']).strip()} <= 2 x {_us(s['relay_p99_us']).strip()} + "
            f"{_us(s['map_p99_us']).strip()} = {_us(s['budget_p99_us']).strip()}: {'met' if s['met'] else 'NOT met'}"
        )
        commands = pipe["pipeline"].get("commands", {})
        lines.append(
            f"{'':6s}   whole run: glove sent {pipe['published']}, mapper received {mapper.get('received', '?')}, "
            f"superseded {mapper.get('dropped', '?')} (newest wins), published {commands.get('published', '?')} "
            f"commands, {commands.get('lost', '?')} of them lost; glove {raw['achieved_hz']:.0f}/"
            f"{pipe['achieved_hz']:.0f} Hz achieved"
        )
        lines.append(
            f"{'':6s}   bytes: glove {_us(pipe['bytes']['glove']).strip()}, command "
            f"{_us(pipe['bytes']['out']).strip()}, relay {_us(raw['bytes']['out']).strip()}"
        )
    lines.append(f"target: {result['target']}: {'met' if result['met'] else 'NOT met'}")
    return "\n".join(lines)
