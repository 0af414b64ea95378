"""The mapping benchmark's interleaved timing: taking turns frame by frame changes no result.

Each mapper keeps its own warm start, so a mapper timed in turn with others must give exactly what it
gives stepped alone; the timing figures themselves are what `handmap bench` prints.
"""

from __future__ import annotations

import numpy as np

from app.bench.mapping import demo_motion, interleaved_cycle_times
from app.hands.model import load_hand
from app.mapping.mapper import Mapper, MapperConfig

OPTIMIZERS = ("golden", "levenberg", "fixed")


def test_interleaved_mappers_give_what_each_gives_alone() -> None:
    human, robot = load_hand("human_default"), load_hand("fps_hand")
    theta = demo_motion(human)[::7]  # 84 frames of every demo motion
    cycles = len(theta) + 10  # wraps around: the results are of the first len(theta) cycles
    mappers = {name: Mapper(human, robot, MapperConfig(optimizer=name)) for name in OPTIMIZERS}
    timed = interleaved_cycle_times(mappers, theta, cycles)
    assert list(timed) == list(OPTIMIZERS)
    for name in OPTIMIZERS:
        times, results = timed[name]
        assert times.shape == (cycles,) and np.all(times > 0)
        alone = Mapper(human, robot, MapperConfig(optimizer=name))
        expected = [alone.step(row) for row in theta]
        assert len(results) == len(theta)
        for got, want in zip(results, expected, strict=True):
            np.testing.assert_array_equal(got.k, want.k)
            np.testing.assert_array_equal(got.theta_r, want.theta_r)
            assert got.D == want.D
    assert not np.array_equal(timed["golden"][1][-1].k, timed["fixed"][1][-1].k)  # the mappers differ
