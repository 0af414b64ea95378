"""A bus of emulated Dynamixel X-series servos speaking Protocol 2.0 on a pseudo-terminal.

Written from the protocol's documentation (the ROBOTIS e-manual's Protocol 2.0 page and an X-series
control table), not from any SDK: a driver under test opens `bus.path` (a symlink to the pty's
device, so that the port can vanish and come back under the same name, as a USB adapter does) and
meets servos that answer as the manual says, with faults a test injects.

Protocol facts used here:
- a packet is `FF FF FD 00`, ID, LEN_L LEN_H (the bytes after the length field: instruction,
  parameters, CRC), instruction, parameters, CRC_L CRC_H; the CRC is CRC-16 with polynomial 0x8005,
  initial value 0, not reflected, over every byte before it (header included, as sent);
- byte stuffing: in the instruction and parameters, `FF FF FD` is followed by an extra `FD`, which the
  receiver removes; the length counts the stuffed bytes;
- instructions: ping 0x01, read 0x02, write 0x03, reboot 0x08, sync read 0x82, sync write 0x83, fast
  sync read 0x8A, bulk read 0x92; a status packet has instruction 0x55, then an error byte (bit 7: a
  hardware alert, bits 0-6: 1 result fail, 2 instruction error, 3 CRC error, 4 data range error,
  5 data length error, 6 data limit error, 7 access error), then its parameters;
- ID 0xFE is the broadcast ID; sync read, fast sync read and bulk read are sent to it and each named
  servo answers in the order of the request; a servo answers after its return delay (address 9, in
  units of 2 us);
- fast sync read: one status packet to ID 0xFE with, per servo, error, ID, data, then a CRC that
  covers the packet up to there; the last servo's CRC is the packet's own;
- control table (X series): model number 0 (2 bytes), firmware version 6, ID 7, baud rate 8, return
  delay time 9, operating mode 11, current limit 38 (2), shutdown 63, torque enable 64, hardware
  error status 70, position D/I/P gains 80/82/84 (2 each), goal current 102 (2), goal position 116
  (4, 4096 per revolution), present current 126 (2, signed), present velocity 128 (4, signed, units
  of 0.229 rev/min), present position 132 (4, signed), present temperature 146 [deg C]. Addresses
  below 64 (EEPROM) can be written only with torque off (else an access error). A hardware error in
  the shutdown mask turns torque off until a reboot.
Choices of this emulator: a silent servo answers nothing (the others of a sync read still answer; in
a fast sync read its part is missing, so the packet comes short); a fast sync read's status packet is
not byte-stuffed; motion is first order towards the goal with time constant `tau_s` while torque is
on; the present current is proportional to the distance to the goal, bounded by the goal current.
"""

from __future__ import annotations

import contextlib
import math
import os
import select
import struct
import threading
import time
import tty
from dataclasses import dataclass, field
from pathlib import Path

HEADER = b"\xff\xff\xfd\x00"
BROADCAST = 0xFE
STATUS = 0x55
PING, READ, WRITE, REBOOT, SYNC_READ, SYNC_WRITE, FAST_SYNC_READ, BULK_READ = 1, 2, 3, 8, 0x82, 0x83, 0x8A, 0x92
ERR_CRC, ERR_INSTRUCTION, ERR_LENGTH, ERR_ACCESS, ALERT = 3, 2, 5, 7, 0x80
MODEL_NUMBER = 1200  # reported by ping (an XC330's family number; the driver does not depend on it)
TICKS_PER_REV = 4096

# control table addresses (X series)
RETURN_DELAY, OPERATING_MODE, CURRENT_LIMIT, SHUTDOWN, TORQUE_ENABLE, HARDWARE_ERROR = 9, 11, 38, 63, 64, 70
GOAL_CURRENT, GOAL_POSITION = 102, 116
PRESENT_CURRENT, PRESENT_VELOCITY, PRESENT_POSITION, PRESENT_TEMPERATURE = 126, 128, 132, 146
OVERHEATING, OVERLOAD, INPUT_VOLTAGE = 0x04, 0x20, 0x01  # hardware error status bits


def crc16(data: bytes) -> int:
    """CRC-16, polynomial 0x8005, initial 0, MSB first, no final xor."""
    crc = 0
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else crc << 1
            crc &= 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """body with an FD inserted after every FF FF FD."""
    out = bytearray()
    for byte in body:
        out.append(byte)
        if out[-3:] == b"\xff\xff\xfd":
            out.append(0xFD)
    return bytes(out)


def unstuff(body: bytes) -> bytes:
    """body without the FD that follows each FF FF FD."""
    out = bytearray()
    i = 0
    while i < len(body):
        out.append(body[i])
        if out[-3:] == b"\xff\xff\xfd" and i + 1 < len(body) and body[i + 1] == 0xFD:
            i += 1
        i += 1
    return bytes(out)


def packet(dxl_id: int, instruction: int, params: bytes = b"") -> bytes:
    """A complete packet as it goes on the wire (stuffed, with its CRC)."""
    body = stuff(bytes([instruction]) + params)
    head = HEADER + bytes([dxl_id]) + struct.pack("<H", len(body) + 2) + body
    return head + struct.pack("<H", crc16(head))


@dataclass
class Servo:
    """One emulated servo: its control table (256 bytes) and its continuous position [ticks]."""

    id: int
    position: float = 2048.0
    tau_s: float = 0.03  # first-order time constant of the motion towards the goal [s]
    silent: bool = False  # answers nothing (a cut cable, a dead servo)
    corrupt: int = 0  # the next `corrupt` status packets go out with a wrong CRC
    table: bytearray = field(default_factory=lambda: bytearray(256))

    def __post_init__(self) -> None:
        self.put(0, 2, MODEL_NUMBER)
        self.put(6, 1, 52)
        self.put(7, 1, self.id)
        self.put(8, 1, 6)  # 4 Mbaud
        self.put(RETURN_DELAY, 1, 250)  # 500 us, the factory default
        self.put(OPERATING_MODE, 1, 3)  # position control, the factory default
        self.put(CURRENT_LIMIT, 2, 910)
        self.put(SHUTDOWN, 1, 0x34)  # overheating, electrical shock, overload
        self.put(68, 1, 2)  # status return level: answer everything
        self.put(GOAL_CURRENT, 2, 910)
        self.put(PRESENT_TEMPERATURE, 1, 30)
        self.put(GOAL_POSITION, 4, round(self.position))
        self._sync_present(0.0)

    def get(self, address: int, size: int, signed: bool = False) -> int:
        return int.from_bytes(self.table[address : address + size], "little", signed=signed)

    def put(self, address: int, size: int, value: int) -> None:
        self.table[address : address + size] = (value % (1 << (8 * size))).to_bytes(size, "little")

    def advance(self, dt: float) -> None:
        """Move towards the goal for dt [s] (torque on), update the present values."""
        before = self.position
        if self.get(TORQUE_ENABLE, 1) and dt > 0:
            goal = self.get(GOAL_POSITION, 4, signed=True)
            self.position += (goal - self.position) * (1.0 - math.exp(-dt / self.tau_s))
        self._sync_present((self.position - before) / dt if dt > 0 else 0.0)

    def _sync_present(self, ticks_per_s: float) -> None:
        self.put(PRESENT_POSITION, 4, round(self.position))
        self.put(PRESENT_VELOCITY, 4, round(ticks_per_s / TICKS_PER_REV * 60.0 / 0.229))
        torque = self.get(TORQUE_ENABLE, 1)
        gap = self.get(GOAL_POSITION, 4, signed=True) - self.position if torque else 0.0
        bound = self.get(GOAL_CURRENT, 2)
        self.put(PRESENT_CURRENT, 2, round(max(-bound, min(bound, 2.0 * gap))))

    def write(self, address: int, data: bytes) -> int:
        """Write data at address; returns the status error (0 or an access error)."""
        if address + len(data) > 256:
            return ERR_ACCESS
        if address < TORQUE_ENABLE and self.get(TORQUE_ENABLE, 1):
            return ERR_ACCESS  # EEPROM is locked while torque is on
        if address <= TORQUE_ENABLE < address + len(data) and data[TORQUE_ENABLE - address] and self.shut_down:
            data = bytearray(data)
            data[TORQUE_ENABLE - address] = 0  # a servo in shutdown keeps torque off until rebooted
        self.table[address : address + len(data)] = data
        return 0

    @property
    def shut_down(self) -> bool:
        return bool(self.get(HARDWARE_ERROR, 1) & self.get(SHUTDOWN, 1))

    def fail(self, bits: int) -> None:
        """A hardware error (e.g. OVERHEATING): its status bits set, torque off if the shutdown mask says so."""
        self.put(HARDWARE_ERROR, 1, self.get(HARDWARE_ERROR, 1) | bits)
        if self.shut_down:
            self.put(TORQUE_ENABLE, 1, 0)

    def reboot(self) -> None:
        self.put(HARDWARE_ERROR, 1, 0)
        self.put(TORQUE_ENABLE, 1, 0)

    @property
    def error_byte(self) -> int:
        return ALERT if self.get(HARDWARE_ERROR, 1) else 0


@dataclass(frozen=True)
class GoalWrite:
    """A goal position a servo accepted: when [s, time.monotonic], which servo, the goal [ticks], torque on."""

    t: float
    id: int
    ticks: int
    torque: bool


class ServoBus:
    """Servos with IDs `ids` behind one pseudo-terminal, served by a thread; `path` is what a driver opens.

    Every packet that comes in (`received`) and goes out (`sent`) is logged as it was on the wire,
    every accepted goal position in `goals`. Faults: `servo(i).silent`, `servo(i).corrupt`,
    `servo(i).fail(bits)`, `unplug()` / `plug()`.
    """

    def __init__(self, ids: range | list[int], path: Path, positions: dict[int, float] | None = None) -> None:
        self.path = path
        self.servos = {i: Servo(i, position=(positions or {}).get(i, 2048.0)) for i in ids}
        self.received: list[bytes] = []
        self.sent: list[bytes] = []
        self.goals: list[GoalWrite] = []
        self.lock = threading.Lock()  # held while a packet is handled and by a test reading the logs
        self._fds: tuple[int, int] | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._last = time.monotonic()

    def servo(self, dxl_id: int) -> Servo:
        return self.servos[dxl_id]

    def start(self) -> ServoBus:
        self.plug()
        self._thread = threading.Thread(target=self._serve, name="servo-bus", daemon=True)
        self._thread.start()
        return self

    def plug(self) -> None:
        """A new pty, linked from `path` (the adapter comes back)."""
        master, slave = os.openpty()
        tty.setraw(master)
        link = Path(self.path)
        if link.is_symlink() or link.exists():
            link.unlink()
        link.symlink_to(os.ttyname(slave))
        with self.lock:
            self._fds = (master, slave)

    def unplug(self) -> None:
        """Close the pty and remove `path` (the adapter is pulled out)."""
        with self.lock:
            fds, self._fds = self._fds, None
        if fds is not None:
            for fd in fds:
                os.close(fd)
        Path(self.path).unlink(missing_ok=True)

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
        self.unplug()

    def __enter__(self) -> ServoBus:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ---------------------------------------------------------------- serving

    def _serve(self) -> None:
        buffer = bytearray()
        while not self._stop.is_set():
            fds = self._fds
            if fds is None:
                buffer.clear()
                time.sleep(0.005)
                continue
            try:
                ready, _, _ = select.select([fds[0]], [], [], 0.02)
                if not ready:
                    continue
                buffer += os.read(fds[0], 4096)
            except OSError:  # unplugged meanwhile, or the driver closed its side
                time.sleep(0.002)
                continue
            while True:
                frame = self._take_frame(buffer)
                if frame is None:
                    break
                with self.lock:
                    self.received.append(frame)
                    replies = self._handle(frame)
                for delay, reply in replies:
                    if delay:
                        time.sleep(delay)
                    self._send(fds[0], reply)

    @staticmethod
    def _take_frame(buffer: bytearray) -> bytes | None:
        """The first complete packet in buffer (removed from it), or None; bytes before a header are dropped."""
        start = buffer.find(HEADER)
        if start < 0:
            del buffer[: max(0, len(buffer) - 3)]
            return None
        del buffer[:start]
        if len(buffer) < 7:
            return None
        end = 7 + struct.unpack_from("<H", buffer, 5)[0]
        if len(buffer) < end:
            return None
        frame = bytes(buffer[:end])
        del buffer[:end]
        return frame

    def _send(self, fd: int, data: bytes) -> None:
        with self.lock:
            self.sent.append(data)
        with contextlib.suppress(OSError):  # unplugged meanwhile
            os.write(fd, data)

    def _handle(self, frame: bytes) -> list[tuple[float, bytes]]:
        """The replies (return delay [s], packet) to one incoming packet."""
        now = time.monotonic()
        for servo in self.servos.values():
            servo.advance(now - self._last)
        self._last = now
        dxl_id, body = frame[4], frame[7:-2]
        if crc16(frame[:-2]) != struct.unpack("<H", frame[-2:])[0]:
            target = self.servos.get(dxl_id)
            if target is None or target.silent:
                return []
            return [self._status(target, ERR_CRC)]
        body = unstuff(body)
        instruction, params = body[0], body[1:]
        if instruction in (SYNC_READ, FAST_SYNC_READ, SYNC_WRITE, BULK_READ):
            return self._group(instruction, params, now)
        servo = self.servos.get(dxl_id)
        targets = list(self.servos.values()) if dxl_id == BROADCAST else [servo] if servo else []
        replies = []
        for s in targets:
            if s.silent:
                continue
            reply = self._single(s, instruction, params, now)
            if reply is not None and (dxl_id != BROADCAST or instruction == PING):
                replies.append(reply)
        return replies

    def _single(self, s: Servo, instruction: int, params: bytes, now: float) -> tuple[float, bytes] | None:
        if instruction == PING:
            return self._status(s, 0, struct.pack("<HB", s.get(0, 2), s.get(6, 1)))
        if instruction == READ:
            if len(params) != 4:
                return self._status(s, ERR_LENGTH)
            address, size = struct.unpack("<HH", params)
            return self._status(s, 0, bytes(s.table[address : address + size]))
        if instruction == WRITE:
            if len(params) < 3:
                return self._status(s, ERR_LENGTH)
            address = struct.unpack_from("<H", params)[0]
            error = self._write(s, address, params[2:], now)
            return self._status(s, error)
        if instruction == REBOOT:
            s.reboot()
            return self._status(s, 0)
        return self._status(s, ERR_INSTRUCTION)

    def _write(self, s: Servo, address: int, data: bytes, now: float) -> int:
        error = s.write(address, data)
        if not error and address <= GOAL_POSITION < address + len(data):
            at = GOAL_POSITION - address
            ticks = int.from_bytes(data[at : at + 4], "little", signed=True)
            self.goals.append(GoalWrite(now, s.id, ticks, bool(s.get(TORQUE_ENABLE, 1))))
        s.advance(0.0)
        return error

    def _group(self, instruction: int, params: bytes, now: float) -> list[tuple[float, bytes]]:
        if instruction == BULK_READ:
            asked = [struct.unpack_from("<BHH", params, i) for i in range(0, len(params), 5)]
            return [
                self._status(self.servos[i], 0, bytes(self.servos[i].table[a : a + n]))
                for i, a, n in asked
                if i in self.servos and not self.servos[i].silent
            ]
        address, size = struct.unpack_from("<HH", params)
        if instruction == SYNC_WRITE:
            for at in range(4, len(params), 1 + size):
                s = self.servos.get(params[at])
                if s is not None and not s.silent:
                    self._write(s, address, params[at + 1 : at + 1 + size], now)
            return []
        ids = list(params[4:])
        if instruction == SYNC_READ:
            return [
                self._status(self.servos[i], 0, bytes(self.servos[i].table[address : address + size]))
                for i in ids
                if i in self.servos and not self.servos[i].silent
            ]
        return self._fast(ids, address, size)

    def _fast(self, ids: list[int], address: int, size: int) -> list[tuple[float, bytes]]:
        """One status packet to the broadcast ID with every answering servo's part (module docstring)."""
        answering = [self.servos[i] for i in ids if i in self.servos]
        if not answering or answering[0].silent:
            return []
        length = 1 + len(answering) * (2 + size) + 2 * len(answering)
        out = bytearray(HEADER + bytes([BROADCAST]) + struct.pack("<H", length) + bytes([STATUS]))
        corrupt = False
        for n, s in enumerate(answering):
            if s.silent:
                break  # the servos after it hear no predecessor: the packet ends short
            out += bytes([s.error_byte, s.id]) + s.table[address : address + size]
            if s.corrupt:
                s.corrupt -= 1
                corrupt = True
            crc = crc16(bytes(out)) ^ (1 if corrupt and n == len(answering) - 1 else 0)
            out += struct.pack("<H", crc)
        return [(self._delay(answering[0]), bytes(out))]

    @staticmethod
    def _delay(s: Servo) -> float:
        return 2e-6 * s.get(RETURN_DELAY, 1)

    def _status(self, s: Servo, error: int, params: bytes = b"") -> tuple[float, bytes]:
        reply = bytearray(packet(s.id, STATUS, bytes([error | s.error_byte]) + params))
        if s.corrupt:
            s.corrupt -= 1
            reply[-1] ^= 0x01
        return self._delay(s), bytes(reply)


if __name__ == "__main__":  # serve 16 servos (IDs 0..15) on a pty linked from argv[1] until Ctrl-C
    import sys

    with ServoBus(range(16), Path(sys.argv[1])) as served:
        print(f"16 emulated servos on {served.path}; Ctrl-C stops", flush=True)
        with contextlib.suppress(KeyboardInterrupt):
            threading.Event().wait()
