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
"""

from __future__ import annotations

import importlib.resources
import os
from pathlib import Path

PACKAGE = Path(str(importlib.resources.files(__package__)))  # the folder of the `app` package this process runs
INSTALLED = (PACKAGE / "hand_models").is_dir()  # a built package carries its data inside itself
CACHE_ENV = "HANDMAP_CACHE_DIR"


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
