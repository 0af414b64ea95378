"""The options of the commands that publish human angles on the glove key (`glove`, `camera`): the human
model, `--with-names` and the Zenoh session (connecting to where the mapper listens), read back as
the fields their configurations share.

    add_glove_arguments(parser)
    config = GloveConfig(..., **glove_fields(args)); node = GloveNode(config, glove_session(args, log))
"""

from __future__ import annotations

import argparse
import logging
from typing import Any

from app.commands.session_options import add_session_arguments, keys_from_args, session_config_from_args
from app.hands.sides import DEFAULT_HUMAN
from app.transport.session import DEFAULT_ENDPOINT, SessionConfig


def add_glove_arguments(p: argparse.ArgumentParser) -> None:
    """--human, --with-names and the session options (connect to DEFAULT_ENDPOINT by default)."""
    p.add_argument("--human", help="human hand model (default: human_default, human_default_left for --hand left)")
    p.add_argument("--with-names", action="store_true", help="send the joint names in every message")
    add_session_arguments(p, connect=(DEFAULT_ENDPOINT,))


def glove_fields(args: argparse.Namespace) -> dict[str, Any]:
    """The `human`, `keys` and `with_names` fields of the command's configuration."""
    return {
        "human": args.human or DEFAULT_HUMAN[args.hand],
        "keys": keys_from_args(args),
        "with_names": args.with_names,
    }


def glove_session(args: argparse.Namespace, log: logging.Logger) -> SessionConfig:
    """The session the options describe, logged (as "<command>: Zenoh ...")."""
    session = session_config_from_args(args)
    log.info("%s: Zenoh %s", args.command, session.describe())
    return session
