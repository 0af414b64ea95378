"""Request/answer over Zenoh queries: a JSON queryable (get = read, get with payload = change) and its client.

    serve_queryable(session, keys.mapper_config, answer)  # answer(payload | None) -> (ok, bytes)
    ok, body = ask(session, keys.mapper_config, b'{"eps": 0.02}')

The answer function runs on a Zenoh thread: it must be quick and must not raise (an exception is
turned into an error reply).
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import zenoh

from app.transport.session import TransportError

log = logging.getLogger("app.transport")
Answer = Callable[[bytes | None], tuple[bool, bytes]]


def serve_queryable(session: zenoh.Session, key_expr: str, answer: Answer) -> zenoh.Queryable:
    """Declare a queryable on key_expr; keep the returned object alive (dropping it undeclares)."""

    def on_query(query: zenoh.Query) -> None:
        payload = None if query.payload is None else query.payload.to_bytes()
        try:
            ok, body = answer(payload)
        except Exception as e:  # the Zenoh thread must survive a bug in the answer
            log.exception("queryable %s: the answer failed", key_expr)
            ok, body = False, f'{{"error": "internal: {type(e).__name__}"}}'.encode()
        try:
            if ok:
                query.reply(key_expr, body, encoding=zenoh.Encoding.APPLICATION_JSON)
            else:
                query.reply_err(body, encoding=zenoh.Encoding.APPLICATION_JSON)
        except zenoh.ZError as e:
            log.warning("queryable %s: cannot reply: %s", key_expr, e)

    return session.declare_queryable(key_expr, on_query)


def ask(
    session: zenoh.Session, key_expr: str, payload: bytes | None = None, timeout: float = 2.0
) -> tuple[bool, bytes]:
    """Query key_expr (with an optional payload) and return the first reply as (ok, body).

    Raises TransportError when nobody answers within timeout seconds.
    """
    replies = session.get(key_expr, payload=payload, timeout=timeout)
    for reply in replies:
        if reply.ok is not None:
            return True, reply.ok.payload.to_bytes()
        if reply.err is not None:
            return False, reply.err.payload.to_bytes()
    raise TransportError(f"no answer on {key_expr} within {timeout:g} s: is the node running and connected?")
