"""The whole configuration of one mapper node as one JSON document: what `handmap mapper --node-config
FILE` reads (`-`: standard input), and what the dashboard hands its mapper child on stdin.

    {"node":    {"human": "human_default", "robot": "shadow_hand", "keys": {"prefix": "handmap", "hand": "right"},
                 "limits": {"max_velocity": 2.0}, "status_period_s": 0.1, "ros2": null, ...},
     "mapper":  {"optimizer": "golden", "eps": 0.01, "lo": [0.5], ...},
     "session": {"mode": "peer", "connect": ["tcp/127.0.0.1:7447"], "listen": ["tcp/127.0.0.1:0"]}}

The sections are MapperNodeConfig, MapperConfig and SessionConfig, field for field (their dataclasses
are the schema, declared once); a section or field left out takes its default, a path is a string,
None is null. Decoding runs each dataclass's own checks and refuses a field that none of them has,
naming the valid ones, so a misspelled setting never falls back silently to its default.
"""

from __future__ import annotations

import dataclasses
import re
import sys
from pathlib import Path
from typing import Any

import msgspec

from app.errors import ConfigError, HandmapError
from app.mapping.mapper import MapperConfig
from app.mapping.node import MapperNodeConfig
from app.transport.session import SessionConfig


class NodeDocument(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """One mapper node: its guards and models, its mapping settings, its Zenoh session."""

    node: MapperNodeConfig = msgspec.field(default_factory=MapperNodeConfig)
    mapper: MapperConfig = msgspec.field(default_factory=MapperConfig)
    session: SessionConfig = msgspec.field(default_factory=SessionConfig)


def _encode_path(value: Any) -> Any:
    if isinstance(value, Path):
        return str(value)
    raise NotImplementedError(f"no JSON form for {type(value).__name__}")


def _decode_path(kind: type, value: Any) -> Any:
    if kind is Path and isinstance(value, str) and value:
        return Path(value)
    raise ValueError(f"Expected a file path, got {value!r}")  # msgspec adds where


def encode_document(document: NodeDocument) -> bytes:
    """The JSON text of a document (every field, defaults included)."""
    return msgspec.json.encode(document, enc_hook=_encode_path)


def _refuse_unknown(given: Any, decoded: Any, where: str) -> None:
    """Raise ConfigError for the first key of the JSON object `given` that is no field of the dataclass
    `decoded` (msgspec ignores them in dataclasses), nested objects too."""
    if not (isinstance(given, dict) and dataclasses.is_dataclass(decoded)):
        return
    names = [f.name for f in dataclasses.fields(decoded)]
    for key, value in given.items():
        if key not in names:
            raise ConfigError(f"{where}{key}: unknown field; valid: {', '.join(names)}")
        _refuse_unknown(value, getattr(decoded, key), f"{where}{key}.")


def decode_document(data: bytes | str, source: str) -> NodeDocument:
    """The document in `data` (JSON), checked; raises ConfigError (or the error of the section's own
    check) prefixed with `source`, e.g. the file's name."""
    try:
        document = msgspec.json.decode(data, type=NodeDocument, dec_hook=_decode_path)
        given = msgspec.json.decode(data)
        for section in NodeDocument.__struct_fields__:
            _refuse_unknown(given.get(section), getattr(document, section), f"{section}.")
    except msgspec.ValidationError as e:  # "Expected `float`, got `str` - at `$.node.stale_after_s`"
        what, _, at = str(e).partition(" - at `$.")
        unknown = re.fullmatch(r"Object contains unknown field `(.*)`", what)
        if unknown:  # only NodeDocument forbids them itself
            what = f"unknown section; valid: {', '.join(NodeDocument.__struct_fields__)}"
            at = unknown[1]
        field = at.rstrip("`") or "the document"
        raise ConfigError(f"{source}: {field}: {what[0].lower()}{what[1:]}".replace("`", "")) from None
    except msgspec.DecodeError as e:
        raise ConfigError(f"{source}: not a JSON document ({e})") from None
    except HandmapError as e:  # a section's own check: its own error class, when it takes a message alone
        try:
            error = type(e)(f"{source}: {e}")
        except TypeError:
            error = ConfigError(f"{source}: {e}")
        raise error from None
    return document


def read_document(path: str) -> NodeDocument:
    """The document in the file `path` ("-": standard input); raises ConfigError naming the file."""
    if path == "-":
        return decode_document(sys.stdin.buffer.read(), "the node configuration on stdin")
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise ConfigError(f"--node-config {path}: cannot read it ({e.strerror})") from None
    return decode_document(data, path)
