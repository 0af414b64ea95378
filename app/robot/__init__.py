"""The robot side: the simulated hand in MuJoCo (mujoco is imported here and, to read MJCF hand files, in
app/hands/mjcf_tree.py only: tests/test_layers.py)."""

from app.robot.sim import HandState, SimError, SimulatedHand

__all__ = ["HandState", "SimError", "SimulatedHand"]
