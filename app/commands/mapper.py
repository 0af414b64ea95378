"""`handmap mapper`: map glove samples to robot commands over Zenoh, serving its configuration."""

from __future__ import annotations

import argparse
import json
import logging

from app.commands.mapper_options import (
    add_hands_argument,
    add_mapper_arguments,
    add_mapper_node_arguments,
    hands_from_args,
    mapper_config_from_args,
    mapper_node_config_from_args,
)
from app.commands.running import run_node
from app.commands.session_options import add_ros2_arguments, add_session_arguments, session_config_from_args
from app.errors import ConfigError
from app.mapping.mapper import MapperConfig
from app.mapping.node import MapperNode, engagement_line
from app.mapping.node_document import encode_document, read_document
from app.transport.keys import Keys
from app.transport.metrics import PHASES
from app.transport.session import DEFAULT_ENDPOINT, open_session

log = logging.getLogger("app.commands.mapper")
_OPTION_DEFAULTS = "_mapper_option_defaults"  # every option's default, to tell which ones were given


def json_object(text: str) -> dict:
    """argparse type: a JSON object."""
    try:
        value = json.loads(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"not JSON: {e}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError('expected a JSON object, e.g. {"eps": 0.02}')
    return value


def register(p: argparse.ArgumentParser) -> None:
    """The `mapper` options."""
    p.description = __doc__ + f" Listens on {DEFAULT_ENDPOINT} by default (the glove and robot connect there)."
    add_mapper_arguments(p)
    add_mapper_node_arguments(p)
    p.add_argument(
        "--settings",
        type=json_object,
        metavar="JSON",
        help='mapper settings as JSON over the options above, e.g. \'{"lo": [0.5, ...], "eps": 0.02}\' '
        "(the fields of a mapper/config get)",
    )
    add_session_arguments(p, listen=(DEFAULT_ENDPOINT,))
    add_hands_argument(p)
    add_ros2_arguments(p)
    p.add_argument(
        "--node-config",
        metavar="FILE|-",
        help="the whole configuration of the node as one JSON document (-: from stdin), instead of the options "
        'above: {"node": {...}, "mapper": {...}, "session": {...}} (app/mapping/node_document.py)',
    )
    p.set_defaults(func=run, **{_OPTION_DEFAULTS: vars(p.parse_args([]))})


def _from_document(args: argparse.Namespace) -> MapperNode:
    """The node of --node-config; raises ConfigError naming the other options given with it."""
    defaults = getattr(args, _OPTION_DEFAULTS)
    given = [name for name, default in defaults.items() if name != "node_config" and vars(args)[name] != default]
    if given:
        flags = ", ".join("--" + name.replace("_", "-") for name in given)
        raise ConfigError(f"--node-config {args.node_config} with {flags}: the document is the whole "
                          "configuration; set those in it, or drop --node-config")  # fmt: skip
    document = read_document(args.node_config)
    log.info("mapper: node configuration %s", encode_document(document).decode())
    log.info("mapper: Zenoh %s", document.session.describe())
    return MapperNode(document.node, document.mapper, document.session)


def run(args: argparse.Namespace) -> int:
    """Map until SIGINT/SIGTERM, logging a status line every few seconds. With --hands: one mapper node
    per hand (each on its own keys and thread), on one Zenoh session. With --node-config: the one node
    the document describes."""
    if args.node_config is not None:
        node = _from_document(args)
        return run_node(node, lambda: status(node, node.config.keys.hand), log)
    sides = hands_from_args(args)
    mapper_config = mapper_config_from_args(args)
    if args.settings is not None:
        mapper_config = MapperConfig.from_dict(args.settings, base=mapper_config)
    configs = [mapper_node_config_from_args(args, Keys(args.prefix, side)) for side in sides]
    session_config = session_config_from_args(args)
    log.info("mapper: Zenoh %s", session_config.describe())
    if len(configs) == 1:
        node = MapperNode(configs[0], mapper_config, session_config)
        return run_node(node, lambda: status(node, args.hand or ""), log)  # a --hand given is named
    session = open_session(session_config)  # the hands' nodes borrow it
    nodes = [MapperNode(config, mapper_config, session) for config in configs]
    try:
        return run_node(nodes, lambda: " | ".join(status(node, node.config.keys.hand) for node in nodes), log)
    finally:
        session.close()


def status(node: MapperNode, hand: str = "") -> str:
    """The status line of one mapper node (hand: named in it: with several, or with --hand, as a stack's
    mapper processes are started)."""
    name = f"mapper {hand}".strip()
    cycle, glove = node.last_cycle(), node.counters()["glove"]
    name += ": " + engagement_line(node.engagement, node.config.keys.mapper_engage)
    if node.phase in ("normalization", "compiling"):
        return f"{name}; {PHASES[node.phase]}"
    if cycle is None:
        return f"{name}; waiting for glove samples on {node.glove_source}"
    if node.stale:
        return f"{name}; no glove sample for over {node.config.stale_after_s:g} s on {node.glove_source} (stale)"
    r = cycle.result
    return (
        f"{name}; seq {cycle.seq}, {node.glove_rate_hz():.0f} Hz, D {r.D:.4f} (k=1: {r.D_k1:.4f}), "
        f"cycle {1e6 * r.elapsed_s:.0f} us, latency {1e6 * cycle.latency_s:.0f} us, "
        f"dropped {glove['dropped']}, rejected {glove['rejected']}"
    )
