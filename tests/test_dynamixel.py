"""The Dynamixel driver against emulated servos on a pseudo-terminal (tests/dynamixel_emulator.py): the
bytes the ROBOTIS SDK puts on the bus, the start (present position held before torque, then a ramp at
the velocity limit), torque policies, staleness, exit, and every fault injected: a silent motor, a
corrupt CRC, a hardware error bit, the port vanishing and coming back.

The driver runs in this process, its cycles paced at DT on the wall clock as the robot node paces
them, so each written step is bounded by max_velocity * DT (by a little less when a cycle came early);
the servos move on the wall clock too.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import numpy as np
import pytest
from deadlines import wait_until
from dynamixel_emulator import GOAL_POSITION, OVERHEATING, TORQUE_ENABLE, ServoBus, crc16

from app.bench.dynamixel import bus_benchmark, format_bus
from app.dashboard.status import StatusInputs, Thresholds, driver_fields, render_status
from app.errors import HandmapError, ModelError
from app.hands.profile import PROFILE_FILE, load_profile, model_folder
from app.robot.dynamixel import MISSES_TO_FAULT, DynamixelHand
from app.robot.dynamixel_bus import DynamixelBus, fast_sync_read_bytes, sync_read_bytes, sync_write_bytes

DT = 0.01  # [s] per driver cycle (virtual)
VMAX = 2.0  # [rad/s]
MARGIN_S = 0.1  # the driver's answer timeout beyond the protocol's time [s]: this machine may be loaded
TICK = 2 * math.pi / 4096
IDS = range(16)


def _profile_or_skip() -> None:
    try:
        load_profile("leap_hand")
    except ModelError as e:
        pytest.skip(f"the LEAP Hand's URDF is not on this machine: {e}")


@pytest.fixture
def bus(tmp_path):
    _profile_or_skip()
    positions = {i: 2048 + 40 * (i % 4) for i in IDS}  # inside the URDF limits, not at zero
    with ServoBus(IDS, tmp_path / "ttyDXL", positions) as servos:
        yield servos


@pytest.fixture
def hand(bus):
    """The LEAP Hand's driver on the emulated bus (torque on at the first command), closed after the test."""
    driver = DynamixelHand("leap_hand", str(bus.path), VMAX, margin_s=MARGIN_S)
    yield driver
    driver.close()


def _profile_with(tmp_path: Path, **settings: str) -> Path:
    """A copy of the leap_hand profile with `key = value` lines of its [driver] section replaced."""
    text = (model_folder("leap_hand") / PROFILE_FILE).read_text()
    for key, value in settings.items():
        lines = [line if not line.startswith(f"{key} =") else f"{key} = {value}" for line in text.splitlines()]
        text = "\n".join(lines) + "\n"
    path = tmp_path / "leap_copy" / PROFILE_FILE
    path.parent.mkdir()
    path.write_text(text)
    return path


def _run(hand: DynamixelHand, cycles: int, target: np.ndarray | None = None) -> None:
    """`cycles` driver cycles, one per DT of wall time (none skipped when the machine falls behind)."""
    due = time.monotonic()
    for _ in range(cycles):
        if target is not None:
            hand.set_target(target)
        hand.advance(DT)
        due += DT
        time.sleep(max(0.0, due - time.monotonic()))


def _torque(bus: ServoBus) -> list[int]:
    with bus.lock:
        return [bus.servo(i).get(TORQUE_ENABLE, 1) for i in IDS]


def _status(report: dict) -> tuple[str, list[str]]:
    """The dashboard's status panel for a quiet, engaged mapper and this driver report."""
    quiet = StatusInputs(
        zid="0123456789", peers=1, routers=0, endpoint="tcp/127.0.0.1:7447", glove_hz=100.0, stale=False,
        engaged=True, engage_reason="engaged", glove_source="open_close", glove_paused=False, seq=1,
        rejected={}, dropped=0, out_of_order=0, clipped_human=0, cycle_ms=0.1, cycle_max_ms=0.2,
        latency_ms=0.5, state_age_s=0.01, state_hz=200.0, tracking_max_deg=1.0, optimizer="golden",
        D=0.02, D_k1=0.03, reduction=30.0, clients=1, recording=None,
        driver=driver_fields(report),
    )  # fmt: skip
    return render_status(quiet, Thresholds())


# ---------------------------------------------------------------------------------- bytes on the bus


def test_packets_on_the_bus_are_the_protocols(tmp_path):
    """Ping, sync write of goal position and sync read of present position as the ROBOTIS e-manual's
    Protocol 2.0 examples write them (CRC bytes included), and a stuffed FF FF FD."""
    with ServoBus([1, 2], tmp_path / "ttyDXL") as servos:
        port = DynamixelBus(str(servos.path), 4_000_000, MARGIN_S)
        port.open()
        try:
            assert port.ping(1)
            assert servos.received[-1] == bytes.fromhex("FF FF FD 00 01 03 00 01 19 4E")
            assert servos.sent[-1][:8] == bytes.fromhex("FF FF FD 00 01 07 00 55")  # a status packet to it
            port.sync_write(GOAL_POSITION, 4, {1: 150, 2: 170})
            assert wait_until(lambda: len(servos.received) == 2)
            assert servos.received[-1] == bytes.fromhex(
                "FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00 82 87"
            )
            read = port.sync_read(132, 4, [1, 2], fast=False, delay_s=0.0005)
            assert servos.received[-1] == bytes.fromhex("FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA")
            assert set(read.data) == {1, 2} and not read.missing and read.corrupt == 0
            # a write whose data hold FF FF FD goes stuffed (an FD after them): the servo takes the data
            # without it. (The SDK 4.1.0 sends such data unstuffed; handmap's goals never hold FF FF FD.)
            head = bytes.fromhex("FF FF FD 00 01 0A 00 03 74 00 FF FF FD FD 00")
            stuffed = head + crc16(head).to_bytes(2, "little")
            fd = os.open(servos.path, os.O_RDWR | os.O_NOCTTY)
            try:
                os.write(fd, stuffed)
                assert wait_until(lambda: servos.servo(1).get(GOAL_POSITION, 4) == 0x00FDFFFF)
            finally:
                os.close(fd)
            port.close()
            port.open()
            fast = port.sync_read(132, 4, [1, 2], fast=True, delay_s=0.0005)
            assert servos.received[-1][7] == 0x8A and set(fast.data) == {1, 2}
            assert len(servos.sent[-1]) == fast_sync_read_bytes(2, 4)[1]
        finally:
            port.close()


def test_protocol_time_of_a_cycle_from_packet_sizes():
    """16 goals written and 16 positions read at 4 Mbaud (10 bits a byte) with the factory return delay
    of 500 us: a sync read waits 16 delays (~9 ms), a fast sync read one (~1.2 ms with the write)."""
    write = sync_write_bytes(16, 4)
    assert write == 14 + 16 * 5
    ask, answer = sync_read_bytes(16, 4)
    assert (ask, answer) == (30, 16 * 15)
    sync_ms = 1e3 * ((write + ask + answer) * 10 / 4e6 + 16 * 500e-6)
    fast_ask, fast_answer = fast_sync_read_bytes(16, 4)
    assert fast_answer == 8 + 16 * 8
    fast_ms = 1e3 * ((write + fast_ask + fast_answer) * 10 / 4e6 + 500e-6)
    assert 8.5 < sync_ms < 9.5 and 1.0 < fast_ms < 1.3


# ---------------------------------------------------------------------------------- start and ramp


def test_start_holds_the_present_position_then_ramps_at_the_velocity_limit(bus):
    present = {i: bus.servo(i).get(132, 4) for i in IDS}
    hand = DynamixelHand("leap_hand", str(bus.path), VMAX, margin_s=MARGIN_S)
    try:
        # configured as the profile says, every goal so far the servo's own position, torque still off
        s = bus.servo(5)
        assert s.get(11, 1) == 5 and s.get(38, 2) == 350 and s.get(9, 1) == 0
        assert (s.get(84, 2), s.get(82, 2), s.get(80, 2)) == (600, 0, 200)
        assert _torque(bus) == [0] * 16
        assert {g.id: g.ticks for g in bus.goals} == present and not any(g.torque for g in bus.goals)
        np.testing.assert_allclose(hand.state().position, [TICK * 40 * (i % 4) for i in IDS], atol=1e-9)
        before = len(bus.goals)
        target = np.clip(np.full(16, 1.0), hand.limits[:, 0], hand.limits[:, 1])
        _run(hand, 1, target)  # the first command: torque on, after the present position is the goal again
        assert _torque(bus) == [1] * 16
        first = {g.id: g.ticks for g in bus.goals[before:]}
        assert all(abs(first[i] - present[i]) <= 1 for i in IDS), (first, present)
        _run(hand, 60, target)
        goals = np.array([[g.ticks for g in bus.goals if g.id == i and g.torque] for i in IDS])
        steps = np.abs(np.diff(goals, axis=1)) * TICK
        assert steps.max() <= VMAX * DT + TICK  # never faster than the limit (1 tick of rounding)
        assert steps.max() >= VMAX * DT / 2  # and near it while far from the target
        assert hand.limited_steps > 0
        angles = (goals - 2048) * TICK
        assert np.all(angles >= hand.limits[:, :1] - TICK) and np.all(angles <= hand.limits[:, 1:] + TICK)
    finally:
        hand.close()


def test_targets_are_clipped_into_the_urdf_limits_and_bad_ones_refused(bus):
    hand = DynamixelHand("leap_hand", str(bus.path), 50.0, margin_s=MARGIN_S)
    try:
        assert not hand.set_target(np.full(16, np.nan)) and hand.rejected_targets == 1
        _run(hand, 40, np.full(16, 3.0))  # beyond every joint's upper limit
        assert hand.clipped_targets == 40
        top = hand.limits[:, 1]
        np.testing.assert_allclose(hand.state().setpoint, top)
        ticks = np.array([bus.servo(i).get(GOAL_POSITION, 4) for i in IDS])
        assert np.all(np.abs((ticks - 2048) * TICK - top) <= TICK)
    finally:
        hand.close()


def test_torque_off_follows_the_hand_moved_by_hand(bus):
    hand = DynamixelHand("leap_hand", str(bus.path), VMAX, torque="off", margin_s=MARGIN_S)
    try:
        _run(hand, 5, np.full(16, 0.5))
        with bus.lock:
            bus.servo(1).position = 2048 + 512  # someone bends joint 1 by 45 deg
        _run(hand, 5, np.full(16, 0.5))
        assert _torque(bus) == [0] * 16 and not any(g.torque for g in bus.goals)
        assert abs(hand.state().position[1] - math.pi / 4) < 2 * TICK
        assert hand.state().setpoint[1] == hand.state().position[1]  # a ramp would start from here
    finally:
        hand.close()


def test_a_stale_command_stream_holds_where_the_hand_is(bus, hand):
    _run(hand, 10, np.full(16, 1.0))
    moving = hand.state().setpoint.copy()
    _run(hand, round(hand.section.stale_after_s / DT) + 2)  # no command meanwhile
    assert hand.stale_holds == 1
    held = hand.state()
    np.testing.assert_array_equal(held.target, held.setpoint)
    assert np.all(np.abs(held.setpoint - moving) <= VMAX * (hand.section.stale_after_s + 3 * DT))
    _run(hand, 10)
    np.testing.assert_array_equal(hand.state().setpoint, held.setpoint)


@pytest.mark.parametrize("on_exit", ["limp", "hold"])
def test_exit_leaves_the_servos_limp_or_holding(bus, tmp_path, on_exit):
    hand = DynamixelHand(_profile_with(tmp_path, on_exit=f'"{on_exit}"'), str(bus.path), VMAX, margin_s=MARGIN_S)
    _run(hand, 10, np.full(16, 0.3))
    hand.close()
    assert _torque(bus) == ([0] * 16 if on_exit == "limp" else [1] * 16)
    if on_exit == "hold":  # held where the driver last read the hand, not where its ramp was going
        measured = np.round(hand.state().position / TICK + 2048)
        np.testing.assert_array_equal([bus.servo(i).get(GOAL_POSITION, 4) for i in IDS], measured)


# ---------------------------------------------------------------------------------- faults


def test_a_silent_motor_is_a_fault_its_torque_goes_off_and_it_comes_back(bus, hand):
    _run(hand, 5, np.zeros(16))
    bus.servo(6).silent = True
    _run(hand, MISSES_TO_FAULT + 1, np.zeros(16))
    report = hand.report()
    assert report["faults_silent"] == 1 and report["fault_active"] and report["motor_fault"][6] == 1
    assert "motor 6" in report["fault"] and "stopped answering" in report["fault"]
    assert report["torque"][6] == 0 and sum(report["torque"]) == 15  # on_fault = "motor"
    text, warnings = _status(report)
    assert "**Driver** dynamixel: bus cycle" in text and "silent 1, hardware 0, crc 0, port 0" in text
    assert warnings == [f"robot driver fault: {report['fault']}"]
    bus.servo(6).silent = False
    assert wait_until(lambda: (_run(hand, 1, np.zeros(16)), hand.report()["torque"][6])[1] == 1, timeout=10)
    report = hand.report()
    assert not report["fault_active"] and report["faults_silent"] == 1
    assert _status(report)[1] == []  # counted, no longer warned about


def test_corrupt_packets_are_counted_and_the_hand_carries_on(bus, hand):
    _run(hand, 5, np.zeros(16))
    bus.servo(9).corrupt = 1
    _run(hand, 5, np.zeros(16))
    report = hand.report()
    assert report["faults_crc"] >= 1 and report["faults_silent"] == 0
    assert not report["fault_active"] and sum(report["torque"]) == 16


@pytest.mark.parametrize("on_fault", ["motor", "all"])
def test_a_hardware_error_turns_torque_off_as_configured(bus, tmp_path, on_fault):
    hand = DynamixelHand(_profile_with(tmp_path, on_fault=f'"{on_fault}"'), str(bus.path), VMAX, margin_s=MARGIN_S)
    try:
        _run(hand, 5, np.zeros(16))
        bus.servo(2).fail(OVERHEATING)
        _run(hand, 3, np.zeros(16))
        report = hand.report()
        assert report["faults_hardware"] == 1 and report["motor_fault"][2] == 2
        assert "overheating" in report["fault"] and report["hardware_error"][2] == OVERHEATING
        assert _torque(bus) == ([1] * 2 + [0] + [1] * 13 if on_fault == "motor" else [0] * 16)
        _run(hand, 10, np.zeros(16))  # it stays so (the servo needs a reboot)
        assert _torque(bus)[2] == 0 and hand.report()["faults_hardware"] == 1
    finally:
        hand.close()


def test_the_port_vanishing_is_a_fault_and_the_hand_comes_back_when_it_returns(bus, hand):
    _run(hand, 5, np.full(16, 0.2))
    bus.unplug()
    _run(hand, 5, np.full(16, 0.2))  # never an exception
    report = hand.report()
    assert report["faults_port"] == 1 and report["fault_active"] and "port lost" in report["fault"]
    bus.plug()
    assert wait_until(lambda: (_run(hand, 1, np.full(16, 0.2)), not hand.report()["fault_active"])[1], timeout=10)
    start = len(bus.goals)
    _run(hand, 60, np.full(16, 0.4))
    assert sum(hand.report()["torque"]) == 16 and len(bus.goals) > start
    np.testing.assert_allclose(hand.state().setpoint, 0.4)


def test_no_servo_answering_at_start_is_one_clear_error(tmp_path):
    _profile_or_skip()
    with ServoBus([], tmp_path / "ttyDXL") as servos, pytest.raises(HandmapError, match="no servo answered at 4000000"):
        DynamixelHand("leap_hand", str(servos.path), VMAX)
    with pytest.raises(HandmapError, match="cannot open it"):
        DynamixelHand("leap_hand", str(tmp_path / "nothing"), VMAX)
    with pytest.raises(ModelError, match=r'has no \[driver\] section; --driver dynamixel needs .* kind = "dynamixel"'):
        DynamixelHand("fps_hand", str(tmp_path / "nothing"), VMAX)


# ---------------------------------------------------------------------------------- the bench


def test_the_bus_bench_times_four_ways_and_puts_the_return_delay_back(tmp_path):
    with ServoBus(IDS, tmp_path / "ttyDXL") as servos:
        result = bus_benchmark(str(servos.path), list(IDS), cycles=5)
        assert [servos.servo(i).get(9, 1) for i in IDS] == [250] * 16  # the factory 500 us, as before
    ways = {(w["read"], w["return_delay_us"]): w for w in result["ways"]}
    assert set(ways) == {(r, d) for r in ("sync read", "fast sync read") for d in (500, 0)}
    assert all(w["cycle"]["n"] == 5 for w in ways.values())
    assert ways[("sync read", 500)]["protocol_us"] == pytest.approx(1e6 * ((94 + 30 + 240) * 10 / 4e6 + 16 * 500e-6))
    assert ways[("fast sync read", 0)]["protocol_us"] == pytest.approx(1e6 * (94 + 30 + 136) * 10 / 4e6)
    # the emulated servos wait their return delays: 16 of them per sync read cycle
    assert ways[("sync read", 500)]["cycle"]["median_us"] > 16 * 500
    table = format_bus(result)
    assert "fast sync read" in table and table.count(" ms") >= 12


def test_the_reply_margin_comes_from_the_profile(bus, tmp_path):
    """The answer timeout's margin is the [driver] section's reply_margin_ms unless the caller gives one."""
    for robot, margin, expected in (
        (_profile_with(tmp_path, reply_margin_ms="150"), None, 0.15),
        ("leap_hand", MARGIN_S, MARGIN_S),
    ):
        hand = DynamixelHand(robot, str(bus.path), VMAX, margin_s=margin)
        try:
            assert hand.bus.margin_s == pytest.approx(expected)
        finally:
            hand.close()
    assert load_profile("leap_hand").driver.reply_margin_ms == 20.0


@pytest.mark.parametrize(
    ("line", "replacement", "error"),
    [
        ('"3" = { id = 3,', '"3" = { id = 2,', r"driver\.motors\.3\.id: ID 2 is also '2''s: IDs are unique"),
        (
            '"15" = { id = 15, zero_deg = 180.0, direction = 1 }',
            "",
            r"driver\.motors: every command joint needs a motor; missing 15",
        ),
        ("direction = 1 }", "direction = 2 }", r"driver\.motors\.0\.direction: expected 1 or -1, got the integer 2"),
        (
            'read = "fast_sync"',
            'read = "bulk"',
            r"driver\.read: expected one of fast_sync, sync, got the string 'bulk'",
        ),
        ("cycle_hz = 200", "cycle_hz = 200\nbaudrate = 1", r"driver\.baudrate: unknown key; valid keys: baud, "),
        (
            "reply_margin_ms = 20",
            "reply_margin_ms = 0",
            r"driver\.reply_margin_ms: expected a time \[ms\] in \(0, 1000\]",
        ),
        (
            "reply_margin_ms = 20",
            "reply_margin_ms = 5000",
            r"driver\.reply_margin_ms: expected a time \[ms\] in \(0, 1000\]",
        ),
    ],
)
def test_a_driver_section_is_refused_naming_its_key(tmp_path, line, replacement, error):
    _profile_or_skip()
    path = _profile_with(tmp_path)
    text = path.read_text()
    assert line in text
    path.write_text(text.replace(line, replacement, 1))
    with pytest.raises(ModelError, match=error):
        load_profile(path)
