"""The nodes of `handmap demo` and `handmap serve`, started and stopped in order.

    demo:  session (peer, listening) + mapper process + robot (MuJoCo) + glove (demo motion) + dashboard
    serve: session (peer, listening) + mapper process + dashboard; glove and robot are external

The mapper runs in a child process (app/mapping/process.py) that joins this process's session,
so the dashboard cannot delay its cycles; the dashboard sees it through a RemoteMapper (its
metrics and its config queryable), exactly as it would see a mapper on another machine. The
other nodes share this process's session. Every message travels through Zenoh, so an external
glove or robot can join the same key expressions. When the listen endpoint is the default
(tcp/127.0.0.1:7447) and that port is taken, the session listens on a free port instead and
says so. The mapper process starts first: its first start takes longest (app/mapping/node.py). Stop
order is the reverse of start: dashboard, glove, robot, mapper, session.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace
from typing import Any

from app.dashboard.app import Dashboard, DashboardConfig
from app.glove.node import GloveConfig, GloveNode
from app.hands.sides import mapping_pair
from app.mapping.mapper import MapperConfig
from app.mapping.node import MapperNodeConfig
from app.mapping.process import MapperProcess
from app.mapping.remote import RemoteMapper
from app.robot.node import RobotNode, RobotNodeConfig
from app.transport.keys import Keys
from app.transport.session import (
    DEFAULT_ENDPOINT,
    Session,
    SessionConfig,
    TransportError,
    free_tcp_port,
    open_session,
)

log = logging.getLogger("app.dashboard")


@dataclass(frozen=True)
class StackConfig:
    """What to run in this process."""

    session: SessionConfig = field(default_factory=lambda: SessionConfig(listen=(DEFAULT_ENDPOINT,)))
    fallback_listen: bool = True  # listen on a free port when the session's listen port is taken
    keys: Keys = field(default_factory=Keys)
    # engaged by default, as handmap demo starts (it drives its own simulation); serve passes its own
    mapper: MapperNodeConfig = field(default_factory=lambda: MapperNodeConfig(engaged=True))
    mapper_config: MapperConfig = field(default_factory=MapperConfig)
    glove: GloveConfig | None = field(default_factory=GloveConfig)  # None: the glove is external
    robot: RobotNodeConfig | None = field(default_factory=RobotNodeConfig)  # None: the robot is external
    dashboard: DashboardConfig | None = field(default_factory=DashboardConfig)  # None: no dashboard (benchmarks)


def open_listening_session(config: SessionConfig, fallback: bool) -> tuple[Session, SessionConfig]:
    """Open the session; if its one tcp listen port is taken and fallback is on, use a free port."""
    try:
        return open_session(config), config
    except TransportError as e:
        listen = config.listen or ()
        if not (fallback and len(listen) == 1 and listen[0].startswith("tcp/") and "in use" in str(e)):
            raise
        host = listen[0][len("tcp/") :].rsplit(":", 1)[0]
        moved = replace(config, listen=(f"tcp/{host}:{free_tcp_port(host)}",))
        log.warning("zenoh: %s is taken; listening on %s instead", listen[0], moved.listen[0])  # type: ignore[index]
        return open_session(moved), moved


class Stack:
    """The nodes of the demo (or serve) on one Zenoh session, and its mapper process."""

    def __init__(self, config: StackConfig) -> None:
        self.config = config
        self.session: Session | None = None
        self.session_config: SessionConfig = config.session
        self.robot: RobotNode | None = None
        self.mapper_process: MapperProcess | None = None
        self.mapper: RemoteMapper | None = None
        self.glove: GloveNode | None = None
        self.dashboard: Dashboard | None = None

    @property
    def endpoint(self) -> str:
        """Where this process's Zenoh session listens (for external nodes to connect to)."""
        return ",".join(self.session_config.listen or ()) or self.session_config.describe()

    def start(self) -> Stack:
        """Open the session and start robot, mapper, glove and dashboard (what the config has)."""
        cfg = self.config
        try:
            self.session, self.session_config = open_listening_session(cfg.session, cfg.fallback_listen)
            keys = cfg.keys
            node = replace(cfg.mapper, keys=keys)
            human, robot = mapping_pair(keys.hand, node.human, node.robot, node.allow_mirror)  # as the mapper's
            self.mapper = RemoteMapper(self.session, keys, human, robot, cfg.mapper_config).start()
            self.mapper_process = MapperProcess(node, lambda: self._mapper_config(), self.session_config).start()
            if cfg.robot is not None:
                self.robot = RobotNode(replace(cfg.robot, keys=keys), self.session).start()
            if cfg.glove is not None:
                self.glove = GloveNode(replace(cfg.glove, keys=keys), self.session).start()
            if cfg.dashboard is not None:
                dashboard = replace(cfg.dashboard, endpoint=cfg.dashboard.endpoint or self.endpoint)
                self.dashboard = Dashboard(dashboard, self.mapper, self.session, keys, self.glove).start()
        except BaseException:
            self.stop()
            raise
        return self

    def _mapper_config(self) -> MapperConfig:
        """The configuration to (re)start the mapper process with: the newest the mapper accepted."""
        return self.config.mapper_config if self.mapper is None else self.mapper.mapper_config

    def wait_mapper(self, timeout: float = 30.0) -> bool:
        """Wait until the mapper process answers on its config queryable; True if it does."""
        return self.mapper is not None and self.mapper.wait_ready(timeout)

    def stop(self) -> None:
        """Stop everything that runs, in reverse order, then close the session. Idempotent."""
        nodes: list[Any] = [self.dashboard, self.glove, self.robot, self.mapper, self.mapper_process]
        for node in nodes:
            if node is None:
                continue
            try:
                node.stop()
            except Exception:
                log.exception("stack: stopping %s failed", type(node).__name__)
        self.dashboard = self.glove = self.mapper = self.mapper_process = self.robot = None
        if self.session is not None:
            try:
                self.session.close()
            except Exception:
                log.exception("stack: closing the Zenoh session failed")
            self.session = None

    def __enter__(self) -> Stack:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
