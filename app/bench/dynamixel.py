"""The Dynamixel bus cycle: write 16 goals (one sync write) and read 16 present positions, measured on a
serial port (a real hand with torque off, or the tests' emulator: `python tests/dynamixel_emulator.py
PATH`) next to the time the protocol needs at the bus's baud rate, computed from the packet sizes.

Four ways, each timed for `cycles` cycles: sync read (one status packet per servo, each after its
return delay) or fast sync read (one packet for all, one return delay), with the servos' factory
return delay of 500 us and with 0 us (the LEAP makers' advice). The return delay is written to the
servos (torque off first: it lives in EEPROM) and put back as it was at the end. The goals written
are the servos' own present positions, so with torque on nothing would move either.
"""

from __future__ import annotations

import time
from typing import Any

from app.bench.stats import percentiles_us
from app.errors import HandmapError
from app.robot.dynamixel import PRESENT, RETURN_DELAY, TORQUE_ENABLE
from app.robot.dynamixel_bus import (
    BITS_PER_BYTE,
    DynamixelBus,
    fast_sync_read_bytes,
    sync_read_bytes,
    sync_write_bytes,
)

POSITION, GOAL = PRESENT + 6, 116  # present position (4 bytes), goal position (4 bytes)
DELAYS_US = (500, 0)


def protocol_s(n: int, baud: int, fast: bool, delay_us: float) -> float:
    """Time on the wire of one cycle [s]: a sync write of n goals and a (fast) sync read of n positions,
    10 bits a byte, plus the return delays the read waits for (n for a sync read, 1 for a fast one)."""
    ask, answer = (fast_sync_read_bytes if fast else sync_read_bytes)(n, 4)
    wire = (sync_write_bytes(n, 4) + ask + answer) * BITS_PER_BYTE / baud
    return wire + (1 if fast else n) * 1e-6 * delay_us


def bus_benchmark(port: str, ids: list[int], baud: int = 4_000_000, cycles: int = 500) -> dict[str, Any]:
    """Time `cycles` bus cycles per read kind and return delay on `port` (module docstring); returns per
    way the measured cycle (percentiles [us]), the protocol's time [us], missed reads and corrupt packets."""
    bus = DynamixelBus(port, baud)
    bus.open()
    delays: dict[int, tuple[int, int] | None] = {}
    try:
        delays = {i: bus.read(i, RETURN_DELAY, 1, 1e-3) for i in ids}
        lost = [i for i, d in delays.items() if d is None]
        if lost:
            raise HandmapError(f"{port}: servos {lost} do not answer at {baud} baud (IDs asked: {ids})")
        for i in ids:
            bus.write(i, TORQUE_ENABLE, 1, 0)
        ways = []
        for delay_us in DELAYS_US:
            for i in ids:
                bus.write(i, RETURN_DELAY, 1, delay_us // 2)
            for fast in (False, True):
                ways.append(_time_way(bus, ids, baud, fast, delay_us, cycles))
    finally:
        if bus.is_open:
            for i, d in delays.items():
                if d is not None:
                    bus.write(i, RETURN_DELAY, 1, d[0])
        bus.close()
    return {"port": port, "baud": baud, "servos": len(ids), "cycles": cycles, "ways": ways}


def _time_way(bus: DynamixelBus, ids: list[int], baud: int, fast: bool, delay_us: int, cycles: int) -> dict[str, Any]:
    first = bus.sync_read(POSITION, 4, ids, False, 1e-6 * delay_us)
    goals = {i: int.from_bytes(first.data.get(i, bytes(4)), "little", signed=True) for i in ids}
    took, missed, corrupt = [], 0, 0
    for _ in range(cycles):
        start = time.perf_counter()
        bus.sync_write(GOAL, 4, goals)
        read = bus.sync_read(POSITION, 4, ids, fast, 1e-6 * delay_us)
        took.append(time.perf_counter() - start)
        missed += len(read.missing)
        corrupt += read.corrupt
    return {
        "read": "fast sync read" if fast else "sync read",
        "return_delay_us": delay_us,
        "protocol_us": 1e6 * protocol_s(len(ids), baud, fast, delay_us),
        "cycle": percentiles_us(took),
        "missed_reads": missed,
        "corrupt_packets": corrupt,
    }


def format_bus(result: dict[str, Any]) -> str:
    """The table `handmap bench --dynamixel` prints."""
    lines = [
        f"Dynamixel bus on {result['port']}: {result['servos']} servos at {result['baud']} baud, "
        f"{result['cycles']} cycles each (write {result['servos']} goals + read {result['servos']} positions)",
        f"{'read':<16}{'return delay':>14}{'protocol':>12}{'median':>10}{'p99':>10}{'missed':>8}",
    ]
    for w in result["ways"]:
        lines.append(
            f"{w['read']:<16}{w['return_delay_us']:>11} us{w['protocol_us'] / 1e3:>9.2f} ms"
            f"{w['cycle']['median_us'] / 1e3:>7.2f} ms{w['cycle']['p99_us'] / 1e3:>7.2f} ms{w['missed_reads']:>8}"
        )
    lines.append(
        "protocol: the bytes on the wire at the baud rate (10 bits a byte) and the return delays waited for; "
        "median, p99: the measured cycle (on an emulator, its own processing too)"
    )
    return "\n".join(lines)
