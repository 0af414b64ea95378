"""The README's "Two commands": they make their own venv (stock Debian and Ubuntu refuse `pip
install` into the system's Python, PEP 668), and `.ci/run` runs the test command verbatim."""

import re

from cli_util import REPO


def two_commands() -> list[str]:
    """The shell commands of the README's "Two commands" section, without their trailing comments."""
    section = (REPO / "README.md").read_text().split("## Two commands", 1)[1].split("\n## ", 1)[0]
    return [re.sub(r"\s+#.*$", "", block.strip()) for block in re.findall(r"```sh\n(.*?)\n```", section, re.DOTALL)]


def test_the_commands_install_into_a_venv_of_their_own() -> None:
    demo, tests, *_ = two_commands()
    for command in (demo, tests):
        assert "python3 -m venv .venv && .venv/bin/pip install" in command, command
        assert "python3 -m pip install" not in command, command
    assert demo.endswith(".venv/bin/handmap demo") and tests.endswith(".venv/bin/python -m pytest -q")


def test_ci_runs_the_readme_test_command_verbatim() -> None:
    tests = two_commands()[1]
    assert tests in (REPO / ".ci" / "run").read_text().splitlines()
