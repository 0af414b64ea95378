"""Shared fixtures: the two default hand models, a headless Chromium per module, a random posture generator."""

import os
import tempfile
from collections.abc import Iterator

import numpy as np
import pytest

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
