"""The live plots (uPlot) and the history behind them: one row per dashboard tick over a fixed window.

Plots, x = seconds before now:
- D (optimized k) against D_k1 (fixed mapping k = 1), the title giving the running reduction in
  percent over the window: 100 (1 - mean D / mean D_k1); both plain (every point weighing 1:
  `D_uniform`, `D_k1_uniform` of the metrics), so the curves stay comparable when the weights
  change, by hand or by `auto` (the status line gives the weighted D next to them);
- the k of the joints a chosen finger drives (a D-H hand's abd, mcp, pip, dip; a robot profile's
  joints under their names) with its search bounds (the finger's lowest lo and highest hi, dashed);
- the mapper's cycle time (the longest cycle of each tick) and the glove-to-command latency [ms];
- the glove rate taken by the mapper and the robot state rate [Hz];
- the robot's tracking error, the largest and the RMS over its command joints [deg] (measured
  from `robot/state`, so a real robot shows its own).

The history is a fixed-size ring (memory stays flat); a whole plot's data is resent at the plot
rate (a few Hz), as uPlot replaces its data on every update.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import viser
from viser.uplot import Scale, Series

from app.dashboard.assets import Theme
from app.mapping.problem import RobotTarget

# columns of a history row: these, then k, lo and hi of every robot command joint (n each)
T, D, D_K1, CYCLE_MS, LATENCY_MS, GLOVE_HZ, STATE_HZ, TRACK_MAX, TRACK_RMS = range(9)
K0 = 9


@dataclass
class Row:
    """One tick's values; None: nothing new this tick (the plot holds the previous value)."""

    t: float  # time.time() [s]
    D: float | None = None
    D_k1: float | None = None
    k: np.ndarray | None = None  # (n_command,)
    lo: np.ndarray | None = None  # (n_command,) the bounds the cycle used
    hi: np.ndarray | None = None
    cycle_ms: float | None = None  # the longest mapper cycle since the previous tick
    latency_ms: float | None = None  # the largest glove-to-command latency since the previous tick
    glove_hz: float = 0.0
    state_hz: float = 0.0
    track_max_deg: float | None = None
    track_rms_deg: float | None = None


class PlotHistory:
    """A ring of the last `capacity` rows (one per dashboard tick) of a robot with n_joints command joints."""

    def __init__(self, capacity: int, n_joints: int) -> None:
        self.capacity, self.n_joints = capacity, n_joints
        self.columns = K0 + 3 * n_joints  # ... k, lo, hi
        self._data = np.zeros((capacity, self.columns))
        self._n = 0  # rows written in total
        self._last = np.zeros(self.columns)
        self._last[K0 : K0 + n_joints] = 1.0

    def k_lo_hi(self, rows: np.ndarray, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """From window rows: k (n_rows, len(joints)) of those command joints, their lowest lo and highest hi."""
        n = self.n_joints
        k, lo, hi = (rows[:, K0 + i * n : K0 + (i + 1) * n][:, joints] for i in range(3))
        return k, lo.min(axis=1), hi.max(axis=1)

    def __len__(self) -> int:
        return min(self._n, self.capacity)

    def append(self, row: Row) -> None:
        """Add a row; fields left None repeat the previous row's value."""
        v = self._last.copy()
        v[T], v[GLOVE_HZ], v[STATE_HZ] = row.t, row.glove_hz, row.state_hz
        for col, value in (
            (D, row.D),
            (D_K1, row.D_k1),
            (CYCLE_MS, row.cycle_ms),
            (LATENCY_MS, row.latency_ms),
            (TRACK_MAX, row.track_max_deg),
            (TRACK_RMS, row.track_rms_deg),
        ):
            if value is not None:
                v[col] = value
        n = self.n_joints
        for i, joints in enumerate((row.k, row.lo, row.hi)):
            if joints is not None:
                v[K0 + i * n : K0 + (i + 1) * n] = joints
        self._data[self._n % self.capacity] = v
        self._last = v
        self._n += 1

    def window(self, now: float, seconds: float) -> np.ndarray:
        """(n, columns) rows of the last `seconds`, oldest first, with T made relative to now [s]."""
        n = len(self)
        if self._n <= self.capacity:
            rows = self._data[:n]
        else:
            i = self._n % self.capacity
            rows = np.concatenate([self._data[i:], self._data[:i]])
        rows = rows[rows[:, T] >= now - seconds].copy()
        rows[:, T] -= now
        return rows


MAX_POINTS = 300  # per series and update: more than a plot's width in pixels would only cost bytes
_PEAKS = (CYCLE_MS, LATENCY_MS, TRACK_MAX)  # columns binned by their maximum (a spike must stay visible)


def decimate(rows: np.ndarray, max_points: int = MAX_POINTS) -> np.ndarray:
    """At most max_points rows: consecutive rows binned, each bin shown by its last row, except the
    peak columns (cycle time, latency, tracking error), which show the bin's maximum."""
    n = len(rows)
    step = -(-n // max_points)  # ceil
    if step <= 1:
        return rows
    start = n % step
    head = rows[:start]
    bins = rows[start:].reshape(-1, step, rows.shape[1])
    out = bins[:, -1, :].copy()
    for col in _PEAKS:
        out[:, col] = bins[:, :, col].max(axis=1)
    if len(head):
        first = head[-1].copy()
        for col in _PEAKS:
            first[col] = head[:, col].max()
        out = np.vstack([first, out])
    return out


def reduction_percent(rows: np.ndarray) -> float | None:
    """100 (1 - mean D / mean D_k1) over the rows, None when D_k1 is zero or there are no rows."""
    if len(rows) == 0:
        return None
    mean_k1 = float(np.mean(rows[:, D_K1]))
    if mean_k1 <= 0.0:
        return None
    return 100.0 * (1.0 - float(np.mean(rows[:, D])) / mean_k1)


class Plots:
    """The uPlot widgets, created once in the current GUI container; `update` resends their data."""

    def __init__(self, server: viser.ViserServer, theme: Theme, window_s: float, robot: RobotTarget) -> None:
        """robot: whose joints the k plot shows, per finger (its finger_joints, named by joint_names)."""
        self.window_s = window_s
        self.finger_joints = robot.finger_joints
        self.labels = {  # a joint's name, less its finger's (a D-H hand's index_mcp is "mcp")
            finger: [robot.joint_names[j].removeprefix(f"{finger}_") for j in joints]
            for finger, joints in self.finger_joints.items()
        }
        self._n_k = max(len(j) for j in self.finger_joints.values())  # k series (a finger with fewer: NaN)
        c = theme.plot
        gui = server.gui
        x: Series = {"label": "t [s]"}
        scales: dict[str, Scale] = {"x": {"time": False, "range": (-window_s, 0.0)}}
        empty = (np.array([-window_s, 0.0]), np.zeros(2))

        def plot(title: str, series: list[Series], height: int = 170) -> viser.GuiUplotHandle:
            return gui.add_uplot(
                (empty[0], *[empty[1]] * len(series)),
                (x, *series),
                title=title,
                scales=scales,
                legend={"show": True},
                height=height,
            )

        self.distance = plot(
            "Generalized Distance D vs D(k=1)",
            [{"label": "D", "stroke": c["D"], "width": 2}, {"label": "D (k=1)", "stroke": c["D_k1"], "width": 2}],
        )
        self._finger = "index" if "index" in self.finger_joints else next(iter(self.finger_joints))
        self.k_plot = plot(f"k of the {self._finger} finger", self._k_series(self._finger, c["joints"]))
        self.timing = plot(
            "Mapper cycle and glove-to-command latency [ms]",
            [
                {"label": "cycle (max)", "stroke": c["cycle"], "width": 2},
                {"label": "latency", "stroke": c["latency"], "width": 2},
            ],
        )
        self.rates = plot(
            "Rates [Hz]",
            [
                {"label": "glove", "stroke": c["rate"], "width": 2},
                {"label": "robot state", "stroke": "#7f8c8d", "width": 1},
            ],
            height=140,
        )
        self.tracking = plot(
            "Robot tracking error [deg]",
            [
                {"label": "max", "stroke": c["tracking"], "width": 2},
                {"label": "rms", "stroke": "#bb8fce", "width": 1},
            ],
            height=140,
        )
        self._colours = c["joints"]
        self.last_reduction: float | None = None

    def _k_series(self, finger: str, colours: list[str]) -> list[Series]:
        labels = self.labels[finger] + ["-"] * (self._n_k - len(self.labels[finger]))
        k: list[Series] = [{"label": j, "stroke": colours[i % len(colours)], "width": 2} for i, j in enumerate(labels)]
        return [
            *k,
            {"label": "lo", "stroke": "#555555", "width": 1, "dash": (6, 4)},
            {"label": "hi", "stroke": "#555555", "width": 1, "dash": (6, 4)},
        ]

    def update(self, history: PlotHistory, now: float, finger: str) -> None:
        """Resend every plot's data for the window ending now; finger: whose k to show."""
        rows = history.window(now, self.window_s)
        if len(rows) < 2:
            return
        self.last_reduction = reduction_percent(rows)
        rows = decimate(rows)
        t = rows[:, T]
        title = "Generalized Distance D vs D(k=1)"
        if self.last_reduction is not None:
            title += f": {self.last_reduction:+.1f} % lower over {self.window_s:g} s"
        if self.distance.title != title:
            self.distance.title = title
        self.distance.data = (t, rows[:, D], rows[:, D_K1])
        if finger != self._finger and finger in self.finger_joints:
            self._finger = finger
            self.k_plot.title = f"k of the {finger} finger"
            self.k_plot.series = (self.k_plot.series[0], *self._k_series(finger, self._colours))
        k, lo, hi = history.k_lo_hi(rows, self.finger_joints[self._finger])
        missing = [np.full(len(t), np.nan)] * (self._n_k - k.shape[1])  # uPlot draws nothing for NaN
        self.k_plot.data = (t, *k.T, *missing, lo, hi)
        self.timing.data = (t, rows[:, CYCLE_MS], rows[:, LATENCY_MS])
        self.rates.data = (t, rows[:, GLOVE_HZ], rows[:, STATE_HZ])
        self.tracking.data = (t, rows[:, TRACK_MAX], rows[:, TRACK_RMS])
