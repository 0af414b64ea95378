"""The camera panel: the newest picture of `handmap camera` (`<prefix>/<hand>/camera/image`, the
tracked hand drawn on it) and the camera's line and warnings in the status panel.

The panel ("Camera", above the status) stays hidden until the first picture arrives, so a glove user
never sees it. Pictures come through a newest-wins mailbox, decoded strictly on the Zenoh thread: a
payload that is not the message of app/transport/camera_image.py, or whose JPEG does not decode, is
counted (the status panel's rejected messages) and logged at a limited rate, and the last good
picture stays. The dashboard thread only shows the newest one.
"""

from __future__ import annotations

import contextlib
from typing import Any

import imageio.v3 as iio
import numpy as np

from app.transport.camera_image import MAX_IMAGE_BYTES, CameraImage, decode_camera_image
from app.transport.codec import DecodeError, Reject
from app.transport.keys import Keys
from app.transport.mailbox import Mailbox
from app.transport.session import Session

SILENT_AFTER_S = 2.0  # a camera quiet for longer is reported as gone


def decode_picture(payload: bytes) -> tuple[CameraImage, np.ndarray]:
    """Payload -> (the message, its (H, W, 3) uint8 RGB pixels); raises DecodeError."""
    message = decode_camera_image(payload)
    try:
        pixels = iio.imread(message.jpeg, extension=".jpg", mode="RGB")  # a grey JPEG too
    except Exception as e:  # imageio raises what its plugin raises (OSError, SyntaxError, ValueError, ...)
        raise DecodeError(Reject.BAD_TYPE, f"jpeg: does not decode: {e}") from None
    return message, pixels


class CameraPanel:
    """The camera's picture in the GUI; built, updated and read by the dashboard thread."""

    def __init__(self, server: Any, keys: Keys, title: str = "Camera", order: float | None = None) -> None:
        """order: its place in the panel (viser's; None: after what was built before it)."""
        self.keys = keys
        self.pictures: Mailbox[tuple[CameraImage, np.ndarray]] = Mailbox(
            decode_picture, name=keys.camera_image, max_payload_bytes=MAX_IMAGE_BYTES
        )
        self.folder = server.gui.add_folder(title, visible=False, order=order)
        with self.folder:
            self.image = server.gui.add_image(np.zeros((180, 320, 3), np.uint8), format="jpeg")
        self._subscriber: Any = None

    def start(self, session: Session) -> None:
        self._subscriber = self.pictures.subscribe(session, self.keys.camera_image)

    def stop(self) -> None:
        if self._subscriber is not None:
            with contextlib.suppress(Exception):  # the session may be closed already
                self._subscriber.undeclare()
            self._subscriber = None
        self.pictures.close()

    def update(self) -> None:
        """Show the newest picture, if one came since the last call."""
        letter = self.pictures.take()
        if letter is None:
            return
        self.image.image = letter.value[1]
        if not self.folder.visible:
            self.folder.visible = True

    def status(self, now: float) -> tuple[str | None, list[str]]:
        """(the status panel's camera line, or None before any picture; warnings) at time.time() `now`."""
        letter = self.pictures.latest
        if letter is None:
            return None, []
        m = letter.value[0]
        age = max(0.0, now - letter.t_received)
        line = f"**Camera** {m.source}: frame {m.frame}, {m.frames} read, no hand in {m.no_hand}"
        warnings = []
        if age > SILENT_AFTER_S:
            warnings.append(
                f"no camera picture for {age:.0f} s on {self.keys.camera_image}: has `handmap camera` ended?"
            )
        if m.calibrating:
            warnings.append(f"camera calibrating: show the open, flat hand ({m.calibrating} frames to go)")
        elif not m.tracked:
            warnings.append(f"camera sees no hand ({m.no_hand} frames so far): the last good pose is held")
        return line, warnings
