"""The mapping benchmark's interleaved timing: taking turns frame by frame (or batch piece by batch
piece) changes no result.

Each mapper keeps its own warm start, so a mapper timed in turn with others must give exactly what it
gives stepped alone; the timing figures themselves are what `handmap bench` prints.
"""

from __future__ import annotations

import numpy as np

from app.bench.mapping import demo_motion, interleaved_batches, interleaved_cycle_times, robot_comparison, turns
from app.hands.model import load_hand
from app.hands.profile import load_profile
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


def test_turns_rotate_so_that_none_is_always_first():
    rounds = [turns(["a", "b", "c"], i) for i in range(4)]
    assert rounds == [["a", "b", "c"], ["b", "c", "a"], ["c", "a", "b"], ["a", "b", "c"]]


def test_robots_mapped_in_turns_piece_by_piece_give_one_batch_each() -> None:
    """interleaved_batches (what `bench --robot` times): each robot's pieces, in turn with the other's,
    give the D of one map_trajectory call over the whole motion."""
    human = load_hand("human_default")
    theta = demo_motion(human)[::5]
    robots = {"fps_hand": load_hand("fps_hand"), "profile": load_profile("fps_hand")}
    batches = interleaved_batches({name: Mapper(human, robot) for name, robot in robots.items()}, theta, pieces=4)
    assert list(batches) == list(robots)
    for name, robot in robots.items():
        frames_per_s, D, D_k1 = batches[name]
        alone = Mapper(human, robot).map_trajectory(theta)
        assert frames_per_s > 0
        np.testing.assert_array_equal(D, alone.D)
        np.testing.assert_array_equal(D_k1, alone.D_k1)


def test_the_robot_comparison_reports_every_robot_timed_in_turns() -> None:
    result = robot_comparison(["fps_hand"], cycles=50)
    assert result["timing"] == "interleaved" and list(result["robots"]) == ["fps_hand"]
    seed = result["robots"]["fps_hand"]
    assert seed["joints"] == 20 and 0 < seed["median_us"] <= seed["p99_us"] and seed["batch_frames_per_s"] > 0
    assert 0 < seed["mean_D"] < seed["mean_D_k1"] and seed["import_ms"] is None
