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
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from app.errors import GloveProfileError, UnknownJoint
from app.joints import JOINT_NAMES, N_JOINTS
from app.paths import shipped

PROFILES_DIR = shipped("hand_models") / "gloves"
UNITS = {"deg": 1.0, "rad": 180.0 / math.pi, "raw": 1.0}  # channel unit -> degrees per unit of the weights
_TOP_KEYS = {"name", "description", "source", "channel_unit", "channels", "joints"}
_JOINT_KEYS = {"channel", "sign", "scale", "combine", "coupling", "offset_deg"}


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


def parse_profile(data: dict[str, Any], path: Path) -> GloveProfile:
    """Validate a profile's TOML table; every error names the file and the key, and what would fit."""

    def fail(key: str, why: str) -> GloveProfileError:
        return GloveProfileError(f"{path}: {key}: {why}")

    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise fail(unknown[0], f"unknown key; valid: {', '.join(sorted(_TOP_KEYS))}")
    for key in ("name", "channels", "joints"):
        if key not in data:
            raise fail(key, "missing")
    unit = data.get("channel_unit", "deg")
    if unit not in UNITS:
        raise fail("channel_unit", f"{unit!r}: expected one of {', '.join(UNITS)}")
    channels = data["channels"]
    if not isinstance(channels, list) or not channels or not all(isinstance(c, str) and c for c in channels):
        raise fail("channels", 'expected a non-empty list of channel names, e.g. ["IndexMPJ", "IndexPIJ"]')
    twice = sorted({c for c in channels if channels.count(c) > 1})
    if twice:
        raise fail("channels", f"{', '.join(twice)} listed twice; each channel once")
    table = data["joints"]
    if not isinstance(table, dict):
        raise fail("joints", "expected a table: one entry per canonical joint")
    extra = [j for j in table if j not in JOINT_NAMES]
    if extra:
        raise fail(f"joints.{extra[0]}", f"unknown joint; valid: {', '.join(JOINT_NAMES)}")
    missing = [j for j in JOINT_NAMES if j not in table]
    if missing:
        raise fail("joints", f"missing {', '.join(missing)}; give every canonical joint (a held one as {{}})")
    factor = UNITS[unit]
    joints = {name: _joint_source(table[name], f"joints.{name}", channels, factor, fail) for name in JOINT_NAMES}
    for key in ("name", "description", "source"):
        if not isinstance(data.get(key, ""), str):
            raise fail(key, "expected a string")
    return GloveProfile(
        name=data["name"],
        description=data.get("description", ""),
        source=data.get("source", ""),
        channel_unit=unit,
        channels=tuple(channels),
        joints=joints,
        path=path,
    )


def _joint_source(entry: Any, key: str, channels: list[str], factor: float, fail: Any) -> JointSource:
    """One `joints.<name>` entry -> its JointSource, weights in degrees per channel unit."""
    if not isinstance(entry, dict):
        raise fail(key, 'expected a table, e.g. { channel = "IndexMPJ", sign = -1, scale = 1.0 }')
    unknown = sorted(set(entry) - _JOINT_KEYS)
    if unknown:
        raise fail(f"{key}.{unknown[0]}", f"unknown key; valid: {', '.join(sorted(_JOINT_KEYS))}")

    def number(k: str, value: Any) -> float:
        return finite(value, fail, f"{key}.{k}")

    def weights(k: str) -> dict[str, float]:
        table = entry.get(k, {})
        if not isinstance(table, dict):
            raise fail(f"{key}.{k}", "expected a table of channel = weight, e.g. { MiddleIndexAb = -0.5 }")
        for ch in table:
            if ch not in channels:
                raise fail(f"{key}.{k}.{ch}", f"unknown channel; valid: {', '.join(channels)}")
        return {ch: number(f"{k}.{ch}", w) * factor for ch, w in table.items()}

    if "channel" in entry and "combine" in entry:
        raise fail(key, "give either channel (with sign and scale) or combine, not both")
    terms = weights("combine")
    if "channel" in entry:
        ch = entry["channel"]
        if ch not in channels:
            raise fail(f"{key}.channel", f"unknown channel {ch!r}; valid: {', '.join(channels)}")
        sign = entry.get("sign", 1)
        if sign not in (1, -1) or isinstance(sign, bool):
            raise fail(f"{key}.sign", f"expected 1 or -1, got {sign!r}")
        scale = number("scale", entry.get("scale", 1.0))
        if not scale > 0:
            raise fail(f"{key}.scale", f"expected a positive number (the sign goes in sign), got {scale}")
        terms = {ch: sign * scale * factor}
    elif "sign" in entry or "scale" in entry:
        raise fail(key, "sign and scale go with channel")
    coupling = weights("coupling")
    both = sorted(set(terms) & set(coupling))
    if both:
        raise fail(f"{key}.coupling.{both[0]}", "is also a term of this joint; a channel is one or the other")
    return JointSource(terms, coupling, number("offset_deg", entry.get("offset_deg", 0.0)))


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


def parse_calibration(data: dict[str, Any], path: str | Path, profile: GloveProfile) -> Calibration:
    """Validate a calibration's TOML table against `profile`; every error names path and the key."""
    if data.get("profile") != profile.name:
        raise GloveProfileError(
            f"{path}: profile: this calibration is for glove profile {data.get('profile')!r}, not {profile.name!r}; "
            f"calibrate {profile.name} with handmap calibrate"
        )

    def fail(key: str, why: str) -> GloveProfileError:
        return GloveProfileError(f"{path}: {key}: {why}")

    def number(where: str, value: Any) -> float:
        return finite(value, fail, where)

    def table(where: str, value: Any) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise fail(where, f"expected a table, got {value!r}")
        return value

    gains, offsets = {}, {}
    for ch, entry in table("channels", data.get("channels", {})).items():
        if ch not in profile.channels:
            raise GloveProfileError(f"{path}: channels.{ch}: unknown channel; valid: {', '.join(profile.channels)}")
        if isinstance(entry, dict) and "gain" in entry:
            gains[ch] = number(f"channels.{ch}.gain", entry["gain"])
            offsets[ch] = number(f"channels.{ch}.offset", entry.get("offset", 0.0))
    coupling: dict[str, dict[str, float]] = {}
    for joint, weights in table("coupling", data.get("coupling", {})).items():
        if joint not in JOINT_NAMES:
            raise GloveProfileError(f"{path}: coupling.{joint}: {UnknownJoint(joint, JOINT_NAMES)}")
        allowed = profile.joints[joint].coupling
        for ch, w in table(f"coupling.{joint}", weights).items():
            if ch not in allowed:
                couples = ", ".join(allowed) or "nothing"
                raise GloveProfileError(
                    f"{path}: coupling.{joint}.{ch}: the profile couples {joint} only with {couples}"
                )
            coupling.setdefault(joint, {})[ch] = number(f"coupling.{joint}.{ch}", w)
    return Calibration(gains, offsets, coupling)


def finite(value: Any, fail: Callable[[str, str], GloveProfileError], key: str) -> float:
    """A TOML value that must be a finite number (a bool is not one); else fail(key, why) is raised."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise fail(key, f"expected a finite number, got {value!r}")
    return float(value)


def read_toml(path: Path) -> dict[str, Any]:
    """A TOML file's table; raises GloveProfileError naming the file when it cannot be read or parsed."""
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise GloveProfileError(f"{path}: cannot read: {e.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise GloveProfileError(f"{path}: not a TOML file: {e}") from None
