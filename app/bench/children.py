"""Child processes of the benchmarks, each with its output in a log file of one folder.

`Children` stops every child it started (SIGTERM, then SIGKILL; see app/child.py) when its `with`
block ends, also on an error.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from app.child import Child, ChildError
from app.transport.session import free_tcp_port as free_port

__all__ = ["Child", "ChildError", "Children", "free_port"]


class Children:
    """Starts children with logs in one folder and stops them all at the end of a `with` block."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        log_dir.mkdir(parents=True, exist_ok=True)
        self._started: list[Child] = []

    def start(self, name: str, module: str, *args: str, env: Mapping[str, str] | None = None) -> Child:
        """`python -m module args` with `env` over this process's environment."""
        child = Child(module, args, self.log_dir / f"{len(self._started):02d}-{name}.log", env)
        self._started.append(child)
        return child

    def handmap(self, name: str, *args: str, env: Mapping[str, str] | None = None) -> Child:
        """A `handmap <args>` command (the real command line)."""
        return self.start(name, "app.cli", *args, env=env)

    def __enter__(self) -> Children:
        return self

    def __exit__(self, *exc: object) -> None:
        for child in reversed(self._started):
            child.stop()
