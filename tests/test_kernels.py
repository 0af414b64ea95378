"""The compiled kernels are safe to edit: their cache follows every source they compile in, the packed
row's offsets come from one table, and an optimizer code without a kernel branch is an error."""

import ast
import inspect
import json
import os
import shutil
import subprocess
import sys
from itertools import accumulate
from pathlib import Path

import pytest
from deadlines import COLD_START_S, deadline_s

from app import kernel_cache
from app.kernel_cache import KERNEL_SOURCES, PREFIX, cache_folder, source_key
from app.mapping import kernels
from app.paths import PACKAGE


def _imports_from_app(tree: ast.Module) -> dict[str, str]:
    """name -> the app module (a path relative to the package) it is imported from."""
    return {
        alias.asname or alias.name: node.module.removeprefix("app.").replace(".", "/") + ".py"
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("app.")
        for alias in node.names
    }


def _compiled_names(tree: ast.Module) -> set[str]:
    """The names read inside @njit functions (nested ones included) and by module-level assignments:
    what numba compiles in, code or frozen constant."""
    parts: list[ast.AST] = [
        node
        for node in ast.walk(tree)
        if isinstance(node, ast.FunctionDef) and any(ast.unparse(d).startswith("njit") for d in node.decorator_list)
    ]
    parts += [node.value for node in tree.body if isinstance(node, ast.Assign | ast.AnnAssign) and node.value]
    return {n.id for part in parts for n in ast.walk(part) if isinstance(n, ast.Name)}


def test_the_cache_key_names_every_module_the_kernels_compile_in():
    """Every module that defines compiled functions is a kernel source, and so is every app module whose
    functions or constants they read (kinematics.py's N_POINTS comes from joints.py)."""
    defining = {
        path.relative_to(PACKAGE).as_posix()
        for path in PACKAGE.rglob("*.py")
        if any(
            isinstance(node, ast.ImportFrom) and node.module == "numba" and "njit" in [a.name for a in node.names]
            for node in ast.walk(ast.parse(path.read_text()))
        )
    }
    assert defining == {
        "mapping/kernels.py",
        "mapping/golden.py",
        "hands/kinematics.py",
        "hands/chain.py",
        "glove/keypoints.py",
    }
    assert defining <= set(KERNEL_SOURCES)
    for name in KERNEL_SOURCES:
        tree = ast.parse((PACKAGE / name).read_text())
        imported = _imports_from_app(tree)
        read = {imported[n] for n in _compiled_names(tree) & imported.keys()}
        assert read <= set(KERNEL_SOURCES), f"{name} compiles in names from {sorted(read - set(KERNEL_SOURCES))}"
    assert _imports_from_app(ast.parse((PACKAGE / "mapping/kernels.py").read_text()))["N_JOINTS"] == "joints.py"


def test_an_edit_to_any_kernel_source_changes_the_cache_folder(tmp_path):
    for name in KERNEL_SOURCES:
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(PACKAGE / name, tmp_path / name)
    assert source_key(tmp_path) == source_key()
    keys = {source_key()}
    for name in KERNEL_SOURCES:
        text = (tmp_path / name).read_text()
        (tmp_path / name).write_text(text + "\n# an edit\n")
        keys.add(source_key(tmp_path))
        (tmp_path / name).write_text(text)
    assert len(keys) == 1 + len(KERNEL_SOURCES)
    assert source_key(tmp_path) == source_key()


def test_the_cache_folder_sits_in_the_users_folder_once(tmp_path):
    """The user's NUMBA_CACHE_DIR is the parent; a folder of ours handed down by a parent process
    counts as its parent's (a child with other sources gets a sibling)."""
    folder = f"{PREFIX}{source_key()}"
    assert cache_folder({}) == PACKAGE / "__pycache__" / folder  # a checkout keeps it in the package
    assert cache_folder({"NUMBA_CACHE_DIR": str(tmp_path)}) == tmp_path / folder
    assert cache_folder({"NUMBA_CACHE_DIR": str(tmp_path / f"{PREFIX}0123456789abcdef")}) == tmp_path / folder
    assert os.environ[kernel_cache.ENV] == str(cache_folder())  # set when app was imported


# A child that compiles robot_points (kernels.py; it compiles in finger_points_into from kinematics.py)
# and prints whether it came from the cache, and the points of the finger it is given for k = 1 at zero angles.
ROBOT_POINTS = """
import json, os, numpy as np
import sys
from app.mapping import kernels as K
F = np.zeros(K.KIN + 16)
F[K.KIND], F[K.N], F[K.LIM : K.LIM + 8] = K.DH, 4, (-1.0, 1.0) * 4
F[K.KIN :] = json.loads(sys.argv[1])  # a finger's D-H parameters
work = np.zeros((5, 3))
K.robot_points(np.ones(4), F, work, np.zeros(4), np.zeros(4))
hits = sum(K.robot_points.stats.cache_hits.values())
print(json.dumps({"hit": bool(hits), "points": work.tolist(), "folder": os.environ["NUMBA_CACHE_DIR"]}))
"""
# An edit to kinematics.py alone (kernels.py stays as it was): every point at 7 m.
EDIT = """

@njit(cache=True, nogil=True)
def finger_points_into(pf, th, out):
    out[:] = 7.0
"""


@pytest.mark.process
@pytest.mark.slow
def test_an_edit_to_an_inlined_module_recompiles_the_kernel_that_holds_it(tmp_path, human):
    """In a copy of the package: a second start loads robot_points from the cache; after an edit to
    kinematics.py alone it compiles again and runs the new code (numba's own check, on kernels.py's
    stamp, would have loaded the old points)."""
    shutil.copytree(PACKAGE, tmp_path / "app", ignore=shutil.ignore_patterns("__pycache__"))
    env = {k: v for k, v in os.environ.items() if k != kernel_cache.ENV} | {"PYTHONPATH": str(tmp_path)}

    def start() -> dict:
        run = subprocess.run(
            [sys.executable, "-c", ROBOT_POINTS, json.dumps(human.params()[1].tolist())],
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
            timeout=deadline_s(COLD_START_S),
        )
        assert run.returncode == 0, run.stderr
        return json.loads(run.stdout)

    first, second = start(), start()
    assert (first["hit"], second["hit"]) == (False, True)
    assert first["points"] == second["points"] and first["points"][0] != [7.0] * 3
    assert Path(first["folder"]).parent == tmp_path / "app" / "__pycache__"
    with (tmp_path / "app" / "hands" / "kinematics.py").open("a") as f:
        f.write(EDIT)
    edited = start()
    assert not edited["hit"] and edited["points"] == [[7.0] * 3] * 5
    assert edited["folder"] != first["folder"]


def test_the_row_offsets_follow_the_table():
    """Each field starts where the one before it ends, in ROW_FIELDS' order; KIN after the last."""
    starts = [getattr(kernels, name) for name in kernels.ROW_FIELDS] + [kernels.KIN]
    assert starts == list(accumulate(kernels.ROW_FIELDS.values(), initial=0))


def test_an_optimizer_code_without_a_kernel_is_an_error():
    """An unknown code is refused naming the known ones, and every known one but EXHAUSTIVE (the last
    branch's) has a branch of its own in map_frames: none falls through to the reference silently."""
    with pytest.raises(ValueError, match=r"optimizer code 6 is none of .*'golden': 1.*'levenberg': 5"):
        kernels._kernel(len(kernels.METHODS))
    assert len(kernels.MAP_FRAMES) == len(kernels.METHODS)
    source = inspect.getsource(kernels._kernel)
    branches = {name for name in dir(kernels) if f"method == {name}:" in source}
    assert {getattr(kernels, name) for name in branches} == set(kernels.METHODS.values()) - {kernels.EXHAUSTIVE}
