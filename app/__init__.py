"""handmap: Feature Points Set teleoperation mapping for 20-DOF five-finger robot hands."""

__version__ = "0.1.0"
