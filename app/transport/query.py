"""Request/answer over Zenoh queries: a JSON queryable (get = read, get with payload = change) and its client.

    serve_queryable(session, keys.mapper_config, answer)  # answer(payload | None) -> (ok, bytes)
    ok, body = ask(session, keys.mapper_config, b'{"eps": 0.02}')
    ask_later(session, keys.mapper_config, on_reply, on_done)   # without waiting

The answer function runs on a Zenoh thread: it must be quick and must not raise (an exception is
turned into an error reply).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

import zenoh

from app.transport.session import TransportError

log = logging.getLogger("app.transport")
RETRY_S = 0.05  # pause before a query that found no queryable is sent again [s]
ZENOH_TIMEOUT = b"Timeout"  # the error body of a query that timed out (never valid JSON)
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


def _answer_of(reply: zenoh.Reply) -> tuple[bool, bytes] | None:
    """(ok, body) of a queryable's reply; None for Zenoh's own "Timeout" error, which the querying
    session and the queryable's session both send when the query outlives its timeout."""
    if reply.ok is not None:
        return True, reply.ok.payload.to_bytes()
    if reply.err is None:
        return None
    body = reply.err.payload.to_bytes()
    return None if body == ZENOH_TIMEOUT else (False, body)


def ask(
    session: zenoh.Session, key_expr: str, payload: bytes | None = None, timeout: float = 2.0
) -> tuple[bool, bytes]:
    """Query key_expr (with an optional payload) and return the first reply as (ok, body).

    A query that ends without an answer (the queryable's declaration has not reached this session
    yet, or the queryable was too slow: Zenoh's own "Timeout" error is not an answer) is sent again
    until timeout seconds have passed; then TransportError.
    """
    deadline = time.monotonic() + timeout
    while (left := deadline - time.monotonic()) > 0:
        for reply in session.get(key_expr, payload=payload, timeout=left):
            if (got := _answer_of(reply)) is not None:
                return got
        time.sleep(min(RETRY_S, max(0.0, deadline - time.monotonic())))
    raise TransportError(f"no answer on {key_expr} within {timeout:g} s: is the node running and connected?")


def ask_later(
    session: zenoh.Session,
    key_expr: str,
    on_reply: Callable[[bool, bytes], None],
    on_done: Callable[[], None],
    timeout: float = 2.0,
    payload: bytes | None = None,
) -> None:
    """Query key_expr (with an optional payload) without waiting: on_reply(ok, body) for each reply,
    then on_done() once (also after a timeout with no answer), both on a Zenoh thread."""

    def reply(r: zenoh.Reply) -> None:
        if (got := _answer_of(r)) is not None:
            on_reply(*got)

    session.get(key_expr, payload=payload, handler=zenoh.handlers.Callback(reply, on_done), timeout=timeout)
