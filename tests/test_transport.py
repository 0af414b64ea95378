"""The transport over real Zenoh sessions on loopback (multicast scouting off, free ports).

Keys, session configuration and CLI options; messages arriving intact and in order between two
sessions of one process and across two processes; the newest-wins mailbox and its counters;
a garbage flood that does not displace the last good sample; a restarted peer reconnecting.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import threading
import time

import numpy as np
import pytest
from deadlines import deadline_s, wait_until
from zenoh_util import child, endpoint, free_port, session, session_pair, wait_matched

from app.commands.session_options import add_session_arguments, keys_from_args, session_config_from_args
from app.transport.codec import Reject, decode_joints, encode_joints
from app.transport.keys import KeyExprError, Keys
from app.transport.mailbox import INTERNAL, Mailbox
from app.transport.presence import declare_presence, watch_presence
from app.transport.query import ask, ask_later, serve_queryable
from app.transport.session import (
    BOUNDS,
    COMMAND,
    DEFAULT_ENDPOINT,
    GLOVE,
    MAX_MESSAGE_BYTES,
    Session,
    SessionConfig,
    TransportError,
    declare_publisher,
    open_session,
    put,
)


def positions(seq: int) -> np.ndarray:
    """The angles the test publishers send with message seq (checkable on arrival)."""
    return np.sin(np.arange(20) + 0.001 * seq) * (1.0 + seq % 7)


# ------------------------------------------------------------------------------ keys


def test_keys_follow_spec_9() -> None:
    k = Keys()
    assert k.glove_joints == "handmap/right/glove/joints"
    assert k.robot_command == "handmap/right/robot/command"
    assert k.robot_state == "handmap/right/robot/state"
    assert k.mapper_metrics == "handmap/right/mapper/metrics"
    assert k.mapper_config == "handmap/right/mapper/config"
    assert k.mapper_ready == "handmap/right/mapper/ready"
    assert k.everything == "handmap/right/**"
    assert Keys("lab1/handmap", "left").robot_command == "lab1/handmap/left/robot/command"


def test_presence_is_seen_already_there_and_goes_with_its_last_holder_or_session() -> None:
    key, port = Keys("presence_test").mapper_ready, free_port()
    with session(SessionConfig(listen=(endpoint(port),))) as here:
        first: list[bool] = []
        later: list[bool] = []
        there = open_session(SessionConfig(connect=(endpoint(port),)))
        elsewhere = open_session(SessionConfig(connect=(endpoint(port),)))

        def passed(sender: Session, name: str) -> None:
            """Wait until a token `sender` declares now is seen here: what it sent before has arrived."""
            seen: list[bool] = []
            marker = declare_presence(sender, f"{key}/{name}")
            watch = watch_presence(here, f"{key}/{name}", seen.append)
            assert wait_until(lambda: seen == [True], timeout=deadline_s(10)), name
            marker.undeclare()
            watch.undeclare()

        try:
            watches = [watch_presence(here, key, first.append)]
            token = declare_presence(there, key)
            assert wait_until(lambda: first == [True], timeout=deadline_s(10)), first
            watches.append(watch_presence(here, key, later.append))  # declared after: told by history
            assert wait_until(lambda: later == [True], timeout=deadline_s(10)), later
            token.undeclare()
            assert wait_until(lambda: first == later == [True, False], timeout=deadline_s(10)), (first, later)
            token = declare_presence(there, key)  # held: a token that is dropped is withdrawn
            assert wait_until(lambda: first == [True, False, True], timeout=deadline_s(10)), first
            second = declare_presence(elsewhere, key)  # a second holder: the key stays until both are gone
            passed(elsewhere, "after-second")  # what elsewhere sent before has arrived here
            token.undeclare()
            passed(there, "after-undeclare")  # so would a DELETE for the token there
            assert first == [True, False, True], first
            second.undeclare()
            assert wait_until(lambda: first == [True, False, True, False], timeout=deadline_s(10)), first
            token = declare_presence(there, key)
            assert wait_until(lambda: first == [True, False, True, False, True], timeout=deadline_s(10)), first
        finally:
            elsewhere.close()
            there.close()  # the token goes with its session
        assert wait_until(lambda: first[-1:] == [False] and len(first) == 6, timeout=deadline_s(10)), first
        for watch in watches:
            watch.undeclare()


@pytest.mark.parametrize(
    ("prefix", "hand"),
    [("", "right"), ("handmap", ""), ("hand*", "right"), ("handmap", "le/ft"),
     ("/handmap", "right"), ("a//b", "right"), ("handmap", "r$"), ("handmap", "right hand"),
     ("handmap/", "right")],
)  # fmt: skip
def test_keys_refuse_what_zenoh_would_misread(prefix: str, hand: str) -> None:
    with pytest.raises(KeyExprError, match=r"(e\.g\.|non-empty)"):
        Keys(prefix, hand)


# ------------------------------------------------------------------------------ session config


def test_session_defaults_stay_on_loopback() -> None:
    cfg = SessionConfig().to_zenoh()
    assert cfg.get_json("mode") == '"peer"'
    assert cfg.get_json("scouting/multicast/enabled") == "false"
    assert cfg.get_json("listen/endpoints") == '["tcp/127.0.0.1:0"]'
    assert SessionConfig(mode="router").to_zenoh().get_json("listen/endpoints") == f'["{DEFAULT_ENDPOINT}"]'
    assert SessionConfig(mode="client", connect=(DEFAULT_ENDPOINT,)).to_zenoh().get_json("listen/endpoints") == "[]"


def test_session_config_errors_say_what_would_work() -> None:
    with pytest.raises(TransportError, match="--connect"):
        SessionConfig(mode="client")
    with pytest.raises(TransportError, match="cannot listen"):
        SessionConfig(mode="client", listen=("tcp/127.0.0.1:1",), connect=(DEFAULT_ENDPOINT,))
    with pytest.raises(TransportError, match="<proto>/<address>"):
        SessionConfig(connect=("127.0.0.1:7447",))
    with pytest.raises(TransportError, match="list of endpoints"):
        SessionConfig(listen="tcp/127.0.0.1:7447")  # type: ignore[arg-type]
    with pytest.raises(TransportError, match="peer, client, router"):
        SessionConfig(mode="broker")  # type: ignore[arg-type]
    with pytest.raises(TransportError, match="no such file"):
        SessionConfig(zenoh_config="/nonexistent.json5").to_zenoh()  # type: ignore[arg-type]


def test_a_client_without_a_router_fails_at_once() -> None:
    t0 = time.monotonic()
    with pytest.raises(TransportError, match="cannot open"):
        open_session(SessionConfig(mode="client", connect=(endpoint(free_port()),)))
    assert time.monotonic() - t0 < deadline_s(15)  # a deadline: it does not hang


def test_zenoh_config_file_is_used_untouched(tmp_path) -> None:
    path = tmp_path / "zenoh.json5"
    path.write_text(
        "{\n  // a comment, as JSON5 allows\n  mode: 'peer',\n"
        "  metadata: {name: 'glove-lab', location: 'bench'},\n"
        "  scouting: {multicast: {enabled: false}},\n  listen: {endpoints: ['tcp/127.0.0.1:0']},\n"
        "  connect: {retry: {period_init_ms: 2500}},\n}\n"
    )
    cfg = SessionConfig(zenoh_config=path).to_zenoh()
    assert json.loads(cfg.get_json("metadata"))["name"] == "glove-lab"
    assert '"period_init_ms":2500' in cfg.get_json("connect/retry")  # not replaced by our retry
    over = SessionConfig(zenoh_config=path, connect=(DEFAULT_ENDPOINT,)).to_zenoh()
    assert over.get_json("connect/endpoints") == f'["{DEFAULT_ENDPOINT}"]'  # explicit options apply
    assert json.loads(over.get_json("metadata"))["name"] == "glove-lab"
    bad = tmp_path / "bad.json5"
    bad.write_text("{mode: 'peer', no_such_key: 1}")
    with pytest.raises(TransportError, match="no_such_key"):
        SessionConfig(zenoh_config=bad).to_zenoh()


def test_bounds_apply_over_a_config_file_where_it_leaves_zenohs_default(tmp_path) -> None:
    plain = SessionConfig().to_zenoh()
    for key, value in BOUNDS.items():
        assert json.loads(plain.get_json(key)) == json.loads(value), key
    path = tmp_path / "zenoh.json5"
    path.write_text("{transport: {link: {rx: {max_message_size: 4096}}}}")
    cfg = SessionConfig(zenoh_config=path).to_zenoh()
    assert json.loads(cfg.get_json("transport/link/rx/max_message_size")) == 4096  # the file's own say
    assert cfg.get_json("transport/shared_memory/enabled") == "false"  # left at Zenoh's default: bounded
    assert json.loads(cfg.get_json("transport/unicast/max_sessions")) == json.loads(
        BOUNDS["transport/unicast/max_sessions"]
    )


def parse(argv: list[str], **defaults: tuple[str, ...]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_session_arguments(parser, **defaults)
    return parser.parse_args(argv)


def test_cli_options_resolve_as_documented(tmp_path) -> None:
    node = {"connect": (DEFAULT_ENDPOINT,)}
    cfg = session_config_from_args(parse([], **node))
    assert (cfg.mode, cfg.listen, cfg.connect, cfg.multicast_scouting) == (
        None,
        None,
        (DEFAULT_ENDPOINT,),
        None,
    )
    cfg = session_config_from_args(parse(["--listen", "tcp/127.0.0.1:7000"], **node))
    assert (cfg.listen, cfg.connect) == (("tcp/127.0.0.1:7000",), None)  # no hidden default connect
    cfg = session_config_from_args(
        parse(
            ["--connect", "tcp/10.0.0.2:7447,tcp/10.0.0.3:7447", "--connect", "tcp/10.0.0.4:7447"],
            **node,
        )
    )
    assert cfg.connect == ("tcp/10.0.0.2:7447", "tcp/10.0.0.3:7447", "tcp/10.0.0.4:7447")
    cfg = session_config_from_args(parse(["--mode", "router", "--multicast-scouting"], listen=(DEFAULT_ENDPOINT,)))
    assert (cfg.mode, cfg.listen, cfg.multicast_scouting) == ("router", (DEFAULT_ENDPOINT,), True)
    f = tmp_path / "z.json5"
    cfg = session_config_from_args(parse(["--zenoh-config", str(f)], **node))
    assert (cfg.zenoh_config, cfg.listen, cfg.connect) == (f, None, None)  # the file decides
    assert keys_from_args(parse(["--prefix", "lab", "--hand", "left"])) == Keys("lab", "left")


# ------------------------------------------------------------------------------ one process


def test_every_message_arrives_intact_and_in_order_between_two_sessions() -> None:
    n = 3000
    got: list[bytes] = []
    done = threading.Event()

    def on_sample(sample) -> None:
        got.append(sample.payload.to_bytes())
        if len(got) == n:
            done.set()

    with session_pair() as (a, b, _):
        sub = b.declare_subscriber("test/intact", on_sample)
        pub = declare_publisher(a, "test/intact", COMMAND)
        wait_matched(pub)
        assert str(pub.congestion_control) == "CongestionControl.BLOCK" and str(pub.encoding) == "application/json"
        sent = [encode_joints(positions(i), stamp=time.time(), seq=i) for i in range(n)]
        for payload in sent:
            pub.put(payload)
        assert done.wait(deadline_s(10)), f"{len(got)} of {n} arrived"
        sub.undeclare()
    assert got == sent
    assert [decode_joints(p).seq for p in got] == list(range(n))


def test_glove_publisher_drops_rather_than_blocks() -> None:
    with session_pair() as (a, _, _):
        assert str(declare_publisher(a, "test/glove", GLOVE).congestion_control) == "CongestionControl.DROP"


def test_session_put_uses_json_encoding() -> None:
    got = []
    with session_pair() as (a, b, _):
        sub = b.declare_subscriber("test/put", lambda s: got.append((str(s.encoding), s.payload.to_bytes())))
        probe = declare_publisher(a, "test/put", COMMAND)
        wait_matched(probe)
        put(a, "test/put", b'{"eps": 0.01}', COMMAND)
        assert wait_until(lambda: len(got) == 1)
        sub.undeclare()
    assert got == [("application/json", b'{"eps": 0.01}')]


# ------------------------------------------------------------------------------ two processes

PUBLISHER = """
import sys, time
import numpy as np
from app.transport.codec import encode_joints
from app.transport.session import COMMAND, SessionConfig, declare_publisher, open_session
from app.transport.session import wait_for_subscribers
port, n = int(sys.argv[1]), int(sys.argv[2])
s = open_session(SessionConfig(connect=(f"tcp/127.0.0.1:{port}",)))
pub = declare_publisher(s, "test/xproc", COMMAND)
assert wait_for_subscribers(pub, 10)
for i in range(n):
    position = np.sin(np.arange(20) + 0.001 * i) * (1.0 + i % 7)
    pub.put(encode_joints(position, stamp=time.time(), seq=i))
time.sleep(0.2)
s.close()
print("sent", n)
"""


@pytest.mark.process
def test_every_message_arrives_intact_and_in_order_across_processes() -> None:
    n = 5000
    port = free_port()
    box_seq: list[int] = []
    bad: list[int] = []
    done = threading.Event()

    def on_sample(sample) -> None:
        m = decode_joints(sample.payload.to_bytes())
        box_seq.append(m.seq)
        if not np.array_equal(m.position, positions(m.seq)):
            bad.append(m.seq)
        if len(box_seq) == n:
            done.set()

    with session(SessionConfig(listen=(endpoint(port),))) as s:
        sub = s.declare_subscriber("test/xproc", on_sample)
        with child(["-c", PUBLISHER, str(port), str(n)]) as proc:
            _, err = proc.communicate(timeout=deadline_s(30))
            assert proc.returncode == 0, err
        assert done.wait(deadline_s(5)), f"{len(box_seq)} of {n} arrived"
        sub.undeclare()
    assert box_seq == list(range(n)) and not bad


# A peer that is not handmap: Zenoh's own defaults (shared memory on, messages up to 1 GiB).
# argv: port, then the payload sizes [bytes] to put on test/foreign, in order.
FOREIGN_PEER = """
import sys, time, zenoh
port, sizes = int(sys.argv[1]), [int(a) for a in sys.argv[2:]]
cfg = zenoh.Config()
cfg.insert_json5("scouting/multicast/enabled", "false")
cfg.insert_json5("connect/endpoints", f'["tcp/127.0.0.1:{port}"]')
with zenoh.open(cfg) as s:
    pub = s.declare_publisher("test/foreign", congestion_control=zenoh.CongestionControl.BLOCK)
    t0 = time.monotonic()
    while not pub.matching_status.matching and time.monotonic() - t0 < 20:
        time.sleep(0.01)
    for size in sizes:
        pub.put(bytes(size))
    time.sleep(0.5)
print("sent", len(sizes))
"""


@pytest.mark.process
def test_messages_above_the_cap_never_reach_a_callback_and_the_rest_flow() -> None:
    port = free_port()
    small, big = 100, MAX_MESSAGE_BYTES + 1
    plan = [small, big] * 10 + [small] * 5
    sizes: list[int] = []
    with session(SessionConfig(listen=(endpoint(port),))) as s:
        sub = s.declare_subscriber("test/foreign", lambda sample: sizes.append(len(sample.payload.to_bytes())))
        with child(["-c", FOREIGN_PEER, str(port), *map(str, plan)]) as proc:
            _, err = proc.communicate(timeout=deadline_s(60))
            assert proc.returncode == 0, err
        assert wait_until(lambda: len(sizes) >= plan.count(small), 5), sizes
        assert sizes == [small] * plan.count(small)  # every small one, in order; no big one
        pub = declare_publisher(s, "test/foreign", COMMAND)  # the node itself is fine
        pub.put(b"{}")
        assert wait_until(lambda: len(sizes) > plan.count(small), 5)
        sub.undeclare()


def _shared_memory_mapped() -> set[str]:
    """Paths of Zenoh shared-memory segments mapped into this process."""
    with open("/proc/self/maps") as f:
        return {line.split()[-1] for line in f if "/dev/shm/" in line and ".zenoh" in line}


@pytest.mark.process
def test_a_peer_that_sends_large_messages_leaves_nothing_mapped_behind() -> None:
    """Zenoh 1.10 keeps a departed peer's 16 MiB shared-memory pool mapped (about 20 MB of RSS per peer
    session); a handmap session never takes shared memory, so the peer's segments are never mapped."""
    port = free_port()
    got = [0]
    before = _shared_memory_mapped()
    with session(SessionConfig(listen=(endpoint(port),))) as s:
        sub = s.declare_subscriber("test/foreign", lambda sample: got.__setitem__(0, got[0] + 1))
        with child(["-c", FOREIGN_PEER, str(port), *["10000"] * 2000]) as proc:
            _, err = proc.communicate(timeout=deadline_s(60))
            assert proc.returncode == 0, err
        assert wait_until(lambda: got[0] == 2000, 5), got
        assert _shared_memory_mapped() - before == set()
        sub.undeclare()


# ------------------------------------------------------------------------------ mailbox


def test_mailbox_newest_wins_and_counts() -> None:
    box: Mailbox[int] = Mailbox(int, name="t")
    assert box.take() is None and box.latest is None
    for v in (1, 2, 3):
        box.put(v)
    letter = box.take()
    assert letter is not None and letter.value == 3 and letter.number == 3
    assert box.take() is None  # already taken
    assert box.latest is not None and box.latest.value == 3  # but still in force
    box.put(4)
    assert box.take().value == 4  # type: ignore[union-attr]
    s = box.stats()
    assert (s.received, s.taken, s.dropped, s.rejected) == (4, 2, 2, 0)


def test_mailbox_take_waits_and_close_wakes() -> None:
    box: Mailbox[int] = Mailbox(int)
    t0 = time.monotonic()
    assert box.take(timeout=0.05) is None
    assert time.monotonic() - t0 >= 0.045
    threading.Timer(0.05, box.put, args=(7,)).start()
    letter = box.take(timeout=deadline_s(5))
    assert letter is not None and letter.value == 7
    threading.Timer(0.05, box.close).start()
    t0 = time.monotonic()
    assert box.take(timeout=None) is None and time.monotonic() - t0 < deadline_s(5)  # woken, not hung


def test_mailbox_counters_add_up_under_concurrency() -> None:
    box: Mailbox[int] = Mailbox(int)
    n, taken = 20_000, []
    stop = threading.Event()

    def consume() -> None:
        while not stop.is_set() or box.stats().received > box.stats().taken + box.stats().dropped:
            letter = box.take(timeout=0.01)
            if letter is not None:
                taken.append(letter.value)

    consumer = threading.Thread(target=consume)
    consumer.start()
    producers = [threading.Thread(target=lambda k=k: [box.put(k * n + i) for i in range(n)]) for k in range(2)]
    for p in producers:
        p.start()
    for p in producers:
        p.join()
    stop.set()
    consumer.join(10)
    s = box.stats()
    assert s.received == 2 * n and s.taken == len(taken) and s.taken + s.dropped == s.received
    assert len(set(taken)) == len(taken)  # nothing delivered twice
    for k in range(2):  # each producer's values arrive in its order
        mine = [v for v in taken if v // n == k]
        assert mine == sorted(mine)


class FakeSample:
    def __init__(self, payload: bytes) -> None:
        self.payload = FakePayload(payload)


class FakePayload:
    def __init__(self, data: bytes) -> None:
        self.data = data

    def __len__(self) -> int:
        return len(self.data)

    def to_bytes(self) -> bytes:
        return self.data


def test_mailbox_callback_never_raises() -> None:
    def broken(data: bytes) -> int:
        raise ZeroDivisionError("decoder bug")

    box: Mailbox[int] = Mailbox(broken)
    box.on_sample(FakeSample(b"{}"))
    box.on_sample(object())  # not even a sample
    assert box.stats().rejected_by_reason == {INTERNAL: 2}


def garbage(rng: np.random.Generator, i: int) -> bytes:
    kind = i % 6
    if kind == 0:
        return rng.bytes(int(rng.integers(1, 300)))
    if kind == 1:
        return b'{"stamp": 1, "seq": 1, "position": [NaN' + b", 0" * 19 + b"]}"
    if kind == 2:
        return encode_joints(np.zeros(20), stamp=1.0, seq=i)[:-5] + b"]}"  # cut short: invalid JSON
    if kind == 3:
        return b'{"stamp": 1, "seq": 1, "position": [' + b"0," * 18 + b"0]}"  # 19 values
    if kind == 4:
        return b'{"stamp": 1, "seq": 1, "name": ["index_pp"], "position": [0]}'
    return b"[]"


def test_garbage_flood_does_not_displace_the_last_good_sample(
    caplog: pytest.LogCaptureFixture,
) -> None:
    rng = np.random.default_rng(0)
    box = Mailbox(decode_joints, name="test/flood")
    good = positions(41)
    n_garbage = 3000
    with caplog.at_level(logging.WARNING, logger="app.transport"), session_pair() as (a, b, _):
        sub = box.subscribe(b, "test/flood")
        pub = declare_publisher(a, "test/flood", COMMAND)
        wait_matched(pub)
        pub.put(encode_joints(good, stamp=1.0, seq=41))
        assert wait_until(lambda: box.stats().received == 1)
        first = box.take()
        assert first is not None and first.value.seq == 41
        for i in range(n_garbage):
            pub.put(garbage(rng, i))
        pub.put(os.urandom(100 * 1024))  # above the codec's 64 KiB: rejected unread
        pub.put(os.urandom(10 * 1024 * 1024))  # 10 MB, above the session's cap: dropped by Zenoh
        assert wait_until(lambda: box.stats().rejected == n_garbage + 1, timeout=20), box.stats()
        assert box.take() is None  # nothing new to act on
        latest = box.latest
        assert latest is not None and latest.value.seq == 41 and np.array_equal(latest.value.position, good)
        pub.put(encode_joints(good + 0.1, stamp=2.0, seq=42))  # the stream carries on
        letter = box.take(timeout=deadline_s(5))
        assert letter is not None and letter.value.seq == 42
        sub.undeclare()
    s = box.stats()
    assert s.received == 2 and s.rejected_by_reason[Reject.TOO_LARGE] == 1
    assert {Reject.MALFORMED_JSON, Reject.WRONG_LENGTH, Reject.NOT_OBJECT} <= set(s.rejected_by_reason)
    lines = [r for r in caplog.records if "test/flood" in r.getMessage()]
    assert 1 <= len(lines) <= len(s.rejected_by_reason)  # one line per reason, not per sample


def test_a_restarted_peer_is_reconnected() -> None:
    port = free_port()
    box = Mailbox(decode_joints, name="test/restart")
    with session(SessionConfig(connect=(endpoint(port),))) as b:
        box.subscribe(b, "test/restart")
        for run in range(2):  # the listening peer starts, dies, starts again on the same port
            with session(SessionConfig(listen=(endpoint(port),))) as a:
                pub = declare_publisher(a, "test/restart", COMMAND)
                wait_matched(pub, timeout=10)
                pub.put(encode_joints(positions(run), stamp=1.0, seq=run))
                letter = box.take(timeout=deadline_s(5))
                assert letter is not None and letter.value.seq == run


# ------------------------------------------------------------------------------ queries


def test_a_slow_queryable_is_not_a_refusal() -> None:
    """Zenoh's own "Timeout" error reply is no answer: ask raises, ask_later reports nothing."""
    delay_s = 0.8

    def slow(payload: bytes | None) -> tuple[bool, bytes]:
        time.sleep(delay_s)
        return True, b'{"slow": true}'

    with session_pair() as (a, b, _):
        slow_q = serve_queryable(a, "test/slow", slow)
        refusing_q = serve_queryable(a, "test/refusing", lambda payload: (False, b'{"error": "no"}'))
        assert ask(b, "test/refusing", timeout=deadline_s(5)) == (False, b'{"error": "no"}')
        with pytest.raises(TransportError, match=r"no answer on test/slow within 0\.3 s"):
            ask(b, "test/slow", timeout=0.3)
        replies: list[tuple[bool, bytes]] = []
        done = threading.Event()
        ask_later(b, "test/slow", lambda ok, body: replies.append((ok, body)), done.set, timeout=0.3)
        assert done.wait(deadline_s(5)) and replies == []
        time.sleep(2 * delay_s)  # the queryable is idle again
        assert ask(b, "test/slow", timeout=5 * delay_s) == (True, b'{"slow": true}')
        del slow_q, refusing_q
