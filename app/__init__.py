"""handmap: Feature Points Set teleoperation mapping for 20-DOF five-finger robot hands."""

from app import kernel_cache

kernel_cache.configure()  # before any kernel module is imported (numba reads its cache folder then)
