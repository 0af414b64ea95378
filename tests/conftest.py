"""Shared fixtures (the two default hand models, a headless Chromium per module, a random posture
generator) and the suite's markers and timeout (tests/README.md):

- every test that uses the `browser` fixture is marked `browser`;
- a test that starts a child process (subprocess.Popen: a command, a node, a venv) while it is not
  marked `process` (or `browser`) fails, so `-m "not process"` leaves out every one of them;
- the per-test timeout (pytest-timeout, `timeout` in pyproject.toml) grows with the deadlines when
  HANDMAP_TEST_TIMEOUT_SCALE is set (tests/deadlines.py).
"""

import os
import subprocess
import sys
import tempfile
from collections.abc import Generator, Iterator
from pathlib import Path

import numpy as np
import pytest
from deadlines import SCALE

from app.hands.model import HandModel, load_hand

# Normalization bounds are computed afresh for the test session (and its subprocesses), not read
# from the user's cache.
os.environ["HANDMAP_CACHE_DIR"] = tempfile.mkdtemp(prefix="handmap-test-cache-")


@pytest.fixture(scope="session")
def human() -> HandModel:
    return load_hand("human_default")


@pytest.fixture(scope="session")
def robot() -> HandModel:
    return load_hand("fps_hand")


@pytest.fixture(scope="session")
def limits_deg(human: HandModel) -> np.ndarray:
    """(20, 2) the default human model's range of motion [deg] (the calibration poses' nominal angles)."""
    return np.degrees(human.limits)


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    """One headless Chromium for the module (each page gets its own context); skips without Playwright."""
    pytest.importorskip("playwright.sync_api")
    from browser import headless_browser

    with headless_browser() as b:
        yield b


def random_postures(hand: HandModel, n: int, seed: int, margin: float = 0.0) -> np.ndarray:
    """(n, 20) angles drawn uniformly inside hand.limits widened by `margin` [rad] on each side."""
    lim = hand.limits
    return np.random.default_rng(seed).uniform(lim[:, 0] - margin, lim[:, 1] + margin, size=(n, 20))


_started: list[str] = []  # the programs the running test started (subprocess.Popen's audit event)
_OURS = tuple(str(Path(__file__).resolve().parents[1] / part) + os.sep for part in ("app", "tests"))


def _audit(event: str, args: tuple) -> None:
    """Note a process that handmap's code or a test started (a library's own, such as the one glfw
    starts when MuJoCo is first imported, is not the test's doing)."""
    if event != "subprocess.Popen":
        return
    frame = sys._getframe(1)
    while frame.f_back is not None and frame.f_code.co_filename == subprocess.__file__:
        frame = frame.f_back
    if frame.f_code.co_filename.startswith(_OURS):
        argv = args[1]
        _started.append(argv if isinstance(argv, str | bytes) else " ".join(map(str, argv[:3])))


sys.addaudithook(_audit)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    timeout = 0.0
    if SCALE > 1 and config.pluginmanager.hasplugin("timeout"):
        timeout = SCALE * float(config.getoption("timeout") or config.getini("timeout") or 0)
    for item in items:
        if "browser" in item.fixturenames:
            item.add_marker(pytest.mark.browser)
        if timeout and item.get_closest_marker("timeout") is None:
            item.add_marker(pytest.mark.timeout(timeout))


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item: pytest.Item) -> None:
    _started.clear()


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(
    item: pytest.Item, call: pytest.CallInfo
) -> Generator[None, pytest.TestReport, pytest.TestReport]:
    report = yield
    marked = item.get_closest_marker("process") or item.get_closest_marker("browser")
    if report.when == "call" and report.passed and _started and not marked:
        report.outcome = "failed"
        report.longrepr = (
            f"this test started {', '.join(sorted(set(_started)))} but is not marked `process`: add "
            "@pytest.mark.process (or `pytestmark = pytest.mark.process` for a module of such tests)"
        )
    return report
