"""The files a browser can reach (app/dashboard/files.py): names in the recordings directory, uploads."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from app.dashboard.files import KEEP_UPLOADS, MAX_FILE_BYTES, FileRefused, RecordingFiles, UploadDir, shown


@pytest.fixture
def recordings(tmp_path: Path) -> RecordingFiles:
    directory = tmp_path / "recordings"
    directory.mkdir()
    (directory / "handmap-20260101-120000.csv").write_text("t\n")
    (directory / "b.csv").write_text("t\n")
    os.utime(directory / "b.csv", (1e9, 1e9))  # older
    (directory / "notes.txt").write_text("not a csv")
    (directory / "sub").mkdir()
    (directory / "sub" / "inner.csv").write_text("t\n")
    (tmp_path / "secret.csv").write_text("t\nsecret\n")
    (directory / "inside-link.csv").symlink_to(directory / "b.csv")
    (directory / "outside-link.csv").symlink_to(tmp_path / "secret.csv")
    (directory / "dangling.csv").symlink_to(tmp_path / "missing.csv")
    return RecordingFiles(directory)


def test_the_list_holds_the_csv_files_that_resolve_newest_first(recordings):
    names = recordings.names()
    assert names[0] == "handmap-20260101-120000.csv"
    assert set(names) == {"handmap-20260101-120000.csv", "b.csv", "inside-link.csv"}
    for name in names:
        assert recordings.resolve(name).parent == recordings.directory.resolve()
    assert RecordingFiles(recordings.directory / "not-there").names() == []


def test_mcap_recordings_are_offered_and_resolve_too(recordings):
    (recordings.directory / "handmap-20260101-130000.mcap").write_bytes(b"")
    assert "handmap-20260101-130000.mcap" in recordings.names()
    assert recordings.resolve("handmap-20260101-130000.mcap").suffix == ".mcap"


@pytest.mark.parametrize(
    ("name", "reason"),
    [
        ("../secret.csv", "names a directory or '..'"),
        ("..", "names a directory or '..'"),
        ("sub/inner.csv", "names a directory or '..'"),
        ("..\\secret.csv", "names a directory or '..'"),
        ("/etc/passwd", "is an absolute path"),
        ("C:\\secret.csv", "is an absolute path"),
        ("outside-link.csv", "symlink pointing out of"),
        ("b.csv\0.txt", "contains a NUL byte"),
        ("notes.txt", "is not a .csv or .mcap file"),
        ("dangling.csv", "is not a file in"),
        ("missing.csv", "is not a file in"),
        ("", "no recording chosen"),
        ("a" * 5000 + ".csv", "File name too long"),  # an OSError of the file system, not a traceback
    ],
)
def test_names_that_leave_the_directory_or_are_no_recording_are_refused_with_the_reason(recordings, name, reason):
    with pytest.raises(FileRefused, match=reason.replace(".", r"\.")) as refused:
        recordings.resolve(name)
    assert "choose a name from the list" in str(refused.value)


def test_a_file_over_the_limit_is_refused(recordings):
    big = recordings.directory / "big.csv"
    with big.open("wb") as fh:
        fh.truncate(MAX_FILE_BYTES + 1)  # sparse: no disk space used
    with pytest.raises(FileRefused, match="the limit is 64 MiB"):
        recordings.resolve("big.csv")
    assert "big.csv" not in recordings.names()


def test_client_names_are_shown_without_markup_or_control_characters():
    assert shown("<img src=x onerror=alert(1)>*\0") == "'?img src?x onerror?alert?1????'"
    assert shown("a" * 100) == "'" + "a" * 60 + "...'"


def test_uploads_get_server_names_in_one_temporary_directory_removed_on_close():
    uploads = UploadDir()
    assert uploads.path is None
    paths = [uploads.save(f"t\n{i}\n".encode()) for i in range(KEEP_UPLOADS + 2)]
    directory = uploads.path
    assert directory is not None and all(p.parent == directory for p in paths)
    assert [p.name for p in paths[:2]] == ["upload-1.csv", "upload-2.csv"]
    assert sorted(directory.iterdir()) == sorted(paths[-KEEP_UPLOADS:])  # the oldest are removed
    assert paths[-1].read_bytes() == f"t\n{KEEP_UPLOADS + 1}\n".encode()
    with pytest.raises(FileRefused, match=r"the upload has 64\.0 MiB; the limit is 64 MiB"):
        uploads.save(b"x" * (MAX_FILE_BYTES + 1))
    uploads.close()
    assert not directory.exists() and uploads.path is None
    uploads.close()  # idempotent
