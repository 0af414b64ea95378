"""Per-point weights of the Generalized Distance (REFERENCE.md sections 3 and 5): the presets and their checks.

    D_w = sqrt( sum_j w_j ||p_hat_h[j] - p_hat_r[j]||^2 / sum_j w_j )

over the feature points both hands have; w = 1 everywhere is the plain D. A weight vector has one
value per feature point (26: the palm origin, then base, MCP, PIP, DIP and tip of the thumb, index,
middle, ring and little finger); MapperConfig's `weights` also takes 5 values (base..tip, the same
for every finger, the palm origin 1) or the name of a preset:

- `power` (the default): uniform, the whole shape of every finger alike: the plain D.
- `precision`: on every finger the DIP centre 3 and the fingertip 6, the other points 1: the
  fingertips land where the operator's are, at the cost of the base of the fingers.
- `pinch`: the thumb and index fingertips 10, their DIP centres 3, everything else 1: the two
  fingers that meet in a pinch.
- `auto`: one of the three, chosen every cycle from the human posture (app/mapping/grasp.py).

Each finger is optimized on its own, so the weights of a finger's points move that finger's
optimum; how the fingers' weights compare (a finger's sum against another's) changes only the
value of D_w, not the commands.

The dashboard's per-finger slider is a "tip focus" s in [0, 1] per finger: weights 1 - s on the
base, MCP, PIP and DIP points and 1 on the tip (`focus_weights`); 0 is the whole finger, 1 the
fingertip alone. `tip_focus` reads any weights back onto that scale (for a preset: how much more
its tip counts than the rest of the finger).
"""

from __future__ import annotations

import numpy as np

from app.errors import ConfigError
from app.joints import FINGERS, N_POINTS

POINTS = ("base", "MCP", "PIP", "DIP", "tip")  # p1..p5 of a finger
AUTO = "auto"
CUSTOM = "custom"  # how numbers given in place of a name are shown


def _weights(finger: dict[str, tuple[float, ...]]) -> np.ndarray:
    """(26,) from per-finger point weights (5,) by finger name (the others 1), the palm origin 1."""
    w = np.ones(N_POINTS)
    for f, name in enumerate(FINGERS):
        w[1 + 5 * f : 6 + 5 * f] = finger.get(name, (1.0,) * 5)
    return w


PRESETS: dict[str, np.ndarray] = {  # name -> (26,) weights
    "power": _weights({}),
    "precision": _weights({name: (1.0, 1.0, 1.0, 3.0, 6.0) for name in FINGERS}),
    "pinch": _weights({"thumb": (1.0, 1.0, 1.0, 3.0, 10.0), "index": (1.0, 1.0, 1.0, 3.0, 10.0)}),
}
WEIGHT_NAMES = (*PRESETS, AUTO)  # what MapperConfig's weights takes by name
SHAPES = (
    f"a preset ({', '.join(WEIGHT_NAMES)}), {len(POINTS)} numbers ({', '.join(POINTS)} of every finger) "
    f"or {N_POINTS} (the palm origin, then {', '.join(POINTS)} of {', '.join(FINGERS)})"
)


def check_weights(spec: str | tuple[float, ...]) -> None:
    """Refuse weights that are no preset name nor 5 or 26 non-negative numbers, not all zero; raises ConfigError."""
    if isinstance(spec, str):
        if spec not in WEIGHT_NAMES:
            raise ConfigError(f"weights: {spec!r} is not a preset; expected {SHAPES}")
        return
    if len(spec) not in (len(POINTS), N_POINTS):
        raise ConfigError(f"weights: expected {SHAPES}; got {len(spec)} numbers")
    negative = [f"{v:g} at {point_name(i, len(spec))}" for i, v in enumerate(spec) if v < 0]
    if negative:
        raise ConfigError(f"weights: must not be negative; got {', '.join(negative)}")
    if not any(spec):
        raise ConfigError("weights: at least one must be above 0 (all zero weigh nothing); e.g. 'power'")


def point_name(i: int, n: int = N_POINTS) -> str:
    """Point i of n weights (5: of every finger; 26: of the hand), as an error names it."""
    if n == len(POINTS):
        return POINTS[i]
    return "the palm origin" if i == 0 else f"{FINGERS[(i - 1) // 5]} {POINTS[(i - 1) % 5]}"


def point_weights(spec: str | tuple[float, ...]) -> np.ndarray:
    """(26,) weights of a checked spec that is not `auto`: a preset's, or the numbers spread over the hand."""
    if isinstance(spec, str):
        return PRESETS[spec].copy()
    if len(spec) == len(POINTS):
        return np.concatenate([[1.0], np.tile(spec, len(FINGERS))])
    return np.array(spec, dtype=np.float64)


def weights_label(spec: str | tuple[float, ...]) -> str:
    """What a spec is called in metrics and the dashboard: its name, or `custom` for numbers."""
    return spec if isinstance(spec, str) else CUSTOM


def weights_shown(spec: str | tuple[float, ...], active: str | None) -> str:
    """How the dashboard names the weights in force: `auto: pinch` once auto has chosen (active, from the
    newest cycle), else weights_label(spec)."""
    if spec == AUTO:
        return f"{AUTO}: {active}" if active else AUTO
    return weights_label(spec)


def focus_weights(focus: np.ndarray) -> np.ndarray:
    """(26,) weights of the per-finger tip focus (5,) in [0, 1]: 1 - s on base..DIP, 1 on the tip, palm 1."""
    s = np.clip(np.asarray(focus, dtype=np.float64), 0.0, 1.0)
    w = np.ones(N_POINTS)
    for f in range(len(FINGERS)):
        w[1 + 5 * f : 5 + 5 * f] = 1.0 - s[f]
    return w


def tip_focus(weights: np.ndarray) -> np.ndarray:
    """(5,) the tip focus of (26,) weights: 1 - mean(base..DIP) / tip per finger, in [0, 1] (0 for a zero tip)."""
    w = np.asarray(weights, dtype=np.float64)[1:].reshape(len(FINGERS), len(POINTS))
    tip, rest = w[:, 4], w[:, :4].mean(axis=1)
    return np.where(tip > 0, np.clip(1.0 - rest / np.where(tip > 0, tip, 1.0), 0.0, 1.0), 0.0)
