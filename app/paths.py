"""Where handmap finds the files it ships and where it writes its own.

Shipped: `hand_models/` (hand models, robot profiles, glove profiles in `hand_models/gloves/`) and
`web_assets/` sit at the top of the repository; a wheel (or `pip install .`) carries them inside the
package, as `app/hand_models` and `app/web_assets`
(pyproject.toml's force-include), found through importlib.resources. A checkout that runs without a
built package (an editable install, or PYTHONPATH) has them beside `app/`.

Written: nothing goes into an installed package. Caches (normalization bounds; for an installed
package also numba's compiled kernels and the model files `handmap models build` or `handmap robots
import` write by default) live in `cache_dir()`. In a checkout the generated model files go into its
own `hand_models/`, where they are committed, and numba keeps its cache in the package's `__pycache__`
(app/kernel_cache.py).

The lerobot extra (LeRobot's dataset writer, with torch) lives in a venv of its own, `lerobot/` inside
the main venv (the README's `.venv/lerobot`), or wherever `$HANDMAP_LEROBOT_PYTHON` points:
`lerobot_python()` finds it for the processes that write datasets.
"""

from __future__ import annotations

import importlib.resources
import importlib.util
import os
import sys
from pathlib import Path

PACKAGE = Path(str(importlib.resources.files(__package__)))  # the folder of the `app` package this process runs
INSTALLED = (PACKAGE / "hand_models").is_dir()  # a built package carries its data inside itself
CACHE_ENV = "HANDMAP_CACHE_DIR"
LEROBOT_ENV = "HANDMAP_LEROBOT_PYTHON"
LEROBOT_VENV_SETUP = "python3 -m venv .venv/lerobot && .venv/lerobot/bin/pip install -e '.[lerobot]'"


def shipped(name: str) -> Path:
    """The shipped folder `name` ("hand_models" or "web_assets")."""
    return (PACKAGE if INSTALLED else PACKAGE.parent) / name


def cache_dir() -> Path:
    """handmap's cache: `$HANDMAP_CACHE_DIR`, else `$XDG_CACHE_HOME/handmap`, else `~/.cache/handmap`."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "handmap"


def output_dir(name: str) -> Path:
    """Where files that belong in the shipped folder `name` are written: that folder in a checkout,
    `cache_dir() / name` for an installed package."""
    return cache_dir() / name if INSTALLED else shipped(name)


def lerobot_python() -> Path | None:
    """The Python that has the lerobot extra: `$HANDMAP_LEROBOT_PYTHON`, else this one if it has
    lerobot, else `<this venv>/lerobot/bin/python` if it exists (else None: LEROBOT_VENV_SETUP makes it)."""
    if os.environ.get(LEROBOT_ENV):
        return Path(os.environ[LEROBOT_ENV])
    if importlib.util.find_spec("lerobot") is not None:
        return Path(sys.executable)
    venv = Path(sys.prefix) / "lerobot" / "bin" / "python"
    return venv if venv.is_file() else None
