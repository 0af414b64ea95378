"""Simulation speed of the simulated hand: physics steps per second and real-time factor."""

from __future__ import annotations

import importlib.metadata
import time

import numpy as np

from app.robot.sim import SimulatedHand

COMMAND_PERIOD = 0.01  # [s] simulated time between new targets (a 100 Hz command stream)


def sim_benchmark(seconds: float = 5.0, model: str = "seed_robot") -> dict[str, float | int | str]:
    """Step `model`'s scene as fast as possible for about `seconds` of wall time.

    The hand opens and closes at 1 Hz (each flexion joint between 0 and 70% of its flexion limit,
    abduction over half its range, fingers out of phase), with a new target every COMMAND_PERIOD
    of simulated time. The fingers knock the ball off the table in the first second; after that
    the contacts are the objects' own (ball on the floor, cylinder on the table).
    Returns steps, wall_s, sim_s, steps_per_s, realtime_factor (simulated s per wall s),
    timestep [s], mean and max contacts, and the model and MuJoCo version.
    """
    hand = SimulatedHand(model)
    lo, hi = hand.limits[:, 0], hand.limits[:, 1]
    flexion = np.array([not name.endswith("_abd") for name in hand.joint_names])
    mid = np.where(flexion, 0.35 * lo, 0.5 * (lo + hi))
    amp = np.where(flexion, 0.35 * lo, 0.25 * (hi - lo))
    phase = np.repeat(np.linspace(0.0, np.pi, 5), 4)
    per_command = max(1, round(COMMAND_PERIOD / hand.timestep))
    steps = 0
    contacts = 0
    max_contacts = 0
    start = time.perf_counter()
    while True:
        hand.set_target(mid + amp * np.sin(2.0 * np.pi * hand.time + phase))
        hand.step(per_command)
        steps += per_command
        contacts += int(hand.data.ncon)
        max_contacts = max(max_contacts, int(hand.data.ncon))
        wall = time.perf_counter() - start
        if wall >= seconds:
            break
    sim_s = steps * hand.timestep
    return {
        "model": model,
        "mujoco": importlib.metadata.version("mujoco"),
        "timestep": hand.timestep,
        "steps": steps,
        "wall_s": wall,
        "sim_s": sim_s,
        "steps_per_s": steps / wall,
        "realtime_factor": sim_s / wall,
        "mean_contacts": contacts / (steps / per_command),
        "max_contacts": max_contacts,
    }
