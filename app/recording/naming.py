"""Recording file names: `<directory>/handmap-YYYYmmdd-HHMMSS.<ext>` (-2, -3, ... within one second), never
overwriting an existing file and never following a planted symlink."""

from __future__ import annotations

import itertools
import time
from pathlib import Path
from typing import IO

from app.errors import HandmapError


class RecordingFileError(HandmapError):
    """A recording file that cannot be created (names the path and what would work)."""


def open_new_recording(directory: Path, suffix: str, *, binary: bool) -> tuple[IO, Path]:
    """A new file in directory (created if missing) named after the local time, open for writing
    ("xb" or "x" with newline=""); raises RecordingFileError saying why not."""
    stem = time.strftime("handmap-%Y%m%d-%H%M%S")
    try:
        directory.mkdir(parents=True, exist_ok=True)
        for n in itertools.count(1):
            target = directory / (f"{stem}{suffix}" if n == 1 else f"{stem}-{n}{suffix}")
            try:
                return (target.open("xb") if binary else target.open("x", newline="")), target
            except FileExistsError:
                continue
    except OSError as e:
        raise RecordingFileError(
            f"cannot record to {directory}: {e.strerror}; start with --recordings DIR (writable)"
        ) from None
    raise AssertionError("unreachable")  # itertools.count never ends


def open_recording(path: Path) -> IO[bytes]:
    """path, a file that does not exist yet, open for binary writing; raises RecordingFileError."""
    try:
        return path.open("xb")
    except FileExistsError:
        raise RecordingFileError(f"{path}: exists; recordings are never overwritten, give a new name") from None
    except OSError as e:
        raise RecordingFileError(f"{path}: cannot write: {e.strerror}; pick a file in a writable directory") from None
