"""handmap: Feature Points Set teleoperation mapping for 20-DOF five-finger robot hands."""

import os

from app.paths import INSTALLED, cache_dir

if INSTALLED:  # numba caches its compiled kernels beside their sources: not inside an installed package
    os.environ.setdefault("NUMBA_CACHE_DIR", str(cache_dir() / "numba"))
