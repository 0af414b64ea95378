"""The node configuration document (`handmap mapper --node-config`): every field round-trips, and a bad
document is refused naming the file, the field and what would have worked."""

from __future__ import annotations

from pathlib import Path

import pytest

from app.cli import build_parser
from app.commands.mapper import _from_document
from app.commands.mapper_options import mapper_node_config_from_args
from app.errors import ConfigError
from app.mapping.limits import MotionLimits
from app.mapping.mapper import MapperConfig
from app.mapping.node import MapperNodeConfig
from app.mapping.node_document import NodeDocument, decode_document, encode_document, read_document
from app.ros2.participant import RosConfig
from app.ros2.rmw_zenoh import RosNameError
from app.transport.keys import KeyExprError, Keys
from app.transport.session import SessionConfig


def test_a_document_round_trips_every_field() -> None:
    document = NodeDocument(
        MapperNodeConfig(
            keys=Keys("lab", "left"), limits=MotionLimits(max_velocity=None), disengage_after_s=None,
            status_period_s=0.5, ros2=RosConfig(glove_profile="manus", glove_calibration=Path("cal.toml")),
        ),
        MapperConfig(lo=(0.6,), weights=(1.0, 2.0, 3.0, 4.0, 5.0)),
        SessionConfig(mode="client", connect=("tcp/127.0.0.1:7447",), zenoh_config=Path("z.json5")),
    )  # fmt: skip
    assert decode_document(encode_document(document), "doc") == document
    assert decode_document(b"{}", "doc") == NodeDocument()  # every section and field has its default


@pytest.mark.parametrize(
    ("text", "error", "message"),
    [
        ('{"node": {"stale_after_s": true}}', ConfigError, "f.json: node.stale_after_s: expected float, got bool"),
        ('{"node": {"limits": {"max_velocty": 1}}}', ConfigError,
         "f.json: node.limits.max_velocty: unknown field; valid: max_velocity, max_acceleration, max_step_s"),
        ('{"nodes": {}}', ConfigError, "f.json: nodes: unknown section; valid: node, mapper, session"),
        ("[]", ConfigError, "f.json: the document: expected object, got array"),
        ("{", ConfigError, "f.json: not a JSON document"),
        ('{"node": {"status_period_s": 0}}', ConfigError, "f.json: status_period_s: must be positive, got 0"),
        ('{"node": {"keys": {"hand": "a/b"}}}', KeyExprError, "f.json: hand 'a/b': must be one key chunk"),
        ('{"node": {"ros2": {"glove_profile": "m", "glove_calibration": ""}}}', ConfigError,
         "f.json: node.ros2.glove_calibration: expected a file path, got ''"),
        ('{"node": {"ros2": {"domain_id": 300}}}', RosNameError, "f.json: "),
        ('{"mapper": {"eps": 7}}', ConfigError, "f.json: eps: must be within 0.0001..0.5"),
        ('{"session": {"listen": "tcp/127.0.0.1:1"}}', ConfigError, "f.json: session.listen: expected array | null"),
    ],
)  # fmt: skip
def test_a_bad_document_is_refused_naming_the_file_and_field(text: str, error: type, message: str) -> None:
    with pytest.raises(error) as raised:
        decode_document(text, "f.json")
    assert str(raised.value).startswith(message), raised.value


def test_node_config_is_the_whole_configuration(tmp_path: Path) -> None:
    path = tmp_path / "node.json"
    path.write_bytes(encode_document(NodeDocument(MapperNodeConfig(status_period_s=0.25, realtime_priority=0))))
    parser = build_parser(["mapper"])
    node = _from_document(parser.parse_args(["mapper", "--node-config", str(path)]))
    assert node.config == MapperNodeConfig(status_period_s=0.25, realtime_priority=0)
    with pytest.raises(ConfigError, match=r"with --eps, --hand: the document is the whole configuration"):
        _from_document(parser.parse_args(["mapper", "--node-config", str(path), "--eps", "0.1", "--hand", "left"]))
    with pytest.raises(ConfigError, match=r"--node-config .*missing.json: cannot read it \(No such file"):
        read_document(str(tmp_path / "missing.json"))


def test_the_options_and_the_document_describe_the_same_node() -> None:
    options = ["--status-period", "0.3", "--realtime-priority", "0", "--stale-after", "0.5", "--max-velocity", "2"]
    parser = build_parser(["mapper"])
    node = mapper_node_config_from_args(parser.parse_args(["mapper", *options]), Keys())
    node_text = '"status_period_s": 0.3, "realtime_priority": 0, "stale_after_s": 0.5, "limits": {"max_velocity": 2}'
    text = f'{{"node": {{{node_text}}}}}'
    assert node == decode_document(text, "doc").node
