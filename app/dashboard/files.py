"""The only files a browser can reach: recordings (CSV, MCAP) in the recordings directory, chosen by name,
and uploads.

A browser never sends a path. It picks a name from the list the server offers
(`RecordingFiles.names`), and because a client can put any string on the websocket, the server
resolves that name again (`RecordingFiles.resolve`): a plain `*.csv` or `*.mcap` name directly inside the
directory, a regular file (a symlink only if it stays inside), at most `MAX_FILE_BYTES`. Anything
else is refused with a `FileRefused` that says why and what would have worked. Uploads are
written under names the server makes into one temporary directory per server (`UploadDir`),
removed when the dashboard stops or the process exits.
"""

from __future__ import annotations

import shutil
import tempfile
import threading
import weakref
from pathlib import Path

from app.dashboard.assets import DashboardError

MAX_FILE_BYTES = 64 * 2**20  # largest upload, replayed recording or download [bytes]
SUFFIXES = (".csv", ".mcap")  # the recordings offered for replay
KEEP_UPLOADS = 4  # uploads kept in the temporary directory (older ones are removed)
_SHOWN_CHARS = 60


class FileRefused(DashboardError):
    """A file name or an upload the dashboard will not use (says why)."""


def shown(name: str) -> str:
    """A client-sent name made safe to show in the panel's markdown: printable, short, quoted."""
    safe = "".join(c if c.isalnum() or c in "._-/ " else "?" for c in name[:_SHOWN_CHARS])
    return f"'{safe}{'...' if len(name) > _SHOWN_CHARS else ''}'"


def check_size(n_bytes: int, what: str) -> None:
    """Refuse more than MAX_FILE_BYTES."""
    if n_bytes > MAX_FILE_BYTES:
        raise FileRefused(f"{what} has {n_bytes / 2**20:.1f} MiB; the limit is {MAX_FILE_BYTES // 2**20} MiB")


class RecordingFiles:
    """The recordings (SUFFIXES) directly in one directory, offered and resolved by name."""

    def __init__(self, directory: Path | str) -> None:
        self.directory = Path(directory)

    def names(self) -> list[str]:
        """The names `resolve` accepts, newest first (by modification time)."""
        try:
            entries = [p for p in self.directory.iterdir() if p.suffix in SUFFIXES]
        except OSError:  # not created yet
            return []
        usable = []
        for p in entries:
            try:
                usable.append((self.resolve(p.name).stat().st_mtime, p.name))
            except (FileRefused, OSError):
                continue
        return [name for _, name in sorted(usable, reverse=True)]

    def resolve(self, name: str) -> Path:
        """The file of a listed name, or FileRefused naming the problem."""
        hint = "choose a name from the list (e.g. handmap-20260101-120000.csv)"
        if not isinstance(name, str) or not name:
            raise FileRefused(f"no recording chosen; {hint}")
        if "\0" in name:
            raise FileRefused(f"{shown(name)} contains a NUL byte; {hint}")
        if name.startswith(("/", "\\")) or (len(name) > 1 and name[1] == ":"):
            raise FileRefused(f"{shown(name)} is an absolute path; paths are refused, {hint}")
        if "/" in name or "\\" in name or name in (".", ".."):
            raise FileRefused(f"{shown(name)} names a directory or '..'; only names in {self.directory}: {hint}")
        if not name.endswith(SUFFIXES):
            raise FileRefused(f"{shown(name)} is not a .csv or .mcap file; {hint}")
        candidate = self.directory / name
        try:
            is_file = candidate.is_file()
        except OSError as e:  # e.g. a name too long for the file system (ENAMETOOLONG)
            raise FileRefused(f"{shown(name)}: {e.strerror}; {hint}") from None
        if not is_file:
            raise FileRefused(f"{shown(name)} is not a file in {self.directory}; {hint}")
        try:
            root, target = self.directory.resolve(strict=True), candidate.resolve(strict=True)
        except OSError as e:
            raise FileRefused(f"{shown(name)}: {e.strerror}; {hint}") from None
        if target.parent != root:
            raise FileRefused(f"{shown(name)} is a symlink pointing out of {self.directory}; {hint}")
        check_size(target.stat().st_size, shown(name))
        return target


class UploadDir:
    """One temporary directory for this server's uploads; removed by close() or at exit. Thread-safe."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._path: Path | None = None
        self._count = 0
        self._finalizer: weakref.finalize | None = None

    @property
    def path(self) -> Path | None:
        """The directory (None until the first upload, and after close)."""
        return self._path

    def save(self, content: bytes) -> Path:
        """Write an upload under a name the server makes (upload-<n>.csv); keeps the newest KEEP_UPLOADS."""
        check_size(len(content), "the upload")
        with self._lock:
            if self._path is None:
                self._path = Path(tempfile.mkdtemp(prefix="handmap-uploads-"))
                self._finalizer = weakref.finalize(self, shutil.rmtree, self._path, ignore_errors=True)
            self._count += 1
            target = self._path / f"upload-{self._count}.csv"
            target.write_bytes(content)
            (self._path / f"upload-{self._count - KEEP_UPLOADS}.csv").unlink(missing_ok=True)
        return target

    def close(self) -> None:
        """Remove the directory and every upload in it. Idempotent."""
        with self._lock:
            if self._finalizer is not None:
                self._finalizer()
            self._path = self._finalizer = None
