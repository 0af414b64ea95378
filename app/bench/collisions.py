"""Self-collision of the mapping's commands on every robot, with the mapper's collision term on and off.

Each robot maps the demo motion and, when its file is there, the filmed hand's keypoints
(FILMED_KEYPOINTS, seen from the current directory, or the --keypoints file); every command is posed
in the robot's MuJoCo model (app/robot/collisions.py) and a frame counts when two fingers' links
interpenetrate by more than PENETRATION_MM (a pinch's distal links excepted). Next to the count: D,
and how far the fingertips moved against the mapping without the collision term [mm].
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from app.bench.mapping import demo_motion, recorded_motion
from app.hands.bodies import profile_bodies
from app.hands.kinematics import feature_points
from app.hands.model import HandModel, load_hand
from app.hands.profile import RobotProfile, load_robot
from app.joints import FINGERS
from app.mapping.mapper import COLLIDE_WEIGHT, Mapper, MapperConfig
from app.robot.collisions import PENETRATION_MM, SelfCollision, collision_fraction

FILMED_KEYPOINTS = Path("..", "shared", "data", "mediapipe_right_hand", "keypoints.npy")  # from the current directory
ROBOTS = ("fps_hand", "shadow_hand", "allegro_hand", "leap_hand")
TIPS = [5 + 5 * f for f in range(len(FINGERS))]  # the fingertips' rows among the 26 feature points


def collision_benchmark(
    keypoints: Path | None = None, robots: Sequence[str] = ROBOTS, human: str = "human_default"
) -> dict:
    """Per motion (demo, filmed) and robot: the self-collision percentage and deepest penetration [mm]
    with the collision term (collision_weight COLLIDE_WEIGHT) and without it (the default), mean D of
    both, and the mean and largest fingertip shift between the two [mm]. A missing filmed motion is
    skipped with the reason."""
    h = load_hand(human)
    filmed = keypoints or FILMED_KEYPOINTS
    motions: dict[str, np.ndarray | str] = {"demo": demo_motion(h)}
    motions["filmed"] = recorded_motion(h, filmed) if filmed.is_file() else f"skipped: no keypoints at {filmed}"
    out: dict = {"human": human, "penetration_mm": PENETRATION_MM, "filmed_keypoints": str(filmed), "motions": {}}
    for motion, theta in motions.items():
        if isinstance(theta, str):
            out["motions"][motion] = theta
            continue
        rows: dict = {"frames": len(theta)}
        out["motions"][motion] = rows
        for name in robots:
            robot, counter = load_robot(name), SelfCollision(name)
            on = Mapper(h, robot, MapperConfig(collision_weight=COLLIDE_WEIGHT)).map_trajectory(theta)
            off = Mapper(h, robot).map_trajectory(theta)
            depth_on, depth_off = counter.depths(on.theta_r), counter.depths(off.theta_r)
            shift = np.linalg.norm(_tips(robot, on.theta_r) - _tips(robot, off.theta_r), axis=-1)
            rows[name] = {
                "collision_pct": 100.0 * collision_fraction(depth_on),
                "collision_pct_off": 100.0 * collision_fraction(depth_off),
                "deepest_mm": 1e3 * float(depth_on.max()),
                "deepest_mm_off": 1e3 * float(depth_off.max()),
                "mean_D": float(on.D.mean()),
                "mean_D_off": float(off.D.mean()),
                "tip_shift_mean_mm": 1e3 * float(np.nanmean(shift)),
                "tip_shift_max_mm": 1e3 * float(np.nanmax(shift)),
            }
    return out


def _tips(robot: HandModel | RobotProfile, theta_r: np.ndarray) -> np.ndarray:
    """(T, 5, 3) the robot's fingertips [m] for commands theta_r (T, n_command) (NaN for absent fingers)."""
    if isinstance(robot, RobotProfile):
        bodies = profile_bodies(robot)
        points = bodies.feature_points(bodies.poses(bodies.rotations(theta_r)))
    else:
        points = feature_points(robot, theta_r)
    return points[:, TIPS]


def format_collisions(result: dict) -> str:
    """Table of collision_benchmark's result."""
    lines = [
        f"self-collision (two fingers' links more than {result['penetration_mm']:g} mm into each other, a pinch's "
        f"distal links excepted), golden with the collision term (collision_weight {COLLIDE_WEIGHT:g}; and without)"
    ]
    for motion, rows in result["motions"].items():
        if isinstance(rows, str):
            lines.append(f"{motion}: {rows}")
            continue
        lines.append(f"{motion} ({rows['frames']} frames)")
        lines.append(f"  {'robot':14s} {'collide':>16s} {'deepest':>18s} {'mean D':>16s} {'tip shift mean/max':>20s}")
        for name, r in rows.items():
            if name == "frames":
                continue
            lines.append(
                f"  {name:14s} {r['collision_pct']:5.1f}% ({r['collision_pct_off']:5.1f}%) "
                f"{r['deepest_mm']:5.1f}mm ({r['deepest_mm_off']:5.1f}mm) "
                f"{r['mean_D']:.4f} ({r['mean_D_off']:.4f}) "
                f"{r['tip_shift_mean_mm']:7.1f} / {r['tip_shift_max_mm']:5.1f}mm"
            )
    return "\n".join(lines)
