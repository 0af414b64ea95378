"""The command line loads only what the command it runs uses: `handmap --help` and `handmap glove`
import neither numba, scipy, MuJoCo nor viser (before, both imported all of them: 1,763 modules).

Each case runs the real command line in a fresh interpreter and lists the modules it imported.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from deadlines import deadline_s
from zenoh_util import REPO, endpoint, free_port

from app.cli import COMMANDS, build_parser, main

HEAVY = ("numba", "scipy", "mujoco", "viser", "cv2", "mediapipe")  # the mapper's compiler, its optimizer, the
# simulator, the dashboard, the camera's tracker
MARK = "IMPORTED "
PROBE = f"""
import json, runpy, sys
sys.argv = ["handmap", *sys.argv[1:]]
code = 0
try:
    runpy.run_module("app.cli", run_name="__main__")
except SystemExit as e:
    code = e.code
print({MARK!r} + json.dumps({{"code": code, "modules": sorted(sys.modules)}}))
"""


def imported(*args: str, cwd: Path) -> tuple[int, set[str], str]:
    """Run `handmap args` in a new interpreter: (exit code, top-level packages imported, its stdout)."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.run(
        [sys.executable, "-c", PROBE, *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=deadline_s(120)
    )
    line = next((x for x in proc.stdout.splitlines() if x.startswith(MARK)), None)
    assert line is not None, proc.stdout[-2000:] + proc.stderr[-2000:]
    report = json.loads(line[len(MARK) :])
    return report["code"], {name.split(".")[0] for name in report["modules"]}, proc.stdout


@pytest.mark.process
def test_help_lists_every_command_and_imports_no_library_of_theirs(tmp_path):
    code, packages, out = imported("--help", cwd=tmp_path)
    assert code == 0
    assert not packages & {*HEAVY, "zenoh"}, sorted(packages & {*HEAVY, "zenoh"})
    for name, (_, help_line) in COMMANDS.items():
        assert name in out and help_line.split()[0] in out, name


@pytest.mark.process
def test_glove_publishes_without_the_mapper_the_robot_or_the_dashboard_libraries(tmp_path):
    nobody = endpoint(free_port())  # a peer opens anyway and publishes to no one
    code, packages, _ = imported("glove", "--connect", nobody, "--rate", "50", "--duration", "0.3", cwd=tmp_path)
    assert code == 0
    assert "zenoh" in packages  # it did run and publish
    assert not packages & set(HEAVY), sorted(packages & set(HEAVY))


@pytest.mark.process
def test_record_writes_without_the_mapper_the_robot_or_the_dashboard_libraries(tmp_path):
    nobody = endpoint(free_port())  # nothing to record: an empty recording, its summary printed
    code, packages, out = imported("record", "--connect", nobody, "--duration", "0.3", cwd=tmp_path)
    assert code == 0 and "recorded 0 messages" in out, out
    assert "zenoh" in packages and "mcap" in packages
    assert not packages & set(HEAVY), sorted(packages & set(HEAVY))
    assert len(list((tmp_path / "recordings").glob("handmap-*.mcap"))) == 1


def test_the_parser_of_one_command_reads_its_options_as_the_full_parser_does():
    argv = ["glove", "--rate", "50", "--motion", "wave"]
    alone, full = build_parser(("glove",)).parse_args(argv), build_parser().parse_args(argv)
    assert vars(alone) == vars(full) and (alone.rate, alone.motion) == (50.0, "wave")


@pytest.mark.process
def test_help_lists_the_commands_in_the_order_a_user_meets_them(tmp_path):
    code, _, out = imported("--help", cwd=tmp_path)
    listed = re.findall(r"^    (\w+) ", out, flags=re.MULTILINE)
    assert code == 0 and listed == list(COMMANDS), out
    assert listed == ["demo", "serve", "glove", "camera", "xr", "mapper", "robot", "router", "record", "recording",
                      "map", "calibrate", "robots", "models", "bench"]  # fmt: skip


@pytest.mark.process
def test_version_is_the_installed_packages_and_loads_nothing_heavy(tmp_path):
    code, packages, out = imported("--version", cwd=tmp_path)
    assert code == 0 and out.splitlines()[0] == f"handmap {importlib.metadata.version('handmap')}", out
    assert not packages & {*HEAVY, "zenoh"}, sorted(packages & {*HEAVY, "zenoh"})


def _commands(parser: argparse.ArgumentParser, words: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    """The words of every subcommand under parser, nested ones too (`robots import`)."""
    found = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                found += [(*words, name), *_commands(sub, (*words, name))]
    return found


@pytest.mark.process
def test_a_command_line_error_names_the_command_it_is_about(tmp_path):
    """`handmap robot --bogus`, as a user types it: the usage and the error are the robot command's."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    run = subprocess.run([sys.executable, "-m", "app.cli", "robot", "--bogus"], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=deadline_s(120))  # fmt: skip
    assert run.returncode == 2 and run.stderr.startswith("usage: handmap robot "), run.stderr
    assert run.stderr.splitlines()[-1] == "handmap robot: error: unrecognized arguments: --bogus"


@pytest.mark.parametrize("command", list(COMMANDS))
def test_every_command_reports_its_own_errors(command, capsys):
    """The command and each of its actions (`robots import`): the usage and the error line name it."""
    nested = [words for words in _commands(build_parser((command,))) if words[0] == command]
    assert nested[0] == (command,)
    for words in nested:
        with pytest.raises(SystemExit) as exit_:
            main([*words, "--no-such-option"])
        err = capsys.readouterr().err
        assert exit_.value.code == 2 and err.startswith(f"usage: handmap {' '.join(words)} "), err
        assert err.splitlines()[-1].startswith(f"handmap {' '.join(words)}: error: "), err
