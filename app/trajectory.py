"""Trajectory CSV files (REFERENCE.md section 8): `t` [s], then the 20 canonical joints [deg], extra columns allowed.

A trajectory is read from a CSV file or from a handmap MCAP recording (app/recording/mcap_file.py);
`trajectory_format` tells them apart by the extension. Numbers are written with 12 significant digits
(an angle of 100 deg to 1e-10 deg, a k of 1 to 1e-12).

Files are UTF-8 (a byte order mark is allowed); each column name appears once. Readers take
the 20 canonical joint columns (in any order) and ignore other columns (`k_*`, `D`,
`robot_*`, ...), so a recorded session or a `handmap map` output reads back as a trajectory.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from app.errors import TrajectoryFileError
from app.joints import JOINT_NAMES

FORMATS = {".csv": "csv", ".mcap": "mcap"}  # extension (any case) -> format


def trajectory_format(path: str | Path) -> str:
    """'csv' or 'mcap', by the file's extension; TrajectoryFileError naming both for any other."""
    kind = FORMATS.get(Path(path).suffix.lower())
    if kind is None:
        raise TrajectoryFileError(
            f"{path}: unknown trajectory format {Path(path).suffix or '(no extension)'!r}; give a trajectory "
            "CSV (.csv: t, then the 20 joints in degrees) or a handmap MCAP recording (.mcap)"
        )
    return kind


def read_trajectory(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a trajectory CSV -> t (T,) [s], theta (T, 20) [rad] in canonical order.

    Raises TrajectoryFileError naming the file, the row (1 = header) and the column.
    """
    path = Path(path)
    header, rows = read_table(path)
    missing = [n for n in JOINT_NAMES if n not in header]
    if missing:
        raise TrajectoryFileError(f"{path}: row 1: missing joint columns {', '.join(missing)}")
    data = numeric_columns(path, header, rows, ("t", *JOINT_NAMES))
    return data[:, 0], np.radians(data[:, 1:])


def read_table(path: Path) -> tuple[list[str], list[list[str]]]:
    """A CSV file whose first column is `t` [s] -> (header, data rows as text).

    Checks what every handmap CSV shares: UTF-8 (a byte order mark is allowed), a header starting
    with `t`, each column name once, every row as long as the header, at least one data row.
    Raises TrajectoryFileError naming the file and the row (1 = header).
    """
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise TrajectoryFileError(f"{path}: cannot read: {e.strerror}") from None
    try:
        text = raw.decode("utf-8-sig")  # a byte order mark (spreadsheet exports) is allowed
    except UnicodeDecodeError as e:
        line = raw.count(b"\n", 0, e.start) + 1
        raise TrajectoryFileError(
            f"{path}: row {line}: byte 0x{raw[e.start]:02x} is not UTF-8 text; save the file as UTF-8 (or ASCII) CSV"
        ) from None
    try:
        rows = list(csv.reader(io.StringIO(text, newline="")))
    except csv.Error as e:
        raise TrajectoryFileError(f"{path}: not a CSV text file: {e}") from None
    if not rows:
        raise TrajectoryFileError(f"{path}: empty file; expected a header row: t, {', '.join(JOINT_NAMES[:2])}, ...")
    header = [h.strip() for h in rows[0]]
    if not header or header[0] != "t":
        raise TrajectoryFileError(f"{path}: row 1: the first column must be 't' (seconds), got {header[:1]}")
    duplicates = {h: [i + 1 for i, g in enumerate(header) if g == h] for h in header if header.count(h) > 1}
    if duplicates:
        where = "; ".join(f"{h} in columns {', '.join(map(str, at))}" for h, at in duplicates.items())
        raise TrajectoryFileError(f"{path}: row 1: duplicate columns ({where}); each column name must appear once")
    for r, row in enumerate(rows[1:]):
        if len(row) != len(header):
            raise TrajectoryFileError(f"{path}: row {r + 2}: {len(row)} fields, the header has {len(header)}")
    if len(rows) == 1:
        raise TrajectoryFileError(f"{path}: no data rows after the header")
    return header, rows[1:]


def numeric_columns(path: Path, header: list[str], rows: list[list[str]], names: tuple[str, ...]) -> np.ndarray:
    """The columns `names` (the first must be `t`, which must increase) of read_table's rows -> (T, len(names)).

    Raises TrajectoryFileError naming the row and the column of a cell that is not a finite number.
    """
    columns = [header.index(n) for n in names]
    try:  # numpy's parser first, for speed
        data = np.array([[row[c] for c in columns] for row in rows], dtype=np.float64)
    except ValueError:
        data = np.full((len(rows), len(names)), np.nan)
    if not np.isfinite(data).all():  # a bad cell, named here (or text that float() reads and numpy does not)
        data = _cell_by_cell(path, rows, columns, names)
    t = data[:, 0]
    backwards = np.flatnonzero(np.diff(t) <= 0)
    if len(backwards):
        r = int(backwards[0]) + 3
        raise TrajectoryFileError(f"{path}: row {r}, column t: time must increase ({t[r - 3]} then {t[r - 2]})")
    return data


def _cell_by_cell(path: Path, rows: list[list[str]], columns: list[int], names: tuple[str, ...]) -> np.ndarray:
    """numeric_columns' cells one by one with float(): (T, len(names)), or TrajectoryFileError naming the
    row and the column of the first cell that is not a finite number."""
    data = np.empty((len(rows), len(names)))
    for r, row in enumerate(rows):
        for c, (col, name) in enumerate(zip(columns, names, strict=True)):
            text = row[col]
            try:
                value = float(text)
            except ValueError:
                raise TrajectoryFileError(f"{path}: row {r + 2}, column {name}: {text!r} is not a number") from None
            if not math.isfinite(value):
                raise TrajectoryFileError(f"{path}: row {r + 2}, column {name}: {text!r} is not finite")
            data[r, c] = value
    return data


def check_writable(path: str | Path) -> Path:
    """path, if a CSV can be written there (checked before a long job); raises TrajectoryFileError saying why not."""
    path = Path(path)
    parent = path.parent
    if path.is_dir():
        raise TrajectoryFileError(f"{path}: is a directory; give a file name, e.g. {path / 'robot.csv'}")
    if not parent.is_dir():
        what = "is not a directory" if parent.exists() else "does not exist"
        raise TrajectoryFileError(f"{path}: cannot write: the directory {parent} {what}; create it or pick another")
    if not os.access(parent if not path.exists() else path, os.W_OK):
        raise TrajectoryFileError(f"{path}: cannot write: permission denied; pick a file in a writable directory")
    return path


def write_trajectory(path: str | Path, t: np.ndarray, columns: Mapping[str, np.ndarray]) -> None:
    """Write t (T,) [s] and named columns, each (T,), as CSV; angle columns are expected in degrees.

    Raises TrajectoryFileError when the file cannot be written (naming the file and why).
    """
    names = ["t", *columns]
    table = np.column_stack([t, *columns.values()]) if columns else np.asarray(t)[:, None]
    row_format = ",".join(["%.12g"] * len(names)) + "\r\n"  # one format per row: csv.writer's line ending
    try:
        with Path(path).open("w", newline="") as fh:
            csv.writer(fh).writerow(names)
            fh.writelines(row_format % tuple(row) for row in table.tolist())
    except OSError as e:
        raise TrajectoryFileError(f"{path}: cannot write: {e.strerror}") from None


def joint_columns(theta: np.ndarray, prefix: str = "", names: tuple[str, ...] = JOINT_NAMES) -> dict[str, np.ndarray]:
    """theta (T, len(names)) [rad] -> {prefix + joint name: (T,) [deg]} in the order of names (default canonical)."""
    degrees = np.degrees(theta)
    return {f"{prefix}{name}": degrees[:, i] for i, name in enumerate(names)}
