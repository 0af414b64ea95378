"""End to end: glove, mapper and robot as separate processes of the real command line on loopback.

Every glove sample the mapper receives gives one command with its seq, inside the robot limits, or
is counted as superseded by a newer one; the simulated robot follows and settles on the last
command; the mapper goes stale when the glove ends; its configuration answers queries from another
process. Once with the nodes as peers around the mapper's endpoint, once as clients that reach each
other only through `handmap router`. Nothing here depends on how fast the machine is.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from deadlines import COLD_START_S, deadline_s, wait_until
from node_util import KEYS, SETTLED, Recorder, processes, recording, states
from zenoh_util import endpoint, free_port, session

from app.child import Child
from app.hands.model import HandModel
from app.transport.query import ask
from app.transport.session import Session, SessionConfig

pytestmark = [pytest.mark.process, pytest.mark.slow]

STARTUP_S = COLD_START_S  # for a process to come up (scaled by deadlines.py)


def answers(observer: Session) -> bool:
    """The mapper's configuration queryable answers (the mapper is up and reachable)."""
    try:
        ask(observer, KEYS.mapper_config, timeout=deadline_s(1.0))
        return True
    except Exception:
        return False


def stream_and_check(
    start: Callable[..., Child],
    observer: Session,
    rec: Recorder,
    robot: HandModel,
    session_args: list[str],
    rate_hz: float,
    seconds: float,
) -> None:
    """Run a glove for `seconds`, then check commands, robot state and metrics.

    Every check is a count, an order or a bound that holds however slow the machine is: a starved
    process sends fewer samples, loses some (counted or at the start) and settles later, but never
    breaks these."""
    glove = start("glove", "glove", *session_args, "--rate", f"{rate_hz:g}", "--duration", f"{seconds:g}")
    assert glove.wait(seconds + deadline_s(STARTUP_S)) == 0, glove.log()
    m = re.search(r"stopped after (\d+) messages \(last seq (\d+)", glove.log())
    assert m, glove.log()
    published, last = int(m.group(1)), int(m.group(2))
    assert published == last + 1 and 0 < published <= rate_hz * seconds + 1  # never ahead of its rate

    def last_command_in() -> bool:
        c = rec.joints(KEYS.robot_command, max(0, rec.count(KEYS.robot_command) - 1))
        return bool(c) and c[-1].seq == last

    assert wait_until(last_command_in, timeout=20), "the last glove sample gave no command"
    commands = rec.joints(KEYS.robot_command)
    seqs = [c.seq for c in commands]
    assert seqs == sorted(set(seqs)) and set(seqs) <= set(range(published))  # in order, none twice
    m0 = rec.count(KEYS.mapper_metrics)
    assert wait_until(lambda: any(x["stale"] for x in rec.objects(KEYS.mapper_metrics, m0)), timeout=10)
    final = rec.objects(KEYS.mapper_metrics)[-1]  # the glove is gone: the mapper says stale
    counts = final["glove"]
    # Glove samples go with congestion control DROP (newest wins) and the first ones can leave before
    # the route to the mapper exists: the mapper receives at most what was sent, and no garbage.
    assert counts["received"] <= published and counts["rejected"] == 0, counts
    # Every sample the mapper received gives one command, unless a newer one overtook it in the
    # newest-wins mailbox, or it came while the mapper waited to hear where the robot is (both counted).
    uncommanded = final["not_commanded"] + final["out_of_order"]
    assert len(seqs) + counts["dropped"] + uncommanded == counts["received"], (len(seqs), counts, final)
    theta = np.stack([c.position for c in commands])
    assert np.all(theta >= robot.limits[:, 0]) and np.all(theta <= robot.limits[:, 1])
    for c in commands:
        assert c.extra["glove_stamp"] <= c.extra["t_received"] <= c.stamp

    def settled() -> bool:  # the robot follows: the last command in force, the hand on it
        s = states(rec, max(0, rec.count(KEYS.robot_state) - 1))
        return bool(s) and s[-1].extra["command_seq"] == last and np.abs(s[-1].extra["tracking_error"]).max() < SETTLED

    n_states = rec.count(KEYS.robot_state)
    assert wait_until(settled, timeout=20), (
        f"{rec.count(KEYS.robot_state) - n_states} states in 20 s, last: {states(rec)[-1].extra}, last command {last}"
    )
    final = states(rec)[-1]
    assert np.array_equal(final.extra["target"], commands[-1].position)
    followed = [s.extra["command_seq"] for s in states(rec) if s.extra["command_seq"] >= 0]
    assert followed == sorted(followed) and set(followed) <= set(seqs)  # the commands in force, in order

    cycle = [x for x in rec.objects(KEYS.mapper_metrics) if "seq" in x]
    assert {x["seq"] for x in cycle} <= set(seqs) and cycle and cycle[-1]["seq"] == last


def check_config_queryable(observer: Session) -> None:
    ok, body = ask(observer, KEYS.mapper_config, timeout=deadline_s(5))
    assert ok and json.loads(body)["optimizer"] == "golden"
    ok, body = ask(observer, KEYS.mapper_config, b'{"eps": 0.02}', timeout=deadline_s(5))
    assert ok and json.loads(body)["eps"] == 0.02
    ok, body = ask(observer, KEYS.mapper_config, b'{"lo": 2.0, "hi": 1.0}', timeout=deadline_s(5))
    assert not ok and "lo must be below hi" in json.loads(body)["error"]
    ok, body = ask(observer, KEYS.mapper_config, timeout=deadline_s(5))
    assert ok and json.loads(body)["eps"] == 0.02 and json.loads(body)["lo"] == [0.5] * 20


def test_glove_mapper_robot_as_peer_processes(tmp_path: Path, robot: HandModel) -> None:
    port = free_port()
    at_mapper = ["--connect", endpoint(port)]
    with (
        processes(tmp_path) as start,
        session(SessionConfig(connect=(endpoint(port),))) as observer,
        recording(observer, KEYS.robot_command, KEYS.robot_state, KEYS.mapper_metrics) as rec,
    ):
        mapper = start("mapper", "mapper", "--engaged", "--listen", endpoint(port))
        robot_proc = start("robot", "robot", *at_mapper)
        assert wait_until(lambda: answers(observer) and rec.count(KEYS.robot_state) > 10, timeout=STARTUP_S), (
            mapper.log() + robot_proc.log()
        )
        stream_and_check(start, observer, rec, robot, at_mapper, rate_hz=200, seconds=2)
        check_config_queryable(observer)
        assert mapper.alive() and robot_proc.alive()
        assert mapper.stop() == 0 and robot_proc.stop() == 0  # SIGTERM: a clean exit
    assert "Traceback" not in mapper.log() + robot_proc.log()


def test_nodes_reach_each_other_only_through_the_router(tmp_path: Path, robot: HandModel) -> None:
    port = free_port()
    client = ["--mode", "client", "--connect", endpoint(port)]
    with processes(tmp_path) as start:
        router = start("router", "router", "--listen", endpoint(port))
        assert router.wait_log(r"router: Zenoh mode=router", timeout=deadline_s(STARTUP_S)), router.log()
        with (
            session(SessionConfig(mode="client", connect=(endpoint(port),))) as observer,
            recording(observer, KEYS.robot_command, KEYS.robot_state, KEYS.mapper_metrics) as rec,
        ):
            mapper = start("mapper", "mapper", "--engaged", *client)
            robot_proc = start("robot", "robot", *client)
            assert wait_until(lambda: answers(observer) and rec.count(KEYS.robot_state) > 10, timeout=STARTUP_S), (
                mapper.log() + robot_proc.log() + router.log()
            )
            stream_and_check(start, observer, rec, robot, client, rate_hz=100, seconds=2)
            check_config_queryable(observer)
        log = router.log()
        assert len(re.findall(r"router: client \w+ connected from tcp/127\.0\.0\.1:\d+", log)) >= 4, log
        assert re.search(r"router: client \w+ left", log), log  # the glove, after its duration
        assert router.stop() == 0 and "router: stopped" in router.log()
