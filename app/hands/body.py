"""The physical body plan of a hand, derived from its HandModel: links, joints, meshes, materials,
inertials, collision shapes and joint servos. The URDF and MJCF writers only serialize this plan.

Frames follow REFERENCE.md section 2 exactly. Per finger `f` the chain is
`palm -f_abd-> f_knuckle -f_mcp-> f_proximal -f_pip-> f_medial -f_dip-> f_distal -fixed-> f_tip`;
every link frame is its parent joint's frame (a URDF link frame), so feature points p1..p5 are the
origins of knuckle, proximal, medial, distal and tip (for the thumb the same chain stands for CMC
abduction, CMC flexion, MCP and IP: its "proximal" link is the metacarpal).

Shape choices the model file does not fix (not measured, chosen to look right; see the folder
READMEs): finger radius = `_RADIUS_PER_L1` x L1, tapering along the finger; palm half-thickness =
1.2 x the index radius; palm outline through the four finger bases and two wrist corners
1.3 x the knuckle line's distance behind the palm origin; thenar and hypothenar bulges.

A left hand (a mirrored HandModel) gets the mirror image of its right twin's body from its own bases:
every link mesh is symmetric about its link's x-y and x-z planes, so the mirrored link frames carry
the same meshes, and the palm is the hull of mirrored points. Hulls wind their triangles outward, so
no mesh is inside out (a reflected mesh's triangles would wind inward and need flipping).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh

from app.hands import meshes
from app.hands.model import Finger, HandModel

LINK_SUFFIXES: tuple[str, ...] = ("knuckle", "proximal", "medial", "distal", "tip")
"""Child links of the joints abd, mcp, pip, dip and of the fixed fingertip joint, in chain order."""

# Joint servos: kp = I w^2, kv = 2 zeta w I, with I the inertia the joint moves (zero pose) plus the
# armature. Slightly overdamped, because the finger's joints are coupled (an MCP step jolts the DIP):
# each joint alone settles to 2% in ~0.09 s; all 20 stepping at once, in < 0.14 s with < 0.5% overshoot.
SERVO_NATURAL_FREQUENCY = 80.0  # [rad/s]
SERVO_DAMPING_RATIO = 1.2
ARMATURE = 3e-4  # [kg m^2] reflected rotor inertia of a geared joint servo; also damps the coupling

_DENSITY = {"human": 1100.0, "robot": 1300.0}  # [kg/m^3] soft tissue and bone; plastic shells and motors
_RADIUS_PER_L1 = {"human": 0.19, "robot": 0.18}  # finger radius at the MCP per proximal length L1
# radius at the MCP, PIP, DIP and fingertip, relative to the MCP radius
_TAPER = {"human": (1.0, 0.88, 0.78, 0.70), "robot": (1.0, 0.95, 0.9, 0.85)}
_ROBOT_EDGE = 0.45  # robot links: edge rounding radius per half-width


@dataclass(frozen=True)
class Material:
    """A named colour: rgba in 0..1."""

    name: str
    rgba: tuple[float, float, float, float]


MATERIALS: dict[str, tuple[Material, ...]] = {
    "human": (Material("skin", (0.89, 0.71, 0.6, 1.0)),),
    "robot": (Material("metal", (0.7, 0.72, 0.75, 1.0)), Material("dark", (0.12, 0.12, 0.14, 1.0))),
}


@dataclass(frozen=True, eq=False)
class Inertial:
    """Mass properties of a link: mass [kg], com (3,) [m] and inertia (3, 3) about the com [kg m^2],
    both in the link frame."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class Axle:
    """A joint axle drawn as a cylinder along the link's z axis through its origin [m]."""

    radius: float
    half_length: float
    material: str

    def __post_init__(self) -> None:  # shapes to 0.1 um: readable files, nothing kinematic
        object.__setattr__(self, "radius", _round_fixed(self.radius, 7))
        object.__setattr__(self, "half_length", _round_fixed(self.half_length, 7))


@dataclass(frozen=True)
class Capsule:
    """Collision capsule along the link's +x axis, segment from the origin to x = length [m]."""

    length: float
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "length", _round_fixed(self.length, 7))
        object.__setattr__(self, "radius", _round_fixed(self.radius, 7))


@dataclass(frozen=True, eq=False)
class Link:
    """One rigid link. mesh: name of its visual mesh (assets/<mesh>.stl) or None; the palm collides
    with its own (convex) mesh, phalanges with a capsule; the fingertip frame has no inertial."""

    name: str
    inertial: Inertial | None
    mesh: str | None = None
    material: str | None = None
    axle: Axle | None = None
    capsule: Capsule | None = None
    mesh_collision: bool = False


@dataclass(frozen=True, eq=False)
class Joint:
    """A joint: fixed transform parent -> joint frame (R (3, 3), p (3,) [m]), then (if revolute) a
    rotation about the joint's z axis within limits (lo, hi) [rad], driven by a position servo with
    stiffness kp [N m/rad] and damping kv [N m s/rad]; effort [N m] and velocity [rad/s] are the
    servo's peak torque and speed on a full-range step."""

    name: str
    parent: str
    child: str
    R_parent_joint: np.ndarray
    p_parent_joint: np.ndarray
    limits: tuple[float, float] | None = None
    kp: float = 0.0
    kv: float = 0.0
    effort: float = 0.0
    velocity: float = 0.0

    @property
    def revolute(self) -> bool:
        return self.limits is not None


@dataclass(frozen=True, eq=False)
class HandBody:
    """The body plan of one hand: links (palm first), joints (per finger abd, mcp, pip, dip, tip),
    the meshes by name and the materials the links use."""

    name: str
    kind: str
    materials: tuple[Material, ...]
    links: tuple[Link, ...]
    joints: tuple[Joint, ...]
    meshes: dict[str, trimesh.Trimesh]
    armature: float

    def link(self, name: str) -> Link:
        return next(link for link in self.links if link.name == name)


def feature_frames(fingers: tuple[str, ...]) -> tuple[str, ...]:
    """The 26 link frames whose origins are the Feature Points Set: palm, then per finger
    knuckle (p1), proximal (p2), medial (p3), distal (p4), tip (p5)."""
    return ("palm", *(f"{f}_{suffix}" for f in fingers for suffix in LINK_SUFFIXES))


def body_plan(hand: HandModel) -> HandBody:
    """The body plan of a hand model (deterministic: same model, same plan)."""
    kind = hand.kind
    rho = _DENSITY[kind]
    materials = MATERIALS[kind]
    shell = materials[0].name
    dark = materials[-1].name
    index = next(f for f in hand.fingers if f.name == "index")
    half_thickness = 1.2 * _RADIUS_PER_L1[kind] * index.lengths[0]

    mesh_by_name: dict[str, trimesh.Trimesh] = {}
    palm_mesh = _palm_mesh(hand, half_thickness)
    mesh_by_name["palm"] = palm_mesh
    links: list[Link] = [
        Link("palm", _inertial(palm_mesh, rho), "palm", shell, mesh_collision=True),
    ]
    joints: list[Joint] = []
    twist = hand.twist  # Rx(alpha1): -90 deg on a right hand, +90 deg on a left one
    rot_mcp = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -twist], [0.0, twist, 0.0]])
    eye = np.eye(3)
    for finger in hand.fingers:
        f = finger.name
        r0 = _RADIUS_PER_L1[kind] * finger.lengths[0]
        radii = [r0 * t for t in _TAPER[kind]]  # at MCP, PIP, DIP, tip
        links.append(_knuckle_link(finger, kind, r0, half_thickness, rho, shell, dark, mesh_by_name))
        for k, suffix in enumerate(("proximal", "medial", "distal")):
            links.append(
                _phalanx_link(
                    f"{f}_{suffix}",
                    kind,
                    finger.lengths[k],
                    radii[k],
                    radii[k + 1],
                    k == 2,
                    rho,
                    shell,
                    dark,
                    mesh_by_name,
                )
            )
        links.append(Link(f"{f}_tip", None))
        chain = (f"{f}_knuckle", f"{f}_proximal", f"{f}_medial", f"{f}_distal")
        origins = (
            ("palm", finger.R_palm_base, finger.p_palm_base),
            (chain[0], rot_mcp, np.array([finger.a1, 0.0, 0.0])),
            (chain[1], eye, np.array([finger.lengths[0], 0.0, 0.0])),
            (chain[2], eye, np.array([finger.lengths[1], 0.0, 0.0])),
        )
        for j, ((parent, R, p), joint) in enumerate(zip(origins, ("abd", "mcp", "pip", "dip"), strict=True)):
            lo, hi = (float(v) for v in finger.limits[j])
            joints.append(Joint(f"{f}_{joint}", parent, chain[j], R, p, (lo, hi)))
        joints.append(Joint(f"{f}_tip_joint", chain[3], f"{f}_tip", eye, np.array([finger.lengths[2], 0.0, 0.0])))
    joints = [_with_servo(j, links, joints) if j.revolute else j for j in joints]
    return HandBody(hand.name, kind, materials, tuple(links), tuple(joints), mesh_by_name, ARMATURE)


def _palm_mesh(hand: HandModel, half_thickness: float) -> trimesh.Trimesh:
    """Palm: a rounded slab through the four finger bases and two wrist corners, with a thenar
    bulge at the thumb's base and a hypothenar bulge on the little finger's side."""
    others = [f for f in hand.fingers if f.name != "thumb"]
    thumb = next(f for f in hand.fingers if f.name == "thumb")
    knuckles = np.array([f.p_palm_base[:2] for f in others])
    x_wrist = -1.3 * float(knuckles[:, 0].max())
    y_edges = (0.8 * knuckles[0, 1], 0.8 * knuckles[-1, 1])
    outline = np.vstack([knuckles, [[x_wrist, y_edges[0]], [x_wrist, y_edges[1]]]])
    hypothenar = np.array([0.5 * x_wrist, 0.85 * knuckles[-1, 1], 0.3 * half_thickness])
    bulges = np.vstack([thumb.p_palm_base, hypothenar])
    return meshes.palm_slab(outline, half_thickness, bulges, np.array([1.15, 1.0]) * half_thickness)


def _knuckle_link(
    finger: Finger,
    kind: str,
    r0: float,
    half_thickness: float,
    rho: float,
    shell: str,
    dark: str,
    mesh_by_name: dict[str, trimesh.Trimesh],
) -> Link:
    """Link between the abduction and flexion axes (length a1); massive enough to simulate at a1 = 0."""
    name = f"{finger.name}_knuckle"
    axle = Axle(0.7 * r0, 1.05 * half_thickness, dark) if kind == "robot" else None
    if finger.a1 <= 0.0:
        r = 0.5 * r0  # a small sphere at the base: the abduction joint's own rotor body
        mass = rho * 4.0 / 3.0 * math.pi * r**3
        inertial = _rounded(mass, np.zeros(3), np.eye(3) * 0.4 * mass * r**2)
        return Link(name, inertial, axle=axle)
    if kind == "robot":
        mesh = meshes.rounded_bar(finger.a1, 0.8 * r0, _ROBOT_EDGE * 0.8 * r0)
    else:
        mesh = meshes.tapered_capsule(finger.a1, r0, r0)
    mesh_by_name[name] = mesh
    return Link(name, _inertial(mesh, rho), name, shell, axle=axle)


def _phalanx_link(
    name: str,
    kind: str,
    length: float,
    r_start: float,
    r_end: float,
    is_distal: bool,
    rho: float,
    shell: str,
    dark: str,
    mesh_by_name: dict[str, trimesh.Trimesh],
) -> Link:
    """A phalanx along +x from its joint to the next joint (the distal one ends at the fingertip)."""
    if kind == "robot":
        edge = _ROBOT_EDGE * r_start
        end = length - edge if is_distal else length
        mesh = meshes.rounded_bar(end, r_start, edge)
        capsule = Capsule(length - r_start if is_distal else length, r_start)
        axle: Axle | None = Axle(0.7 * r_start, 1.25 * r_start, dark)
    else:
        end = length - r_end if is_distal else length
        mesh = meshes.tapered_capsule(end, r_start, r_end)
        r_mean = 0.5 * (r_start + r_end)
        capsule = Capsule(length - r_mean if is_distal else length, r_mean)
        axle = None
    mesh_by_name[name] = mesh
    return Link(name, _inertial(mesh, rho), name, shell, axle=axle, capsule=capsule)


def _round_sig(x: float, digits: int = 6) -> float:
    return float(f"{x:.{digits}g}") + 0.0


def _rounded(mass: float, com: np.ndarray, inertia: np.ndarray) -> Inertial:
    """Inertial rounded for readable, stable files: mass to 6 digits, com to 0.1 um, inertia to
    6 digits of its largest entry (round-off terms vanish)."""
    decimals = 5 - math.floor(math.log10(float(np.abs(inertia).max())))
    inertia = 0.5 * (inertia + inertia.T)
    return Inertial(
        _round_sig(mass),
        np.array([_round_fixed(v, 7) for v in com]),
        np.array([[_round_fixed(v, decimals) for v in row] for row in inertia]),
    )


def _round_fixed(x: float, decimals: int) -> float:
    """x rounded to `decimals` digits after the point, as the double nearest that decimal."""
    return float(f"{x:.{decimals}f}") + 0.0


def _inertial(mesh: trimesh.Trimesh, rho: float) -> Inertial:
    """Mass properties of a closed mesh of uniform density rho [kg/m^3]."""
    mass = float(mesh.volume) * rho
    return _rounded(mass, np.asarray(mesh.center_mass), np.asarray(mesh.moment_inertia) * rho)


def _axis_inertia(joint: Joint, links: list[Link], joints: list[Joint]) -> float:
    """Inertia [kg m^2] about a joint's axis of everything it moves, in the zero configuration."""
    children: dict[str, list[Joint]] = {}
    for j in joints:
        children.setdefault(j.parent, []).append(j)
    by_name = {link.name: link for link in links}
    total = 0.0
    stack = [(joint.child, np.eye(3), np.zeros(3))]  # (link, R, p) of the link in the joint frame
    while stack:
        name, R, p = stack.pop()
        inertial = by_name[name].inertial
        if inertial is not None:
            d = p + R @ inertial.com
            total += float((R @ inertial.inertia @ R.T)[2, 2]) + inertial.mass * float(d[0] ** 2 + d[1] ** 2)
        for j in children.get(name, []):
            stack.append((j.child, R @ j.R_parent_joint, p + R @ j.p_parent_joint))
    return total


def _with_servo(joint: Joint, links: list[Link], joints: list[Joint]) -> Joint:
    """The joint with a critically damped position servo tuned to the inertia it moves."""
    assert joint.limits is not None
    inertia = _axis_inertia(joint, links, joints) + ARMATURE
    w = SERVO_NATURAL_FREQUENCY
    span = joint.limits[1] - joint.limits[0]
    kp = _round_sig(inertia * w * w)
    return Joint(
        joint.name,
        joint.parent,
        joint.child,
        joint.R_parent_joint,
        joint.p_parent_joint,
        joint.limits,
        kp=kp,
        kv=_round_sig(2.0 * SERVO_DAMPING_RATIO * w * inertia),
        effort=_round_sig(kp * span, 4),
        velocity=_round_sig(span * _peak_speed_per_step(w, SERVO_DAMPING_RATIO), 4),
    )


def _peak_speed_per_step(w: float, zeta: float) -> float:
    """Peak speed [1/s] of the step response of a servo with natural frequency w [rad/s] and damping
    ratio zeta >= 1, per unit of step size."""
    if zeta <= 1.0:
        return w / math.e
    root = math.sqrt(zeta * zeta - 1.0)
    p1, p2 = w * (zeta - root), w * (zeta + root)  # the two real poles
    t = math.log(p2 / p1) / (p2 - p1)
    return p1 * p2 / (p2 - p1) * (math.exp(-p1 * t) - math.exp(-p2 * t))
