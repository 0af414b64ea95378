"""`handmap demo` and `handmap serve` as the README runs them: real child processes of the console script.

The demo serves its page (the test waits up to STARTUP_S; in practice it takes 2-5 s here: the
compiled kernels and normalization bounds come from their caches after the first run; a cold
first start compiles for ~20 s more), keep every message on Zenoh (an outside session sees the
robot state and gets the mapper's configuration), and stop cleanly on SIGTERM.
"""

from __future__ import annotations

import json
import os
import socket
import urllib.request

import pytest
from cli_util import REPO, running, script, stop_with_sigterm, url_in, wait_for_line
from deadlines import ANSWER_S, COLD_START_S, deadline_s, wait_until

from app.glove.node import GloveConfig, GloveNode
from app.hands.profile import ROBOTS_ENV, robot_search_path
from app.stack import open_listening_session
from app.transport.codec import decode_joints
from app.transport.keys import Keys
from app.transport.query import ask
from app.transport.session import SessionConfig, free_tcp_port, open_session

STARTUP_S = deadline_s(COLD_START_S)  # for `handmap demo` to serve its page (cold caches included)


@pytest.mark.process
def test_handmap_demo_serves_the_page_talks_zenoh_and_stops_on_sigterm(tmp_path):
    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen()
    port = taken.getsockname()[1]  # the requested dashboard port is taken: the demo says so and moves on
    zenoh_port = free_tcp_port()
    try:
        demo = [script("handmap"), "demo", "--port", str(port), "--listen", f"tcp/127.0.0.1:{zenoh_port}"]
        with running(demo, tmp_path) as (proc, lines):
            line = wait_for_line(proc, lines, "dashboard at http://", STARTUP_S)
            url = url_in(line)
            assert f":{port}" not in url and f"port {port} is taken" in line
            assert f"tcp/127.0.0.1:{zenoh_port}" in line
            with urllib.request.urlopen(url, timeout=deadline_s(10)) as response:
                assert response.status == 200
                assert b"<html" in response.read(4096).lower()
            # an outside Zenoh peer sees the robot's state and the mapper's configuration
            keys = Keys()
            session = open_session(SessionConfig(connect=(f"tcp/127.0.0.1:{zenoh_port}",)))
            try:
                states: list = []
                sub = session.declare_subscriber(
                    keys.robot_state, lambda s: states.append(decode_joints(s.payload.to_bytes()))
                )
                assert wait_until(lambda: len(states) >= 20, timeout=15), "no robot/state from the demo on Zenoh"
                # the robot follows the commands of the mapper process (up a second or two after the page)
                # (a cold start computes the normalization bounds first: up to a minute on a loaded machine)
                assert wait_until(lambda: states[-1].extra["command_seq"] >= 0, timeout=COLD_START_S), (
                    "the robot got no command from the mapper process"
                )
                ok, body = ask(session, keys.mapper_config, timeout=deadline_s(ANSWER_S))
                assert ok and json.loads(body)["optimizer"] == "golden"
                sub.undeclare()
            finally:
                session.close()
            stop_with_sigterm(proc, lines)
            assert any("handmap demo: stopped" in x for x in lines)
    finally:
        taken.close()


@pytest.mark.process
def test_handmap_demo_runs_a_urdf_robot(tmp_path):
    """`handmap demo --robot allegro_hand`: the robot node, the mapper process and the dashboard all take
    the profile: robot/state names its joints, mapper/config has one k bound per command joint."""
    from tests.test_chain import _profile

    names = _profile("allegro_hand").command_order  # skips, saying so, without the URDF
    zenoh_port = free_tcp_port()
    args = [
        script("handmap"),
        "demo",
        "--robot",
        "allegro_hand",
        "--port",
        str(free_tcp_port()),
        "--listen",
        f"tcp/127.0.0.1:{zenoh_port}",
    ]
    # the child runs in tmp_path: it finds the URDF where this process did (../shared/robots is seen
    # from the current directory)
    env = {
        **os.environ,
        "PYTHONPATH": str(REPO),
        ROBOTS_ENV: os.pathsep.join(str(p.resolve()) for p in robot_search_path()),
    }
    with running(args, tmp_path, env) as (proc, lines):
        url = url_in(wait_for_line(proc, lines, "dashboard at http://", STARTUP_S))
        with urllib.request.urlopen(url, timeout=deadline_s(10)) as response:
            assert response.status == 200
        session = open_session(SessionConfig(connect=(f"tcp/127.0.0.1:{zenoh_port}",)))
        try:
            states: list = []
            sub = session.declare_subscriber(
                Keys().robot_state, lambda s: states.append(json.loads(s.payload.to_bytes()))
            )
            assert wait_until(lambda: len(states) >= 5, timeout=30), "no robot/state from the demo"
            assert states[-1]["name"] == list(names)
            ok, body = ask(session, Keys().mapper_config, timeout=deadline_s(240))  # a cold mapper process
            assert ok and json.loads(body)["lo"] == [0.5] * len(names)
            sub.undeclare()
        finally:
            session.close()
        stop_with_sigterm(proc, lines)
    assert not [line for line in lines if "Traceback" in line], "".join(lines[-30:])


@pytest.mark.process
def test_handmap_serve_maps_an_external_glove(tmp_path):
    zenoh_port = free_tcp_port()
    endpoint = f"tcp/127.0.0.1:{zenoh_port}"
    serve = [script("handmap"), "serve", "--port", str(free_tcp_port()), "--listen", endpoint]
    with running(serve, tmp_path) as (proc, lines):
        url = url_in(wait_for_line(proc, lines, "dashboard at http://", STARTUP_S))
        with urllib.request.urlopen(url, timeout=deadline_s(10)) as response:
            assert response.status == 200
        session = open_session(SessionConfig(connect=(endpoint,)))
        glove = GloveNode(GloveConfig(motion="open_close", rate_hz=50.0), session)
        commands: list = []
        cycles: list[dict] = []  # the mapper's metrics of mapped samples

        def on_metrics(sample) -> None:
            metrics = json.loads(sample.payload.to_bytes())
            if "seq" in metrics:
                cycles.append(metrics)

        subs = [
            session.declare_subscriber(
                Keys().robot_command, lambda s: commands.append(decode_joints(s.payload.to_bytes()))
            ),
            session.declare_subscriber(Keys().mapper_metrics, on_metrics),
        ]
        try:
            glove.start()
            keys = Keys()
            ok, body = ask(session, keys.mapper_engage, timeout=deadline_s(60))  # the mapper process is up ...
            assert ok and json.loads(body)["engaged"] is False  # ... and, serving a real robot, disengaged
            n = len(cycles)
            assert wait_until(lambda: len(cycles) >= n + 10, timeout=30), "the served mapper maps no glove sample"
            assert commands == [] and not any(m["commanded"] for m in cycles[n:])  # mapped, never commanded
            ok, body = ask(session, keys.mapper_engage, b'{"engaged": true}', timeout=deadline_s(10))
            assert ok and json.loads(body)["engaged"] is True
            assert wait_until(lambda: len(commands) >= 20, timeout=COLD_START_S), (  # (bounds computed cold)
                "the served mapper sends no commands for the external glove"
            )
        finally:
            glove.stop()
            for sub in subs:
                sub.undeclare()
            session.close()
        stop_with_sigterm(proc, lines)


def test_a_taken_listen_port_moves_to_a_free_one():
    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen()
    port = taken.getsockname()[1]
    config = SessionConfig(listen=(f"tcp/127.0.0.1:{port}",))
    try:
        with pytest.raises(Exception, match="in use"):
            open_listening_session(config, fallback=False)
        session, used = open_listening_session(config, fallback=True)
        try:
            assert used.listen and used.listen[0] != config.listen[0]  # type: ignore[index]
            assert used.listen[0].startswith("tcp/127.0.0.1:")
        finally:
            session.close()
    finally:
        taken.close()
