"""The layers of app/: no import cycle between its packages, and every import goes down the declared layering.

A unit is a subpackage of app (app/glove/, ...) or a top-level module (app/cli.py, ...). Every `import` and
`from ... import` in app/ counts, at module level or inside a function (a lazy import is a dependency all the
same; it only loads later). A module that starts another as a child process (`Child("app.cli", ...)`) does
not import it, and neither does the CLI's table of command modules (imported by name): only statements count.

LAYERS is the intended layering, lower layers first: each unit with the units it may import. A new package
goes into the table where it belongs; an import the table does not allow fails with the file and line.
LIBRARIES keeps the heavy libraries where they belong (the core math runs with numpy alone). Test tooling
(headless Chromium, the screenshot) lives in tests/, outside the package.
"""

from __future__ import annotations

import ast
import itertools
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import pytest

APP = Path(__file__).resolve().parent.parent / "app"

BASE = {"errors", "joints", "paths", "validate", "schema"}  # the shared vocabulary: errors, joint names, paths,
# checks of configuration values and of file schemas
# fmt: off
LAYERS: dict[str, set[str]] = {  # unit -> the units it may import; every one of them comes earlier in the table
    "errors": set(),
    "paths": set(),
    "joints": {"errors"},
    "validate": {"errors"},
    "schema": set(),  # file schemas (msgspec) decoded with our wording
    "realtime": set(),  # SCHED_FIFO for a loop thread
    "trajectory": {"errors", "joints"},  # trajectory CSV files
    "child": {"errors", "paths"},  # a child process of this interpreter (or of another venv's)
    "kernel_cache": {"paths"},  # numba's cache folder, keyed on the kernels' sources
    "__init__": {"kernel_cache"},  # app/__init__.py: sets the numba cache before any kernel loads
    "transport": BASE,  # Zenoh keys, wire messages (codec, metrics), sessions, mailboxes
    "ros2": {*BASE, "transport"},  # rmw_zenoh: ROS 2 nodes on the same Zenoh sessions
    "hands": BASE,  # hand models, robot profiles, kinematics, model files (URDF, MJCF)
    "recording": {*BASE, "transport", "ros2"},  # MCAP recordings of the streams
    "glove": {*BASE, "transport", "ros2", "hands", "recording", "trajectory"},  # glove sources and their node
    "mapping": {*BASE, "transport", "ros2", "hands", "glove", "realtime", "child", "trajectory"},  # the mapper and
    # its node (a ROS 2 glove's JointState reaches it through the glove's profile: app/glove/ros_input.py), and
    # the offline path that writes a mapped trajectory's CSV (app/mapping/offline.py)
    "robot": {*BASE, "transport", "ros2", "hands"},  # the drivers (MuJoCo, Dynamixel), the node
    "dataset": {*BASE, "transport", "hands", "recording", "robot"},  # a task scene's episodes as a LeRobot dataset
    "camera": {*BASE, "transport", "hands", "glove"},  # hand tracking in a camera, published as a glove
    "dashboard": {*BASE, "transport", "ros2", "hands", "recording", "glove", "mapping", "robot", "camera", "child"},
    "xr": {*BASE, "transport", "hands", "glove", "dashboard"},  # the headset page (the dashboard's passcode rules)
    "stack": {*BASE, "transport", "hands", "glove", "mapping", "robot", "dashboard", "xr"},  # demo's, serve's nodes
    "bench": {*BASE, "transport", "ros2", "hands", "glove", "mapping", "robot", "dataset", "dashboard", "xr", "stack",
              "child", "trajectory"},
    "commands": {*BASE, "transport", "ros2", "hands", "recording", "glove", "mapping", "robot", "dataset", "camera",
                 "dashboard", "xr", "stack", "bench", "trajectory"},
    "cli": {"errors"},  # the command table names the command modules; each is imported by name
}
# fmt: on
LIBRARIES = {  # a heavy third-party library -> the only places in app/ that import it
    "zenoh": ("transport", "bench/flood.py"),  # the flood bench is a foreign peer on Zenoh's defaults
    "mujoco": ("robot", "hands/mjcf_tree.py"),  # the simulator, and the reader of MJCF hand files
    "viser": ("dashboard",),
    "websockets": ("xr",),  # the headset page's server (viser's own dependency)
    "cryptography": ("xr/certificate.py",),
    "dynamixel_sdk": ("robot/dynamixel_bus.py",),  # the Dynamixel bus, behind the driver
    "lerobot": ("dataset/lerobot_dataset.py",),  # LeRobot's dataset writer (the lerobot extra)
}


@dataclass(frozen=True)
class Import:
    """One import statement of app/: where it is and the module it names."""

    path: str  # e.g. app/glove/node.py
    line: int
    target: str  # e.g. app.recording.mcap_file

    def __str__(self) -> str:
        return f"{self.path}:{self.line} imports {self.target}"


def unit_of(module: str) -> str:
    """'app.glove.node' -> 'glove', 'app.cli' -> 'cli', 'app' -> '__init__'."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def module_of(path: Path, app: Path) -> str:
    relative = path.relative_to(app.parent).with_suffix("")
    parts = relative.parts[:-1] if relative.name == "__init__" else relative.parts
    return ".".join(parts)


def imports_of(path: Path, app: Path) -> list[Import]:
    """Every module of the app package that path imports, at any depth of its code."""
    module, shown = module_of(path, app), str(path.relative_to(app.parent))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), shown)):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the package, up level - 1
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*up, *([node.module] if node.module else [])])
            # `from app import glove` names the subpackage; `from app.glove import node` is inside glove anyway
            names = [f"{base}.{alias.name}" for alias in node.names] if base == app.name else [base]
        else:
            continue
        found += [Import(shown, node.lineno, name) for name in names if name.split(".")[0] == app.name]
    return found


def import_graph(app: Path) -> dict[tuple[str, str], list[Import]]:
    """(importing unit, imported unit) -> the imports that make the edge, between different units."""
    edges: dict[tuple[str, str], list[Import]] = defaultdict(list)
    for path in sorted(app.rglob("*.py")):
        source = unit_of(module_of(path, app))
        for imp in imports_of(path, app):
            target = unit_of(imp.target)
            if target != source:
                edges[source, target].append(imp)
    return dict(edges)


def units(app: Path) -> set[str]:
    """The subpackages and top-level modules of app."""
    return {unit_of(module_of(path, app)) for path in app.rglob("*.py")}


def cycles(edges: dict[tuple[str, str], list[Import]]) -> list[list[str]]:
    """One cycle of units ([a, b, ..., a]) through every unit that is on one, shortest first from each."""
    after: dict[str, set[str]] = defaultdict(set)
    for source, target in edges:
        after[source].add(target)
    found: list[list[str]] = []
    on_cycle: set[str] = set()
    for start in sorted(after):
        if start in on_cycle:
            continue
        paths, seen = [[start]], {start}  # breadth first: the shortest way back to start
        while paths:
            path = paths.pop(0)
            for nxt in sorted(after[path[-1]]):
                if nxt == start:
                    found.append([*path, start])
                    on_cycle.update(path)
                    paths = []
                    break
                if nxt not in seen:
                    seen.add(nxt)
                    paths.append([*path, nxt])
    return found


def described(cycle: list[str], edges: dict[tuple[str, str], list[Import]]) -> str:
    """'glove -> ros2 -> glove (app/glove/node.py:45 imports app.ros2.participant; ...)'."""
    steps = "; ".join(str(edges[a, b][0]) for a, b in itertools.pairwise(cycle))
    return f"{' -> '.join(cycle)} ({steps})"


# ------------------------------------------------------------------------------ the checks


def test_no_import_cycle_between_the_packages_of_app() -> None:
    edges = import_graph(APP)
    found = [described(cycle, edges) for cycle in cycles(edges)]
    assert not found, "import cycles between units of app/:\n" + "\n".join(found)


def test_every_import_goes_down_the_layering() -> None:
    wrong = [
        f"{imp}: {source} may import {', '.join(sorted(LAYERS[source])) or 'nothing of app'}"
        for (source, target), found in sorted(import_graph(APP).items())
        if source in LAYERS and target not in LAYERS[source]
        for imp in found
    ]
    assert not wrong, "imports the layering (LAYERS in tests/test_layers.py) does not allow:\n" + "\n".join(wrong)


def test_the_layering_names_every_unit_and_each_only_imports_earlier_ones() -> None:
    present = units(APP)
    assert not present - LAYERS.keys(), f"not in LAYERS (add them where they belong): {sorted(present - LAYERS.keys())}"
    assert not LAYERS.keys() - present, f"in LAYERS but not in app/: {sorted(LAYERS.keys() - present)}"
    order = list(LAYERS)
    for unit, allowed in LAYERS.items():
        later = sorted(a for a in allowed if a not in order[: order.index(unit)])
        assert not later, f"LAYERS: {unit} may import {', '.join(later)}, which come later (or not at all)"


@pytest.mark.parametrize("library", sorted(LIBRARIES))
def test_a_heavy_library_is_imported_only_where_it_belongs(library: str) -> None:
    places = LIBRARIES[library]
    offenders = []
    for path in sorted(APP.rglob("*.py")):
        relative = path.relative_to(APP).as_posix()
        if relative in places or relative.split("/")[0] in places:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                named = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                named = [node.module or ""]
            else:
                continue
            if any(name.split(".")[0] == library for name in named):
                offenders.append(f"app/{relative}:{node.lineno}")
    assert not offenders, f"{library} is imported outside {', '.join(places)}: {', '.join(offenders)}"


# ------------------------------------------------------------------------------ the checker itself


def _write(root: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text)
    return root / "app"


def test_a_cycle_through_a_function_level_import_is_found_and_named(tmp_path: Path) -> None:
    app = _write(tmp_path, {
        "app/__init__.py": "",
        "app/low/__init__.py": "",
        "app/low/x.py": "def f():\n    from app.high.y import g  # lazy, but a dependency\n    return g\n",
        "app/high/__init__.py": "",
        "app/high/y.py": "from app.low import x\n\ng = 1\n",
        "app/top.py": "from app import high\nfrom .low import x\n",
    })  # fmt: skip
    edges = import_graph(app)
    assert set(edges) == {("low", "high"), ("high", "low"), ("top", "high"), ("top", "low")}
    assert [described(c, edges) for c in cycles(edges)] == [
        "high -> low -> high (app/high/y.py:1 imports app.low; app/low/x.py:2 imports app.high.y)"
    ]
    del edges["low", "high"]
    assert cycles(edges) == []
