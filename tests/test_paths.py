"""Where handmap finds the files it ships and writes its own (app/paths.py), and child processes
that import this same package wherever the user works (app/child.py).

An installed package (data inside it, caches in the user's cache) is tested end to end in
test_wheel.py; here, a checkout.
"""

import sys
from pathlib import Path

import numpy as np
import pytest
from cli_util import REPO
from deadlines import deadline_s

from app.child import Child
from app.hands.model import load_hand
from app.paths import CACHE_ENV, INSTALLED, LEROBOT_ENV, cache_dir, lerobot_python, output_dir, shipped
from app.trajectory import joint_columns, write_trajectory


def test_the_cache_is_handmap_cache_dir_else_xdg_cache_home_else_home(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.delenv(CACHE_ENV, raising=False)
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache_dir() == tmp_path / "home" / ".cache" / "handmap"
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "handmap"
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "mine"))
    assert cache_dir() == tmp_path / "mine"


def test_a_checkout_reads_and_writes_the_folders_at_its_top() -> None:
    assert not INSTALLED
    for name in ("hand_models", "web_assets"):
        assert shipped(name) == output_dir(name) == REPO / name


@pytest.mark.process
def test_a_child_runs_this_app_in_the_working_directory_of_its_parent(tmp_path: Path, monkeypatch) -> None:
    decoy = tmp_path / "app"  # another project's package of the same name, where the user works
    decoy.mkdir()
    (decoy / "__init__.py").write_text("raise SystemExit('imported the app/ of the working directory')\n")
    theta = np.random.default_rng(7).uniform(*load_hand("human_default").limits.T, size=(5, 20))
    write_trajectory(tmp_path / "human.csv", np.arange(5) / 100.0, joint_columns(theta))
    monkeypatch.chdir(tmp_path)
    child = Child("app.cli", ["map", "human.csv", "-o", "robot.csv"], log_path=tmp_path / "map.log")
    try:
        code = child.wait(deadline_s(300))
    finally:
        child.stop()
    assert code == 0, child.log()
    assert len((tmp_path / "robot.csv").read_text().splitlines()) == 6  # relative paths: the parent's directory


def test_the_lerobot_python_is_the_named_one_else_the_venv_inside_this_one(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv(LEROBOT_ENV, str(tmp_path / "python"))
    assert lerobot_python() == tmp_path / "python"
    monkeypatch.delenv(LEROBOT_ENV)
    monkeypatch.setattr(sys, "prefix", str(tmp_path))  # this Python has no lerobot (the base install)
    assert lerobot_python() is None
    (tmp_path / "lerobot" / "bin").mkdir(parents=True)
    (tmp_path / "lerobot" / "bin" / "python").touch()
    assert lerobot_python() == tmp_path / "lerobot" / "bin" / "python"
