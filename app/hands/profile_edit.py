"""Rewriting the offsets of a profile.toml in place, every other line and comment kept (`handmap robots fit --write`).

A driven joint's table `[joint."NAME"]` gets `offset_deg = V`: its existing offset_deg line is
replaced, or one is added as the table's last line. The new text is parsed as a profile before it is
returned, so a file is never written that would not load with the offsets asked for.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import numpy as np

from app.errors import ModelError
from app.hands.profile import parse_profile

_TABLE = re.compile(r'^\s*\[\s*joint\s*\.\s*(?:"([^"]+)"|([A-Za-z0-9_-]+))\s*\]')
_OFFSET = re.compile(r"^\s*offset_deg\s*=")
NOTE = "fitted by `handmap robots fit`"


def with_offsets_text(text: str, path: Path, offsets_deg: dict[str, float]) -> str:
    """The profile text with offset_deg = offsets_deg[name] (rounded to 0.01 deg) in each named joint's
    table; path: where the profile lives (its URDF is found from there). Raises ModelError."""
    lines = text.splitlines(keepends=True)
    starts = {}
    for i, line in enumerate(lines):
        m = _TABLE.match(line)
        if m:
            starts[m.group(1) or m.group(2)] = i
    missing = [name for name in offsets_deg if name not in starts]
    if missing:
        raise ModelError(f'{path}: no [joint."NAME"] table for {", ".join(missing)}; tables: {", ".join(starts)}')
    for name in sorted(offsets_deg, key=lambda n: -starts[n]):  # bottom up: earlier line numbers stay valid
        start = starts[name]
        end = next((i for i in range(start + 1, len(lines)) if lines[i].lstrip().startswith("[")), len(lines))
        new = f"offset_deg = {round(float(offsets_deg[name]), 2)}  # {NOTE}\n"
        current = [i for i in range(start + 1, end) if _OFFSET.match(lines[i])]
        if current:
            lines[current[0]] = new
        else:
            last = max(i for i in range(start, end) if lines[i].strip())
            if not lines[last].endswith("\n"):
                lines[last] += "\n"
            lines.insert(last + 1, new)
    out = "".join(lines)
    try:
        profile = parse_profile(tomllib.loads(out), path)
    except tomllib.TOMLDecodeError as e:
        raise ModelError(f"{path}: the rewritten profile is not TOML ({e}); the file was left as it was") from None
    for name, value in offsets_deg.items():
        if abs(np.degrees(profile.joints[name].offset) - value) > 0.006:
            raise ModelError(f"{path}: {name}'s offset reads {np.degrees(profile.joints[name].offset):g} deg after "
                             f"rewriting, not {value:g}; the file was left as it was")  # fmt: skip
    return out
