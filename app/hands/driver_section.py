"""The `[driver]` section of a robot profile: the hardware facts a real hand's driver needs, kept in
data, not in code (app/robot/dynamixel.py reads them). For the LEAP Hand (hand_models/leap_hand):

    [driver]
    kind = "dynamixel"            # Dynamixel Protocol 2.0 servos on one serial bus
    baud = 4000000                # the bus's baud rate [bit/s]; every servo must be set to it
    operating_mode = 5            # X-series control table address 11: 5 = current-based position control
    gains = { p = 600, i = 0, d = 200 }   # position P/I/D gains (addresses 84/82/80), in the servo's units
    current_limit_ma = 350        # written to current limit (38) and goal current (102) [mA]
    current_unit_ma = 1.0         # what one unit of the current registers is on this model [mA]
    read = "fast_sync"            # "fast_sync" (one status packet for all motors) or "sync" (one per motor)
    return_delay_us = 0           # each servo's wait before it answers (address 9) [us]; factory default 500
    cycle_hz = 200                # bus cycles per second: write every goal, read every position
    stale_after_s = 0.3           # no command for this long: hold where the hand is now [s]
    reply_margin_ms = 20          # an answer's timeout beyond its time on the wire [ms]: the USB adapter's
                                  # latency and the host's scheduling (an FTDI adapter left at its 16 ms
                                  # latency timer needs more, or its timer set to 1 ms)
    on_fault = "motor"            # a faulty motor: "motor" (its torque off) or "all" (every motor's)
    on_exit = "limp"              # when the driver stops: "limp" (torque off) or "hold" (hold where it is)
    [driver.motors]               # command joint = { id, zero_deg, direction }: one entry per command joint
    "0" = { id = 0, zero_deg = 180.0, direction = 1 }

zero_deg is what the motor reads [deg] where the URDF reads 0, direction +1 or -1: motor angle =
zero + direction * joint angle.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Literal

import msgspec

from app.errors import ModelError
from app.schema import Finite, decode_table

KINDS = ("dynamixel",)
MAX_ID = 252  # the highest Dynamixel ID a servo can have (253-255 are reserved and broadcast)


def _positive(description: str, most: float = sys.float_info.max) -> msgspec.Meta:
    return msgspec.Meta(gt=0, le=most, description=description)


class _Gains(msgspec.Struct, forbid_unknown_fields=True):
    p: Annotated[int, msgspec.Meta(ge=0, le=16383)]
    i: Annotated[int, msgspec.Meta(ge=0, le=16383)]
    d: Annotated[int, msgspec.Meta(ge=0, le=16383)]


class _Motor(msgspec.Struct, forbid_unknown_fields=True):
    id: Annotated[int, msgspec.Meta(ge=0, le=MAX_ID, description=f"an integer ID 0..{MAX_ID}")]
    zero_deg: Annotated[Finite, msgspec.Meta(description="a finite number of degrees")]
    direction: Annotated[Literal[1, -1], msgspec.Meta(description="1 or -1")]


class _DriverTable(msgspec.Struct, forbid_unknown_fields=True):
    kind: Literal["dynamixel"]
    baud: Annotated[int, msgspec.Meta(gt=0, description="a baud rate [bit/s], e.g. 4000000")]
    motors: Annotated[dict[str, _Motor], msgspec.Meta(description="a table { joint = { id, zero_deg, direction } }")]
    operating_mode: Annotated[int, msgspec.Meta(ge=0, le=16, description="an operating mode, e.g. 5")] = 5
    gains: _Gains = msgspec.field(default_factory=lambda: _Gains(p=600, i=0, d=200))
    current_limit_ma: Annotated[float, _positive("a current [mA] above 0")] = 350.0
    current_unit_ma: Annotated[float, _positive("a current unit [mA] above 0")] = 1.0
    read: Literal["fast_sync", "sync"] = "fast_sync"
    return_delay_us: Annotated[int, msgspec.Meta(ge=0, le=508, description="an even number of us in 0..508")] = 0
    cycle_hz: Annotated[float, _positive("a rate in (0, 2000] Hz", 2000.0)] = 200.0
    stale_after_s: Annotated[float, _positive("a time [s] above 0")] = 0.3
    reply_margin_ms: Annotated[float, _positive("a time [ms] in (0, 1000]", 1000.0)] = 20.0
    on_fault: Literal["motor", "all"] = "motor"
    on_exit: Literal["limp", "hold"] = "limp"


@dataclass(frozen=True)
class Motor:
    """One servo: the command joint it drives, its bus ID, zero [rad] (its reading at joint 0), direction +-1."""

    joint: str
    id: int
    zero: float
    direction: int


@dataclass(frozen=True)
class DriverSection:
    """A validated `[driver]` section (module docstring); motors in the profile's command order."""

    kind: str
    baud: int
    motors: tuple[Motor, ...]
    operating_mode: int
    gains: tuple[int, int, int]  # (p, i, d)
    current_limit_ma: float
    current_unit_ma: float
    read: str
    return_delay_us: int
    cycle_hz: float
    stale_after_s: float
    reply_margin_ms: float
    on_fault: str
    on_exit: str


def parse_driver(table: object, command_order: tuple[str, ...], fail: Callable[[str, str], Exception]) -> DriverSection:
    """The `[driver]` table of a profile; every command joint has one motor, IDs are unique; raises fail(key, why)."""
    section = decode_table(table, _DriverTable, lambda key, why: fail(f"driver.{key}", why))
    for joint in section.motors:
        if joint not in command_order:
            raise fail(f"driver.motors.{joint}", f"not a command joint; valid: {', '.join(command_order)}")
    missing = [joint for joint in command_order if joint not in section.motors]
    if missing:
        raise fail("driver.motors", f"every command joint needs a motor; missing {', '.join(missing)}")
    if section.return_delay_us % 2:
        raise fail("driver.return_delay_us", f"expected an even number of us in 0..508, got {section.return_delay_us}")
    seen: dict[int, str] = {}
    for joint, motor in section.motors.items():
        if motor.id in seen:
            raise fail(f"driver.motors.{joint}.id", f"ID {motor.id} is also {seen[motor.id]!r}'s: IDs are unique")
        seen[motor.id] = joint
    motors = tuple(
        Motor(j, section.motors[j].id, math.radians(section.motors[j].zero_deg), section.motors[j].direction)
        for j in command_order
    )
    g = section.gains
    return DriverSection(
        kind=section.kind,
        baud=section.baud,
        motors=motors,
        operating_mode=section.operating_mode,
        gains=(g.p, g.i, g.d),
        current_limit_ma=section.current_limit_ma,
        current_unit_ma=section.current_unit_ma,
        read=section.read,
        return_delay_us=section.return_delay_us,
        cycle_hz=section.cycle_hz,
        stale_after_s=section.stale_after_s,
        reply_margin_ms=section.reply_margin_ms,
        on_fault=section.on_fault,
        on_exit=section.on_exit,
    )


def require_driver(section: DriverSection | None, kind: str, profile: str) -> DriverSection:
    """section if it is of `kind`; raises ModelError naming the profile and what it would need."""
    if section is None or section.kind != kind:
        has = "no [driver] section" if section is None else f"a {section.kind!r} driver"
        raise ModelError(
            f"{profile}: the robot profile has {has}; --driver {kind} needs a [driver] section with "
            f'kind = "{kind}" (app/hands/driver_section.py; hand_models/leap_hand/profile.toml has one)'
        )
    return section
