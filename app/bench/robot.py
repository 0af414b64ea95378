"""Simulation speed of the simulated hand: physics steps per second and real-time factor, with and
without the robot node's velocity limit."""

from __future__ import annotations

import importlib.metadata
import time

import numpy as np

from app.robot.node import ROBOT_MAX_VELOCITY
from app.robot.sim import SimulatedHand

COMMAND_PERIOD = 0.01  # [s] simulated time between new targets (a 100 Hz command stream)


def sim_benchmark(
    seconds: float = 5.0, model: str = "fps_hand", max_velocity: float = ROBOT_MAX_VELOCITY
) -> dict[str, float | int | str]:
    """Step two copies of `model`'s scene as fast as possible for about `seconds` of wall time in all:
    one with the robot node's velocity limit (`max_velocity` [rad/s]), one without, in turn, command by command, so
    that a busy machine slows both alike.

    The hand opens and closes at 1 Hz (each flexion joint between 0 and 70% of its flexion limit,
    abduction over half its range, fingers out of phase), with a new target every COMMAND_PERIOD
    of simulated time. The fingers knock the ball off the table in the first second; after that
    the contacts are the objects' own (ball on the floor, cylinder on the table).
    Returns, for the hand without limits: steps, wall_s, sim_s, steps_per_s, realtime_factor
    (simulated s per wall s), timestep [s], mean and max contacts; for the one with them:
    limited_steps_per_s, limited_fraction (of its steps that held a joint back) and limits_cost (its
    wall time over the other's); and the model and MuJoCo version.
    """
    free, held = SimulatedHand(model), SimulatedHand(model, max_velocity)
    lo, hi = free.limits[:, 0], free.limits[:, 1]
    flexion = np.array([not name.endswith("_abd") for name in free.joint_names])
    mid = np.where(flexion, 0.35 * lo, 0.5 * (lo + hi))
    amp = np.where(flexion, 0.35 * lo, 0.25 * (hi - lo))
    phase = np.repeat(np.linspace(0.0, np.pi, 5), 4)
    per_command = max(1, round(COMMAND_PERIOD / free.timestep))
    steps = 0
    contacts = 0
    max_contacts = 0
    walls = {id(free): 0.0, id(held): 0.0}
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        target = mid + amp * np.sin(2.0 * np.pi * free.time + phase)
        for hand in (free, held) if steps % (2 * per_command) == 0 else (held, free):
            t0 = time.perf_counter()
            hand.set_target(target)
            hand.step(per_command)
            walls[id(hand)] += time.perf_counter() - t0
        steps += per_command
        contacts += int(free.data.ncon)
        max_contacts = max(max_contacts, int(free.data.ncon))
    wall, wall_held = walls[id(free)], walls[id(held)]
    sim_s = steps * free.timestep
    return {
        "model": model,
        "mujoco": importlib.metadata.version("mujoco"),
        "timestep": free.timestep,
        "steps": steps,
        "wall_s": wall,
        "sim_s": sim_s,
        "steps_per_s": steps / wall,
        "realtime_factor": sim_s / wall,
        "mean_contacts": contacts / (steps / per_command),
        "max_contacts": max_contacts,
        "max_velocity": max_velocity,
        "limited_steps_per_s": steps / wall_held,
        "limited_fraction": held.limited_steps / steps,
        "limits_cost": wall_held / wall,
    }


def format_simulation(sim: dict) -> str:
    """One line of sim_benchmark's result."""
    return (
        f"simulation {sim['model']} (MuJoCo {sim['mujoco']}, {1e3 * float(sim['timestep']):g} ms step): "
        f"{float(sim['steps_per_s']):,.0f} steps/s, {float(sim['realtime_factor']):.1f}x real time; "
        f"with the robot's {float(sim['max_velocity']):g} rad/s limit: {float(sim['limits_cost']):.2f}x the "
        f"time per step ({100 * float(sim['limited_fraction']):.0f}% of its steps held a joint back)"
    )
