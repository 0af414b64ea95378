"""Raw glove channels: recordings as CSV (REFERENCE.md section 10), live samples as JSON over Zenoh (section 9).

Raw CSV: `t` [s], then one column per channel under the profile's names (extra columns are
ignored; every channel the profile reads must be there), optionally a text column labelling the
calibration poses. Raw JSON, one sample per message, in either of two shapes:

    {"t": 12.25, "channels": {"IndexMPJ": 131.0, "IndexPIJ": 96.5, ...}}
    {"t": 12.25, "names": ["IndexMPJ", "IndexPIJ", ...], "values": [131.0, 96.5, ...]}

`t` is the sender's time [s]; every channel the profile reads must be given, names it does not
know are refused (with the valid ones), values must be finite numbers. A bad message is counted and
logged at a limited rate by the mailbox that decodes it; it never stops the node.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from app.errors import GloveProfileError, TrajectoryFileError
from app.glove.profile import GloveProfile, load_calibration, load_profile
from app.trajectory import numeric_columns, read_table
from app.transport.codec import DecodeError, Reject, decode_json_object


@dataclass(frozen=True, eq=False)
class RawRecording:
    """t (T,) [s]; values (T, n) in the order of `channels` (the profile's used ones); labels (T,) or None."""

    t: np.ndarray
    channels: tuple[str, ...]
    values: np.ndarray
    labels: list[str] | None


def read_raw(path: str | Path, profile: GloveProfile, label_column: str | None = None) -> RawRecording:
    """Read a raw CSV for `profile`; raises GloveProfileError (columns that do not match the profile)
    or TrajectoryFileError (the CSV itself: row and column)."""
    path = Path(path)
    header, rows = read_table(path)
    used = profile.used
    missing = [c for c in used if c not in header]
    if missing:
        raise GloveProfileError(
            f"{path}: row 1: missing channel columns {', '.join(missing)} of glove profile {profile.name!r}; "
            f"expected t, {', '.join(used)} (got {', '.join(header)})"
        )
    labels = None
    if label_column is not None:
        if label_column not in header:
            raise GloveProfileError(
                f"{path}: row 1: no label column {label_column!r}; the columns are {', '.join(header)}"
            )
        at = header.index(label_column)
        labels = [row[at].strip() for row in rows]
    try:
        data = numeric_columns(path, header, rows, ("t", *used))
    except TrajectoryFileError as e:
        raise GloveProfileError(str(e)) from None
    return RawRecording(data[:, 0], used, data[:, 1:], labels)


def write_raw(path: str | Path, recording: RawRecording, label_column: str = "pose") -> None:
    """Write a recording as the raw CSV `read_raw` reads: t, its channels and (if labelled) label_column,
    numbers exactly (repr of each float, so a fit of the file repeats a fit of the recording)."""
    try:
        with Path(path).open("w", newline="", encoding="utf-8") as fh:
            writer = csv.writer(fh)
            writer.writerow(["t", *recording.channels, *([label_column] if recording.labels is not None else [])])
            for i, t in enumerate(recording.t):
                label = [] if recording.labels is None else [recording.labels[i]]
                writer.writerow([repr(float(t)), *(repr(float(v)) for v in recording.values[i]), *label])
    except OSError as e:
        raise GloveProfileError(f"{path}: cannot write: {e.strerror}") from None


@dataclass(frozen=True, slots=True)
class RawSample:
    """One live sample: t [s] (the sender's time), values (n,) in the profile's used order."""

    t: float
    values: np.ndarray


def raw_decoder(profile: GloveProfile) -> Callable[[bytes], RawSample]:
    """payload -> RawSample for `profile`, raising only DecodeError (the mailbox counts its reason)."""
    used = profile.used
    known = set(profile.channels)
    valid = ", ".join(profile.channels)

    def number(value: object, what: str) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise DecodeError(Reject.BAD_TYPE, f"{what}: expected a number, got {type(value).__name__}")
        if not math.isfinite(value):
            raise DecodeError(Reject.NOT_FINITE, f"{what}: {value} is not finite")
        return float(value)

    def decode(payload: bytes) -> RawSample:
        msg = decode_json_object(payload)
        if "t" not in msg:
            raise DecodeError(Reject.MISSING_FIELD, 'no "t" (the sample time [s])')
        if "channels" in msg:
            channels = msg["channels"]
            if not isinstance(channels, dict):
                raise DecodeError(Reject.BAD_TYPE, '"channels": expected an object {name: value}')
        elif "names" in msg and "values" in msg:
            names, values = msg["names"], msg["values"]
            if not isinstance(names, list) or not isinstance(values, list):
                raise DecodeError(Reject.BAD_TYPE, '"names" and "values": expected two lists')
            if len(names) != len(values):
                raise DecodeError(Reject.WRONG_LENGTH, f"{len(names)} names but {len(values)} values")
            if not all(isinstance(n, str) for n in names):
                raise DecodeError(Reject.BAD_TYPE, '"names": expected strings')
            if len(set(names)) != len(names):
                raise DecodeError(Reject.DUPLICATE_NAME, "a channel is named twice")
            channels = dict(zip(names, values, strict=True))
        else:
            raise DecodeError(Reject.MISSING_FIELD, 'expected "channels": {name: value} or "names" + "values"')
        unknown = [n for n in channels if n not in known]
        if unknown:
            raise DecodeError(Reject.UNKNOWN_NAME, f"unknown channel {unknown[0]!r}; valid: {valid}")
        missing = [c for c in used if c not in channels]
        if missing:
            raise DecodeError(Reject.MISSING_FIELD, f"missing channels {', '.join(missing)}")
        values = np.array([number(channels[c], c) for c in used])
        return RawSample(number(msg["t"], "t"), values)

    return decode


def raw_angles(
    path: str | Path, profile: str | Path | GloveProfile, calibration: str | Path | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """A raw CSV through a glove profile (and its calibration file) -> t (T,) [s], theta (T, 20) [rad]."""
    glove = profile if isinstance(profile, GloveProfile) else load_profile(profile)
    recording = read_raw(path, glove)
    fitted = None if calibration is None else load_calibration(calibration, glove)
    return recording.t, glove.channel_map(fitted)(recording.values)
