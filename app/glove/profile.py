"""Glove profiles (REFERENCE.md section 10): how a device's named channels become the 20 canonical joints.

A profile is `hand_models/gloves/<name>.toml` (shipped ones: `available_profiles()`), or any path to such a
file. It lists the device's channels and gives every canonical joint as a linear function of them:

    theta_j [deg] = offset_deg_j + sum_i W_ji * (gain_i * c_i + offset_i) + sum_i K_ji * c_i

c_i is channel i in the device's unit; W_ji (the profile's `channel` + `sign` + `scale`, or its
`combine` weights) says how much of channel i's calibrated value goes into joint j; K_ji (`coupling`)
is cross-talk of another sensor, whose weight the calibration fits. A channel's gain and offset are 1
and 0 until a calibration (app/glove/calibration.py) fits them; `channel_map` folds it all into one
matrix. A joint with neither channel nor combine is held at its `offset_deg` (a joint the device
does not sense).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import msgspec
import numpy as np

from app.errors import GloveProfileError, UnknownJoint
from app.joints import JOINT_NAMES, N_JOINTS
from app.paths import shipped
from app.schema import Finite, decode_table

PROFILES_DIR = shipped("hand_models") / "gloves"
UNITS = {"deg": 1.0, "rad": 180.0 / math.pi, "raw": 1.0}  # channel unit -> degrees per unit of the weights
_JOINT_EXAMPLE = 'a table, e.g. { channel = "IndexMPJ", sign = -1, scale = 1.0 }'


@dataclass(frozen=True)
class JointSource:
    """What one canonical joint is made of. terms, coupling: channel -> weight [deg per channel unit]."""

    terms: dict[str, float]
    coupling: dict[str, float]
    offset_deg: float = 0.0


@dataclass(frozen=True)
class Calibration:
    """Per-channel gain and offset [channel units] and per-joint coupling [deg per channel unit].

    A channel or coupling left out keeps the profile's own (gain 1, offset 0, its coupling weight)."""

    gains: dict[str, float] = field(default_factory=dict)
    offsets: dict[str, float] = field(default_factory=dict)
    coupling: dict[str, dict[str, float]] = field(default_factory=dict)  # joint -> channel -> weight


@dataclass(frozen=True, eq=False)
class ChannelMap:
    """raw channels (..., n) in `channels` order -> (..., 20) canonical angles [rad] = raw @ A.T + b."""

    channels: tuple[str, ...]
    A: np.ndarray  # (20, n) [rad per channel unit]
    b: np.ndarray  # (20,) [rad]

    def __call__(self, raw: np.ndarray) -> np.ndarray:
        raw = np.asarray(raw, dtype=np.float64)
        if raw.shape[-1:] != (len(self.channels),):
            raise GloveProfileError(f"expected (..., {len(self.channels)}) channel values, got shape {raw.shape}")
        return raw @ self.A.T + self.b


@dataclass(frozen=True, eq=False)
class GloveProfile:
    """A validated glove profile. channels: every channel the device sends; joints: canonical name -> source."""

    name: str
    description: str
    source: str
    channel_unit: str
    channels: tuple[str, ...]
    joints: dict[str, JointSource]
    path: Path | None = None

    @property
    def used(self) -> tuple[str, ...]:
        """The channels some joint reads (terms or coupling), in the order of `channels`."""
        read = {c for s in self.joints.values() for c in (*s.terms, *s.coupling)}
        return tuple(c for c in self.channels if c in read)

    def channel_map(self, calibration: Calibration | None = None) -> ChannelMap:
        """The linear map from the used channels to the 20 angles, with the calibration applied."""
        cal = calibration or Calibration()
        used = self.used
        column = {c: i for i, c in enumerate(used)}
        A = np.zeros((N_JOINTS, len(used)))
        b = np.zeros(N_JOINTS)
        for j, name in enumerate(JOINT_NAMES):
            src = self.joints[name]
            b[j] = src.offset_deg
            for ch, w in src.terms.items():
                A[j, column[ch]] += w * cal.gains.get(ch, 1.0)
                b[j] += w * cal.offsets.get(ch, 0.0)
            fitted = cal.coupling.get(name, {})
            for ch, w in src.coupling.items():
                A[j, column[ch]] += fitted.get(ch, w)
        return ChannelMap(used, np.radians(A), np.radians(b))


def available_profiles() -> list[str]:
    """Names of the shipped glove profiles."""
    return sorted(p.stem for p in PROFILES_DIR.glob("*.toml"))


def load_profile(name_or_path: str | Path) -> GloveProfile:
    """A shipped profile by name (`cyberglove2`) or a profile file by path; raises GloveProfileError."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = PROFILES_DIR / f"{name_or_path}.toml"
        if not path.is_file():
            raise GloveProfileError(
                f"no glove profile {str(name_or_path)!r} (looked for {path}); shipped: "
                f"{', '.join(available_profiles()) or 'none'}, or give the path of a .toml file"
            )
    return parse_profile(read_toml(path), path)


_Weights = Annotated[
    dict[str, Finite], msgspec.Meta(description="a table of channel = weight, e.g. { MiddleIndexAb = -0.5 }")
]


class _JointTable(msgspec.Struct, forbid_unknown_fields=True):
    """One `joints.<name>` entry of a profile (module docstring); None: not given."""

    channel: Annotated[str | None, msgspec.Meta(description="a channel name")] = None
    sign: Annotated[Literal[1, -1] | None, msgspec.Meta(description="1 or -1")] = None
    scale: Annotated[float | None, msgspec.Meta(description="a positive number (the sign goes in sign)")] = None
    combine: _Weights = msgspec.field(default_factory=dict)
    coupling: _Weights = msgspec.field(default_factory=dict)
    offset_deg: Finite = 0.0


class _ProfileFile(msgspec.Struct, forbid_unknown_fields=True):
    """A glove profile file."""

    name: str
    channels: Annotated[
        list[Annotated[str, msgspec.Meta(min_length=1)]],
        msgspec.Meta(min_length=1, description='a non-empty list of channel names, e.g. ["IndexMPJ", "IndexPIJ"]'),
    ]
    joints: Annotated[
        dict[str, Annotated[_JointTable, msgspec.Meta(description=_JOINT_EXAMPLE)]],
        msgspec.Meta(description="a table: one entry per canonical joint"),
    ]
    description: str = ""
    source: str = ""
    channel_unit: Literal["deg", "rad", "raw"] = "deg"


def _shown(value: Any, key: str) -> str:
    return repr(value)


def parse_profile(data: dict[str, Any], path: Path) -> GloveProfile:
    """Validate a profile's TOML table; every error names the file and the key, and what would fit."""

    def fail(key: str, why: str) -> GloveProfileError:
        return GloveProfileError(f"{path}: {key}: {why}")

    profile = decode_table(data, _ProfileFile, fail, _shown, valid="valid")
    channels = profile.channels
    twice = sorted({c for c in channels if channels.count(c) > 1})
    if twice:
        raise fail("channels", f"{', '.join(twice)} listed twice; each channel once")
    extra = [j for j in profile.joints if j not in JOINT_NAMES]
    if extra:
        raise fail(f"joints.{extra[0]}", f"unknown joint; valid: {', '.join(JOINT_NAMES)}")
    missing = [j for j in JOINT_NAMES if j not in profile.joints]
    if missing:
        raise fail("joints", f"missing {', '.join(missing)}; give every canonical joint (a held one as {{}})")
    factor = UNITS[profile.channel_unit]
    joints = {
        name: _joint_source(profile.joints[name], f"joints.{name}", channels, factor, fail) for name in JOINT_NAMES
    }
    return GloveProfile(
        name=profile.name,
        description=profile.description,
        source=profile.source,
        channel_unit=profile.channel_unit,
        channels=tuple(channels),
        joints=joints,
        path=path,
    )


def _joint_source(entry: _JointTable, key: str, channels: list[str], factor: float, fail: Any) -> JointSource:
    """One `joints.<name>` entry -> its JointSource, weights in degrees per channel unit."""

    def weights(k: str, table: dict[str, float]) -> dict[str, float]:
        for ch in table:
            if ch not in channels:
                raise fail(f"{key}.{k}.{ch}", f"unknown channel; valid: {', '.join(channels)}")
        return {ch: w * factor for ch, w in table.items()}

    if entry.channel is not None and entry.combine:
        raise fail(key, "give either channel (with sign and scale) or combine, not both")
    terms = weights("combine", entry.combine)
    if entry.channel is not None:
        if entry.channel not in channels:
            raise fail(f"{key}.channel", f"unknown channel {entry.channel!r}; valid: {', '.join(channels)}")
        scale = 1.0 if entry.scale is None else entry.scale
        if not 0 < scale < math.inf:
            raise fail(f"{key}.scale", f"expected a positive number (the sign goes in sign), got {scale}")
        terms = {entry.channel: (entry.sign or 1) * scale * factor}
    elif entry.sign is not None or entry.scale is not None:
        raise fail(key, "sign and scale go with channel")
    coupling = weights("coupling", entry.coupling)
    both = sorted(set(terms) & set(coupling))
    if both:
        raise fail(f"{key}.coupling.{both[0]}", "is also a term of this joint; a channel is one or the other")
    return JointSource(terms, coupling, entry.offset_deg)


def load_calibration(path: str | Path, profile: GloveProfile) -> Calibration:
    """Read a calibration file written for `profile`; raises GloveProfileError naming the file and the key."""
    path = Path(path)
    return parse_calibration(read_toml(path), path, profile)


def calibration_from_text(text: str, where: str, profile: GloveProfile) -> Calibration:
    """A calibration file's text (e.g. sent over Zenoh) for `profile`, validated as `load_calibration` does;
    `where` names its origin in the errors."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise GloveProfileError(f"{where}: not a TOML file: {e}") from None
    return parse_calibration(data, where, profile)


class _ChannelCalibration(msgspec.Struct, forbid_unknown_fields=True):
    """One `channels.<name>` entry of a calibration file: its fit (none: the profile's) and residual."""

    gain: Finite | None = None
    offset: Finite = 0.0
    residual_deg: float = math.nan  # a report: not read


class _CalibrationFile(msgspec.Struct, forbid_unknown_fields=True):
    """A calibration file (app/glove/calibration.py writes it); poses, undetermined, never_moved, the
    residuals, redo, held_to_range and range_unmet are its report (not read)."""

    profile: str
    channels: dict[str, _ChannelCalibration] = msgspec.field(default_factory=dict)
    coupling: Annotated[
        dict[str, Annotated[dict[str, Finite], msgspec.Meta(description="a table of channel = weight")]],
        msgspec.Meta(description="a table of joint tables"),
    ] = msgspec.field(default_factory=dict)
    poses: dict[str, int] = msgspec.field(default_factory=dict)
    undetermined: list[str] = msgspec.field(default_factory=list)
    never_moved: list[str] = msgspec.field(default_factory=list)
    residual_deg: dict[str, float] = msgspec.field(default_factory=dict)
    # written since the fit respects the range of motion; a file without them (an older handmap's) reads the same
    pose_residual_deg: dict[str, dict[str, float]] = msgspec.field(default_factory=dict)
    redo: dict[str, dict[str, float]] = msgspec.field(default_factory=dict)
    held_to_range: dict[str, float] = msgspec.field(default_factory=dict)
    range_unmet: bool = False


def parse_calibration(data: dict[str, Any], path: str | Path, profile: GloveProfile) -> Calibration:
    """Validate a calibration's TOML table against `profile`; every error names path and the key."""
    if data.get("profile") != profile.name:
        raise GloveProfileError(
            f"{path}: profile: this calibration is for glove profile {data.get('profile')!r}, not {profile.name!r}; "
            f"calibrate {profile.name} with handmap calibrate"
        )

    def fail(key: str, why: str) -> GloveProfileError:
        return GloveProfileError(f"{path}: {key}: {why}")

    calibration = decode_table(data, _CalibrationFile, fail, _shown, valid="valid")
    gains, offsets = {}, {}
    for ch, entry in calibration.channels.items():
        if ch not in profile.channels:
            raise fail(f"channels.{ch}", f"unknown channel; valid: {', '.join(profile.channels)}")
        if entry.gain is not None:
            gains[ch], offsets[ch] = entry.gain, entry.offset
    for joint, weights in calibration.coupling.items():
        if joint not in JOINT_NAMES:
            raise fail(f"coupling.{joint}", str(UnknownJoint(joint, JOINT_NAMES)))
        allowed = profile.joints[joint].coupling
        for ch in weights:
            if ch not in allowed:
                raise fail(
                    f"coupling.{joint}.{ch}", f"the profile couples {joint} only with {', '.join(allowed) or 'nothing'}"
                )
    return Calibration(
        gains, offsets, {joint: dict(weights) for joint, weights in calibration.coupling.items() if weights}
    )


def read_toml(path: Path) -> dict[str, Any]:
    """A TOML file's table; raises GloveProfileError naming the file when it cannot be read or parsed."""
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise GloveProfileError(f"{path}: cannot read: {e.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise GloveProfileError(f"{path}: not a TOML file: {e}") from None
