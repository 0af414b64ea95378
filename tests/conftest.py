"""Shared fixtures: the two default hand models and a mapper-ready random posture generator."""

import os
import tempfile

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
    return load_hand("seed_robot")


def random_postures(hand: HandModel, n: int, seed: int, margin: float = 0.0) -> np.ndarray:
    """(n, 20) angles drawn uniformly inside hand.limits widened by `margin` [rad] on each side."""
    lim = hand.limits
    return np.random.default_rng(seed).uniform(lim[:, 0] - margin, lim[:, 1] + margin, size=(n, 20))
