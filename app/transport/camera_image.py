"""The camera picture message on `<prefix>/<hand>/camera/image` (REFERENCE.md section 9): one JPEG and
where the tracking stands, from `handmap camera` to the dashboard.

Wire shape (UTF-8 JSON object, Zenoh encoding `application/json`):

    {"stamp": <float s>, "seq": <int >= 0>, "source": "video.mp4" | "camera 0", "frame": <int >= 0>,
     "t_source": <float s>, "tracked": <bool>, "frames": <int>, "no_hand": <int>,
     "calibrating": <int>, "jpeg": "<base64 of a JPEG file>"}

`frame` is the index of the pictured frame in its source, `t_source` its time there; `tracked` says
whether that frame gave a hand; `frames` and `no_hand` count the frames read and those without a
usable hand so far; `calibrating` is the number of open-hand frames the calibration still waits for
(0 once calibrated). `decode_camera_image` raises only `DecodeError`, like the joint codec.
"""

from __future__ import annotations

import base64
import binascii
import math
from dataclasses import dataclass
from typing import Any

import orjson

from app.transport.codec import DecodeError, Reject

MAX_IMAGE_BYTES = 1024 * 1024  # a 320 px wide JPEG is ~15 KiB; anything above 1 MiB is rejected unread
JPEG_MAGIC = b"\xff\xd8\xff"
_COUNTS = ("seq", "frame", "frames", "no_hand", "calibrating")


@dataclass(frozen=True)
class CameraImage:
    """One camera picture and the tracking counters at that frame."""

    stamp: float  # time.time() at publication [s]
    seq: int  # 0, 1, 2, ... per camera run
    source: str  # what is filmed from: the video file's name or "camera N"
    frame: int  # index of this frame in the source
    t_source: float  # time of this frame in the source [s]
    tracked: bool  # this frame gave a hand
    frames: int  # frames read so far
    no_hand: int  # frames so far without a usable hand
    calibrating: int  # open-hand frames the calibration still needs (0: calibrated)
    jpeg: bytes  # the picture, a JPEG file, landmarks drawn


def encode_camera_image(image: CameraImage) -> bytes:
    """-> UTF-8 JSON bytes (the JPEG in base64)."""
    fields = {name: getattr(image, name) for name in CameraImage.__dataclass_fields__}
    fields["jpeg"] = base64.b64encode(image.jpeg).decode("ascii")
    return orjson.dumps(fields)


def decode_camera_image(payload: bytes) -> CameraImage:
    """UTF-8 JSON bytes -> CameraImage; raises DecodeError naming the field that is wrong."""
    if len(payload) > MAX_IMAGE_BYTES:
        raise DecodeError(Reject.TOO_LARGE, f"{len(payload)} bytes; at most {MAX_IMAGE_BYTES} are read")
    try:
        obj = orjson.loads(payload)
    except orjson.JSONDecodeError as e:
        raise DecodeError(Reject.MALFORMED_JSON, str(e)) from None
    if not isinstance(obj, dict):
        raise DecodeError(Reject.NOT_OBJECT, f"expected a JSON object, got {type(obj).__name__}")
    missing = [name for name in CameraImage.__dataclass_fields__ if name not in obj]
    if missing:
        raise DecodeError(Reject.MISSING_FIELD, f"missing {', '.join(missing)}")
    for name in _COUNTS:
        value = obj[name]
        _expect(obj, name, isinstance(value, int) and not isinstance(value, bool) and value >= 0, "an integer >= 0")
    for name in ("stamp", "t_source"):
        value = obj[name]
        number = isinstance(value, int | float) and not isinstance(value, bool)
        _expect(obj, name, number and math.isfinite(value), "a finite number")
    _expect(obj, "tracked", isinstance(obj["tracked"], bool), "true or false")
    _expect(obj, "source", isinstance(obj["source"], str), "a string")
    _expect(obj, "jpeg", isinstance(obj["jpeg"], str), "a base64 string")
    try:
        jpeg = base64.b64decode(obj["jpeg"], validate=True)
    except (binascii.Error, ValueError) as e:
        raise DecodeError(Reject.BAD_TYPE, f"jpeg: not base64: {e}") from None
    if not jpeg.startswith(JPEG_MAGIC):
        raise DecodeError(Reject.BAD_TYPE, "jpeg: not a JPEG file (it starts with FF D8 FF)")
    return CameraImage(
        stamp=float(obj["stamp"]), seq=obj["seq"], source=obj["source"], frame=obj["frame"],
        t_source=float(obj["t_source"]), tracked=obj["tracked"], frames=obj["frames"],
        no_hand=obj["no_hand"], calibrating=obj["calibrating"], jpeg=jpeg,
    )  # fmt: skip


def _expect(obj: dict[str, Any], name: str, ok: bool, what: str) -> None:
    if not ok:
        raise DecodeError(Reject.BAD_TYPE, f"{name}: expected {what}, got {obj[name]!r:.40}")
