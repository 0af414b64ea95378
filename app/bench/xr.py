"""`handmap bench --xr`: the headset path's latency, from the pose in the page to the robot command,
next to a glove's through the same mapper.

In this process: a listening Zenoh session that records (the sink), the headset node
(app/xr/node.py) on it, and a mapper node (engaged, the right hand, fps_hand) on its own session
connected to it; headless Chromium opens the headset page with the emulated Quest 3 of the tests
(tests/xr_headset.py and tests/browser.py, loaded from the checkout: test tooling), whose hands show
the human model's `pinch_power` motion, the pose changed from here every POSE_S. The page stamps
each frame with its wall clock (`t_sent`, Date.now(): this machine's clock, as time.time()); the node
publishes it with the angles, and each command carries the glove message's stamp back, so every
command that arrives at the sink gives
- page -> glove: the glove message's stamp - t_sent (the websocket, JSON, the node's conversion);
- glove -> command: arrival - glove stamp (Zenoh, the mapper's cycle, Zenoh);
- page -> command: the sum.
Then the same mapper gets as long a synthetic glove (GloveNode) at the headset's measured frame rate:
glove -> command, for comparison. A real headset adds its Wi-Fi hop (milliseconds) to page -> glove,
and its own tracking before the page sees a pose.
"""

from __future__ import annotations

import functools
import time
from typing import Any

import numpy as np

from app.bench.dashboard import browser_harness, test_tool
from app.bench.stats import percentiles_us
from app.errors import HandmapError
from app.glove.keypoints import keypoints_of
from app.glove.motions import make_motion
from app.glove.node import GloveConfig, GloveNode
from app.hands.model import load_hand
from app.mapping.node import MapperNode, MapperNodeConfig
from app.transport.codec import decode_joints
from app.transport.keys import Keys
from app.transport.session import SessionConfig, free_tcp_port, open_session
from app.xr.node import XrConfig, XrNode

POSE_S = 0.05  # the emulated hands' pose changes this often [s]
WARMUP_S = 3.0  # after the first command, not counted [s]


def _record(into: list[tuple[float, bytes]], sample: Any) -> None:
    """A Zenoh callback: keep (arrival [s], payload)."""
    into.append((time.time(), sample.payload.to_bytes()))


def _commands(rec: dict[str, list[tuple[float, bytes]]], keys: Keys) -> tuple[np.ndarray, np.ndarray]:
    """(arrival, glove stamp) [s] of every command recorded."""
    got = [(t, decode_joints(p).extra["glove_stamp"]) for t, p in rec[keys.robot_command]]
    return np.array([t for t, _ in got]), np.array([s for _, s in got])


def xr_benchmark(seconds: float = 20.0) -> dict[str, Any]:
    """Run both paths for `seconds` each (after WARMUP_S); their latencies [us] and the headset's frame rate."""
    browser_tools = browser_harness()
    headset = test_tool("xr_headset.py", "handmap bench --xr drives an emulated headset")
    keys, port = Keys(hand="right"), free_tcp_port()
    human, motion = load_hand("human_default"), make_motion("pinch_power")
    rec: dict[str, list[tuple[float, bytes]]] = {keys.robot_command: [], keys.glove_joints: []}
    sink = open_session(SessionConfig(listen=(f"tcp/127.0.0.1:{port}",)))
    subscribers = [sink.declare_subscriber(k, functools.partial(_record, rec[k])) for k in rec]
    peer = SessionConfig(connect=(f"tcp/127.0.0.1:{port}",))
    mapper = MapperNode(MapperNodeConfig(keys=keys, engaged=True), session=peer)
    try:
        mapper.start()
        result: dict[str, Any] = {}
        with XrNode(XrConfig(port=0, calibration_frames=5), sink) as node, browser_tools.headless_browser() as browser:
            page = headset.open_headset(browser, node.url, keypoints_of(human, motion(0.0)))
            start = time.monotonic()
            while not rec[keys.robot_command] and time.monotonic() - start < 120:
                headset.set_hands(page, keypoints_of(human, motion(time.monotonic() - start)))
                time.sleep(POSE_S)
            if not rec[keys.robot_command]:
                raise HandmapError("bench --xr: no command within 120 s of the headset page's first frame")
            counted = time.time() + WARMUP_S
            frames0, t0 = node.status()["right"].frames, time.monotonic()
            while time.time() < counted + seconds:
                headset.set_hands(page, keypoints_of(human, motion(time.monotonic() - start)))
                time.sleep(POSE_S)
            rate_hz = (node.status()["right"].frames - frames0) / (time.monotonic() - t0)
        sent = {}
        for _, payload in rec[keys.glove_joints]:
            message = decode_joints(payload)
            sent[message.stamp] = message.extra["t_sent"]
        arrival, stamp = _commands(rec, keys)
        use = np.flatnonzero((arrival >= counted) & np.isin(stamp, list(sent)))
        t_sent = np.array([sent[s] for s in stamp[use]])
        result["xr"] = {
            "frame_rate_hz": rate_hz,
            "page_to_glove": percentiles_us(stamp[use] - t_sent),
            "glove_to_command": percentiles_us(arrival[use] - stamp[use]),
            "page_to_command": percentiles_us(arrival[use] - t_sent),
        }
        for k in rec:
            rec[k].clear()
        glove = GloveConfig(motion="pinch_power", rate_hz=max(rate_hz, 1.0), keys=keys)
        with GloveNode(glove, peer):
            time.sleep(WARMUP_S + seconds)
        arrival, stamp = _commands(rec, keys)
        use = arrival >= arrival[0] + WARMUP_S if len(arrival) else np.zeros(0, bool)
        result["glove"] = {"rate_hz": glove.rate_hz, "glove_to_command": percentiles_us(arrival[use] - stamp[use])}
        return result
    finally:
        mapper.stop()
        for s in subscribers:
            s.undeclare()
        sink.close()


def format_xr(result: dict[str, Any]) -> str:
    """The figures as a small table [ms]."""
    xr, glove = result["xr"], result["glove"]

    def row(name: str, p: dict[str, float]) -> str:
        return f"  {name:<34} {p['median_us'] / 1e3:8.2f} {p['p99_us'] / 1e3:8.2f} {p['max_us'] / 1e3:8.2f} {p['n']:7d}"

    return "\n".join([
        f"headset path (emulated Quest 3 in headless Chromium, {xr['frame_rate_hz']:.0f} frames/s) next to a glove "
        f"at {glove['rate_hz']:.0f} Hz, through one mapper [ms]:",
        f"  {'':<34} {'median':>8} {'p99':>8} {'max':>8} {'n':>7}",
        row("headset: page -> glove message", xr["page_to_glove"]),
        row("headset: glove message -> command", xr["glove_to_command"]),
        row("headset: page -> command", xr["page_to_command"]),
        row("glove: glove message -> command", glove["glove_to_command"]),
    ])  # fmt: skip
