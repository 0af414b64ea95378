"""docker/: what can be checked without a Docker engine.

The compose file's services and the command line of each (parsed by the real `handmap` parser into
the session it asks for); the Dockerfile's base, entrypoint, command and the files it copies; and
the TLS setup of docker/README.md: its certificate commands run, and the two JSON5 configs carry a
message between two nodes through a router over mutual TLS, refusing a node without a certificate;
and router-acl.json5 in a real router: each certificate may put only its own role's streams.
"""

from __future__ import annotations

import contextlib
import json
import re
import shutil
import subprocess
import time
import tomllib
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh
from deadlines import deadline_s, wait_until
from zenoh_util import free_port

from app.cli import build_parser
from app.commands.session_options import session_config_from_args
from app.transport.keys import Keys
from app.transport.query import ask, serve_queryable
from app.transport.session import TransportError

REPO = Path(__file__).resolve().parents[1]
DOCKER = REPO / "docker"
ROUTER = "tcp/router:7447"


def compose_services(text: str) -> dict[str, dict[str, str]]:
    """service -> {key: raw value} for the top-level keys of each service (a tiny YAML reader for
    this file's style: two-space indents, commands as JSON-like flow lists, no multi-line values)."""
    services: dict[str, dict[str, str]] = {}
    in_services, current = False, None
    for line in text.splitlines():
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        if not line.startswith(" "):
            in_services = line.rstrip() == "services:"
            continue
        if not in_services:
            continue
        m = re.match(r"^  (\w[\w-]*):\s*$", line)
        if m:
            current = m.group(1)
            services[current] = {}
            continue
        m = re.match(r"^    ([\w<]+):\s*(.*)$", line)
        assert m and current, f"unexpected line in services: {line!r}"
        services[current][m.group(1)] = m.group(2).strip()
    return services


@pytest.fixture(scope="module")
def services() -> dict[str, dict[str, str]]:
    return compose_services((DOCKER / "compose.yaml").read_text())


def command(service: dict[str, str]) -> list[str]:
    return list(json.loads(service["command"]))


def test_compose_has_a_router_and_every_node_as_its_client(services: dict[str, dict[str, str]]) -> None:
    assert set(services) == {"router", "robot", "mapper", "dashboard", "glove"}
    router = services["router"]
    assert "eclipse/zenoh" in router["image"] and json.loads(router["ports"]) == ["7447:7447"]
    assert command(router)[:2] == ["--listen", "tcp/0.0.0.0:7447"]
    parser = build_parser()
    subcommands = {"robot": "robot", "mapper": "mapper", "dashboard": "serve", "glove": "glove"}
    for name, sub in subcommands.items():
        service = services[name]
        assert service["<<"] == "*handmap", name  # the handmap image
        args = parser.parse_args(command(service))  # the real command line accepts it
        assert args.command == sub, name
        session = session_config_from_args(args)
        assert (session.mode, session.connect) == ("client", (ROUTER,)), name
    dashboard = parser.parse_args(command(services["dashboard"]))
    assert dashboard.host == "0.0.0.0" and json.loads(services["dashboard"]["ports"]) == ["8080:8080"]
    # `handmap serve` maps too: the headless mapper only starts when asked for, never beside it
    assert json.loads(services["mapper"]["profiles"]) == ["headless"]
    assert "profiles" not in services["dashboard"]


def test_compose_reads_the_same_with_a_real_yaml_parser(services: dict[str, dict[str, str]]) -> None:
    yaml = pytest.importorskip("yaml")
    doc = yaml.safe_load((DOCKER / "compose.yaml").read_text())
    assert set(doc["services"]) == set(services)
    for name, service in doc["services"].items():
        assert service["command"] == command(services[name])
        if name != "router":
            assert service["build"] == {"context": "..", "dockerfile": "docker/Dockerfile"}
            assert service["depends_on"] == ["router"]


@pytest.mark.process
def test_dockerfile_installs_the_project_and_runs_handmap() -> None:
    text = (DOCKER / "Dockerfile").read_text()
    lines = [line.strip() for line in text.splitlines() if line.strip() and not line.lstrip().startswith("#")]
    assert lines[0] == "FROM python:3.11-slim"
    scripts = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
    entrypoint = json.loads(next(line for line in lines if line.startswith("ENTRYPOINT")).split(None, 1)[1])
    assert entrypoint == ["handmap"] and "handmap" in scripts
    cmd = json.loads(next(line for line in lines if line.startswith("CMD")).split(None, 1)[1])
    assert cmd == ["--help"]
    assert any(line.startswith("RUN pip install .") for line in lines)  # a real install, not an editable one
    copied = {source.rstrip("/") for line in lines if line.startswith("COPY") for source in line.split()[1:-1]}
    assert all((REPO / source).exists() for source in copied), copied
    # the build context is everything but what is copied (the checkout's .venv/ alone is over 1 GB)
    rules = [r for r in (DOCKER / "Dockerfile.dockerignore").read_text().splitlines() if r and not r.startswith("#")]
    assert rules[0] == "*" and {r[1:] for r in rules if r.startswith("!")} == copied, rules
    subcommands = set(build_parser()._subparsers._group_actions[0].choices)  # type: ignore[union-attr]
    assert {"glove", "mapper", "robot", "router", "serve"} <= subcommands


def readme_cert_block() -> str:
    text = (DOCKER / "README.md").read_text()
    m = re.search(r"<!-- tls-certs:.*?-->\s*```sh\n(.*?)```", text, re.S)
    assert m, "docker/README.md lost its certificate block"
    return m.group(1)


TLS = "transport/link/tls/"
ROUTER_CONFIGS = ("router-tls.json5", "router-acl.json5")


def tls_config(path: Path, **overrides: object) -> zenoh.Config:
    config = zenoh.Config.from_file(str(path))
    for key, value in overrides.items():
        config.insert_json5(key, json.dumps(value))
    return config


@pytest.fixture(scope="module")
def certs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A directory with the certificates docker/README.md makes (router on localhost/127.0.0.1),
    for the README's nodes and a monitor the access control does not name."""
    if shutil.which("openssl") is None:
        pytest.skip("needs the openssl command")
    block = readme_cert_block()
    assert block.startswith("ROUTER_HOST=")
    nodes = "glove mapper robot dashboard monitor"
    script = f'ROUTER_HOST=localhost ROUTER_IP=127.0.0.1 NODES="{nodes}"\n' + block.split("\n", 1)[1]
    directory = tmp_path_factory.mktemp("tls")
    run = subprocess.run(
        ["bash", "-euc", script], cwd=directory, capture_output=True, text=True, timeout=deadline_s(300)
    )
    assert run.returncode == 0, run.stderr
    return directory


@contextlib.contextmanager
def tls_router(config: Path, certs: Path) -> Iterator[int]:
    """A router session from a docker/ config, its certificate files from certs, on a free
    tls/127.0.0.1 port (yielded)."""
    port = free_port()
    files = {
        "root_ca_certificate": "ca.pem",
        "listen_certificate": "router.pem",
        "listen_private_key": "router-key.pem",
    }
    overrides = {TLS + key: str(certs / name) for key, name in files.items()}
    router = zenoh.open(tls_config(config, **{"listen/endpoints": [f"tls/127.0.0.1:{port}"]}, **overrides))
    try:
        yield port
    finally:
        router.close()


@contextlib.contextmanager
def tls_nodes(certs: Path, port: int, *names: str) -> Iterator[list[zenoh.Session]]:
    """Clients of the router on port with docker/node-tls.json5, each holding certs/<name>.pem."""
    sessions: list[zenoh.Session] = []
    try:
        for name in names:
            files = {
                TLS + "root_ca_certificate": str(certs / "ca.pem"),
                TLS + "connect_certificate": str(certs / f"{name}.pem"),
                TLS + "connect_private_key": str(certs / f"{name}-key.pem"),
            }
            endpoints = {"connect/endpoints": [f"tls/localhost:{port}"]}
            sessions.append(zenoh.open(tls_config(DOCKER / "node-tls.json5", **endpoints, **files)))
        yield sessions
    finally:
        for s in sessions:
            s.close()


@pytest.mark.process
def test_readme_tls_setup_carries_messages_and_refuses_strangers(certs: Path) -> None:
    with tls_router(DOCKER / "router-tls.json5", certs) as port, tls_nodes(certs, port, "glove", "robot") as nodes:
        glove, robot = nodes
        got: list[bytes] = []
        subscriber = robot.declare_subscriber("handmap/right/glove/joints", lambda s: got.append(s.payload.to_bytes()))
        deadline = time.monotonic() + deadline_s(30)
        while not got and time.monotonic() < deadline:
            glove.put("handmap/right/glove/joints", b"over mutual TLS")
            time.sleep(0.05)
        assert got and got[0] == b"over mutual TLS"
        subscriber.undeclare()
        stranger = tls_config(
            DOCKER / "node-tls.json5",
            **{"connect/endpoints": [f"tls/localhost:{port}"], TLS + "root_ca_certificate": str(certs / "ca.pem"),
               TLS + "enable_mtls": False, TLS + "connect_certificate": None, TLS + "connect_private_key": None},
        )  # fmt: skip
        with pytest.raises(zenoh.ZError, match="Unable to connect"):
            zenoh.open(stranger).close()


def test_acl_router_is_the_tls_router_plus_access_control() -> None:
    tls, acl = (zenoh.Config.from_file(str(DOCKER / name)) for name in ROUTER_CONFIGS)
    for key in ("mode", "listen", "scouting", "transport"):
        assert acl.get_json(key) == tls.get_json(key), key
    assert json.loads(acl.get_json("access_control"))["default_permission"] == "deny"


class Inbox:
    """Every (key, payload) that reaches a subscriber on key_expr, in arrival order."""

    def __init__(self, session: zenoh.Session, key_expr: str) -> None:
        self.samples: list[tuple[str, bytes]] = []
        self._subscriber = session.declare_subscriber(key_expr, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        self.samples.append((str(sample.key_expr), sample.payload.to_bytes()))

    def wait_for(self, key: str, payload: bytes, timeout: float = 10.0) -> bool:
        return wait_until(lambda: (key, payload) in self.samples, timeout)


def send_until_received(sender: zenoh.Session, key: str, inbox: Inbox, payload: bytes) -> None:
    """Put on key until the inbox has it: the put is allowed and the routes are in place."""
    deadline = time.monotonic() + deadline_s(30)
    while (key, payload) not in inbox.samples:
        assert time.monotonic() < deadline, f"{key} never arrived"
        sender.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)
        inbox.wait_for(key, payload, timeout=0.05)


def assert_refused(sender: zenoh.Session, key: str, inbox: Inbox, *, allowed_key: str) -> None:
    """sender's put on key does not reach the inbox. The control: a put on allowed_key sent right
    after it on the same link, same priority, arrives; the refused one would have come first."""
    refused = f"refused {key}".encode()
    sender.put(key, refused, congestion_control=zenoh.CongestionControl.BLOCK)
    send_until_received(sender, allowed_key, inbox, f"after {key}".encode())
    assert (key, refused) not in inbox.samples, f"the router forwarded a put on {key}"


@pytest.mark.process
def test_acl_router_lets_only_the_mapper_command_and_only_the_glove_send_joints(certs: Path) -> None:
    keys = Keys()
    names = ("glove", "mapper", "robot", "dashboard", "monitor")
    with tls_router(DOCKER / "router-acl.json5", certs) as port, tls_nodes(certs, port, *names) as nodes:
        glove, mapper, robot, dashboard, monitor = nodes
        inbox = Inbox(monitor, keys.everything)  # a certificate the access control does not name
        # the allowed senders reach the monitor (after this, every declaration has propagated)
        send_until_received(mapper, keys.robot_command, inbox, b"command")
        send_until_received(mapper, keys.mapper_metrics, inbox, b"metrics")
        send_until_received(glove, keys.glove_joints, inbox, b"joints")
        send_until_received(robot, keys.robot_state, inbox, b"state")
        # the robot and the glove cannot command; the mapper and the robot cannot send joint angles
        assert_refused(robot, keys.robot_command, inbox, allowed_key=keys.robot_state)
        assert_refused(glove, keys.robot_command, inbox, allowed_key=keys.glove_joints)
        assert_refused(mapper, keys.glove_joints, inbox, allowed_key=keys.robot_command)
        assert_refused(robot, keys.glove_joints, inbox, allowed_key=keys.robot_state)
        # the mapper's config queryable answers the dashboard, and only the dashboard
        asked: list[bytes | None] = []

        def answer(payload: bytes | None) -> tuple[bool, bytes]:
            asked.append(payload)
            return True, b"{}"

        queryable = serve_queryable(mapper, keys.mapper_config, answer)
        assert ask(dashboard, keys.mapper_config, b'{"eps": 0.02}', timeout=deadline_s(10)) == (True, b"{}")
        with pytest.raises(TransportError, match="no answer"):  # the queryable is known by now
            ask(robot, keys.mapper_config, b'{"eps": 0.5}', timeout=2.0)
        assert ask(dashboard, keys.mapper_config, timeout=deadline_s(10)) == (True, b"{}")
        assert b'{"eps": 0.5}' not in asked and asked[-1] is None, asked
        queryable.undeclare()
