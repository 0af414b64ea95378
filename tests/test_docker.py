"""docker/: what can be checked without a Docker engine.

The compose file's services and the command line of each (parsed by the real `handmap` parser into
the session it asks for); the Dockerfile's base, entrypoint, command and the files it copies; and
the TLS setup of docker/README.md: its certificate commands run, and the two JSON5 configs carry a
message between two nodes through a router over mutual TLS, refusing a node without a certificate.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import time
import tomllib
from pathlib import Path

import pytest
import zenoh
from deadlines import deadline_s
from zenoh_util import free_port

from app.cli import build_parser
from app.transport.options import session_config_from_args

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


def test_dockerfile_installs_the_project_and_runs_handmap() -> None:
    text = (DOCKER / "Dockerfile").read_text()
    lines = [line.strip() for line in text.splitlines() if line.strip() and not line.lstrip().startswith("#")]
    assert lines[0] == "FROM python:3.11-slim"
    scripts = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
    entrypoint = json.loads(next(line for line in lines if line.startswith("ENTRYPOINT")).split(None, 1)[1])
    assert entrypoint == ["handmap"] and "handmap" in scripts
    cmd = json.loads(next(line for line in lines if line.startswith("CMD")).split(None, 1)[1])
    assert cmd == ["--help"]
    assert any(line.startswith("RUN pip install") and "-e ." in line for line in lines)
    ignored = (DOCKER / "Dockerfile.dockerignore").read_text().split()
    for line in lines:
        if line.startswith("COPY"):
            for source in line.split()[1:-1]:
                assert (REPO / source).exists(), source
                assert source.rstrip("/") not in ignored, source
    subcommands = set(build_parser()._subparsers._group_actions[0].choices)  # type: ignore[union-attr]
    assert {"glove", "mapper", "robot", "router", "serve"} <= subcommands


def readme_cert_block() -> str:
    text = (DOCKER / "README.md").read_text()
    m = re.search(r"<!-- tls-certs:.*?-->\s*```sh\n(.*?)```", text, re.S)
    assert m, "docker/README.md lost its certificate block"
    return m.group(1)


def tls_config(path: Path, **overrides: object) -> zenoh.Config:
    config = zenoh.Config.from_file(str(path))
    for key, value in overrides.items():
        config.insert_json5(key, json.dumps(value))
    return config


@pytest.mark.skipif(shutil.which("openssl") is None, reason="needs the openssl command")
def test_readme_tls_setup_carries_messages_and_refuses_strangers(tmp_path: Path) -> None:
    block = readme_cert_block()
    assert block.startswith("ROUTER_HOST=")
    script = 'ROUTER_HOST=localhost ROUTER_IP=127.0.0.1 NODES="glove robot"\n' + block.split("\n", 1)[1]
    run = subprocess.run(
        ["bash", "-euc", script], cwd=tmp_path, capture_output=True, text=True, timeout=deadline_s(120)
    )
    assert run.returncode == 0, run.stderr
    port = free_port()
    tls = "transport/link/tls/"
    router = zenoh.open(
        tls_config(
            DOCKER / "router-tls.json5",
            **{"listen/endpoints": [f"tls/127.0.0.1:{port}"], tls + "root_ca_certificate": str(tmp_path / "ca.pem"),
               tls + "listen_certificate": str(tmp_path / "router.pem"),
               tls + "listen_private_key": str(tmp_path / "router-key.pem")},
        )
    )  # fmt: skip

    def node(name: str) -> zenoh.Session:
        files = {
            tls + "root_ca_certificate": str(tmp_path / "ca.pem"),
            tls + "connect_certificate": str(tmp_path / f"{name}.pem"),
            tls + "connect_private_key": str(tmp_path / f"{name}-key.pem"),
        }
        endpoints = {"connect/endpoints": [f"tls/localhost:{port}"]}
        return zenoh.open(tls_config(DOCKER / "node-tls.json5", **endpoints, **files))

    try:
        glove, robot = node("glove"), node("robot")
        got: list[bytes] = []
        subscriber = robot.declare_subscriber("handmap/right/glove/joints", lambda s: got.append(s.payload.to_bytes()))
        deadline = time.monotonic() + 10
        while not got and time.monotonic() < deadline:
            glove.put("handmap/right/glove/joints", b"over mutual TLS")
            time.sleep(0.05)
        assert got and got[0] == b"over mutual TLS"
        subscriber.undeclare()
        stranger = tls_config(
            DOCKER / "node-tls.json5",
            **{"connect/endpoints": [f"tls/localhost:{port}"], tls + "root_ca_certificate": str(tmp_path / "ca.pem"),
               tls + "enable_mtls": False, tls + "connect_certificate": None, tls + "connect_private_key": None},
        )  # fmt: skip
        with pytest.raises(zenoh.ZError, match="Unable to connect"):
            zenoh.open(stranger).close()
        glove.close()
        robot.close()
    finally:
        router.close()
