"""The Dynamixel driver: a real robot hand of Dynamixel X-series servos (the LEAP Hand) behind the robot
driver interface (app/robot/driver.py), with its hardware facts from the robot profile's `[driver]`
section (app/hands/driver_section.py).

Every bus cycle (`cycle_hz`) writes the goal position of every motor with torque on (one sync write)
and reads present current, velocity and position of every answering motor (one fast sync read, or a
sync read: `read`); every SLOW_EVERY cycles it reads hardware error status and temperature too. Joint
angle theta [rad] and motor reading m [rad] relate as m = zero + direction * theta; 4096 ticks a turn.

Safety, in the order a run meets it:
- start: every motor's operating mode, current limit and return delay are checked (and written, with
  torque off, only where they differ: they live in EEPROM), its gains and goal current written; then its present
  position is written as its goal *before* torque goes on (an X-series servo heads for whatever goal
  it holds when torque comes on), and the driver's setpoint starts there;
- torque (`torque`): "start" on at once, "command" (default) on at the first command, "off" never (a
  first run checks directions by moving the fingers by hand and watching the dashboard);
- every written goal is the setpoint, which moves towards the target (clipped into the URDF limits)
  by at most max_velocity * dt per cycle, dt the time since the last goal write (on the node's
  clock and on the wall clock, whichever is less: a long bring-up or reopen inside one cycle earns
  nothing; at most MAX_STEP_S, so a stalled host does not earn a jump); while a motor's torque is
  off its setpoint follows its position, so the ramp starts from where the hand is when torque
  comes on;
- no command for `stale_after_s`: the target becomes the setpoint, the hand holds where it is;
- faults: a motor that misses MISSES_TO_FAULT reads in a row (no answer, or only corrupt packets)
  is `silent`; a status packet's alert bit or a nonzero hardware error status (overload,
  overheating, input voltage, electrical shock, encoder), confirmed by a read of that motor alone,
  is `hardware`; packets with a bad CRC or cut short are counted as `crc`; a port that fails or
  vanishes is `port`. Each is counted, logged once, shown in `report()` (robot/state) and handled:
  `on_fault` "motor" turns that motor's torque off, "all" every motor's. A silent motor is pinged
  every RETRY_S and brought up again when it answers; a lost port is reopened every RETRY_S and the
  whole hand brought up again, from where it is. A hardware error stays until the servo is rebooted
  (power-cycle it): the servo itself keeps torque off.
- exit (`close`, also on Ctrl-C and SIGTERM through the node): `on_exit` "limp" turns torque off,
  "hold" writes the present positions as goals and leaves torque on. A process killed outright (or
  a host that hangs) leaves the servos holding their last goal.
No exception from the bus leaves this class: every failure is a counted fault.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from app.errors import ConfigError, HandmapError
from app.hands.driver_section import DriverSection, require_driver
from app.hands.profile import load_profile
from app.robot.dynamixel_bus import DynamixelBus, GroupRead, PortLost
from app.robot.sim import HandState, store_target

log = logging.getLogger(__name__)

RETURN_DELAY, OPERATING_MODE, CURRENT_LIMIT, TORQUE_ENABLE, HARDWARE_ERROR = 9, 11, 38, 64, 70
GAINS, GOAL_CURRENT, GOAL_POSITION, PRESENT, TEMPERATURE = 80, 102, 116, 126, 146  # GAINS: D, I, P (2 bytes each)
EEPROM_READS = ((OPERATING_MODE, 1), (CURRENT_LIMIT, 2), (RETURN_DELAY, 1))  # (address, bytes) checked at start
PRESENT_BYTES = 10  # present current (2), velocity (4), position (4)
ALERT = 0x80  # status error byte: the servo has a hardware error
HARDWARE_BITS = {0: "input voltage", 2: "overheating", 3: "motor encoder", 4: "electrical shock", 5: "overload"}
RAD_PER_TICK = 2 * math.pi / 4096
RAD_S_PER_VELOCITY_UNIT = 0.229 * 2 * math.pi / 60  # present velocity: 0.229 rev/min per unit
SLOW_EVERY = 20  # cycles between reads of hardware error status and temperature
MISSES_TO_FAULT = 3  # reads in a row without a good answer that make a motor silent
MAX_STEP_S = 0.05  # the longest time one written step may make up for [s]
RETRY_S = 0.5  # how often a silent motor is pinged, a lost port reopened [s]
RETURN_DELAY_MAX = 254  # the return delay register's largest value [2 us]
TORQUE_POLICIES = ("command", "start", "off")
FAULT_KINDS = ("silent", "hardware", "crc", "port")  # counted; a motor itself can be silent or in hardware error
MOTOR_FAULT_CODES = {None: 0, "silent": 1, "hardware": 2}  # report()'s motor_fault per joint


def hardware_error_text(bits: int) -> str:
    """The hardware error status bits in words, e.g. 'overheating, overload'."""
    named = [name for bit, name in HARDWARE_BITS.items() if bits & (1 << bit)]
    return ", ".join(named) or f"status {bits:#04x}"


class DynamixelHand:
    """A robot profile's hand on a Dynamixel bus, commanded by joint position targets in its command order.

    robot: a robot profile (name or path) with a `[driver]` section of kind "dynamixel"; serial_port:
    the bus's device; max_velocity: the robot's own joint speed limit [rad/s] (required);
    torque: "command", "start" or "off" (module docstring); margin_s: added to each answer's time on
    the wire to give its timeout [s] (None: the section's reply_margin_ms). Raises HandmapError if the
    port cannot be opened or no motor answers.
    """

    def __init__(
        self,
        robot: str | Path,
        serial_port: str,
        max_velocity: float | None,
        torque: str = "command",
        margin_s: float | None = None,
    ) -> None:
        if max_velocity is None:
            raise ConfigError("max_velocity: the Dynamixel driver needs the robot's velocity limit [rad/s], got none")
        if torque not in TORQUE_POLICIES:
            raise ConfigError(f"torque: expected one of {', '.join(TORQUE_POLICIES)}, got {torque!r}")
        profile = load_profile(robot)
        self.section: DriverSection = require_driver(profile.driver, "dynamixel", str(profile.path))
        self.joint_names = profile.command_order
        self.path = profile.path
        self._index = {name: i for i, name in enumerate(self.joint_names)}
        lims = [profile.tree.joints[name].limits or (-math.pi, math.pi) for name in self.joint_names]
        self.limits = np.array(lims, dtype=np.float64)
        self.limits.flags.writeable = False
        self.max_velocity = max_velocity
        self.torque_policy = torque
        motors = self.section.motors
        self._ids = [m.id for m in motors]
        self._zero = np.array([m.zero for m in motors])
        self._direction = np.array([m.direction for m in motors], dtype=np.float64)
        self._period = 1.0 / self.section.cycle_hz
        margin_s = 1e-3 * self.section.reply_margin_ms if margin_s is None else margin_s
        self.bus = DynamixelBus(serial_port, self.section.baud, margin_s)
        n = len(self._ids)
        self._lock = threading.Lock()  # guards what state(), report() and set_target share with the loop
        self._position = np.zeros(n)
        self._velocity = np.zeros(n)
        self._current = np.zeros(n)  # [A]
        self._temperature = np.zeros(n)  # [deg C]
        self._hardware = np.zeros(n, dtype=np.int64)
        self._torque = np.zeros(n, dtype=bool)
        self._fault: list[str | None] = [None] * n  # the fault a motor is in ("silent", "hardware"), None: healthy
        self._misses = np.zeros(n, dtype=np.int64)
        self._target = np.zeros(n)
        self._setpoint = np.zeros(n)
        self._delay_s = 2e-6 * RETURN_DELAY_MAX  # the servos' return delay [s] (for timeouts), until they are set
        self.clipped_targets = self.rejected_targets = self.limited_steps = self.stale_holds = 0
        self.faults = dict.fromkeys(FAULT_KINDS, 0)
        self.fault_text = ""  # the newest fault, in words
        self.cycles = 0
        self.cycle_s = 0.0  # the last bus cycle's duration [s]
        self._time = 0.0
        self._last_cycle: float | None = None
        self._last_command: float | None = None
        self._commanded = False
        self._held = False
        self._retry_at = 0.0
        self._last_write = time.monotonic()  # when goals were last written (wall clock) [s]
        self.bus.open()  # a wrong path is the user's to fix now: one clear error
        self._bring_up(list(range(n)))
        if all(self._fault[j] == "silent" for j in range(n)):
            self.bus.close()
            raise HandmapError(
                f"{serial_port}: no servo answered at {self.section.baud} baud (IDs {', '.join(map(str, self._ids))}"
                f" from {self.path}); check the hand's power supply, the cable, and that the servos are set to this "
                "baud rate (e.g. with ROBOTIS' Dynamixel Wizard)"
            )

    # ---------------------------------------------------------------- the driver interface

    @property
    def time(self) -> float:
        """Time the driver has been advanced by [s] (wall clock, as the node paces it)."""
        return self._time

    def set_target(self, position: np.ndarray | Mapping[str, float]) -> bool:
        """Joint targets [rad] in command order (or {joint: rad}); clipped into the URDF limits (counted);
        one with NaN or infinity is rejected whole (counted, returns False). Raises UnknownJoint, InputError."""
        with self._lock:
            if not store_target(self, position, self._index, self._target):
                return False
            self._last_command, self._commanded, self._held = self._time, True, False
        return True

    def advance(self, seconds: float) -> None:
        """Let `seconds` [s] of wall time pass: one bus cycle once a cycle period has gone by."""
        self._time += max(0.0, seconds)
        if self._last_cycle is None or self._time - self._last_cycle >= self._period:
            dt = self._period if self._last_cycle is None else self._time - self._last_cycle
            self._last_cycle = self._time
            started = time.perf_counter()
            self._cycle(dt)
            self.cycle_s = time.perf_counter() - started
            self.cycles += 1

    def state(self) -> HandState:
        """Measured position and velocity, target, tracking error (target - position), setpoint."""
        with self._lock:
            return HandState(
                time=self._time,
                position=_frozen(self._position),
                velocity=_frozen(self._velocity),
                target=_frozen(self._target),
                tracking_error=_frozen(self._target - self._position),
                setpoint=_frozen(self._setpoint),
            )

    def report(self) -> dict[str, Any]:
        """The driver's fields of robot/state: fault counts, the newest fault, whether one is in force now
        and per joint which (`motor_fault`: 0 none, 1 silent, 2 hardware), torque, current [A],
        temperature [deg C] and hardware error status per joint, the last bus cycle [ms]."""
        with self._lock:
            return {
                "driver": "dynamixel",
                **{f"faults_{kind}": n for kind, n in self.faults.items()},
                "fault": self.fault_text,
                "fault_active": not self.bus.is_open or any(f is not None for f in self._fault),
                "motor_fault": [MOTOR_FAULT_CODES[f] for f in self._fault],
                "torque": [int(t) for t in self._torque],
                "current": self._current.tolist(),
                "temperature": self._temperature.tolist(),
                "hardware_error": self._hardware.tolist(),
                "bus_cycle_ms": 1e3 * self.cycle_s,
                "stale_holds": self.stale_holds,
            }

    def close(self) -> None:
        """Leave the servos as `on_exit` says (limp: torque off; hold: goal = present), close the port."""
        try:
            if self.bus.is_open:
                on = [j for j in range(len(self._ids)) if self._torque[j]]
                if self.section.on_exit == "limp":
                    self._set_torque(on, False)
                else:  # one write per motor, each answered: the hand is known to hold before the port closes
                    for j in on:
                        self.bus.write(self._ids[j], GOAL_POSITION, 4, self._ticks(j, self._position[j]))
        except PortLost as e:
            log.warning("dynamixel: could not leave the servos %s: %s", self.section.on_exit, e)
        self.bus.close()

    # ---------------------------------------------------------------- the bus cycle

    def _cycle(self, dt: float) -> None:
        try:
            if not self.bus.is_open:
                self._reopen()
                return
            self._hold_if_stale()
            self._write_goals(dt)
            self._read_present()
            if self.cycles % SLOW_EVERY == 0:
                self._read_slow()
            self._apply_torque_policy()
            self._retry_silent()
        except PortLost as e:
            self._port_lost(str(e))

    def _hold_if_stale(self) -> None:
        with self._lock:
            last = self._last_command
            if last is not None and not self._held and self._time - last > self.section.stale_after_s:
                self._target[:] = np.clip(self._setpoint, self.limits[:, 0], self.limits[:, 1])
                self._held = True
                self.stale_holds += 1
                log.info("dynamixel: no command for %.2f s: holding where the hand is", self._time - last)

    def _write_goals(self, dt: float) -> None:
        budget = self.max_velocity * min(dt, time.monotonic() - self._last_write, MAX_STEP_S)  # [rad]
        with self._lock:
            on = self._torque.copy()
            gap = self._target - self._setpoint
            step = np.clip(gap, -budget, budget)
            self._setpoint[on] += step[on]
            self.limited_steps += int(np.any(np.abs(gap[on]) > budget))
            goals = {self._ids[j]: self._ticks(j, self._setpoint[j]) for j in np.flatnonzero(on).tolist()}
        self._send_goals(goals)

    def _send_goals(self, goals: dict[int, int]) -> None:
        """One sync write of goal positions {ID: ticks}; the next step's budget counts from now."""
        self.bus.sync_write(GOAL_POSITION, 4, goals)
        self._last_write = time.monotonic()

    def _ticks(self, j: int, theta: float) -> int:
        """Motor ticks of joint j at theta [rad]."""
        return round((self._zero[j] + self._direction[j] * theta) / RAD_PER_TICK)

    def _angle(self, j: int, ticks: int) -> float:
        """Joint j's angle [rad] at a motor reading [ticks]."""
        return float(self._direction[j] * (ticks * RAD_PER_TICK - self._zero[j]))

    def _read_present(self) -> None:
        active = [j for j in range(len(self._ids)) if self._fault[j] != "silent"]
        ids = [self._ids[j] for j in active]
        fast = self.section.read == "fast_sync"
        read = self.bus.sync_read(PRESENT, PRESENT_BYTES, ids, fast, self._delay_s)
        if fast and (read.missing or read.corrupt):  # who failed? a sync read answers servo by servo
            fast_corrupt = read.corrupt
            read = self.bus.sync_read(PRESENT, PRESENT_BYTES, ids, False, self._delay_s)
            silent = len(read.missing) > read.corrupt  # a motor that answered nothing cuts a fast answer short
            self._count("crc", 0 if silent else fast_corrupt)
        self._count("crc", read.corrupt)
        self._take_present(active, read)

    def _take_present(self, active: list[int], read: GroupRead) -> None:
        alerts, silent = [], []
        with self._lock:
            for j in active:
                data = read.data.get(self._ids[j])
                if data is None:
                    self._misses[j] += 1
                    if self._misses[j] >= MISSES_TO_FAULT:
                        silent.append(j)
                    continue
                self._misses[j] = 0
                current = int.from_bytes(data[0:2], "little", signed=True)
                velocity = int.from_bytes(data[2:6], "little", signed=True)
                ticks = int.from_bytes(data[6:10], "little", signed=True)
                self._current[j] = current * self.section.current_unit_ma * 1e-3 * self._direction[j]
                self._velocity[j] = velocity * RAD_S_PER_VELOCITY_UNIT * self._direction[j]
                self._position[j] = self._angle(j, ticks)
                if not self._torque[j]:
                    self._setpoint[j] = self._position[j]  # a limp motor: the ramp will start from here
                if read.errors.get(self._ids[j], 0) & ALERT and self._fault[j] != "hardware":
                    alerts.append(j)
        for j in silent:
            self._declare(j, "silent", f"motor {self._ids[j]} (joint {self.joint_names[j]!r}) stopped answering")
        if alerts:
            self._read_hardware(alerts)

    def _read_slow(self) -> None:
        active = [j for j in range(len(self._ids)) if self._fault[j] != "silent"]
        self._read_hardware(active)
        read = self.bus.sync_read(TEMPERATURE, 1, [self._ids[j] for j in active], False, self._delay_s)
        self._count("crc", read.corrupt)
        with self._lock:
            for j in active:
                if self._ids[j] in read.data:
                    self._temperature[j] = read.data[self._ids[j]][0]

    def _read_hardware(self, joints: list[int]) -> None:
        read = self.bus.sync_read(HARDWARE_ERROR, 1, [self._ids[j] for j in joints], False, self._delay_s)
        self._count("crc", read.corrupt)
        for j in joints:
            data = read.data.get(self._ids[j])
            bits = 0 if data is None else data[0]
            if bits and self._fault[j] != "hardware":  # asked again, alone: the fault latches, so be sure of it
                confirmed = self.bus.read(self._ids[j], HARDWARE_ERROR, 1, self._delay_s)
                bits = 0 if confirmed is None else confirmed[0]
                if bits:
                    what = hardware_error_text(bits)
                    self._declare(j, "hardware", f"motor {self._ids[j]} (joint {self.joint_names[j]!r}): {what}")
            if data is not None:
                with self._lock:
                    self._hardware[j] = bits

    # ---------------------------------------------------------------- faults and recovery

    def _count(self, kind: str, n: int) -> None:
        if n:
            with self._lock:
                self.faults[kind] += n
                self.fault_text = f"{n} corrupt packet(s) on the bus (CRC or cut short)"

    def _declare(self, j: int, kind: str, text: str) -> None:
        """Motor j is in fault `kind`: count, log, torque off as on_fault says."""
        with self._lock:
            self._fault[j] = kind
            self.faults[kind] += 1
            scope = "that motor's" if self.section.on_fault == "motor" else "every motor's"
            self.fault_text = f"{text}: {scope} torque off"
        log.warning("dynamixel: %s", self.fault_text)
        off = [j] if self.section.on_fault == "motor" else list(range(len(self._ids)))
        self._set_torque([k for k in off if self._fault[k] != "silent" or k == j], False)

    def _set_torque(self, joints: list[int], on: bool) -> None:
        for j in joints:
            if self._fault[j] == "silent" and not on:
                with self._lock:
                    self._torque[j] = False  # it hears nothing; tell it anyway, without waiting for an answer
                self.bus.sync_write(TORQUE_ENABLE, 1, {self._ids[j]: 0})
                continue
            answered = self.bus.write(self._ids[j], TORQUE_ENABLE, 1, int(on))
            with self._lock:
                self._torque[j] = on and answered is not None and not answered & 0x7F

    def _engage(self, joints: list[int]) -> None:
        """Torque on for joints, each first told to hold where it is (goal = present position)."""
        if not joints:
            return
        with self._lock:
            for j in joints:
                self._setpoint[j] = self._position[j]
            goals = {self._ids[j]: self._ticks(j, self._position[j]) for j in joints}
        self._send_goals(goals)
        self._set_torque(joints, True)

    def _apply_torque_policy(self) -> None:
        want = self.torque_policy == "start" or (self.torque_policy == "command" and self._commanded)
        if not want:
            return
        if self.section.on_fault == "all" and any(f is not None for f in self._fault):
            return
        self._engage([j for j in range(len(self._ids)) if not self._torque[j] and self._fault[j] is None])

    def _retry_silent(self) -> None:
        silent = [j for j in range(len(self._ids)) if self._fault[j] == "silent"]
        if not silent or time.monotonic() < self._retry_at:
            return
        self._retry_at = time.monotonic() + RETRY_S
        back = [j for j in silent if self.bus.ping(self._ids[j])]
        for j in back:
            log.info("dynamixel: motor %d (joint %r) answers again", self._ids[j], self.joint_names[j])
        self._bring_up(back)

    def _port_lost(self, text: str) -> None:
        with self._lock:
            self.faults["port"] += 1
            self.fault_text = f"port lost: {text}; reopening every {RETRY_S:g} s"
            self._torque[:] = False  # unknown until the hand is brought up again
        log.warning("dynamixel: %s", self.fault_text)
        self.bus.close()
        self._retry_at = time.monotonic() + RETRY_S

    def _reopen(self) -> None:
        if time.monotonic() < self._retry_at:
            return
        self._retry_at = time.monotonic() + RETRY_S
        try:
            self.bus.open()
        except PortLost:
            return
        log.info("dynamixel: %s is back: bringing the hand up again", self.bus.path)
        self._bring_up(list(range(len(self._ids))))

    def _bring_up(self, joints: list[int]) -> None:
        """Configure joints' motors (mode, current limit, gains), read where they are, hold there: torque
        stays off until _apply_torque_policy. A motor that does not answer is silent."""
        s = self.section
        gains = s.gains[2] | s.gains[1] << 16 | s.gains[0] << 32  # D, I, P from address 80
        current = round(s.current_limit_ma / s.current_unit_ma)
        answering = []
        for j in joints:
            dxl_id = self._ids[j]
            mode, limit, delay = (self._read_retrying(dxl_id, a, n) for a, n in EEPROM_READS)
            if mode is None or limit is None or delay is None:
                with self._lock:
                    if self._fault[j] != "silent":
                        self._fault[j] = "silent"
                        self.faults["silent"] += 1
                        self.fault_text = f"motor {dxl_id} (joint {self.joint_names[j]!r}) does not answer"
                log.warning("dynamixel: motor %d (joint %r) does not answer", dxl_id, self.joint_names[j])
                continue
            if (mode[0], limit[0], delay[0]) != (s.operating_mode, current, s.return_delay_us // 2):
                self.bus.write(dxl_id, TORQUE_ENABLE, 1, 0)  # EEPROM: written only with torque off, and seldom
                self.bus.write(dxl_id, OPERATING_MODE, 1, s.operating_mode)
                self.bus.write(dxl_id, CURRENT_LIMIT, 2, current)
                self.bus.write(dxl_id, RETURN_DELAY, 1, s.return_delay_us // 2)
            self.bus.write(dxl_id, GAINS, 6, gains)
            self.bus.write(dxl_id, GOAL_CURRENT, 2, current)
            torque = self._read_retrying(dxl_id, TORQUE_ENABLE, 1)
            with self._lock:
                self._torque[j] = bool(torque and torque[0])
                self._misses[j] = 0
                if self._fault[j] == "silent":
                    self._fault[j] = None
            answering.append(j)
        if not answering:
            return
        self._delay_s = 1e-6 * s.return_delay_us
        read = self.bus.sync_read(PRESENT, PRESENT_BYTES, [self._ids[j] for j in answering], False, self._delay_s)
        self._take_present(answering, read)
        with self._lock:
            for j in answering:
                self._setpoint[j] = self._position[j]
                self._target[j] = np.clip(self._position[j], *self.limits[j])
            held = {self._ids[j]: self._ticks(j, self._position[j]) for j in answering}
        self._send_goals(held)  # a motor whose torque is on already holds here too
        self._read_hardware(answering)

    def _read_retrying(self, dxl_id: int, address: int, size: int) -> tuple[int, int] | None:
        """bus.read, asked up to MISSES_TO_FAULT times (a motor is silent after as many misses as in a run)."""
        for _ in range(MISSES_TO_FAULT):
            answer = self.bus.read(dxl_id, address, size, 2e-6 * RETURN_DELAY_MAX)
            if answer is not None:
                return answer
        return None


def _frozen(a: np.ndarray) -> np.ndarray:
    out = np.array(a, dtype=np.float64)
    out.flags.writeable = False
    return out
