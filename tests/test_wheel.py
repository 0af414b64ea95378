"""The package as a user installs it: a wheel built from this checkout, installed into a fresh venv
outside the checkout, runs `handmap map`, `handmap models build` and `handmap demo` (serves its page
and maps: commands on Zenoh) from a folder outside the checkout. It finds its hand models and web
assets inside itself and writes nothing there: its caches go to $XDG_CACHE_HOME/handmap.

The fresh venv sees the packages of the environment that runs the tests (one .pth line naming its
site-packages), so numba, mujoco, scipy and viser (~1 GB) are not downloaded again and the test
runs offline once the wheel is built. `--system-site-packages` would not do: it shows the base
interpreter's packages, and the tests may run in a venv (the README's) whose packages the base
does not have. Building the wheel fetches the build backend (hatchling) into pip's isolated build
environment, as `pip install .` does: from PyPI the first time, then from pip's cache.
"""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from cli_util import REPO, running, script, stop_with_sigterm, url_in, wait_for_line
from deadlines import deadline_s, wait_until
from node_util import Recorder
from zenoh_util import endpoint, free_port, session

from app.hands.model import load_hand
from app.trajectory import joint_columns, write_trajectory
from app.transport.keys import Keys
from app.transport.session import SessionConfig

pytestmark = [pytest.mark.process, pytest.mark.slow]

COLD_S = deadline_s(300.0)  # a fresh install compiles every kernel (~45 s here on a quiet day)
UNSET = ("PYTHONPATH", "HANDMAP_CACHE_DIR", "NUMBA_CACHE_DIR", "HANDMAP_ROBOTS")  # the user's machine has none


class Installed:
    """handmap installed from its wheel into `venv`; commands run in `work` with caches under `cache_home`."""

    def __init__(self, root: Path) -> None:
        self.venv, self.work, self.cache_home = root / "venv", root / "work", root / "xdg-cache"
        self.work.mkdir()
        self.env = {k: v for k, v in os.environ.items() if k not in UNSET} | {"XDG_CACHE_HOME": str(self.cache_home)}
        self.python = self.venv / "bin" / "python"
        self.handmap = script("handmap", self.venv / "bin")
        self.package = Path(self.run(self.python, "-c", "import app; print(app.__file__)").stdout.strip()).parent

    def run(self, *argv: str | Path, timeout: float = COLD_S) -> subprocess.CompletedProcess:
        """Run argv in `work`; it must succeed."""
        done = subprocess.run(
            [str(a) for a in argv], cwd=self.work, env=self.env, capture_output=True, text=True, timeout=timeout
        )
        assert done.returncode == 0, f"{argv}: exit {done.returncode}\n{done.stdout}\n{done.stderr}"
        return done

    def package_files(self) -> dict[str, tuple[int, int]]:
        """Every file of the installed package: relative path -> (size, mtime_ns)."""
        return {
            str(p.relative_to(self.package)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in self.package.rglob("*")
            if p.is_file()
        }


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Installed:
    root = tmp_path_factory.mktemp("wheel")
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(root / "dist"), str(REPO)],
        capture_output=True,
        text=True,
        timeout=deadline_s(600),
    )
    assert build.returncode == 0, build.stdout + build.stderr
    (wheel,) = (root / "dist").glob("handmap-*.whl")
    subprocess.run([sys.executable, "-m", "venv", str(root / "venv")], check=True, timeout=deadline_s(300))
    venv_python = root / "venv" / "bin" / "python"
    purelib = subprocess.run(
        [venv_python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    ours = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (Path(purelib) / "handmap-test-dependencies.pth").write_text("".join(f"{p}\n" for p in sorted(ours)))
    # --no-deps: they come from the line above; --ignore-installed: a handmap of the tests' environment
    # is visible through it, and is neither uninstalled nor taken for this one
    subprocess.run(
        [venv_python, "-m", "pip", "install", "-q", "--no-index", "--no-deps", "--ignore-installed", str(wheel)],
        check=True,
        timeout=deadline_s(300),
    )
    return Installed(root)


def test_the_installed_package_runs_from_the_venv_with_its_data_inside(installed):
    assert installed.handmap == str(installed.venv / "bin" / "handmap")
    assert installed.package.is_relative_to(installed.venv), installed.package
    for name in (
        "hand_models/fps_hand/hand.toml",
        "hand_models/fps_hand/scene.xml",
        "hand_models/gloves/manus.toml",
        "web_assets/theme.toml",
    ):
        assert (installed.package / name).is_file(), name
    found = installed.run(
        installed.python, "-c", "from app.hands.model import MODELS_DIR; from app.dashboard.assets import WEB_ASSETS;"
        "print(MODELS_DIR); print(WEB_ASSETS)",
    ).stdout.split()  # fmt: skip
    assert found == [str(installed.package / "hand_models"), str(installed.package / "web_assets")]


def test_map_and_models_build_run_from_the_wheel_and_write_only_into_the_cache(installed):
    before = installed.package_files()
    theta = np.random.default_rng(15).uniform(*load_hand("human_default").limits.T, size=(30, 20))
    write_trajectory(installed.work / "human.csv", np.arange(30) / 100.0, joint_columns(theta))
    mapped = installed.run(installed.handmap, "map", "human.csv", "-o", "robot.csv").stdout
    assert "30 frames" in mapped and "reduction" in mapped
    assert len((installed.work / "robot.csv").read_text().splitlines()) == 31
    built = installed.run(installed.handmap, "models", "build").stdout
    cache = installed.cache_home / "handmap"
    for name in ("human_default", "fps_hand"):
        assert f"{name}: " in built
        assert (cache / "hand_models" / name / "scene.xml").is_file(), built
    assert list((cache / "numba").rglob("*.nbi")), "numba's compiled kernels are not in the user cache"
    assert list(cache.glob("bounds-*.npz")), "no normalization bounds in the user cache"
    assert installed.package_files() == before, "a command wrote into the installed package"


def test_demo_from_the_wheel_serves_its_page_and_maps(installed):
    port = free_port()
    demo = [installed.handmap, "demo", "--port", str(free_port()), "--listen", endpoint(port)]
    with running(demo, installed.work, installed.env) as (proc, lines):
        url = url_in(wait_for_line(proc, lines, "dashboard at http://", COLD_S))
        with urllib.request.urlopen(url, timeout=deadline_s(10)) as response:
            assert response.status == 200
            assert b"<html" in response.read(4096).lower()
        with session(SessionConfig(connect=(endpoint(port),))) as s:
            commands = Recorder(s, Keys().robot_command)
            assert wait_until(lambda: commands.count(Keys().robot_command) >= 20, timeout=300.0), (
                "no robot/command from the installed demo's mapper:\n" + "".join(lines[-30:])
            )
        stop_with_sigterm(proc, lines)
    assert not [p for p in installed.package.rglob("*") if p.suffix in (".nbi", ".nbc")], "numba cached in the package"


def test_an_imported_profile_is_found_by_name_from_the_cache(installed):
    """`handmap robots import` writes into the user cache (never into the package), and `--robot NAME` finds it."""
    before = installed.package_files()
    urdf = installed.work / "my_hand.urdf"
    urdf.write_text((installed.package / "hand_models" / "fps_hand" / "fps_hand.urdf").read_text())
    imported = installed.run(installed.handmap, "robots", "import", str(urdf)).stdout
    profile = installed.cache_home / "handmap" / "hand_models" / "my_hand" / "profile.toml"
    assert f"wrote {profile}; drive it with --robot my_hand" in imported and "check: passed" in imported
    theta = np.random.default_rng(16).uniform(*load_hand("human_default").limits.T, size=(10, 20))
    write_trajectory(installed.work / "human.csv", np.arange(10) / 100.0, joint_columns(theta))
    mapped = installed.run(installed.handmap, "map", "human.csv", "-o", "my_hand.csv", "--robot", "my_hand").stdout
    assert "10 frames" in mapped
    assert "robot_index_mcp" in (installed.work / "my_hand.csv").read_text().splitlines()[0]
    argv = [installed.handmap, "map", "human.csv", "-o", "typo.csv", "--robot", "my_hnd"]
    typo = subprocess.run(argv, cwd=installed.work, env=installed.env, capture_output=True, text=True, timeout=COLD_S)
    looked = f"looked for hand.toml and profile.toml in {installed.package / 'hand_models' / 'my_hnd'} and "
    assert typo.returncode == 2 and looked + str(profile.parent.parent / "my_hnd") in typo.stderr, typo.stderr
    assert "robot profiles: allegro_hand, fps_hand, leap_hand, my_hand, shadow_hand" in typo.stderr, typo.stderr
    assert installed.package_files() == before, "a command wrote into the installed package"


def test_version_is_the_wheels(installed):
    metadata = installed.run(installed.python, "-c", "import importlib.metadata as m; print(m.version('handmap'))")
    assert installed.run(installed.handmap, "--version").stdout == f"handmap {metadata.stdout.strip()}\n"
