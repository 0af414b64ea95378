"""The weight presets side by side (`handmap bench --weights`): D and the fingertip distance per preset, against k = 1.

Every row maps the same motion with golden (the default optimizer) and one `weights` setting; the
first row is the fixed mapping k = 1. Columns: the plain D (every point weighing 1, comparable
across rows) and the D each row minimized (weighted), both mean over the frames; the fingertip
distance between the human's and the robot's tips, mean over frames and fingers, in the normalized
space (dimensionless) and in metres (each hand's palm frame: it includes the hands' difference in
size); the same for the thumb and index tips alone (what a pinch needs).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from app.bench.mapping import BenchMotion
from app.hands.kinematics import feature_points
from app.hands.model import HandModel, load_hand
from app.mapping.mapper import Mapper, MapperConfig
from app.mapping.normalization import Normalization

TIPS = np.array([5, 10, 15, 20, 25])  # the fingertips among the 26 feature points
VARIANTS: tuple[tuple[str, MapperConfig], ...] = (
    ("k = 1", MapperConfig(optimizer="fixed")),
    *((name, MapperConfig(weights=name)) for name in ("power", "precision", "pinch", "auto")),
)


def fingertip_distances(
    human: HandModel, robot: HandModel, norm: Normalization, theta_h: np.ndarray, theta_r: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(T, 5) fingertip distances, normalized and [m], of theta_h (T, 20) (clipped to the human range
    of motion, as the mapper does) and the D-H robot's theta_r (T, 20) [rad]."""
    lim = human.limits
    p_h = feature_points(human, np.clip(theta_h, lim[:, 0], lim[:, 1]))[:, TIPS]
    p_r = feature_points(robot, theta_r)[:, TIPS]
    s_h, o_h, s_r, o_r = (a[TIPS] for a in (norm.scale_h, norm.offset_h, norm.scale_r, norm.offset_r))
    normalized = np.linalg.norm((p_h * s_h + o_h) - (p_r * s_r + o_r), axis=-1)
    return normalized, np.linalg.norm(p_h - p_r, axis=-1)


def weights_benchmark(
    keypoints: Path | None = None,
    trajectory: Path | None = None,
    human: str = "human_default",
    robot: str = "fps_hand",
) -> dict:
    """Per VARIANTS row: mean D (plain and weighted) and mean fingertip distances, as a JSON-ready dict."""
    h, r = load_hand(human), load_hand(robot)
    motion = BenchMotion.load(h, keypoints, trajectory)
    mapper = Mapper(h, r)
    rows = {}
    for name, config in VARIANTS:
        mapper.set_config(config)
        mapper.reset()
        batch = mapper.map_trajectory(motion.theta)
        normalized, metres = fingertip_distances(h, r, mapper.norm, motion.theta, batch.theta_r)
        chosen = {preset: batch.weights.count(preset) / len(batch.weights) for preset in sorted(set(batch.weights))}
        rows[name] = {
            "mean_D": float(batch.D_uniform.mean()),
            "mean_D_weighted": float(batch.D.mean()),
            "tip_normalized": float(normalized.mean()),
            "tip_mm": 1e3 * float(metres.mean()),
            "thumb_index_tip_normalized": float(normalized[:, :2].mean()),
            "thumb_index_tip_mm": 1e3 * float(metres[:, :2].mean()),
            "weights_share": chosen,
        }
    return {"human": human, "robot": robot, "motion": motion.source, "frames": len(motion.theta), "presets": rows}


def format_weights(result: dict) -> str:
    """The table `handmap bench --weights` prints."""
    lines = [
        f"weights: {result['human']} -> {result['robot']}, golden, {result['frames']} frames of {result['motion']}",
        f"{'weights':10s} {'D':>7s} {'D_w':>7s} {'tip':>7s} {'tip mm':>7s} {'t+i tip':>8s} {'t+i mm':>7s}  auto chose",
    ]
    for name, r in result["presets"].items():
        share = ", ".join(f"{p} {100 * s:.0f}%" for p, s in r["weights_share"].items()) if name == "auto" else ""
        line = (
            f"{name:10s} {r['mean_D']:7.4f} {r['mean_D_weighted']:7.4f} {r['tip_normalized']:7.4f} "
            f"{r['tip_mm']:7.1f} {r['thumb_index_tip_normalized']:8.4f} {r['thumb_index_tip_mm']:7.1f}  {share}"
        )
        lines.append(line.rstrip())
    return "\n".join(lines)
