"""The files generated from a hand model: URDF, MJCF, scene and meshes, as bytes, and writing them.

`generated_files` is pure (same hand.toml, same bytes); `write_generated` writes only the files
whose bytes changed and removes meshes in `assets/` that are no longer generated.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

from app.hands.body import body_plan
from app.hands.meshes import stl_bytes
from app.hands.mjcf import hand_mjcf_bytes, scene_mjcf_bytes
from app.hands.model import HandModel
from app.hands.urdf import ASSETS_DIR, urdf_bytes

log = logging.getLogger(__name__)


def generated_files(hand: HandModel) -> dict[str, bytes]:
    """Path relative to the model folder -> bytes, for every generated file of `hand`."""
    body = body_plan(hand)
    comment = f"Generated from hand.toml by `handmap models build {hand.name}`: do not edit, regenerate."
    files = {
        f"{hand.name}.urdf": urdf_bytes(body, comment),
        f"{hand.name}.xml": hand_mjcf_bytes(body, comment),
        "scene.xml": scene_mjcf_bytes(body, comment),
    }
    for name, mesh in body.meshes.items():
        files[f"{ASSETS_DIR}/{name}.stl"] = stl_bytes(mesh)
    return files


@dataclass(frozen=True)
class FileChange:
    """What writing did to one file: status is 'written', 'unchanged' or 'removed'."""

    path: Path
    status: str
    size: int  # [bytes] of the new content (0 when removed)


def stale_assets(hand: HandModel, folder: Path, files: dict[str, bytes] | None = None) -> list[Path]:
    """Mesh files in `folder/assets` that the model no longer generates."""
    files = generated_files(hand) if files is None else files
    return sorted(p for p in (folder / ASSETS_DIR).glob("*.stl") if f"{ASSETS_DIR}/{p.name}" not in files)


def out_of_date(hand: HandModel, folder: Path) -> list[Path]:
    """Generated files of `hand` in `folder` that are missing, differ from a fresh build, or are stale."""
    files = generated_files(hand)
    changed = [folder / rel for rel, data in files.items() if not _same(folder / rel, data)]
    return sorted(changed + stale_assets(hand, folder, files))


def write_generated(hand: HandModel, folder: Path) -> list[FileChange]:
    """Write every generated file of `hand` into `folder` (created if needed); returns what changed."""
    files = generated_files(hand)
    changes = []
    for rel, data in files.items():
        path = folder / rel
        if _same(path, data):
            changes.append(FileChange(path, "unchanged", len(data)))
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
        log.debug("wrote %s (%d bytes)", path, len(data))
        changes.append(FileChange(path, "written", len(data)))
    for path in stale_assets(hand, folder, files):
        path.unlink()
        changes.append(FileChange(path, "removed", 0))
    return changes


def _same(path: Path, data: bytes) -> bool:
    return path.is_file() and path.read_bytes() == data
