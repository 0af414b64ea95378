"""Where numba keeps handmap's compiled kernels: a folder named after every source they compile in.

numba's on-disk cache (`cache=True`) checks only the file that defines a function, yet a compiled
kernel holds its callees from other modules and every global it reads (frozen as a constant): after an
edit to golden.py alone, the cached map_frames of kernels.py would keep running the old golden
section. So numba's cache folder (`NUMBA_CACHE_DIR`) is named after a hash of all KERNEL_SOURCES: an
edit to any of them opens a new, empty folder and every kernel compiles afresh once.

The folder's parent is the user's `NUMBA_CACHE_DIR` if set, else `cache_dir()/numba` for an installed
package, else (a checkout) the package's own `__pycache__`. Folders of older sources are never read
again and may be deleted.
"""

from __future__ import annotations

import hashlib
import os
import sys
from collections.abc import Mapping
from pathlib import Path

from app.paths import INSTALLED, PACKAGE, cache_dir

# Every module whose code or constants the compiled kernels hold, relative to the package
# (tests/test_kernel_cache.py checks that it misses none).
KERNEL_SOURCES = (
    "mapping/kernels.py",
    "mapping/golden.py",
    "hands/kinematics.py",
    "hands/chain.py",
    "joints.py",
    "glove/keypoints.py",
)
PREFIX = "kernels-"  # the folder's name: PREFIX + source_key()
ENV = "NUMBA_CACHE_DIR"


def source_key(package: Path = PACKAGE) -> str:
    """16 hex digits of the SHA-256 of the KERNEL_SOURCES under `package` (names and contents)."""
    digest = hashlib.sha256()
    for name in KERNEL_SOURCES:
        digest.update(name.encode() + b"\0" + (package / name).read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def cache_folder(environ: Mapping[str, str] = os.environ) -> Path:
    """The folder numba caches the kernels of this package's sources in (see the module docstring).

    A `NUMBA_CACHE_DIR` that is already one of these folders (handed down by a parent process)
    counts as its parent's: a child running other sources gets a sibling, not a folder inside it."""
    given = environ.get(ENV)
    if given:
        parent = Path(given)
        if parent.name.startswith(PREFIX):
            parent = parent.parent
    else:
        parent = cache_dir() / "numba" if INSTALLED else PACKAGE / "__pycache__"
    return parent / f"{PREFIX}{source_key()}"


def configure() -> None:
    """Point numba at cache_folder() (the environment, so child processes inherit it); numba reads
    the setting when a function is decorated, so this runs before any kernel module is imported."""
    os.environ[ENV] = str(cache_folder())
    if "numba" in sys.modules:  # imported before handmap: make it read the setting again
        from numba.core import config

        config.reload_config()
