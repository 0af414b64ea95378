"""A grasping task scene: the robot hand on a base the operator moves, a table, one object to pick
up, per-fingertip contact forces and the task's success rule, in MuJoCo.

The scene is the hand's own model, the one `SimulatedHand` loads (a D-H hand's MJCF without its
display scene, hand_models/<name>/<name>.xml; a robot profile's URDF or MJCF), edited before it is
compiled (`SimulatedHand(edit=...)`):

- **The base.** The hand's root body (the palm of a D-H hand, the URDF's root link) gets a free joint
  and is welded to a mocap body, `task_wrist`, which goes where `set_wrist` commands: the operator's
  wrist pose is the pose of the hand's root frame in the world. It travels towards the newest command
  at most BASE_MAX_SPEED and BASE_MAX_TURN (a pose sent from far away, a pause in the stream, a jump of
  the dashboard's gizmo: the base goes there, it is never thrown there). A weld (soft, time constant
  WELD_SOLREF) rather than making the root the mocap body itself, so the hand has a real velocity when
  it moves and friction carries a held object along (a mocap body is kinematic: to MuJoCo its velocity
  is zero). Every hand body has gravity compensation (the arm carries the base, the servos hold the
  fingers), so the weld only transmits contact forces. The default wrist pose is the root's pose in
  the model file (the D-H hands: palm down, 0.2 m above the floor, fingers along +x), raised where
  needed so that the hand, open or closed into a fist, is CLEARANCE_M above the object's top (a URDF
  hand's root is at the origin, inside the table). A reset puts the simulated hand, its base and the
  object back at once (a simulation's reset, not a motion: a task scene runs no real robot).
- **The table.** A box on the floor, top at TABLE_TOP_M = 0.05 m, 0.4 m x 0.4 m, centred under the
  default hand.
- **The object** (`TASKS`): a free body of the task's shape, size, mass and friction, resting on the
  table: `reset(seed)` puts it at OBJECT_SPOT shifted by up to SPOT_JITTER_M in x and y and turned by
  up to YAW_JITTER_RAD about z, drawn from the seed, at rest. It has condim 4 (torsional friction:
  a pinched object does not spin about the contact normal).
- **Contacts and gravity: on.** `SimulatedHand` runs a URDF hand with gravity and contacts off (a
  servo hand that reaches every pose); here gravity is (0, 0, -9.81) m/s^2 and contacts are on. The
  hand's geoms collide with the world (object, table, floor) but not with each other (contype 2,
  conaffinity 1, as a D-H hand's MJCF already has them): the task is grasping, not self-collision.
- **Solver.** The hand's timestep (1 ms for a D-H hand), implicitfast, an elliptic friction cone
  with impratio 10 (MuJoCo's advice against slip in grasps: friction constraints solved 10x stiffer
  than normal ones).

The success rule of a task: the object is at least `lift_m` above its resting height, touches the hand
and touches neither the table nor the floor, continuously for `hold_s` seconds (checked every
TICK_S of simulated time); once met, the episode has succeeded until the next `reset`.

`fingertip_forces()` is, per finger (thumb, index, middle, ring, little), the sum of the normal
forces [N] of the contacts on that finger's distal link (and the bodies below it, a URDF's tip links):
what a fingertip pressure sensor would read, against the object or anything else; 0 for a finger
the robot does not have. Thread-safe: a lock serializes every method.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path

import mujoco
import numpy as np

from app.errors import ConfigError, InputError, ModelError
from app.hands.model import MODELS_DIR, HandModel
from app.hands.profile import load_robot
from app.joints import FINGERS
from app.robot.collisions import finger_bodies
from app.robot.sim import HandState, SimulatedHand, readonly

GRAVITY = (0.0, 0.0, -9.81)  # [m/s^2]
IMPRATIO = 10.0  # friction-to-normal constraint stiffness ratio (elliptic cone): less slip in grasps
WELD_SOLREF = (0.01, 1.0)  # the wrist weld's time constant [s] and damping ratio
TABLE_TOP_M = 0.05  # height of the table's top above the floor [m]
TABLE_HALF_M = (0.2, 0.2)  # the table's half-extents in x and y [m]
TABLE_CENTRE_M = (0.07, 0.0)  # the table's centre in x, y [m]: under the default D-H hand's grasp
OBJECT_SPOT = (0.07, 0.0)  # where an object rests, before the jitter (x, y) [m]: under the default hand
SPOT_JITTER_M = 0.02  # reset shifts the object by up to this in x and in y [m]
YAW_JITTER_RAD = 0.35  # reset turns the object by up to this about z [rad] (20 deg)
CLEARANCE_M = 0.03  # the default wrist pose keeps the hand, open or closed, this far above the object's top [m]
LIFT_POSTURES = 200  # postures drawn across the finger joints' ranges when placing the default wrist pose
BASE_MAX_SPEED = 0.5  # the base moves towards its commanded pose no faster than this [m/s] ...
BASE_MAX_TURN = math.pi  # ... and turns no faster than this [rad/s]
TICK_S = 0.01  # the success rule is checked every TICK_S of simulated time [s]
HAND_CONTYPE, HAND_CONAFFINITY = 2, 1  # hand geoms: collide with the world (1, 1), not with each other
CAMERA = "task_camera"  # the scene's camera: in front of the table, above it, looking at the object's spot
CAMERA_POS_M, CAMERA_TARGET_M = (0.07, -0.42, 0.34), (0.07, 0.0, 0.09)  # where it is and what it looks at [m]
CAMERA_FOVY_DEG = 45.0


@dataclass(frozen=True)
class Task:
    """One grasping task: its object and its success rule."""

    name: str  # the key in TASKS
    shape: str  # the object's MuJoCo geom type: "box", "cylinder" (upright) or "sphere"
    size: tuple[float, ...]  # MuJoCo geom size [m]: box half-extents (3,), cylinder (radius, half-height), sphere (r,)
    mass: float  # the object's mass [kg]
    friction: tuple[float, float, float]  # sliding [-], torsional [m], rolling [m] friction of the object
    lift_m: float = 0.05  # success: the object this far above its resting height [m] ...
    hold_s: float = 2.0  # ... off the table and touching the hand for this long [s]
    rgba: tuple[float, float, float, float] = (0.85, 0.3, 0.2, 1.0)  # the object's colour

    @property
    def text(self) -> str:
        """The task in words, as a dataset's episodes carry it."""
        what = {"pinch": "the small cube"}.get(self.name, f"the {self.name}")
        return f"Pick up {what} and hold it {100 * self.lift_m:.0f} cm above the table for {self.hold_s:g} s."

    @property
    def rest_height(self) -> float:
        """The height of the object's centre above the table top when it rests upright [m]."""
        return self.size[{"box": 2, "cylinder": 1, "sphere": 0}[self.shape]]


TASKS: dict[str, Task] = {
    "cube": Task("cube", "box", (0.025, 0.025, 0.025), 0.1, (1.0, 0.005, 0.0001)),  # 5 cm, 100 g (800 kg/m^3)
    "cylinder": Task("cylinder", "cylinder", (0.025, 0.04), 0.12, (1.0, 0.005, 0.0001), rgba=(0.2, 0.5, 0.8, 1.0)),
    "sphere": Task("sphere", "sphere", (0.03,), 0.08, (1.0, 0.005, 0.0001), rgba=(0.3, 0.7, 0.3, 1.0)),
    "pinch": Task("pinch", "box", (0.01, 0.01, 0.01), 0.01, (1.0, 0.005, 0.0001), rgba=(0.9, 0.8, 0.2, 1.0)),
}  # fmt: skip


def task_named(name: str) -> Task:
    """TASKS[name]; raises ConfigError naming the known tasks."""
    try:
        return TASKS[name]
    except (KeyError, TypeError):
        raise ConfigError(f"no task {name!r}; known tasks: {', '.join(TASKS)}") from None


@dataclass(frozen=True)
class TaskStatus:
    """Where the episode stands. time: simulated time since the reset [s]; lifted: the object's height above
    its resting height [m]; held: how long the success rule's condition has held without a break [s];
    touching_table, touching_hand: the object's contacts now; succeeded: the rule was met since reset."""

    time: float
    lifted: float
    held: float
    touching_table: bool
    touching_hand: bool
    succeeded: bool


class TaskScene:
    """A robot hand on an operator-moved base, a table and one task object in MuJoCo (module docstring).

    robot: a robot hand by name or path, as `SimulatedHand` takes it (a D-H hand loads its hand-only
    MJCF). task: a key of TASKS. seed: the object's first pose (`reset`). max_velocity: the hand's
    joint velocity limit [rad/s] (`SimulatedHand`). joint_names: (n,) the command order.
    """

    def __init__(
        self, robot: str | Path = "fps_hand", task: str = "cube", seed: int = 0, max_velocity: float | None = None
    ) -> None:
        self.task = task_named(task)
        profile = load_robot(robot)
        model = MODELS_DIR / profile.name / f"{profile.name}.xml" if isinstance(profile, HandModel) else robot
        self._root = ""
        self.hand = SimulatedHand(model, max_velocity=max_velocity, edit=self._compose)
        self.model, self.data = self.hand.model, self.hand.data
        self.joint_names = self.hand.joint_names
        self.limits = self.hand.limits
        m = self.model
        finger, distal = finger_bodies(m, profile)
        self._tip_finger = np.where(distal, finger, -1)  # (nbody,) the finger whose distal link a body is, -1: none
        root = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, self._root)
        self._object_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "task_object")
        self._object_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "task_object")
        self._world_geoms = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in ("task_table", "task_floor")}
        self._hand_body = m.body_rootid == root  # (nbody,) the hand's bodies: the root and its subtree
        palm_link = "palm" if isinstance(profile, HandModel) else profile.palm_link
        self._R_link_palm = np.eye(3) if isinstance(profile, HandModel) else profile.R_link_palm  # (3, 3)
        self._palm_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, palm_link)
        if self._palm_body < 0:
            raise ModelError(f"{self.hand.path}: no body {palm_link!r} (the palm link) in the task scene's model")
        self._root_qpos = m.jnt_qposadr[m.body_jntadr[root]]
        mujoco.mj_kinematics(m, self.data)  # the root's pose in the palm frame: fixed (no joint between them)
        R_root, R_palm = (self.data.xmat[b].reshape(3, 3) for b in (root, self._palm_body))
        R_world_palm = R_palm @ self._R_link_palm
        self._R_palm_root = R_world_palm.T @ R_root  # (3, 3)
        self._p_palm_root = R_world_palm.T @ (self.data.xpos[root] - self.data.xpos[self._palm_body])  # (3,) [m]
        joint = m.body_jntadr[self._object_body]
        self._object_qpos, self._object_dof = m.jnt_qposadr[joint], m.jnt_dofadr[joint]
        wrist = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "task_wrist")
        self._mocap = m.body_mocapid[wrist]
        self._lock = threading.Lock()
        self._force = np.zeros(6)
        lift = self._lift_clear()
        m.body_pos[wrist, 2] += lift  # the default wrist pose, and the hand's initial pose on it
        m.qpos0[self._root_qpos + 2] += lift
        self.default_wrist = (readonly(m.body_pos[wrist]), readonly(m.body_quat[wrist]))
        self._goal = (self.default_wrist[0].copy(), self.default_wrist[1].copy())  # the commanded base pose
        self._turn = np.empty(3)
        self.reset(seed)

    def _lift_clear(self) -> float:
        """How far [m] to raise the hand from its pose in the file so that its lowest collision geom is
        CLEARANCE_M above the object's top in any posture of its fingers (0 when it is already): the open
        hand (the file's pose), every finger joint at its lower and at its upper limit (a fist, whichever
        way the hand flexes) and LIFT_POSTURES postures drawn across the joints' ranges (seeded). So a hand
        that closes before the operator brings it down does not touch the object."""
        m, d = self.model, self.data
        solid = np.flatnonzero(self._hand_body[m.geom_bodyid] & ((m.geom_contype != 0) | (m.geom_conaffinity != 0)))
        if not len(solid):
            return 0.0
        kinds = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
        fingers = [j for j in range(m.njnt) if self._hand_body[m.jnt_bodyid[j]] and m.jnt_limited[j]
                   and m.jnt_type[j] in kinds]  # fmt: skip
        lo, hi = m.jnt_range[fingers].T
        drawn = np.random.default_rng(0).uniform(lo, hi, (LIFT_POSTURES, len(fingers)))
        centre, half = m.geom_aabb[solid, :3], m.geom_aabb[solid, 3:]
        address = m.jnt_qposadr[fingers]
        lowest = math.inf
        for posture in (m.qpos0[address], lo, hi, *drawn):
            d.qpos[:] = m.qpos0
            d.qpos[address] = posture
            mujoco.mj_kinematics(m, d)
            up = d.geom_xmat[solid].reshape(-1, 3, 3)[:, 2]  # (g, 3) the world's z in each geom's frame
            bottom = d.geom_xpos[solid, 2] + np.einsum("gk,gk->g", up, centre) - np.einsum("gk,gk->g", np.abs(up), half)
            lowest = min(lowest, float(bottom.min()))
        d.qpos[:] = m.qpos0
        mujoco.mj_forward(m, d)
        return max(0.0, TABLE_TOP_M + 2 * self.task.rest_height + CLEARANCE_M - lowest)

    def _compose(self, spec: mujoco.MjSpec) -> None:
        """Turn the hand's spec into the task scene (module docstring); raises ModelError."""
        roots = list(spec.worldbody.bodies)
        if len(roots) != 1 or list(roots[0].joints):
            raise ModelError(
                f"a task scene needs a hand with one fixed root body under the world; this one has "
                f"{', '.join(b.name for b in roots) or 'none'}"
            )
        root = roots[0]
        self._root = root.name
        spec.option.gravity = list(GRAVITY)
        spec.option.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        spec.option.impratio = IMPRATIO
        for b in spec.bodies:  # every body so far is the hand's
            b.gravcomp = 1.0
        for g in spec.geoms:
            if g.contype or g.conaffinity:
                g.contype, g.conaffinity = HAND_CONTYPE, HAND_CONAFFINITY
        wrist = spec.worldbody.add_body(name="task_wrist", mocap=True, pos=root.pos, quat=root.quat)
        wrist.add_site(name="task_wrist", size=[0.005, 0, 0], group=4)
        root.add_freejoint(name="task_base")
        weld = spec.add_equality(type=mujoco.mjtEq.mjEQ_WELD, name1="task_wrist", name2=root.name,
                                 objtype=mujoco.mjtObj.mjOBJ_BODY)  # fmt: skip
        # anchor, relpos, relquat (the root on the wrist), torquescale
        weld.data[:11] = [0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1]
        weld.solref = list(WELD_SOLREF)
        world = spec.worldbody
        # no shadows, no multisampling: software GL renders a 320x240 frame in 5 ms, not 100
        world.add_light(name="task_light", pos=[0.0, -0.3, 1.0], dir=[0.0, 0.3, -1.0],
                        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, castshadow=False)  # fmt: skip
        spec.visual.quality.offsamples = 0
        world.add_camera(name=CAMERA, pos=list(CAMERA_POS_M), quat=list(_looking_at(CAMERA_POS_M, CAMERA_TARGET_M)),
                         fovy=CAMERA_FOVY_DEG)  # fmt: skip
        world.add_geom(name="task_floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05], rgba=[0.2, 0.3, 0.4, 1])
        world.add_geom(name="task_table", type=mujoco.mjtGeom.mjGEOM_BOX,
                       pos=[*TABLE_CENTRE_M, TABLE_TOP_M / 2], size=[*TABLE_HALF_M, TABLE_TOP_M / 2],
                       rgba=[0.45, 0.35, 0.25, 1])  # fmt: skip
        t = self.task
        body = world.add_body(name="task_object", pos=[*OBJECT_SPOT, TABLE_TOP_M + t.rest_height])
        body.add_freejoint(name="task_object")
        shape = {"box": mujoco.mjtGeom.mjGEOM_BOX, "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
                 "sphere": mujoco.mjtGeom.mjGEOM_SPHERE}[t.shape]  # fmt: skip
        size = [*t.size, 0.0, 0.0][:3]
        body.add_geom(name="task_object", type=shape, size=size, mass=t.mass, friction=list(t.friction),
                      condim=4, rgba=list(t.rgba))  # fmt: skip

    # --- the operator's side

    def set_wrist(self, position: np.ndarray, quaternion: np.ndarray) -> None:
        """Command the hand's base: position (3,) [m] and orientation quaternion (4,) (w, x, y, z; normalized
        here) of the hand's root frame in the world. The base goes there as the scene steps, at most
        BASE_MAX_SPEED and BASE_MAX_TURN, and the hand follows through the weld. Raises InputError for
        other shapes, non-finite values or a zero quaternion."""
        p = np.asarray(position, dtype=np.float64)
        q = np.asarray(quaternion, dtype=np.float64)
        if p.shape != (3,) or q.shape != (4,) or not (np.all(np.isfinite(p)) and np.all(np.isfinite(q))):
            raise InputError(f"wrist pose: a finite position (3,) [m], quaternion (4,) wxyz; got {p.shape}, {q.shape}")
        norm = float(np.linalg.norm(q))
        if norm < 1e-9:
            raise InputError("wrist pose: the quaternion is zero")
        with self._lock:
            self._goal = (p, q / norm)

    def wrist(self) -> tuple[np.ndarray, np.ndarray]:
        """The commanded wrist pose: position (3,) [m], quaternion (4,) wxyz (where the base is headed)."""
        with self._lock:
            return readonly(self._goal[0]), readonly(self._goal[1])

    def base(self) -> tuple[np.ndarray, np.ndarray]:
        """Where the base is now, on its way to the commanded pose: position (3,) [m], quaternion (4,) wxyz."""
        with self._lock:
            return readonly(self.data.mocap_pos[self._mocap]), readonly(self.data.mocap_quat[self._mocap])

    def _move_base(self, seconds: float) -> None:
        """The mocap body `seconds` [s] closer to the commanded pose, within the speed limits (holding the lock)."""
        d, m = self.data, self._mocap
        goal_p, goal_q = self._goal
        step = goal_p - d.mocap_pos[m]
        distance = float(np.linalg.norm(step))
        reach = BASE_MAX_SPEED * seconds
        d.mocap_pos[m] += step if distance <= reach else step * (reach / distance)
        mujoco.mju_subQuat(self._turn, goal_q, d.mocap_quat[m])  # the rotation left, in the base's frame
        angle = float(np.linalg.norm(self._turn))
        turn = BASE_MAX_TURN * seconds
        if angle > turn:
            self._turn *= turn / angle
        mujoco.mju_quatIntegrate(d.mocap_quat[m], self._turn, 1.0)

    def set_target(self, position: np.ndarray | Mapping[str, float]) -> bool:
        """The hand's joint targets [rad], in `joint_names` order or by name (`SimulatedHand.set_target`)."""
        with self._lock:
            return self.hand.set_target(position)

    def advance(self, seconds: float) -> None:
        """Advance the simulation by `seconds` [s] of simulated time (as fast as possible), checking the
        success rule every TICK_S."""
        ts = self.hand.timestep
        n = max(0, math.ceil(seconds / ts - 1e-9))
        tick = max(1, round(TICK_S / ts))
        with self._lock:
            while n > 0:
                k = min(n, tick)
                self._move_base(k * ts)
                self.hand.step(k)
                n -= k
                self._check(k * ts)

    def reset(self, seed: int = 0) -> None:
        """A new episode: the hand back to its initial joints and default wrist pose, the object at rest
        on the table at a pose drawn from `seed` (the same seed, the same pose), the status cleared."""
        rng = np.random.default_rng(seed)
        xy = np.asarray(OBJECT_SPOT) + rng.uniform(-SPOT_JITTER_M, SPOT_JITTER_M, 2)
        yaw = rng.uniform(-YAW_JITTER_RAD, YAW_JITTER_RAD)
        with self._lock:
            self.hand.reset()  # the base back at its default pose too (MuJoCo's reset of the mocap body)
            self._goal = (self.default_wrist[0].copy(), self.default_wrist[1].copy())
            d = self.data
            a = self._object_qpos
            self.rest_z = TABLE_TOP_M + self.task.rest_height  # the object's resting height [m]
            d.qpos[a : a + 3] = [xy[0], xy[1], self.rest_z]
            d.qpos[a + 3 : a + 7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
            d.qvel[self._object_dof : self._object_dof + 6] = 0.0
            mujoco.mj_forward(self.model, d)
            self._t0 = float(d.time)
            self._held = 0.0
            self._succeeded = False
            self._touch = self._touching()

    def show(self, joints: np.ndarray, object_pose: np.ndarray, palm_pose: np.ndarray) -> None:
        """Put the scene where a robot/state says it is, without simulating (a replica that renders a
        remote robot's scene): joints (n,) [rad] in `joint_names` order, the object's and the palm's
        pose (7,) as `report` gives them. Raises InputError for other shapes or non-finite values."""
        q, o, p = (np.asarray(a, dtype=np.float64) for a in (joints, object_pose, palm_pose))
        if q.shape != (len(self.joint_names),) or o.shape != (7,) or p.shape != (7,):
            raise InputError(
                f"show: joints ({len(self.joint_names)},), poses (7,); got {q.shape}, {o.shape}, {p.shape}"
            )
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(o)) and np.all(np.isfinite(p))):
            raise InputError("show: joints and poses must be finite")
        R_palm = np.empty(9)
        mujoco.mju_quat2Mat(R_palm, p[3:] / np.linalg.norm(p[3:]))
        R_root = R_palm.reshape(3, 3) @ self._R_palm_root
        root_q = np.empty(4)
        mujoco.mju_mat2Quat(root_q, R_root.ravel())
        with self._lock:
            d = self.data
            d.qpos[self.hand.qpos_index] = q
            d.qpos[self._root_qpos : self._root_qpos + 3] = p[:3] + R_palm.reshape(3, 3) @ self._p_palm_root
            d.qpos[self._root_qpos + 3 : self._root_qpos + 7] = root_q
            d.qpos[self._object_qpos : self._object_qpos + 7] = o
            mujoco.mj_forward(self.model, d)

    def render(self, width: int = 320, height: int = 240) -> np.ndarray:
        """(height, width, 3) uint8: the scene now, through its camera (CAMERA). Needs a GL backend chosen
        before mujoco is imported (MUJOCO_GL=egl or osmesa); raises SimError when there is none."""
        with self._lock:
            return self.hand.render(width, height, CAMERA)

    # --- what the scene measures

    @property
    def time(self) -> float:
        """Simulated time [s] (it runs on through resets: the episode's is `status().time`)."""
        return float(self.data.time)

    def state(self) -> HandState:
        """The hand's joints (`SimulatedHand.state`)."""
        return self.hand.state()

    @property
    def clipped_targets(self) -> int:
        """Targets with a value outside the joint limits (clipped), as `SimulatedHand` counts them."""
        return self.hand.clipped_targets

    @property
    def rejected_targets(self) -> int:
        """Targets with NaN or infinity (refused whole)."""
        return self.hand.rejected_targets

    @property
    def limited_steps(self) -> int:
        """Physics steps in which the velocity limit held some joint back."""
        return self.hand.limited_steps

    def report(self) -> dict[str, object]:
        """Fields of robot/state beyond the joints (the robot driver interface, app/robot/driver.py),
        flat as the joint codec's extra fields are: `task` (its name), `task_` + each field of
        `TaskStatus` (time, lifted, held [s, m], touching_table, touching_hand, succeeded),
        `fingertip_forces` (5,) [N], `object_pose`, `wrist_pose` (the commanded base) and `palm_pose`
        (the palm frame, `palm_pose`): (7,) position [m] and quaternion w x y z, in the world."""
        status = self.status()
        position, quaternion = self.object_pose()
        wrist_p, wrist_q = self.wrist()
        palm_p, palm_q = self.palm_pose()
        return {
            "task": self.task.name,
            **{f"task_{name}": value for name, value in asdict(status).items()},
            "fingertip_forces": self.fingertip_forces().tolist(),
            "object_pose": [*position.tolist(), *quaternion.tolist()],
            "wrist_pose": [*wrist_p.tolist(), *wrist_q.tolist()],
            "palm_pose": [*palm_p.tolist(), *palm_q.tolist()],
        }

    def close(self) -> None:
        """Release the hand's renderers (`SimulatedHand.close`)."""
        self.hand.close()

    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The object's position (3,) [m] (its centre) and orientation quaternion (4,) wxyz, in the world."""
        with self._lock:
            a = self._object_qpos
            return readonly(self.data.qpos[a : a + 3]), readonly(self.data.qpos[a + 3 : a + 7])

    def palm_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The hand's palm frame {P} (REFERENCE.md section 2: x to the fingers, z out of the palm) in the
        world, as the hand is now: position (3,) [m] and quaternion (4,) wxyz."""
        with self._lock:
            d, b = self.data, self._palm_body
            R = d.xmat[b].reshape(3, 3) @ self._R_link_palm
            q = np.empty(4)
            mujoco.mju_mat2Quat(q, R.ravel())
            return readonly(d.xpos[b]), readonly(q)

    def fingertip_forces(self) -> np.ndarray:
        """(5,) the normal contact force on each finger's distal link(s) [N], FINGERS order (thumb first);
        0 for a finger not touching anything or absent on this robot."""
        with self._lock:
            m, d = self.model, self.data
            out = np.zeros(len(FINGERS))
            for i in range(d.ncon):
                c = d.contact[i]
                for g in (c.geom1, c.geom2):
                    f = self._tip_finger[m.geom_bodyid[g]]
                    if f >= 0:
                        mujoco.mj_contactForce(m, d, i, self._force)
                        out[f] += self._force[0]  # the normal component, in the contact frame
            return out

    def status(self) -> TaskStatus:
        """The episode's status against the task's success rule (TaskStatus)."""
        with self._lock:
            table, hand = self._touch
            return TaskStatus(self.time - self._t0, self._lifted(), self._held, table, hand, self._succeeded)

    def success(self) -> bool:
        """Whether the task's success rule was met since the last reset."""
        return self.status().succeeded

    # --- the success rule

    def _lifted(self) -> float:
        return float(self.data.qpos[self._object_qpos + 2]) - self.rest_z

    def _touching(self) -> tuple[bool, bool]:
        """(the object touches the table or the floor, the object touches the hand) now."""
        m, d = self.model, self.data
        table = hand = False
        for i in range(d.ncon):
            c = d.contact[i]
            if self._object_geom not in (c.geom1, c.geom2):
                continue
            other = c.geom2 if c.geom1 == self._object_geom else c.geom1
            table |= other in self._world_geoms
            hand |= bool(self._hand_body[m.geom_bodyid[other]])
        return table, hand

    def _check(self, seconds: float) -> None:
        """Advance the success rule by one tick of `seconds` [s] (holding the lock)."""
        self._touch = table, hand = self._touching()
        if self._lifted() >= self.task.lift_m and hand and not table:
            self._held += seconds
        else:
            self._held = 0.0
        self._succeeded |= self._held >= self.task.hold_s - 1e-9

    def __repr__(self) -> str:
        return f"TaskScene({str(self.hand.path)!r}, task={self.task.name!r}, time={self.time:.3f})"


def _looking_at(position: tuple[float, float, float], target: tuple[float, float, float]) -> np.ndarray:
    """(4,) wxyz: the orientation of a MuJoCo camera at `position` looking at `target` [m], the world's
    z up in its picture (a camera looks along its -z, its y up)."""
    forward = np.subtract(target, position) / np.linalg.norm(np.subtract(target, position))
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.column_stack([right, up, -forward]).ravel())
    return q
