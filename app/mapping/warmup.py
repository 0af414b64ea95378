"""A Mapper made ready for its first cycle as fast as a first start allows.

A first start pays twice: numba compiles the mapping kernels (app/mapping/kernels.py) and the
normalization bounds are computed (app/mapping/normalization.py); both are cached on disk after.
They do not depend on each other, so when the bounds are not in the cache yet a spawned process
computes them (and stores them there) while this one compiles; the Mapper then reads them from the
cache (or, if that process failed, computes them itself). With both caches warm this takes well
under a second and spawns nothing.
"""

from __future__ import annotations

import logging
import multiprocessing
import time
from collections.abc import Callable

import numpy as np

from app.hands.model import HandModel
from app.hands.profile import RobotProfile
from app.joints import N_JOINTS
from app.mapping import kernels
from app.mapping.mapper import Mapper, MapperConfig
from app.mapping.normalization import bounds_on_disk, normalization
from app.mapping.problem import RobotTarget, profile_target

log = logging.getLogger("app.mapper")


def ready_mapper(
    human: HandModel, robot: HandModel | RobotProfile, config: MapperConfig, on_phase: Callable[[str], None]
) -> Mapper:
    """A Mapper with its kernels compiled and one cycle run (then forgotten). on_phase gets "compiling",
    then "normalization" (the wait for the bounds), the node's PHASES (app/mapping/node.py)."""
    swept: HandModel | RobotTarget = robot if isinstance(robot, HandModel) else profile_target(robot)
    helper = None
    if not bounds_on_disk(human, swept):
        helper = multiprocessing.get_context("spawn").Process(
            target=store_bounds, args=(human, swept), name="handmap-bounds", daemon=True
        )
        helper.start()
    on_phase("compiling")
    t0 = time.perf_counter()
    cached = kernels.compile_kernel(kernels.METHODS[config.optimizer])
    log.info("mapper: the %s kernel %s in %.1f s", config.optimizer,
             "was loaded from numba's cache" if cached else "was compiled (cached for the next start)",
             time.perf_counter() - t0)  # fmt: skip
    on_phase("normalization")
    if helper is not None:
        helper.join()
        if helper.exitcode != 0:
            log.warning("mapper: the bounds process exited with %s; computing the bounds here", helper.exitcode)
    mapper = Mapper(human, robot, config)
    mapper.step(np.zeros(N_JOINTS))
    mapper.reset()
    return mapper


def store_bounds(human: HandModel, robot: HandModel | RobotTarget) -> None:
    """Compute the bounds normalization(human, robot) needs into the disk cache (a spawned process's work)."""
    normalization(human, robot)
