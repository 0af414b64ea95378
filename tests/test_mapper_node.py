"""The mapper node over real Zenoh sessions on loopback (its own session, connected to the test's).

Every glove sample the loop takes gives exactly one command with its seq, inside the robot limits
and equal to the Mapper's own result; metrics carry D, D_k1, k and the stage timestamps; the
config queryable round-trips and refuses bad settings with the reason, leaving the old ones in
force; with no glove samples the node goes stale and publishes no commands; the velocity limit
bounds every command step, also after a pause.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from conftest import random_postures
from deadlines import deadline_s, wait_until
from node_util import KEYS, Recorder, idle_turns, mapper_setup, prime, quiet
from zenoh_util import endpoint, free_port, session

from app.hands.model import HandModel
from app.mapping.limits import MotionLimits
from app.mapping.mapper import Mapper, MapperConfig
from app.mapping.node import MapperNode
from app.transport.query import ask
from app.transport.session import COMMAND, Session, SessionConfig, put


def wait_command(rec: Recorder, start: int, timeout: float = 10.0) -> None:
    assert wait_until(lambda: rec.count(KEYS.robot_command) > start, timeout=timeout), "no command came"


def test_every_sample_taken_gives_one_command_with_its_seq(human: HandModel, robot: HandModel) -> None:
    postures = random_postures(human, 60, seed=11, margin=0.3)  # some outside the range of motion
    with mapper_setup() as (node, _, glove, rec):
        prime(node, glove, rec, postures[0])
        primed = node.glove.stats().taken
        n0, m0 = rec.count(KEYS.robot_command), rec.count(KEYS.mapper_metrics)
        stamps = {}
        for seq in range(1, len(postures)):  # lockstep: one sample, its command, the next
            stamps[seq] = glove.send(postures[seq], seq)
            wait_command(rec, n0 + seq - 1)

        def cycle_metrics() -> list[dict[str, Any]]:
            return [m for m in rec.objects(KEYS.mapper_metrics, m0) if m.get("seq", 0) >= 1]

        assert wait_until(lambda: len(cycle_metrics()) >= len(postures) - 1)
        commands = rec.joints(KEYS.robot_command, n0)
        metrics = cycle_metrics()
        counters = node.counters()
    assert [c.seq for c in commands] == list(range(1, len(postures)))
    theta = np.stack([c.position for c in commands])
    assert np.all(theta >= robot.limits[:, 0]) and np.all(theta <= robot.limits[:, 1])
    offline = Mapper(human, robot, MapperConfig())
    for _ in range(primed):  # the node mapped the priming sample this often
        offline.step(postures[0])
    expected = np.stack([offline.step(p).theta_r for p in postures[1:]])
    assert np.array_equal(theta, expected)  # the node's command is the Mapper's result, bit for bit
    for c in commands:
        assert c.extra["glove_stamp"] == stamps[c.seq] <= c.extra["t_received"] <= c.stamp
    assert counters["clipped_human"] > 0 and counters["glove"]["rejected"] == 0

    by_seq = {m["seq"]: m for m in metrics}
    assert sorted(by_seq) == list(range(1, len(postures)))
    for c in commands:
        m = by_seq[c.seq]
        assert m["theta_r"] == c.position.tolist() and m["optimizer"] == "golden" and m["stale"] is False
        assert np.isfinite([m["D"], m["D_k1"]]).all() and min(m["D"], m["D_k1"]) >= 0
        k = np.array(m["k"])
        assert k.shape == (20,) and np.all((k >= 0.5) & (k <= 1.5))
        assert m["glove_stamp"] <= m["t_received"] <= m["t_published"] and m["cycle_us"] > 0
        assert m["latency_us"] == pytest.approx(1e6 * (m["t_published"] - m["glove_stamp"]))
        assert m["evaluations"] > 0 and m["glove"]["rejected"] == 0
    assert np.mean([m["D"] <= m["D_k1"] + 1e-9 for m in metrics]) > 0.9  # the optimizer mostly helps


def test_a_burst_gives_one_command_per_sample_taken(human: HandModel, robot: HandModel) -> None:
    postures = random_postures(human, 1000, seed=12)
    with mapper_setup() as (node, _, glove, rec):
        prime(node, glove, rec, postures[0])
        before = node.glove.stats()
        n0 = rec.count(KEYS.robot_command)
        for seq in range(1, len(postures)):
            glove.send(postures[seq], seq)
        assert wait_until(lambda: node.glove.stats().received == before.received + len(postures) - 1, timeout=20)
        assert wait_until(lambda: quiet(node))
        after = node.glove.stats()
        taken = after.taken - before.taken
        assert wait_until(lambda: rec.count(KEYS.robot_command) == n0 + taken, timeout=10)
        assert idle_turns(rec)  # nothing more comes
        seqs = [c.seq for c in rec.joints(KEYS.robot_command, n0)]
    assert len(seqs) == taken and seqs == sorted(set(seqs))  # one each, in order, none twice
    assert set(seqs) <= set(range(1, len(postures))) and seqs[-1] == len(postures) - 1  # the newest wins
    assert after.dropped - before.dropped == len(postures) - 1 - taken


def settings(hub: Session, payload: bytes | None = None) -> tuple[bool, dict[str, Any]]:
    ok, body = ask(hub, KEYS.mapper_config, payload, timeout=deadline_s(5.0))
    return ok, json.loads(body)


@pytest.fixture(scope="module")
def mapper() -> Iterator[tuple[MapperNode, Session]]:
    port = free_port()
    with (
        session(SessionConfig(listen=(endpoint(port),))) as hub,
        MapperNode(session=SessionConfig(connect=(endpoint(port),))) as node,
    ):
        assert wait_until(lambda: _answers(hub), timeout=20), "the config queryable never answered"
        yield node, hub


def _answers(hub: Session) -> bool:
    try:
        settings(hub)
        return True
    except Exception:
        return False


@pytest.mark.parametrize(
    ("change", "reason"),
    [
        (b'{"lo": 1.5, "hi": 0.5}', "lo must be below hi"),
        (b'{"lo": 1.0, "hi": 1.0}', "lo must be below hi"),
        (b'{"eps": 0}', "eps: must be within 0.0001..0.5"),
        (b'{"eps": -0.01}', "eps: must be within 0.0001..0.5"),
        (b'{"eps": 1e-300}', "eps: must be within 0.0001..0.5 (smaller costs more per cycle)"),
        (b'{"optimizer": "newton"}', "optimizer: 'newton' is not one of"),
        (b'{"bogus": 1}', "unknown setting bogus; valid:"),
        (b'{"sweeps": 0}', "sweeps: must be an integer in 1..10"),
        (b'{"eps": 0.01, "sweeps": 100}', "sweeps: must be an integer in 1..10"),
        (b"eps=0.02", "not a JSON object of settings"),
        (b"[0.02]", "not a JSON object of settings"),
        (b'{"eps": NaN}', "not a JSON object of settings"),
        (b'{"weights": [1, 2]}', "weights: expected a preset (power, precision, pinch, auto), 5 numbers"),
        (b'{"weights": "grip"}', "weights: 'grip' is not a preset"),
    ],
    ids=[
        "lo>hi",
        "lo=hi",
        "eps=0",
        "eps<0",
        "eps-costly",
        "optimizer",
        "unknown",
        "sweeps",
        "sweeps-costly",
        "not-json",
        "list",
        "nan",
        "weights",
        "preset",
    ],
)
def test_config_refuses_bad_values_and_keeps_the_old(
    change: bytes, reason: str, mapper: tuple[MapperNode, Session]
) -> None:
    node, hub = mapper
    ok, before = settings(hub)
    assert ok
    ok, answer = settings(hub, change)
    assert not ok and reason in answer["error"], answer
    assert settings(hub) == (True, before) and node.mapper_config.to_dict() == before


def test_config_queryable_round_trips_and_is_used(human: HandModel) -> None:
    with mapper_setup() as (node, hub, glove, rec):
        prime(node, glove, rec, np.zeros(20))
        ok, config = settings(hub)
        assert ok and config == MapperConfig(lo=[0.5] * 20, hi=[1.5] * 20, offsets=[0.0] * 20).to_dict()
        ok, config = settings(hub, b'{"lo": 0.9, "hi": 1.1, "optimizer": "refined", "eps": 0.02}')
        assert ok and (config["lo"], config["hi"]) == ([0.9] * 20, [1.1] * 20)
        assert (config["optimizer"], config["eps"]) == ("refined", 0.02)
        assert settings(hub) == (True, config) and node.mapper_config.to_dict() == config
        m0 = rec.count(KEYS.mapper_metrics)
        glove.send(random_postures(human, 1, seed=3)[0], seq=1)
        assert wait_until(lambda: any(m.get("seq") == 1 for m in rec.objects(KEYS.mapper_metrics, m0)))
        cycle = next(m for m in rec.objects(KEYS.mapper_metrics, m0) if m.get("seq") == 1)
        assert cycle["optimizer"] == "refined" and all(0.9 <= k <= 1.1 for k in cycle["k"])
        assert cycle["config_version"] == 1

        put(hub, KEYS.mapper_config, b'{"eps": 0.03}', COMMAND)  # a plain put applies too
        assert wait_until(lambda: settings(hub)[1]["eps"] == 0.03)
        rejected = node.counters()["config_rejected"]
        put(hub, KEYS.mapper_config, b'{"eps": -1}', COMMAND)  # ... and a bad one is counted, not applied
        assert wait_until(lambda: node.counters()["config_rejected"] == rejected + 1)
        assert settings(hub)[1]["eps"] == 0.03 and node.counters()["config_version"] == 2


def test_weights_put_on_mapper_config_change_the_commands(human: HandModel, robot: HandModel) -> None:
    """The thumb and index commands follow the pinch weights from the next cycle; the other fingers, whose
    weights stay uniform, keep theirs; metrics report the weighted D next to the plain one."""
    posture = random_postures(human, 1, seed=21)[0]
    with mapper_setup() as (node, hub, glove, rec):
        put(hub, KEYS.mapper_config, b'{"warm_start": false}', COMMAND)  # each cycle from k = 1: comparable
        assert wait_until(lambda: not settings(hub)[1]["warm_start"])
        prime(node, glove, rec, posture)
        n0, m0 = rec.count(KEYS.robot_command), rec.count(KEYS.mapper_metrics)
        glove.send(posture, seq=1)
        wait_command(rec, n0)
        put(hub, KEYS.mapper_config, b'{"weights": "pinch"}', COMMAND)
        assert wait_until(lambda: settings(hub)[1]["weights"] == "pinch")
        glove.send(posture, seq=2)
        wait_command(rec, n0 + 1)
        assert wait_until(lambda: any(m.get("seq") == 2 for m in rec.objects(KEYS.mapper_metrics, m0)))
        uniform, pinch = (c.position for c in rec.joints(KEYS.robot_command, n0)[:2])
        cycle = next(m for m in rec.objects(KEYS.mapper_metrics, m0) if m.get("seq") == 2)
    expected = Mapper(human, robot, MapperConfig(warm_start=False, weights="pinch")).step(posture)
    np.testing.assert_allclose(pinch, expected.theta_r, atol=1e-12)
    assert np.abs(pinch[:8] - uniform[:8]).max() > 1e-3  # thumb and index moved
    np.testing.assert_allclose(pinch[8:], uniform[8:], atol=1e-12)
    assert cycle["weights"] == "pinch" and cycle["D"] == pytest.approx(expected.D, abs=1e-12)
    assert cycle["D_uniform"] == pytest.approx(expected.D_uniform, abs=1e-12) and cycle["D"] != cycle["D_uniform"]


def test_stale_input_holds_the_last_command_and_says_so(human: HandModel) -> None:
    postures = random_postures(human, 20, seed=5)
    with mapper_setup(stale_after_s=0.2, status_period_s=0.05) as (node, _, glove, rec):
        prime(node, glove, rec, postures[0])
        for seq in range(1, 20):
            glove.send(postures[seq], seq)
            time.sleep(0.01)
        assert wait_until(lambda: quiet(node) and rec.count(KEYS.robot_command) > 0)
        assert wait_until(lambda: node.stale, timeout=5)
        t_stale = time.time()  # status sent from now on says stale (some sent before may still be in flight)
        assert wait_until(lambda: rec.joints(KEYS.robot_command)[-1].seq == 19)
        n_commands, m0 = rec.count(KEYS.robot_command), rec.count(KEYS.mapper_metrics)

        def fresh_status() -> list[dict[str, Any]]:
            return [m for m in rec.objects(KEYS.mapper_metrics, m0) if "seq" not in m and m["stamp"] > t_stale]

        assert wait_until(lambda: len(fresh_status()) >= 4, timeout=10)  # status keeps coming
        assert rec.count(KEYS.robot_command) == n_commands  # and no command while stale
        assert all(m["stale"] is True for m in fresh_status())
        assert all(m.get("seq", 0) <= 19 for m in rec.objects(KEYS.mapper_metrics, m0))
        glove.send(postures[0], seq=20)  # the glove comes back: commands resume
        wait_command(rec, n_commands)
        assert rec.joints(KEYS.robot_command)[-1].seq == 20
        assert wait_until(lambda: not node.stale)
        assert wait_until(
            lambda: any(m.get("seq") == 20 and m["stale"] is False for m in rec.objects(KEYS.mapper_metrics, m0))
        )


def test_velocity_limit_holds_across_a_pause(human: HandModel) -> None:
    """The issue's case: the glove pauses longer than the stale timeout and resumes in a fist; no command
    steps more than one glove period's worth of the limit (the budget does not grow with the pause)."""
    limits = MotionLimits(max_velocity=2.0, max_step_s=0.01)
    bound = 2.0 * 0.01
    open_hand, fist = np.zeros(20), 0.8 * human.limits[:, 0]  # flexion is negative: towards the lower limits
    fist[0::4] = 0.0  # no abduction
    with mapper_setup(limits=limits, stale_after_s=0.25, disengage_after_s=None) as (node, _, glove, rec):
        prime(node, glove, rec, open_hand)
        n0 = rec.count(KEYS.robot_command)
        seq = 1
        for _ in range(20):
            glove.send(open_hand, seq)
            seq += 1
            time.sleep(0.01)
        assert wait_until(lambda: node.stale, timeout=30)  # the pause: longer than stale_after_s
        time.sleep(1.5)
        while True:  # resume far away, until the commands have arrived there
            glove.send(fist, seq)
            seq += 1
            time.sleep(0.01)
            cycle = node.last_cycle()
            if cycle is not None and np.array_equal(cycle.command, cycle.result.theta_r) and cycle.seq > 21:
                break
            assert seq < 100_000, "the command never reached the fist"
        assert wait_until(lambda: quiet(node))
        assert wait_until(lambda: rec.joints(KEYS.robot_command)[-1].seq == node.last_cycle().seq)  # type: ignore[union-attr]
        commands = rec.joints(KEYS.robot_command, n0 - 1)  # from the last priming command on
        limited = node.counters()["velocity_limited"]
    theta = np.stack([c.position for c in commands])
    steps = np.abs(np.diff(theta, axis=0)).max(axis=1)
    assert steps.max() <= bound * (1 + 1e-9), steps.max()
    assert limited >= 0.9 * np.abs(theta[-1] - theta[0]).max() / bound  # the ramp took that many commands
    assert steps.max() > 0.5 * bound
