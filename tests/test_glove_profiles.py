"""Glove profiles (app/glove/profile.py), raw recordings and raw samples (app/glove/raw.py), `handmap glove
--profile` with `--raw` and `--listen-raw`.

Shipped profiles load and convert in their device's units; a profile that does not fit is refused
naming the key and what would fit; a raw file whose columns do not match is refused naming the missing
and the expected columns; raw JSON samples in both shapes decode, bad ones are refused with their
reason. End to end over real Zenoh: raw samples put on a key become canonical angles that
`handmap glove --listen-raw` publishes and a real `handmap mapper` maps into robot commands.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import orjson
import pytest
from deadlines import deadline_s, wait_until
from node_util import KEYS, processes, recording
from raw_glove import PROFILE, synthesize
from test_e2e import STARTUP_S
from zenoh_util import REPO, endpoint, free_port, session

from app.cli import main
from app.errors import GloveProfileError
from app.glove.listen import RawGloveNode
from app.glove.node import GloveConfig, GloveError
from app.glove.profile import available_profiles, calibration_from_text, load_profile
from app.glove.raw import raw_decoder, read_raw
from app.hands.model import HandModel
from app.joints import JOINT_NAMES, joint_index
from app.transport.codec import DecodeError, Reject
from app.transport.keys import KeyExprError
from app.transport.session import COMMAND, SessionConfig, declare_publisher

RAW_KEY = "lab/cyberglove/raw"


@pytest.mark.parametrize("name", ["cyberglove2", "manus", "senseglove_dk1"])
def test_shipped_profiles_load_and_give_every_joint(name: str) -> None:
    assert name in available_profiles()
    profile = load_profile(name)
    m = profile.channel_map()
    assert m.A.shape == (20, len(profile.used)) and set(profile.used) <= set(profile.channels)
    assert profile.source and profile.description  # where the names come from is written down
    assert "source" in profile.path.read_text() and "#" in profile.path.read_text()


@pytest.mark.parametrize(
    ("name", "channel", "value", "joint", "degrees"),
    [
        ("manus", "IndexMCPStretch", 90.0, "index_mcp", -90.0),  # a stretch bends positive, handmap negative
        ("senseglove_dk1", "index_mcp", 1.0, "index_mcp", -np.degrees(1.0)),  # radians in, degrees out
        ("cyberglove2", "PinkieDIJ", 40.0, "little_dip", -40.0),  # counts taken as degrees until calibrated
    ],
)
def test_profiles_convert_in_their_devices_units(
    name: str, channel: str, value: float, joint: str, degrees: float
) -> None:
    profile = load_profile(name)
    raw = np.zeros(len(profile.used))
    raw[profile.used.index(channel)] = value
    theta = np.degrees(profile.channel_map()(raw))
    assert theta[joint_index(joint)] == pytest.approx(degrees)
    assert np.count_nonzero(np.abs(theta) > 1e-9) == 1


def test_a_combination_sums_the_between_finger_sensors() -> None:
    m = PROFILE.channel_map()
    raw = np.zeros(len(PROFILE.used))
    raw[PROFILE.used.index("RingMiddleAb")], raw[PROFILE.used.index("PinkieRingAb")] = 10.0, 5.0
    theta = np.degrees(m(raw))
    assert theta[joint_index("ring_abd")] == pytest.approx(10.0) and theta[joint_index("little_abd")] == pytest.approx(
        15.0
    )
    assert theta[joint_index("middle_abd")] == 0.0  # the reference finger, held


def profile_file(tmp_path: Path, joints: dict[str, str]) -> Path:
    lines = ['name = "test"', 'channels = ["A", "B"]', "[joints]"]
    lines += [f"{j} = {joints.get(j, '{}')}" for j in JOINT_NAMES if joints.get(j) != "omit"]
    lines += [f"{j} = {v}" for j, v in joints.items() if j not in JOINT_NAMES]
    path = tmp_path / "test.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize(
    ("joints", "message"),
    [
        (
            {"index_pp": '{ channel = "A" }'},
            r"joints\.index_pp: unknown joint; valid: thumb_abd, thumb_mcp, .*little_dip",
        ),
        ({"index_mcp": '{ channel = "C" }'}, r"joints\.index_mcp\.channel: unknown channel 'C'; valid: A, B"),
        ({"index_mcp": "{ combine = { A = 1, D = 2 } }"}, r"combine\.D: unknown channel; valid: A, B"),
        ({"index_mcp": "omit"}, r"joints: missing index_mcp; give every canonical joint"),
        ({"index_mcp": '{ channel = "A", sign = 2 }'}, r"index_mcp\.sign: expected 1 or -1"),
        (
            {"index_mcp": '{ channel = "A", scale = -1 }'},
            r"scale: expected a positive number \(the sign goes in sign\)",
        ),
        ({"index_mcp": '{ channel = "A", combine = { B = 1 } }'}, r"either channel .* or combine, not both"),
        ({"index_mcp": '{ channel = "A", coupling = { A = 0 } }'}, r"coupling\.A: is also a term"),
        ({"index_mcp": '{ channel = "A", gain = 3 }'}, r"index_mcp\.gain: unknown key; valid: channel, combine"),
        ({"index_mcp": '{ channel = "A", offset_deg = true }'}, r"offset_deg: expected a finite number, got True"),
        ({"index_mcp": '{ channel = "A", offset_deg = inf }'}, r"offset_deg: expected a finite number, got inf"),
        ({"index_mcp": "3"}, r"joints\.index_mcp: expected a table, e\.g\. \{ channel = "),
        ({"index_mcp": "{ combine = 3 }"}, r"index_mcp\.combine: expected a table of channel = weight"),
    ],
)
def test_a_bad_profile_is_refused_naming_the_key_and_what_fits(
    tmp_path: Path, joints: dict[str, str], message: str
) -> None:
    with pytest.raises(GloveProfileError, match=message):
        load_profile(profile_file(tmp_path, joints))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("channels.ThumbRotate = { gain = true }", "W: channels.ThumbRotate.gain: expected a finite number, got True"),
        (
            "channels.ThumbRotate = { gain = 1.0, offset = nan }",
            "channels.ThumbRotate.offset: expected a finite number",
        ),
        ("channels.ThumbRotate = { gain = 1.0, bias = 2.0 }", "channels.ThumbRotate.bias: unknown key; valid: gain,"),
        ("channels.Thumb = { gain = 1.0 }", "channels.Thumb: unknown channel; valid: ThumbRotate, "),
        ("channels = 3", "W: channels: expected a table, got 3"),
        (
            "colour = 1",
            "W: colour: unknown key; valid: channels, coupling, held_to_range, never_moved, pose_residual_deg,",
        ),
        ("coupling.thumb_abd = 2", "W: coupling.thumb_abd: expected a table of channel = weight, got 2"),
        ("coupling.thumb_abd.ThumbRotate = nan", "coupling.thumb_abd.ThumbRotate: expected a finite number, got nan"),
    ],
)
def test_a_bad_calibration_is_refused_naming_the_key_and_what_fits(text: str, message: str) -> None:
    with pytest.raises(GloveProfileError) as caught:
        calibration_from_text(f'profile = "cyberglove2"\n{text}\n', "W", load_profile("cyberglove2"))
    assert message in str(caught.value), caught.value


def test_an_unknown_profile_name_lists_the_shipped_ones() -> None:
    with pytest.raises(GloveProfileError, match="shipped: cyberglove2, manus, senseglove_dk1"):
        load_profile("dataglove9000")


def raw_csv(path: Path, columns: list[str], rows: int = 3) -> Path:
    lines = [",".join(["t", *columns])] + [",".join([str(0.01 * r)] + ["1.5"] * len(columns)) for r in range(rows)]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.process
def test_a_raw_file_whose_columns_do_not_match_names_the_missing_and_expected(tmp_path: Path) -> None:
    columns = [c for c in PROFILE.channels if c not in ("IndexPIJ", "ThumbAb")]
    path = raw_csv(tmp_path / "raw.csv", columns)
    with pytest.raises(GloveProfileError) as caught:
        read_raw(path, PROFILE)
    message = str(caught.value)
    assert "missing channel columns ThumbAb, IndexPIJ of glove profile 'cyberglove2'" in message
    assert "expected t, ThumbRotate, ThumbMPJ, ThumbIJ, ThumbAb, IndexMPJ, IndexPIJ" in message
    done = subprocess.run(
        [sys.executable, "-m", "app.cli", "glove", "--profile", "cyberglove2", "--raw", str(path), "--to-csv",
         str(tmp_path / "out.csv")],
        cwd=REPO, capture_output=True, text=True, timeout=deadline_s(120),
    )  # fmt: skip
    assert done.returncode == 2 and "missing channel columns ThumbAb, IndexPIJ" in done.stderr
    assert "Traceback" not in done.stderr and not (tmp_path / "out.csv").exists()
    path = raw_csv(tmp_path / "raw.csv", list(PROFILE.channels))
    path.write_text(path.read_text().replace("1.5", "x", 1))
    with pytest.raises(GloveProfileError, match="row 2, column ThumbRotate: 'x' is not a number"):
        read_raw(path, PROFILE)


@pytest.mark.parametrize("key", ["lab//raw", "/lab/raw", "lab/**", "lab/$*", "lab raw"])
def test_a_raw_key_that_is_not_one_literal_key_is_refused_naming_a_good_one(
    key: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["glove", "--profile", "manus", "--listen-raw", key, "--duration", "1"]) == 2
    err = capsys.readouterr().err
    assert f"--listen-raw {key!r}" in err and "handmap/right/glove/raw" in err and "Traceback" not in err
    with pytest.raises(KeyExprError, match="raw_key"):
        RawGloveNode(PROFILE, None, key, KEYS)


def test_a_raw_replay_publishes_the_profile_angles(tmp_path: Path) -> None:
    path = raw_csv(tmp_path / "raw.csv", [*PROFILE.channels, "note"])
    source = GloveConfig(raw=path, profile="cyberglove2").source()
    expected = PROFILE.channel_map()(np.full(len(PROFILE.used), 1.5))
    assert np.allclose(source.at(0.01), expected) and source.duration == pytest.approx(0.02)
    with pytest.raises(GloveError, match="goes with --profile"):
        GloveConfig(raw=path)


def test_raw_samples_decode_in_both_shapes_and_bad_ones_are_refused() -> None:
    decode = raw_decoder(PROFILE)
    values = {c: float(i) for i, c in enumerate(PROFILE.channels)}
    a = decode(orjson.dumps({"t": 1.5, "channels": values}))
    b = decode(orjson.dumps({"t": 1.5, "names": list(values)[::-1], "values": list(values.values())[::-1]}))
    assert a.t == b.t == 1.5 and np.array_equal(a.values, b.values)
    assert np.array_equal(a.values, [values[c] for c in PROFILE.used])
    bad = [
        (b"{", Reject.MALFORMED_JSON, ""),
        (b"[1]", Reject.NOT_OBJECT, ""),
        (b"\xff", Reject.NOT_UTF8, ""),
        (orjson.dumps({"channels": values}), Reject.MISSING_FIELD, '"t"'),
        (orjson.dumps({"t": 1, "channels": {**values, "Wrist": 0}}), Reject.UNKNOWN_NAME, "valid: ThumbRotate, "),
        (orjson.dumps({"t": 1, "channels": {"IndexMPJ": 1}}), Reject.MISSING_FIELD, "missing channels ThumbRotate"),
        (orjson.dumps({"t": 1, "channels": {**values, "IndexMPJ": "9"}}), Reject.BAD_TYPE, "IndexMPJ"),
        (b'{"t": 1, "channels": {"IndexMPJ": 1e999}}', Reject.NOT_FINITE, ""),
        (orjson.dumps({"t": 1, "names": ["A"], "values": [1, 2]}), Reject.WRONG_LENGTH, "1 names but 2 values"),
    ]
    for payload, reason, detail in bad:
        with pytest.raises(DecodeError) as caught:
            decode(payload)
        assert caught.value.reason == reason and detail in str(caught.value), payload


def test_the_listen_node_counts_bad_samples_and_keeps_the_good_ones() -> None:
    port = free_port()
    values = {c: float(i) for i, c in enumerate(PROFILE.channels)}
    with session(SessionConfig(listen=(endpoint(port),))) as hub, recording(hub, KEYS.glove_joints) as out:
        node = RawGloveNode(PROFILE, None, RAW_KEY, KEYS, SessionConfig(connect=(endpoint(port),)))
        with node:
            publisher = declare_publisher(hub, RAW_KEY, COMMAND)

            def through() -> bool:  # a good sample reached the node and came back as angles
                publisher.put(orjson.dumps({"t": 1.0, "channels": values}))
                return wait_until(lambda: out.count(KEYS.glove_joints) > 0, timeout=0.2)

            assert wait_until(through, timeout=30)
            for bad in (b"{", orjson.dumps({"t": 2.0, "channels": {**values, "Wrist": 1.0}}), b'{"t": 2.0}'):
                publisher.put(bad)
            publisher.put(orjson.dumps({"t": 3.0, "channels": {**values, "IndexMPJ": 50.0}}))
            assert wait_until(lambda: any(m.extra["t_source"] == 3.0 for m in out.joints(KEYS.glove_joints)), 20)
            stats = node.status().raw
        got = out.joints(KEYS.glove_joints)
    assert stats.rejected == 3 and set(stats.rejected_by_reason) == {"malformed_json", "unknown_name", "missing_field"}
    assert {m.extra["t_source"] for m in got} == {1.0, 3.0} and node.status().published == len(got)
    assert got[-1].position[joint_index("index_mcp")] == pytest.approx(np.radians(-50.0))


@pytest.mark.process
def test_handmap_glove_records_raw_samples_on_a_key_to_a_trajectory_csv(tmp_path: Path) -> None:
    """`--listen-raw KEY --to-csv OUT.csv`: the samples that arrive, as angles, written when it stops (SIGTERM)."""
    port = free_port()
    out = tmp_path / "live.csv"
    with processes(tmp_path) as start, session(SessionConfig(connect=(endpoint(port),))) as hub:
        glove = start("glove", "glove", "--profile", "manus", "--listen-raw", RAW_KEY, "--to-csv", str(out),
                      "--listen", endpoint(port))  # fmt: skip
        glove.wait_log(r"recording raw samples on", timeout=deadline_s(120))
        publisher = declare_publisher(hub, RAW_KEY, COMMAND)
        names = list(load_profile("manus").channels)
        sent = 0

        def received_enough() -> bool:  # stream samples until its status line says 20 arrived
            nonlocal sent
            values = [float(sent + i) for i in range(len(names))]
            publisher.put(orjson.dumps({"t": 0.01 * sent, "names": names, "values": values}))
            sent += 1
            counts = [int(n) for n in re.findall(r"raw: (\d+) received", glove.log())]
            return bool(counts) and counts[-1] >= 20

        assert wait_until(received_enough, timeout=60, step=0.01), glove.log()
        assert glove.stop() == 0, glove.log()
    from app.trajectory import read_trajectory

    t, theta = read_trajectory(out)
    assert len(t) >= 20 and np.all(np.diff(t) > 0)
    k = np.rint(t / 0.01)  # the sample number each row names
    assert np.allclose(t, 0.01 * k) and k.max() < sent
    index_mcp = names.index("IndexMCPStretch")
    assert np.allclose(np.degrees(theta[:, joint_index("index_mcp")]), -(k + index_mcp), atol=1e-6)  # -stretch
    assert "wrote" in glove.log() and "Traceback" not in glove.log()


@pytest.mark.process
def test_raw_samples_on_a_key_are_mapped_by_a_real_mapper(tmp_path: Path, human: HandModel, robot: HandModel) -> None:
    """`handmap glove --listen-raw KEY` and `handmap mapper` as processes; the test streams raw samples on KEY
    (a fist closing and opening, over and over, as a glove streams) until the mapper commands the last one."""
    rec = synthesize(np.degrees(human.limits), reps=1, seed=3)
    used = [PROFILE.channels.index(c) for c in PROFILE.used]
    fist = np.flatnonzero(np.array(rec.labels) == "fist")[::4]
    expected = PROFILE.channel_map()(rec.raw[fist][:, used])
    period = float(rec.t[fist[-1]] - rec.t[fist[0]]) + 0.1
    port = free_port()
    with (
        processes(tmp_path) as start,
        session(SessionConfig(connect=(endpoint(port),))) as observer,
        recording(observer, KEYS.glove_joints, KEYS.robot_command, KEYS.mapper_metrics) as out,
    ):
        mapper = start("mapper", "mapper", "--engaged", "--disengage-after", "0", "--listen", endpoint(port))
        glove = start(
            "glove", "glove", "--profile", "cyberglove2", "--listen-raw", RAW_KEY, "--connect", endpoint(port)
        )

        def ready() -> bool:  # past compiling the kernels and computing the bounds (a first start takes long)
            recent = out.objects(KEYS.mapper_metrics, max(0, out.count(KEYS.mapper_metrics) - 3))
            return any(m.get("phase") in ("waiting", "mapping") for m in recent)

        assert wait_until(ready, timeout=600), mapper.log()
        publisher = declare_publisher(observer, RAW_KEY, COMMAND)
        sent = 0

        def commanded_the_last() -> bool:  # send the next sample; true once the newest glove message has its command
            nonlocal sent
            i = sent % len(fist)
            channels = dict(zip(PROFILE.channels, map(float, rec.raw[fist[i]]), strict=True))
            publisher.put(
                orjson.dumps({"t": float(rec.t[fist[i]]) + period * (sent // len(fist)), "channels": channels})
            )
            sent += 1
            commands, published = out.joints(KEYS.robot_command), out.joints(KEYS.glove_joints)
            return sent > 2 * len(fist) and bool(commands) and commands[-1].seq == published[-1].seq

        assert wait_until(commanded_the_last, timeout=STARTUP_S, step=0.02), mapper.log() + glove.log()
        published, commands = out.joints(KEYS.glove_joints), out.joints(KEYS.robot_command)
        assert glove.stop() == 0 and mapper.stop() == 0
    t_fist = rec.t[fist]
    for m in published:  # each message: the profile's angles of the raw sample its t_source names
        cycle = np.floor((m.extra["t_source"] - t_fist[0] + 1e-9) / period)
        i = int(np.argmin(np.abs(t_fist + cycle * period - m.extra["t_source"])))
        assert np.allclose(m.position, expected[i], atol=1e-9)
    assert np.all(np.diff([m.extra["t_source"] for m in published]) > 0) and np.all(
        np.diff([m.seq for m in published]) == 1
    )
    assert np.ptp(np.stack([m.position for m in published]), axis=0).max() > 0.5  # the fist closed
    seqs = [c.seq for c in commands]
    assert seqs == sorted(set(seqs)) and set(seqs) <= {m.seq for m in published}
    theta = np.stack([c.position for c in commands])
    assert np.all(theta >= robot.limits[:, 0]) and np.all(theta <= robot.limits[:, 1])
    assert "Traceback" not in glove.log() + mapper.log()
