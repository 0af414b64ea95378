"""The robot side: the simulated hand in MuJoCo (the only package, with the model tests, that imports mujoco)."""

from app.robot.sim import HandState, SimError, SimulatedHand

__all__ = ["HandState", "SimError", "SimulatedHand"]
