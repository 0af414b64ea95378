"""`handmap robots fit`: the offset search finds a perturbed offset again, agrees with a dense grid of
its own objective, never raises D, and rewrites a profile.toml's offsets keeping every other line."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from app.errors import ModelError
from app.hands.model import MODELS_DIR, load_hand
from app.hands.profile import PROFILE_FILE, load_profile
from app.hands.profile_edit import NOTE, with_offsets_text
from app.mapping.mapper import Mapper, MapperConfig
from app.mapping.normalization import coarse_normalization, normalization
from app.mapping.offset_fit import COARSE_GRID, TrialDistance, fit_motion, fit_offsets, with_offsets

SECONDS = 4.0  # of each fit motion: 160 frames in all


@pytest.fixture(scope="module")
def human():
    return load_hand("human_default")


@pytest.fixture(scope="module")
def theta():
    return fit_motion(SECONDS)


@pytest.mark.slow
def test_a_perturbed_offset_is_found_again(human, theta) -> None:
    """fps_hand maps the human's zero to its own (b = 0); with index_pip's offset set 30 deg off, the fit
    brings it back to 0 and the mean D down to the unperturbed profile's (the perturbed profile's own
    normalization box hides part of the error: 0.082 against 0.075)."""
    shipped = load_profile("fps_hand")
    perturbed = with_offsets(shipped, {"index_pip": np.radians(-30.0)})
    lines = []
    result = fit_offsets(human, perturbed, theta=theta, joints=("index_pip",), progress=lines.append)
    assert result.changed() == {"index_pip": pytest.approx(0.0, abs=1e-9)}
    D_shipped = Mapper(human, shipped).map_trajectory(theta).D_uniform.mean()
    assert result.D_after == pytest.approx(D_shipped, rel=1e-9) and result.D_before > 1.05 * result.D_after
    assert len(lines) == 2 and lines[-1].startswith("steps of 4 deg: mean D")
    assert "index_pip" in result.table() and "(kept)" in result.table()


@pytest.mark.slow
def test_the_search_agrees_with_a_dense_grid_of_its_objective(human, theta) -> None:
    """One joint, the search's own objective (coarse boxes): the fit ends within one 4-deg step of the
    best of a 1-deg grid over the joint's whole range, at most TOLERANCE above its D."""
    profile = load_profile("fps_hand")
    joint = "thumb_mcp"
    trial_distance = TrialDistance(human, profile, MapperConfig(), theta)

    def coarse_d(b_deg: float) -> float:
        return trial_distance(trial_distance.offsets({joint: np.radians(b_deg)}))

    lo, hi = np.degrees(profile.joints[joint].limits)
    grid = np.arange(max(lo, -60.0), min(hi, 60.0) + 0.5, 1.0)
    values = np.array([coarse_d(b) for b in grid])
    fitted = fit_offsets(human, profile, theta=theta, joints=(joint,)).changed().get(joint, 0.0)
    assert abs(fitted - grid[values.argmin()]) <= 4.0
    assert coarse_d(fitted) <= values.min() + 1e-4 + 1e-12


def test_coarse_boxes_are_near_the_real_ones(human) -> None:
    """The trial boxes (grid only) lie inside the refined ones and within 2% of each coordinate's range."""
    target = Mapper(human, load_profile("fps_hand")).own_target
    real, coarse = normalization(human, target), coarse_normalization(human, target, "per_point", COARSE_GRID)
    live = real.scale_r != 0
    span_real, span_coarse = 2.0 / real.scale_r[live], 2.0 / coarse.scale_r[live]
    assert np.all(span_coarse <= span_real * (1 + 1e-9)) and np.all(span_coarse >= 0.98 * span_real)


def _copy_fps_hand(folder: Path) -> Path:
    shutil.copytree(MODELS_DIR / "fps_hand", folder, ignore=shutil.ignore_patterns("assets", "*.xml", "README.md"))
    return folder / PROFILE_FILE


def test_offsets_are_rewritten_in_place(tmp_path: Path) -> None:
    """A joint with an offset line gets it replaced, one without gets one; nothing else changes."""
    path = _copy_fps_hand(tmp_path / "hand")
    text = path.read_text().replace("[joint.index_dip]\n", "[joint.index_dip]\noffset_deg = 3.0  # old\n")
    new = with_offsets_text(text, path, {"index_dip": -12.5, "thumb_mcp": 7.25})
    removed = [line for line in text.splitlines() if line not in new.splitlines()]
    added = [line for line in new.splitlines() if line not in text.splitlines()]
    assert removed == ["offset_deg = 3.0  # old"]
    assert added == [f"offset_deg = 7.25  # {NOTE}", f"offset_deg = -12.5  # {NOTE}"]  # thumb_mcp, index_dip
    path.write_text(new)
    offsets = {j: np.degrees(load_profile(path).joints[j].offset) for j in ("index_dip", "thumb_mcp", "thumb_pip")}
    assert offsets == pytest.approx({"index_dip": -12.5, "thumb_mcp": 7.25, "thumb_pip": 0.0})
    with pytest.raises(ModelError, match=r"no \[joint.\"NAME\"\] table for wrist; tables: thumb_abd, thumb_mcp"):
        with_offsets_text(text, path, {"wrist": 1.0})


@pytest.mark.slow
def test_the_command_fits_and_writes_the_profile(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _copy_fps_hand(tmp_path / "hand")
    path.write_text(with_offsets_text(path.read_text(), path, {"index_pip": 20.0}))
    args = ["robots", "fit", str(path.parent), "--joints", "index_pip", "--seconds", str(SECONDS)]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "index_pip" in out and f"pass --write to put them into {path}" in out
    assert np.degrees(load_profile(path).joints["index_pip"].offset) == pytest.approx(20.0)  # not written
    assert main([*args, "--write"]) == 0
    out = capsys.readouterr().out
    assert f"wrote the offsets of index_pip into {path}" in out and out.endswith("check: passed\n")
    assert np.degrees(load_profile(path).joints["index_pip"].offset) == pytest.approx(0.0, abs=1e-9)
    assert main(["robots", "fit", str(path.parent), "--joints", "wrist"]) == 2
    assert "--joints: wrist not driven joints of fps_hand; driven: thumb_abd, thumb_mcp" in capsys.readouterr().err
