"""Benchmarks of the mapping engine: cycle time, evaluations, batch rate, quality (D, jerks), and the
camera path's conversion of keypoints to angles.

The motion is the project's own by default (`demo_motion`: the demo motions, one period each, and
the range-of-motion sweep), so the benchmark runs on any machine; recorded 21-keypoint motion (.npy,
as MediaPipe gives it) or a trajectory CSV can be given instead (`BenchMotion.load`).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from app.bench.smoothness import jerk_fraction, joint_inputs
from app.bench.stats import percentiles_us
from app.errors import InputError
from app.glove.keypoints import KeypointAdapter, keypoints_of, most_open_frame
from app.glove.motions import make_motion
from app.hands.importer import import_urdf
from app.hands.model import HandModel, load_hand
from app.hands.profile import RobotProfile, load_robot
from app.mapping.mapper import COLLIDE_WEIGHT, Mapper, MapperConfig
from app.trajectory import read_trajectory

DEMO_MOTIONS = ("pinch_power", "open_close", "wave", "rom_sweep")
DEMO_RATE_HZ = 10.0  # frames per second sampled from the demo motions (585 frames in all)
VARIANTS: tuple[tuple[str, MapperConfig], ...] = (
    ("fixed", MapperConfig(optimizer="fixed")),
    ("golden", MapperConfig(optimizer="golden")),
    ("golden_unsmoothed", MapperConfig(optimizer="golden", smoothing_deg=0.0)),
    ("golden_collision", MapperConfig(optimizer="golden", collision_weight=COLLIDE_WEIGHT)),  # the collision term
    ("golden_3_sweeps", MapperConfig(optimizer="golden", sweeps=3)),
    ("levenberg", MapperConfig(optimizer="levenberg")),
    ("refined", MapperConfig(optimizer="refined")),
    ("nelder_mead", MapperConfig(optimizer="nelder_mead")),
    ("exhaustive", MapperConfig(optimizer="exhaustive", smoothing_deg=0.0)),  # each frame's own optimum: the reference
)


@dataclass(frozen=True, eq=False)
class BenchMotion:
    """What a benchmark maps: theta (T, 20) human angles [rad] and a description of where it came from."""

    theta: np.ndarray
    source: str
    keypoints: np.ndarray | None = None  # (T, 21, 3) [m] the recorded keypoints theta came from, if any

    @classmethod
    def load(cls, human: HandModel, keypoints: Path | None = None, trajectory: Path | None = None) -> BenchMotion:
        """Recorded keypoints (.npy), else a trajectory CSV, else the demo motion."""
        if keypoints is not None:
            recorded = read_keypoints(keypoints)
            return cls(recorded_motion(human, recorded), f"{keypoints.name} (recorded keypoints)", recorded)
        if trajectory is not None:
            return cls(read_trajectory(trajectory)[1], f"{trajectory.name} (trajectory)")
        return cls(demo_motion(human), f"demo motions {', '.join(DEMO_MOTIONS)} at {DEMO_RATE_HZ:g} Hz")


def read_keypoints(path: Path) -> np.ndarray:
    """(T, 21, 3) recorded keypoints [m] from a .npy file (InputError if it holds none)."""
    try:
        return np.load(path)
    except (OSError, ValueError) as e:
        raise InputError(f"{path}: cannot read recorded keypoints, a (T, 21, 3) .npy array: {e}") from None


def recorded_motion(human: HandModel, keypoints: Path | np.ndarray) -> np.ndarray:
    """(T, 20) human angles [rad] from recorded (T, 21, 3) keypoints (or their .npy file), calibrated on
    the most open frame (KeypointAdapter)."""
    if not isinstance(keypoints, np.ndarray):
        keypoints = read_keypoints(keypoints)
    return KeypointAdapter(human, keypoints[most_open_frame(human, keypoints)])(keypoints)


def keypoint_path_cost(human: HandModel, motion: BenchMotion, cycles: int) -> dict:
    """The camera path's conversion (KeypointAdapter, as `handmap camera` calls it on every frame): one
    frame per call, `cycles` calls [us], against one call on all frames [us per frame], and the share of
    angles clipped to the range of motion. On the motion's recorded keypoints, calibrated on their most
    open frame, else on the human model's own keypoints of its angles (keypoints_of), uncalibrated."""
    recorded = motion.keypoints is not None
    keypoints = keypoints_of(human, motion.theta) if motion.keypoints is None else motion.keypoints
    calibration = keypoints[most_open_frame(human, keypoints)] if recorded else None
    adapter = KeypointAdapter(human, calibration)
    for frame in keypoints[:20]:  # compile and warm the caches
        adapter(frame)
    times = np.empty(cycles)
    for i in range(cycles):
        frame = keypoints[i % len(keypoints)]
        t0 = time.perf_counter()
        adapter(frame)
        times[i] = time.perf_counter() - t0
    counted = KeypointAdapter(human, calibration)
    t0 = time.perf_counter()
    theta = counted(keypoints)
    batch_s = time.perf_counter() - t0
    source = "recorded keypoints" if recorded else "the human model's keypoints of the motion"
    return {"source": source, "frames": len(keypoints), **percentiles_us(times),
            "batch_us_per_frame": 1e6 * batch_s / len(keypoints),
            "clipped_pct": float(100.0 * counted.clipped.sum() / theta.size)}  # fmt: skip


def demo_motion(human: HandModel) -> np.ndarray:
    """(T, 20) [rad]: one period of each of DEMO_MOTIONS in `human`'s range of motion, at DEMO_RATE_HZ."""
    parts = []
    for name in DEMO_MOTIONS:
        motion = make_motion(name, seed=0, limits=human.limits)
        assert motion.period is not None
        parts.append(motion(np.arange(0.0, motion.period, 1.0 / DEMO_RATE_HZ)))
    return np.concatenate(parts)


def cycle_times(mapper: Mapper, theta: np.ndarray, cycles: int) -> tuple[np.ndarray, list]:
    """Time mapper.step (Python call included) over theta (T, 20), repeated to `cycles` calls."""
    times, results = interleaved_cycle_times({"": mapper}, theta, cycles)[""]
    return times, results


def turns(names: Sequence[str], i: int) -> list[str]:
    """The order of round i when names take turns: rotated by i, so that none is always first or last."""
    return [names[(i + j) % len(names)] for j in range(len(names))]


def interleaved_cycle_times(mappers: dict[str, Mapper], theta: np.ndarray, cycles: int) -> dict[str, tuple]:
    """Time each mapper's step on the same frames, taking turns frame by frame (`turns`), so that
    whatever else the machine runs slows every mapper alike: name -> ((cycles,) step times [s], the
    results of the first len(theta) cycles)."""
    names = list(mappers)
    for mapper in mappers.values():  # compile and warm the caches
        mapper.reset()
        for row in theta[:20]:
            mapper.step(row)
        mapper.reset()
    times = {name: np.empty(cycles) for name in names}
    results: dict[str, list] = {name: [] for name in names}
    for i in range(cycles):
        row = theta[i % len(theta)]
        for name in turns(names, i):
            t0 = time.perf_counter()
            result = mappers[name].step(row)
            times[name][i] = time.perf_counter() - t0
            if i < len(theta):
                results[name].append(result)
    return {name: (times[name], results[name]) for name in names}


def interleaved_batches(mappers: dict[str, Mapper], theta: np.ndarray, pieces: int = 20) -> dict[str, tuple]:
    """Each mapper's map_trajectory over theta (T, 20) in `pieces` consecutive pieces, the mappers taking
    turns piece by piece (`turns`): name -> (frames/s over its pieces, D (T,), D_k1 (T,)). A piece
    warm-starts where the mapper's last one ended, so the results are those of one call."""
    names = list(mappers)
    wall = dict.fromkeys(names, 0.0)
    D: dict[str, list] = {name: [] for name in names}
    D_k1: dict[str, list] = {name: [] for name in names}
    for i, piece in enumerate(np.array_split(theta, pieces)):
        for name in turns(names, i):
            batch = mappers[name].map_trajectory(piece)
            wall[name] += batch.elapsed_s
            D[name].append(batch.D)
            D_k1[name].append(batch.D_k1)
    return {name: (len(theta) / wall[name], np.concatenate(D[name]), np.concatenate(D_k1[name])) for name in names}


def mapping_benchmark(
    keypoints: Path | None = None,
    trajectory: Path | None = None,
    human: str = "human_default",
    robot: str = "fps_hand",
    cycles: int = 20000,
) -> dict:
    """All mapping figures as a JSON-ready dict (cycle times per optimizer, evaluations, batch rate, quality:
    mean D and the percentage of frames that jerk, app/bench/smoothness.py).

    The real-time optimizers are timed interleaved (interleaved_cycle_times), so their ratios hold on a
    busy machine; `exhaustive`, a reference far slower than a control cycle, maps each frame once on its own.
    """
    h, r = load_hand(human), load_hand(robot)
    t0 = time.perf_counter()
    mapper = Mapper(h, r)
    setup_s = time.perf_counter() - t0
    motion = BenchMotion.load(h, keypoints, trajectory)
    theta = motion.theta
    out: dict = {"human": human, "robot": robot, "motion": motion.source, "frames": len(theta),
                 "mapper_setup_s": setup_s, "timing": "interleaved", "optimizers": {}}  # fmt: skip
    mappers = {name: Mapper(h, r, config) for name, config in VARIANTS if name != "exhaustive"}
    timed = interleaved_cycle_times(mappers, theta, max(cycles, len(theta)))
    mapper.set_config(dict(VARIANTS)["exhaustive"])
    timed["exhaustive"] = cycle_times(mapper, theta, len(theta))
    inputs = joint_inputs(mapper, theta)
    for name, _ in VARIANTS:
        times, results = timed[name]
        D = np.array([res.D for res in results])
        D_k1 = np.array([res.D_k1 for res in results])
        evals = np.array([res.evaluations for res in results])
        out["optimizers"][name] = {
            "cycles": len(times),
            "mean_D": float(D.mean()),
            "mean_D_k1": float(D_k1.mean()),
            "evaluations_per_cycle": float(evals.mean()),
            "evaluations_p99": float(np.percentile(evals, 99)),
            "jerk_pct": 100.0 * jerk_fraction(inputs, np.array([res.theta_r for res in results])),
            **percentiles_us(times),
        }
        if name == "golden":
            out["golden_evaluations_per_joint"] = float(evals.mean() / 20)
            out["golden_iterations_per_joint"] = float(np.mean([res.iterations for res in results]) / 20)
    fixed = out["optimizers"]["fixed"]["mean_D"]
    best = out["optimizers"]["exhaustive"]["mean_D"]
    golden = out["optimizers"]["golden"]
    for stats in out["optimizers"].values():
        stats["reduction_vs_fixed_pct"] = 100.0 * (1.0 - stats["mean_D"] / fixed)
        stats["above_exhaustive_pct"] = 100.0 * (stats["mean_D"] / best - 1.0)
        stats["median_vs_golden"] = stats["median_us"] / golden["median_us"]
        stats["p99_vs_golden"] = stats["p99_us"] / golden["p99_us"]
    mapper.set_config(MapperConfig())
    tiled = np.tile(theta, (int(np.ceil(50000 / len(theta))), 1))
    mapper.map_trajectory(tiled[:100])
    batch = mapper.map_trajectory(tiled)
    out["batch_golden_frames_per_s"] = len(tiled) / batch.elapsed_s
    out["human_angles_clipped_per_frame"] = batch.clipped / len(tiled)
    out["keypoint_adapter"] = keypoint_path_cost(h, motion, cycles)
    return out


def format_mapping(result: dict) -> str:
    """Human-readable table of mapping_benchmark's result."""
    lines = [
        f"mapping {result['human']} -> {result['robot']} on {result['frames']} frames of {result['motion']} "
        f"(mapper setup {result['mapper_setup_s']:.2f} s; real-time optimizers timed interleaved, frame by frame)",
        f"{'optimizer':17s} {'mean D':>8s} {'vs fixed':>9s} {'vs exh.':>8s} {'jerk':>6s} {'evals':>7s} "
        f"{'median':>9s} {'p99':>9s} {'max':>9s} {'median/p99 vs golden':>21s}",
    ]
    for name, s in result["optimizers"].items():
        lines.append(
            f"{name:17s} {s['mean_D']:8.4f} {s['reduction_vs_fixed_pct']:8.1f}% {s['above_exhaustive_pct']:7.2f}% "
            f"{s['jerk_pct']:5.1f}% "
            f"{s['evaluations_per_cycle']:7.0f} {s['median_us']:7.1f}us {s['p99_us']:7.1f}us {s['max_us']:7.0f}us "
            f"{s['median_vs_golden']:10.2f}x {s['p99_vs_golden']:5.2f}x"
        )
    lines.append(
        f"golden: {result['golden_evaluations_per_joint']:.2f} evaluations and "
        f"{result['golden_iterations_per_joint']:.2f} iterations per joint per cycle; "
        f"batch {result['batch_golden_frames_per_s']:,.0f} frames/s; "
        f"{result['human_angles_clipped_per_frame']:.2f} human angles clipped per frame"
    )
    a = result.get("keypoint_adapter")  # absent from the results of older versions
    if a is not None:
        lines.append(
            f"camera path, 21 keypoints -> 20 angles (KeypointAdapter, on {a['source']}): one frame per call "
            f"median {a['median_us']:.1f}us, p99 {a['p99_us']:.1f}us; all {a['frames']} frames in one call "
            f"{a['batch_us_per_frame']:.2f}us/frame; {a['clipped_pct']:.1f}% of the angles clipped to the range "
            "of motion"
        )
    return "\n".join(lines)


def robot_comparison(
    robots: Sequence[str],
    keypoints: Path | None = None,
    trajectory: Path | None = None,
    human: str = "human_default",
    cycles: int = 5000,
) -> dict:
    """golden on each robot next to fps_hand in the same run: cycle median/p99, batch frames/s, D against
    k = 1, and for a robot profile the time `handmap robots import` takes on its URDF (median of 3) [ms].

    The robots take turns, cycle by cycle and batch piece by batch piece (interleaved_cycle_times,
    interleaved_batches), so that a busy machine slows them alike and their ratios hold."""
    h = load_hand(human)
    motion = BenchMotion.load(h, keypoints, trajectory)
    theta = motion.theta
    tiled = np.tile(theta, (int(np.ceil(20000 / len(theta))), 1))
    out: dict = {"human": human, "motion": motion.source, "frames": len(theta), "timing": "interleaved", "robots": {}}
    robots_by_name = {name: load_robot(name) for name in dict.fromkeys(("fps_hand", *robots))}
    mappers = {name: Mapper(h, robot) for name, robot in robots_by_name.items()}
    timed = interleaved_cycle_times(mappers, theta, max(cycles, len(theta)))
    for mapper in mappers.values():
        mapper.map_trajectory(tiled[:100])
    batches = interleaved_batches(mappers, tiled)
    for name, robot in robots_by_name.items():
        frames_per_s, D, D_k1 = batches[name]
        out["robots"][name] = {
            "joints": len(mappers[name].joint_names),
            **percentiles_us(timed[name][0]),
            "batch_frames_per_s": frames_per_s,
            "mean_D": float(D.mean()),
            "mean_D_k1": float(D_k1.mean()),
            "reduction_vs_k1_pct": 100.0 * (1.0 - D.mean() / D_k1.mean()),
            "import_ms": _import_ms(robot.tree.path) if isinstance(robot, RobotProfile) else None,
        }
    return out


def _import_ms(urdf: Path) -> float:
    """Median of 3 wall times of import_urdf on one URDF [ms] (after a first, untimed one)."""
    import_urdf(urdf)
    times = []
    for _ in range(3):
        start = time.perf_counter()
        import_urdf(urdf)
        times.append(time.perf_counter() - start)
    return 1e3 * float(np.median(times))


def format_comparison(result: dict) -> str:
    """Table of robot_comparison's result, each robot's times also as a ratio to fps_hand's."""
    seed = result["robots"]["fps_hand"]
    lines = [
        f"golden on {result['frames']} frames of {result['motion']}, {result['human']} -> each robot "
        "(ratio to fps_hand)",
        f"{'robot':14s} {'joints':>6s} {'median':>16s} {'p99':>16s} {'batch frames/s':>22s} {'D':>7s} {'D_k1':>7s} "
        f"{'reduction':>9s} {'import':>8s}",
    ]
    for name, r in result["robots"].items():
        lines.append(
            f"{name:14s} {r['joints']:6d} {r['median_us']:7.1f}us ({r['median_us'] / seed['median_us']:4.2f}x) "
            f"{r['p99_us']:7.1f}us ({r['p99_us'] / seed['p99_us']:4.2f}x) "
            f"{r['batch_frames_per_s']:12,.0f} ({r['batch_frames_per_s'] / seed['batch_frames_per_s']:4.2f}x) "
            f"{r['mean_D']:7.4f} {r['mean_D_k1']:7.4f} {r['reduction_vs_k1_pct']:8.1f}% "
            + ("       -" if r["import_ms"] is None else f"{r['import_ms']:6.0f}ms")
        )
    return "\n".join(lines)
