"""The simulated robot hand: a MuJoCo model driven by joint position targets, stepped as fast as
possible or paced to the wall clock, reporting measured joints and the tracking error.

Joints cross this boundary by canonical name: the MJCF's hinge joints carry the 20 canonical
names and each is driven by one position actuator whose `ctrlrange` is the joint's limits.
A target outside the limits is clipped (and counted); a target holding NaN or infinity is rejected
whole (and counted) and the hand keeps its last good target. Thread-safe: a lock serializes
targets, steps and state reads.
"""

from __future__ import annotations

import logging
import math
import threading
import time as _time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from app.errors import HandmapError, InputError, ModelError
from app.hands.model import MODELS_DIR, available_models
from app.joints import JOINT_NAMES, N_JOINTS, joint_index

log = logging.getLogger(__name__)


class SimError(HandmapError):
    """The simulation cannot do what was asked (e.g. render without a GL backend)."""


@dataclass(frozen=True, eq=False)
class HandState:
    """A snapshot of the simulated hand, joints in canonical order (arrays are read-only).

    time: simulated time [s]; position, velocity: (20,) measured [rad], [rad/s];
    target: (20,) the target in force [rad]; tracking_error: (20,) target - position [rad].
    """

    time: float
    position: np.ndarray
    velocity: np.ndarray
    target: np.ndarray
    tracking_error: np.ndarray


def _resolve(model: str | Path) -> Path:
    """A model name in hand_models/ (-> its scene.xml) or a path to an MJCF file."""
    path = Path(model)
    if path.suffix == ".xml":
        if not path.is_file():
            raise ModelError(f"no MJCF file at {path}")
        return path
    scene = MODELS_DIR / str(model) / "scene.xml"
    if not scene.is_file():
        raise ModelError(
            f"no simulated hand {str(model)!r} (looked for {scene}); give a path to an MJCF file or "
            f"one of: {', '.join(available_models()) or 'none'} (run `handmap models build` if its "
            "scene.xml is missing)"
        )
    return scene


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=np.float64)
    a.flags.writeable = False
    return a


class SimulatedHand:
    """A 20-joint hand in MuJoCo, commanded by joint position targets.

    model: a folder name in hand_models/ (loads its scene.xml) or a path to an MJCF file.
    """

    joint_names: tuple[str, ...] = JOINT_NAMES

    def __init__(self, model: str | Path = "seed_robot") -> None:
        self.path = _resolve(model)
        try:
            self.model = mujoco.MjModel.from_xml_path(str(self.path))
        except ValueError as e:
            raise ModelError(f"{self.path}: MuJoCo cannot load it: {e}") from None
        self.data = mujoco.MjData(self.model)
        m = self.model
        qpos, dof, act = [], [], []
        for name in JOINT_NAMES:
            jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0 or m.jnt_type[jid] != mujoco.mjtJoint.mjJNT_HINGE:
                raise ModelError(
                    f"{self.path}: no hinge joint named {name!r}; a hand needs all of {', '.join(JOINT_NAMES)}"
                )
            drivers = [
                a
                for a in range(m.nu)
                if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and m.actuator_trnid[a, 0] == jid
            ]
            if len(drivers) != 1 or not m.actuator_ctrllimited[drivers[0]]:
                raise ModelError(f"{self.path}: joint {name!r} needs exactly one actuator with a ctrlrange")
            qpos.append(m.jnt_qposadr[jid])
            dof.append(m.jnt_dofadr[jid])
            act.append(drivers[0])
        self._qpos = np.array(qpos)
        self._dof = np.array(dof)
        self._act = np.array(act)
        self.limits: np.ndarray = _readonly(m.actuator_ctrlrange[self._act])
        self.timestep: float = float(m.opt.timestep)
        self.clipped_targets = 0
        self.rejected_targets = 0
        self._lock = threading.Lock()
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}
        mujoco.mj_forward(m, self.data)
        self._target = np.clip(self.data.qpos[self._qpos], self.limits[:, 0], self.limits[:, 1])
        self.data.ctrl[self._act] = self._target

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    def set_target(self, position: np.ndarray | Mapping[str, float]) -> bool:
        """Set joint targets [rad]: a (20,) array in canonical order, or {joint name: rad} for a subset.

        Values outside the limits are clipped (counted in `clipped_targets`); a target with any NaN
        or infinity is rejected whole (counted in `rejected_targets`, returns False) and the last good
        target stays in force. Raises UnknownJoint for a name that is not canonical, InputError for
        an array that is not (20,).
        """
        try:
            if isinstance(position, Mapping):
                indices = np.array([joint_index(name) for name in position], dtype=np.intp)
                values = np.array([float(v) for v in position.values()], dtype=np.float64)
            else:
                indices = np.arange(N_JOINTS)
                values = np.asarray(position, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise InputError(f"target values must be numbers [rad]: {e}") from None
        if values.shape != indices.shape:
            raise InputError(
                f"target must be a ({N_JOINTS},) array in canonical order or a {{joint name: rad}} "
                f"mapping, got shape {values.shape}"
            )
        with self._lock:
            if not np.all(np.isfinite(values)):
                self.rejected_targets += 1
                log.debug("rejected a non-finite target; holding the last good one")
                return False
            lo, hi = self.limits[indices, 0], self.limits[indices, 1]
            clipped = np.clip(values, lo, hi)
            if np.any(clipped != values):
                self.clipped_targets += 1
            self._target[indices] = clipped
            self.data.ctrl[self._act] = self._target
        return True

    def step(self, n: int = 1) -> None:
        """Advance n physics steps of `timestep` seconds, as fast as possible."""
        if n <= 0:
            return
        with self._lock:
            mujoco.mj_step(self.model, self.data, nstep=int(n))

    def _steps_for(self, seconds: float) -> int:
        return max(0, math.ceil(seconds / self.timestep - 1e-9))

    def advance(self, seconds: float) -> None:
        """Step as fast as possible until the simulated time has advanced by `seconds` [s]."""
        self.step(self._steps_for(seconds))

    def run_realtime(self, seconds: float, chunk: float = 0.002) -> None:
        """Advance `seconds` [s] of simulated time paced to the wall clock (at most one step ahead).

        Steps are taken in bursts every `chunk` [s] of wall time; a slow machine falls behind
        rather than skipping physics.
        """
        total = self._steps_for(seconds)
        start = _time.perf_counter()
        done = 0
        while done < total:
            due = min(total, int((_time.perf_counter() - start) / self.timestep) + 1)
            if due > done:
                self.step(due - done)
                done = due
            else:
                _time.sleep(min(chunk, (done + 1) * self.timestep - (_time.perf_counter() - start)))

    def state(self) -> HandState:
        """The current time, joint positions, velocities, target and tracking error."""
        with self._lock:
            position = self.data.qpos[self._qpos].copy()
            return HandState(
                time=float(self.data.time),
                position=_readonly(position),
                velocity=_readonly(self.data.qvel[self._dof]),
                target=_readonly(self._target),
                tracking_error=_readonly(self._target - position),
            )

    def render(self, width: int = 320, height: int = 240, camera: str | int = "closeup") -> np.ndarray:
        """An offscreen RGB image (height, width, 3) uint8 of the current state.

        Needs a GL backend chosen before mujoco is imported (e.g. MUJOCO_GL=egl); camera: a camera
        name in the model (the free camera if the model has no such camera) or an id.
        """
        key = (int(width), int(height))
        try:
            renderer = self._renderers.get(key)
            if renderer is None:
                renderer = mujoco.Renderer(self.model, height=key[1], width=key[0])
                self._renderers[key] = renderer
        except Exception as e:  # GL context creation fails in many backend-specific ways
            raise SimError(
                f"offscreen rendering failed ({type(e).__name__}: {e}); set MUJOCO_GL=egl (or osmesa) "
                "before starting, and keep width/height within the model's offwidth/offheight"
            ) from None
        if isinstance(camera, str):
            cam_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        else:
            cam_id = int(camera)
        with self._lock:
            renderer.update_scene(self.data, camera=cam_id)
            return renderer.render().copy()

    def close(self) -> None:
        """Release the renderers' GL contexts (the simulation itself needs no cleanup)."""
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()

    def __repr__(self) -> str:
        return f"SimulatedHand({str(self.path)!r}, time={self.time:.3f})"
