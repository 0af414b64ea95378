"""The nodes of `handmap demo` and `handmap serve`, started and stopped in order.

    demo:  session (peer, listening) + mapper process + robot (MuJoCo) + glove (demo motion) + dashboard
    serve: session (peer, listening) + mapper process + dashboard; glove and robot are external

With two hands (`--hands left,right`, StackConfig.hands) each hand has its own mapper process (a
slow solve of one hand never delays the other's commands), and in the demo its own robot and
glove, all on the one session, each on its own hand's keys (`<prefix>/<side>/...`); one dashboard
shows both.

The mapper runs in a child process (app/mapping/process.py) that joins this process's session,
so the dashboard cannot delay its cycles; the dashboard sees it through a RemoteMapper (its
metrics and its config queryable), exactly as it would see a mapper on another machine. The
other nodes share this process's session. Every message travels through Zenoh, so an external
glove or robot can join the same key expressions. When the listen endpoint is the default
(tcp/127.0.0.1:7447) and that port is taken, the session listens on a free port instead and
says so. With `--xr` the headset page (app/xr/node.py) publishes both hands' angles, and the demo
runs no synthetic gloves. The mapper process starts first: its first start takes longest
(app/mapping/node.py). Stop order is the reverse of start: dashboard, headset page, glove, robot,
mapper, session.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

from app.dashboard.app import Dashboard, DashboardConfig
from app.dashboard.hand import HandSource
from app.errors import ConfigError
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

if TYPE_CHECKING:  # the headset page loads only with --xr (its server: websockets, cryptography)
    from app.xr.certificate import Certificate
    from app.xr.node import XrConfig, XrNode

log = logging.getLogger("app.stack")


@dataclass(frozen=True)
class HandNodes:
    """One hand's nodes in a stack of several: its keys (the prefix and its side) and its nodes' settings
    (their own keys are replaced by these)."""

    keys: Keys
    mapper: MapperNodeConfig  # the hand's models, guards, engagement
    glove: GloveConfig | None = None  # None: the glove is external
    robot: RobotNodeConfig | None = None  # None: the robot is external


@dataclass(frozen=True)
class StackConfig:
    """What to run in this process."""

    session: SessionConfig = field(default_factory=lambda: SessionConfig(listen=(DEFAULT_ENDPOINT,)))
    fallback_listen: bool = True  # listen on a free port when the session's listen port is taken
    keys: Keys = field(default_factory=Keys)
    # engaged by default, as handmap demo starts (it drives its own simulation); serve passes its own
    mapper: MapperNodeConfig = field(default_factory=lambda: MapperNodeConfig(engaged=True))
    mapper_config: MapperConfig = field(default_factory=MapperConfig)  # every hand's mapper starts with it
    glove: GloveConfig | None = field(default_factory=GloveConfig)  # None: the glove is external
    robot: RobotNodeConfig | None = field(default_factory=RobotNodeConfig)  # None: the robot is external
    dashboard: DashboardConfig | None = field(default_factory=DashboardConfig)  # None: no dashboard (benchmarks)
    # two hands (`--hands left,right`): each hand's nodes, instead of keys, mapper, glove and robot above
    hands: tuple[HandNodes, ...] = ()
    xr: XrConfig | None = None  # the headset page, publishing both hands' angles (its gloves: no others)
    xr_certificate: Certificate | None = None  # its TLS certificate (None: plain HTTP, on loopback)

    def __post_init__(self) -> None:
        sides = [h.keys.hand for h in self.hands]
        if len(set(sides)) != len(sides) or len({h.keys.prefix for h in self.hands}) > 1:
            raise ConfigError(f"hands: each hand once, under one prefix; got {[h.keys.base for h in self.hands]}")

    def hand_nodes(self) -> tuple[HandNodes, ...]:
        """The hands to run: `hands`, or the one hand of keys, mapper, glove and robot."""
        return self.hands or (HandNodes(self.keys, self.mapper, self.glove, self.robot),)


@dataclass
class RunningHand:
    """One hand's running nodes: its mapper process, the mapper as seen over Zenoh, robot and glove."""

    keys: Keys
    mapper: RemoteMapper | None = None
    mapper_process: MapperProcess | None = None
    robot: RobotNode | None = None
    glove: GloveNode | None = None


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
    """The nodes of the demo (or serve) on one Zenoh session: per hand a mapper process, and in the demo
    a robot and a glove; one dashboard for all hands."""

    def __init__(self, config: StackConfig) -> None:
        self.config = config
        self.session: Session | None = None
        self.session_config: SessionConfig = config.session
        self.hands: list[RunningHand] = []  # in the order of config.hand_nodes()
        self.dashboard: Dashboard | None = None
        self.xr: XrNode | None = None

    # the first hand's nodes: the only hand's, as most callers run one
    @property
    def mapper(self) -> RemoteMapper | None:
        return self.hands[0].mapper if self.hands else None

    @property
    def mapper_process(self) -> MapperProcess | None:
        return self.hands[0].mapper_process if self.hands else None

    @property
    def robot(self) -> RobotNode | None:
        return self.hands[0].robot if self.hands else None

    @property
    def glove(self) -> GloveNode | None:
        return self.hands[0].glove if self.hands else None

    @property
    def endpoint(self) -> str:
        """Where this process's Zenoh session listens (for external nodes to connect to)."""
        return ",".join(self.session_config.listen or ()) or self.session_config.describe()

    def start(self) -> Stack:
        """Open the session and start each hand's mapper, robot and glove, then the dashboard (what the config has)."""
        cfg = self.config
        try:
            self.session, self.session_config = open_listening_session(cfg.session, cfg.fallback_listen)
            for nodes in cfg.hand_nodes():  # every mapper process first: their first start takes longest
                self.hands.append(self._start_mapper(nodes))
            for nodes, hand in zip(cfg.hand_nodes(), self.hands, strict=True):
                if nodes.robot is not None:
                    hand.robot = RobotNode(replace(nodes.robot, keys=hand.keys), self.session).start()
                if nodes.glove is not None:
                    hand.glove = GloveNode(replace(nodes.glove, keys=hand.keys), self.session).start()
            if cfg.xr is not None:
                from app.xr.node import XrNode

                self.xr = XrNode(cfg.xr, self.session, cfg.xr_certificate).start()
            if cfg.dashboard is not None:
                dashboard = replace(cfg.dashboard, endpoint=cfg.dashboard.endpoint or self.endpoint)
                sources = [
                    HandSource(h.mapper, h.keys, h.glove, nodes.mapper.ros2)
                    for nodes, h in zip(cfg.hand_nodes(), self.hands, strict=True)
                    if h.mapper is not None
                ]
                self.dashboard = Dashboard(dashboard, self.session, sources).start()
        except BaseException:
            self.stop()
            raise
        return self

    def _start_mapper(self, nodes: HandNodes) -> RunningHand:
        """One hand's mapper process and the RemoteMapper that sees it."""
        assert self.session is not None
        keys, hand = nodes.keys, RunningHand(nodes.keys)
        node = replace(nodes.mapper, keys=keys)
        human, robot = mapping_pair(keys.hand, node.human, node.robot, node.allow_mirror)  # as the mapper's
        hand.mapper = mapper = RemoteMapper(self.session, keys, human, robot, self.config.mapper_config).start()
        hand.mapper_process = MapperProcess(
            node, lambda: mapper.mapper_config, self.session_config, engaged_source=mapper.engaged_for_restart
        ).start()
        return hand

    def wait_mapper(self, timeout: float = 30.0) -> bool:
        """Wait until every hand's mapper process answers on its config queryable; True if they do."""
        deadline = time.monotonic() + timeout
        return bool(self.hands) and all(
            h.mapper is not None and h.mapper.wait_ready(max(0.0, deadline - time.monotonic())) for h in self.hands
        )

    def stop(self) -> None:
        """Stop everything that runs, in reverse order, then close the session. Idempotent."""
        nodes: list[Any] = [self.dashboard, self.xr]
        for hand in self.hands:
            nodes += [hand.glove, hand.robot]
        for hand in self.hands:
            nodes += [hand.mapper, hand.mapper_process]
        for node in nodes:
            if node is None:
                continue
            try:
                node.stop()
            except Exception:
                log.exception("stack: stopping %s failed", type(node).__name__)
        self.dashboard = self.xr = None
        self.hands = []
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
