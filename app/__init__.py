"""handmap: Feature Points Set teleoperation mapping for 20-DOF five-finger robot hands."""

from app import kernel_cache

__version__ = "0.1.0"

kernel_cache.configure()  # before any kernel module is imported (numba reads its cache folder then)
