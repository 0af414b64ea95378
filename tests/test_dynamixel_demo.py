"""The Dynamixel driver in real processes, against 16 emulated servos on a pseudo-terminal
(tests/dynamixel_emulator.py): `handmap robot --driver dynamixel` commanded over Zenoh, and the whole
loop `handmap demo --driver dynamixel --serial-port PTY --robot leap_hand` (demo glove -> mapper
process -> robot node -> servos), watched from the servos' side and on Zenoh."""

from __future__ import annotations

import json
import math
import os
import time

import numpy as np
import pytest
from cli_util import REPO, running, script, stop_with_sigterm, wait_for_line
from deadlines import COLD_START_S, deadline_s, wait_until
from dynamixel_emulator import TORQUE_ENABLE, ServoBus
from node_util import JointSender
from test_dynamixel import TICK, _profile_or_skip

from app.hands.profile import ROBOTS_ENV, load_profile, robot_search_path
from app.robot.dynamixel import MAX_STEP_S
from app.transport.keys import Keys
from app.transport.session import SessionConfig, free_tcp_port, open_session

VMAX = 3.0  # --robot-max-velocity [rad/s]
RUN_S = 20.0  # [s] how long the hand follows the demo glove before the port is pulled
MIN_HZ = 2  # bus cycles a second the loop must reach (7 were seen over 3 minutes at a load of 16 on 2 cores)
WINDOW_S = 0.25  # [s] the velocity limit is checked over windows this long, on the servos' receipt times ...
SLACK_S = 0.03  # ... which may be late by this much on a loaded machine (the emulator is a Python thread) [s]


def _env() -> dict[str, str]:
    """This environment, with the checkout first on PYTHONPATH and the robot search path spelled out."""
    return {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])]),
        ROBOTS_ENV: os.pathsep.join(str(p.resolve()) for p in robot_search_path()),
    }


@pytest.mark.process
def test_handmap_robot_drives_the_servos_from_zenoh_commands_and_goes_limp_on_sigterm(tmp_path):
    _profile_or_skip()
    names = load_profile("leap_hand").command_order
    zenoh_port = free_tcp_port()
    hub = open_session(SessionConfig(listen=(f"tcp/127.0.0.1:{zenoh_port}",)))
    states: list[dict] = []
    sub = hub.declare_subscriber(Keys().robot_state, lambda s: states.append(json.loads(s.payload.to_bytes())))
    sender = JointSender(hub, Keys().robot_command, names)
    try:
        with ServoBus(range(16), tmp_path / "ttyDXL") as servos:
            robot = [
                script("handmap"), "robot", "--robot", "leap_hand", "--driver", "dynamixel",
                "--serial-port", str(servos.path), "--connect", f"tcp/127.0.0.1:{zenoh_port}",
            ]  # fmt: skip
            with running(robot, tmp_path, _env()) as (proc, lines):
                assert wait_until(lambda: len(states) > 5, timeout=60), "".join(lines[-20:])
                assert states[-1]["torque"] == [0] * 16  # torque waits for the first command
                target = np.full(16, 0.3)
                seq = 0

                def arrived() -> bool:
                    nonlocal seq
                    seq += 1
                    sender.send(target, seq)
                    return bool(np.abs(np.array(states[-1]["position"]) - target).max() < 0.01)

                assert wait_until(arrived, timeout=30, step=0.01), states[-1]
                assert sum(states[-1]["torque"]) == 16 and states[-1]["faults_port"] == 0
                assert all(abs(servos.servo(i).get(132, 4) - round(2048 + 0.3 / TICK)) <= 8 for i in range(16))
                stop_with_sigterm(proc, lines)
            assert not [line for line in lines if "Traceback" in line], "".join(lines[-30:])
            assert any("driving (dynamixel on" in line for line in lines)
            assert [servos.servo(i).get(TORQUE_ENABLE, 1) for i in range(16)] == [0] * 16  # on_exit = "limp"
    finally:
        sub.undeclare()
        hub.close()


@pytest.mark.process
@pytest.mark.slow
def test_demo_drives_emulated_leap_hand_servos_within_limits_and_survives_the_port_vanishing(tmp_path):
    _profile_or_skip()
    profile = load_profile("leap_hand")
    limits = np.array([profile.tree.joints[name].limits for name in profile.command_order])
    zenoh_port = free_tcp_port()
    with ServoBus(range(16), tmp_path / "ttyDXL") as servos:
        demo = [
            script("handmap"), "demo", "--robot", "leap_hand", "--driver", "dynamixel",
            "--serial-port", str(servos.path), "--robot-max-velocity", str(VMAX),
            "--port", str(free_tcp_port()), "--listen", f"tcp/127.0.0.1:{zenoh_port}",
        ]  # fmt: skip
        with running(demo, tmp_path, _env()) as (proc, lines):
            wait_for_line(proc, lines, "dashboard at http://", deadline_s(COLD_START_S))
            session = open_session(SessionConfig(connect=(f"tcp/127.0.0.1:{zenoh_port}",)))
            states: list[dict] = []
            sub = session.declare_subscriber(
                Keys().robot_state, lambda s: states.append(json.loads(s.payload.to_bytes()))
            )
            try:
                assert wait_until(lambda: states[-1]["command_seq"] >= 0, timeout=COLD_START_S), (
                    "no command reached the robot"
                )
                assert wait_until(lambda: sum(states[-1]["torque"]) == 16, timeout=20), states[-1]
                assert states[-1]["driver"] == "dynamixel" and states[-1]["name"] == list(profile.command_order)
                time.sleep(RUN_S)
                with servos.lock:
                    goals = list(servos.goals)
                servos.unplug()  # the adapter is pulled out ...
                assert wait_until(lambda: states[-1]["faults_port"] >= 1 and states[-1]["fault_active"], timeout=10)
                time.sleep(1.0)
                servos.plug()  # ... and comes back
                assert wait_until(
                    lambda: not states[-1]["fault_active"] and sum(states[-1]["torque"]) == 16, timeout=20
                )
                seq = states[-1]["command_seq"]
                assert wait_until(lambda: states[-1]["command_seq"] > seq, timeout=10), (
                    "not commanded after the port came back"
                )
                time.sleep(3.0)
                with servos.lock:
                    after = list(servos.goals[len(goals) :])
            finally:
                sub.undeclare()
                session.close()
            stop_with_sigterm(proc, lines)
        assert not [line for line in lines if "Traceback" in line], "".join(lines[-30:])
        assert [servos.servo(i).get(TORQUE_ENABLE, 1) for i in range(16)] == [0] * 16  # on_exit = "limp"
    for run, cycles in ((goals, MIN_HZ * RUN_S), (after, MIN_HZ)):
        assert sum(g.torque for g in run) > 16 * cycles, (
            f"only {sum(g.torque for g in run)} goals written with torque on"
        )
        for i in range(16):
            mine = [g for g in run if g.id == i]
            angle = np.array([g.ticks for g in mine if g.torque]) * TICK - math.pi
            assert np.all(angle >= limits[i, 0] - TICK) and np.all(angle <= limits[i, 1] + TICK), i
            for t, angle in _engaged_runs(mine):  # a torque-off spell (a fault, a restart) ends a run
                assert np.all(np.abs(np.diff(angle)) <= VMAX * MAX_STEP_S + TICK), i  # no write jumps
                later = np.searchsorted(t, t + WINDOW_S)  # each write and the first one WINDOW_S after it
                pairs = later < len(t)
                moved = np.abs(angle[later[pairs]] - angle[pairs])
                bound = VMAX * (t[later[pairs]] - t[pairs] + SLACK_S) + TICK
                assert np.all(moved <= bound), (i, np.max(moved - bound))  # the velocity limit, on the servos' clock


def _engaged_runs(goals: list) -> list[tuple[np.ndarray, np.ndarray]]:
    """(times [s], angles [rad]) of each run of goals written with torque on, in order."""
    runs: list[list] = [[]]
    for g in goals:
        if g.torque:
            runs[-1].append(g)
        elif runs[-1]:
            runs.append([])
    return [(np.array([g.t for g in r]), np.array([g.ticks for g in r]) * TICK - math.pi) for r in runs if r]
