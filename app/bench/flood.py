"""Memory of a node that a foreign peer floods with large messages: does it stay bounded?

A node listens on loopback: `handmap mapper` (target "mapper", flooded on its glove key) or
`handmap demo` (target "demo", flooded on the robot command key its MuJoCo robot reads). `floods`
times in a row, a separate peer process joins, puts `count` messages of `size_bytes` on that key,
and leaves; the node's resident set size (RSS, from /proc) is read `warmup_s` after the node maps
(the demo's dashboard is still growing before that) and a second after each flood. The peer runs
with Zenoh's own defaults (shared memory on, messages up to 1 GiB), as any peer on the network
could: it opens its session with zenoh directly, not through `app/transport` (whose bounds it
would otherwise inherit):

    python -m app.bench.flood --connect tcp/127.0.0.1:7447 --key handmap/right/glove/joints --size 100000 --count 2000

Both reject every one of these messages unread (above the codec's 64 KiB), so what the RSS shows
is what the transport keeps.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from app.bench.children import ChildError, Children, free_port
from app.bench.latency import wait_ready_to_map
from app.errors import HandmapError
from app.transport.keys import Keys
from app.transport.session import SessionConfig, open_session

MB = 1024.0 * 1024.0
TARGETS = ("mapper", "demo")


@dataclass(frozen=True)
class FloodConfig:
    """Which node, how many floods, of how many messages of what size."""

    target: str = "mapper"  # one of TARGETS
    floods: int = 4  # peer sessions, one after the other
    count: int = 2000  # messages per flood
    size_bytes: int = 100_000  # payload of each message [bytes]
    settle_s: float = 1.0  # wait after a flood before the RSS is read [s]
    warmup_s: float = 30.0  # wait after the node maps before the first reading: its start-up settles [s]

    def __post_init__(self) -> None:
        if self.target not in TARGETS:
            raise HandmapError(f"flood: target {self.target!r}; expected one of {', '.join(TARGETS)}")
        if not (1 <= self.floods <= 100 and 1 <= self.count <= 100_000 and 1 <= self.size_bytes <= 2**26):
            raise HandmapError(f"flood: 1..100 floods of 1..100000 messages of 1..64 MiB expected, got {self}")


def flood_benchmark(config: FloodConfig | None = None, log_dir: Path | None = None) -> dict[str, Any]:
    """Run the floods against a fresh node; returns the RSS after each (JSON-ready). Raises ChildError."""
    config = config or FloodConfig()
    keys = Keys("handmap_bench/flood")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    rss_mb: list[float] = []
    with tempfile.TemporaryDirectory(prefix="handmap-flood-") as tmp, Children(Path(log_dir or tmp)) as children:
        own = ("--listen", endpoint, "--prefix", keys.prefix, "--hand", keys.hand)
        if config.target == "mapper":
            node, key = children.handmap("mapper", "mapper", *own), keys.glove_joints
        else:
            node, key = children.handmap("demo", "demo", "--port", str(free_port()), *own), keys.robot_command
        with open_session(SessionConfig(connect=(endpoint,))) as session:
            wait_ready_to_map(session, keys, node)
        time.sleep(config.warmup_s)
        rss_mb.append(node.rss_bytes() / MB)
        t0 = time.monotonic()
        for n in range(config.floods):
            peer = children.start(
                f"peer{n}", "app.bench.flood", "--connect", endpoint, "--key", key,
                "--size", str(config.size_bytes), "--count", str(config.count),
            )  # fmt: skip
            if peer.wait(timeout=120.0) != 0:
                raise ChildError(f"flooding peer {n} failed: {peer.tail()}")
            time.sleep(config.settle_s)
            rss_mb.append(node.rss_bytes() / MB)
        seconds = time.monotonic() - t0
        alive = node.alive()
    return {
        "config": asdict(config),
        "rss_mb": [round(x, 1) for x in rss_mb],
        "growth_mb": round(rss_mb[-1] - rss_mb[0], 1),
        "seconds": round(seconds, 1),
        "alive": alive,
    }


def format_flood(result: dict[str, Any]) -> str:
    """One line: the floods and the node's RSS before and after each."""
    c = result["config"]
    rss = " -> ".join(f"{x:.1f}" for x in result["rss_mb"])
    return (
        f"flood: {c['floods']} peer sessions x {c['count']} messages of {c['size_bytes']} bytes in "
        f"{result['seconds']:.1f} s; {c['target']} RSS {rss} MB ({result['growth_mb']:+.1f} MB), "
        f"{c['target']} alive: {result['alive']}"
    )


def main(argv: Sequence[str] | None = None) -> int:
    """The flooding peer: connect, wait for the subscriber, put the messages, leave."""
    import zenoh  # a foreign peer: Zenoh's defaults, none of handmap's bounds

    p = argparse.ArgumentParser(prog="python -m app.bench.flood", description=__doc__)
    p.add_argument("--connect", required=True, help="endpoint of the node to flood")
    p.add_argument("--key", required=True, help="key expression to put on")
    p.add_argument("--size", type=int, required=True, help="payload of each message [bytes]")
    p.add_argument("--count", type=int, required=True, help="messages to put")
    args = p.parse_args(argv)
    cfg = zenoh.Config()
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("connect/endpoints", f'["{args.connect}"]')
    with zenoh.open(cfg) as session:
        publisher = session.declare_publisher(args.key, congestion_control=zenoh.CongestionControl.BLOCK)
        deadline = time.monotonic() + 30.0
        while not publisher.matching_status.matching:  # type: ignore[attr-defined]  # (see has_subscribers)
            if time.monotonic() > deadline:
                raise SystemExit(f"no subscriber on {args.key} at {args.connect} within 30 s")
            time.sleep(0.01)
        payload = bytes(args.size)
        for _ in range(args.count):
            publisher.put(payload)
        time.sleep(0.5)  # let the last batches leave before the session closes
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
