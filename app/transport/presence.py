"""Presence over Zenoh liveliness tokens: a node declares a token while it is in a state, others watch it.

    token = declare_presence(session, keys.mapper_ready)        # held while the mapper maps
    watcher = watch_presence(session, keys.mapper_ready, print)  # True when it appears, False when it goes

A token lives as long as its declaration and its session: Zenoh withdraws it when the node undeclares
it (or drops the last reference to it), closes its session, or its process dies and the link drops,
so a watcher also learns of a crash.
A watcher is told of the tokens already present when it is declared (history). Tokens on one key
from several sessions count as one: the key appears with the first and goes with the last.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import zenoh

from app.transport.session import Session


def declare_presence(session: Session, key: str) -> Any:
    """Declare the liveliness token `key` (one literal key); undeclare() withdraws it."""
    return session.liveliness().declare_token(key)


def watch_presence(session: Session, key: str, on_change: Callable[[bool], None]) -> Any:
    """Call on_change(True) when a token on `key` appears (also one present already), on_change(False) when it
    goes; on the Zenoh thread, so it must be quick. Returns the subscriber (undeclare() ends the watch)."""

    def on_sample(sample: zenoh.Sample) -> None:
        on_change(sample.kind == zenoh.SampleKind.PUT)

    return session.liveliness().declare_subscriber(key, on_sample, history=True)
