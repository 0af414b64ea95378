"""One Dynamixel Protocol 2.0 serial bus through the ROBOTIS Dynamixel SDK (PyPI `dynamixel-sdk`).

The SDK frames the packets (header, length, byte stuffing, CRC-16) and talks to the port (pyserial);
this module adds what a driver that must survive faults needs: group reads that say which servo
answered, which did not and how many packets came corrupt (the SDK's own group reads stop at the
first servo that does not answer), timeouts from the packet sizes instead of the SDK's fixed 16 ms
USB latency guess, reads that wait in select() instead of spinning, a pause of `margin_s` after a
read that came short before the next packet goes out (so that an answer arriving late is thrown away
with the input buffer, not taken for the answer to the next request: status packets do not say
which address they answer), and one exception,
`PortLost`, for a port that cannot be opened, vanished or fails (pyserial's SerialException and
OSError, termios.error), so that no serial error reaches the caller as anything else.

Protocol facts (ROBOTIS e-manual, Protocol 2.0): an instruction packet is 10 bytes plus its
parameters (header 4, ID, length 2, instruction, CRC 2), a status packet 11 plus its data (an error
byte more); a sync read's servos answer one status packet each, in the order asked, each after its
return delay; a fast sync read's answer is one packet (error, ID, data and a CRC per servo).
"""

from __future__ import annotations

import contextlib
import logging
import time
from dataclasses import dataclass, field
from typing import Any

from app.errors import HandmapError

log = logging.getLogger(__name__)
BROADCAST = 0xFE
INSTRUCTION_BYTES = 10  # header 4, ID, length 2, instruction, CRC 2
STATUS_BYTES = 11  # the same and the error byte
FAST_PART_BYTES = 4  # per servo in a fast sync read's answer: error, ID, CRC 2
BITS_PER_BYTE = 10  # 8N1: start bit, 8 data bits, stop bit
READ_WAIT_S = 0.0005  # a read waits this long in select() for more bytes [s]


class PortLost(HandmapError):
    """The serial port could not be opened, vanished or failed."""


@dataclass
class GroupRead:
    """What a sync / fast sync read brought: data and status error byte per ID that answered in time,
    the IDs that did not, the packets that came corrupt (bad CRC, cut short)."""

    data: dict[int, bytes] = field(default_factory=dict)
    errors: dict[int, int] = field(default_factory=dict)
    missing: list[int] = field(default_factory=list)
    corrupt: int = 0


def sync_read_bytes(n: int, size: int) -> tuple[int, int]:
    """(instruction bytes, answer bytes) of a sync read of `size` bytes from n servos."""
    return INSTRUCTION_BYTES + 4 + n, n * (STATUS_BYTES + size)


def fast_sync_read_bytes(n: int, size: int) -> tuple[int, int]:
    """(instruction bytes, answer bytes) of a fast sync read of `size` bytes from n servos."""
    return INSTRUCTION_BYTES + 4 + n, STATUS_BYTES - 3 + n * (FAST_PART_BYTES + size)  # no error byte of its own


def sync_write_bytes(n: int, size: int) -> int:
    """Bytes of a sync write of `size` bytes to n servos."""
    return INSTRUCTION_BYTES + 4 + n * (1 + size)


def _sdk() -> Any:
    try:
        import dynamixel_sdk
    except ImportError:
        raise HandmapError(
            "the Dynamixel driver needs the ROBOTIS SDK: pip install dynamixel-sdk (handmap declares it)"
        ) from None
    return dynamixel_sdk


class DynamixelBus:
    """A serial port with Dynamixel Protocol 2.0 servos. Not thread-safe: one owner (the driver's loop).

    path: the port's device (e.g. /dev/ttyUSB0); baud [bit/s]; margin_s: added to every answer's
    expected time on the wire to give its timeout [s] (the USB adapter's latency, the host's scheduling).
    """

    def __init__(self, path: str, baud: int, margin_s: float = 0.02) -> None:
        self.sdk = _sdk()
        self.path, self.baud, self.margin_s = path, baud, margin_s
        self.packets = self.sdk.PacketHandler(2.0)
        self._port: Any = None
        self._late = False  # a read came short: its missing answers may still arrive

    @property
    def is_open(self) -> bool:
        return self._port is not None

    def open(self) -> None:
        """Open the port at the baud rate; raises PortLost."""
        self.close()
        port = self.sdk.PortHandler(self.path)
        try:
            port.baudrate = self.baud
            opened = port.openPort()
            if opened:
                port.ser.timeout = READ_WAIT_S
        except Exception as e:  # as in _call: whatever pyserial raises, the port cannot be used
            raise PortLost(f"{self.path}: cannot open it ({e})") from None
        if not opened:
            raise PortLost(f"{self.path}: the SDK refuses {self.baud} baud (a standard Dynamixel rate, e.g. 4000000)")
        self._port = port

    def close(self) -> None:
        port, self._port = self._port, None
        if port is not None:
            with contextlib.suppress(Exception):  # a vanished port fails in pyserial's own ways
                port.ser.flush()  # what was written goes out first (a sync write has no answer to wait for)
            with contextlib.suppress(Exception):
                port.closePort()

    def _call(self, what: str, fn: Any, *args: Any) -> Any:
        """fn(port, *args), with every serial failure a PortLost (the port is closed then)."""
        if self._port is None:
            raise PortLost(f"{self.path}: not open")
        if self._late:  # let a late answer arrive; the SDK clears the input buffer before it sends
            self._late = False
            time.sleep(self.margin_s)
        try:
            return fn(self._port, *args)
        except Exception as e:  # pyserial and termios fail in many ways (SerialException, OSError, termios.error,
            # TypeError on a closed fd): at this boundary each is the same fact, the port is gone
            self.close()
            raise PortLost(f"{self.path}: {what} failed ({e})") from None

    def _timeout(self, answer_bytes: int, delays: int, delay_s: float) -> None:
        wire = answer_bytes * BITS_PER_BYTE / self.baud
        self._port.setPacketTimeoutMillis(1e3 * (wire + delays * delay_s + self.margin_s))

    def ping(self, dxl_id: int) -> bool:
        """Whether servo dxl_id answers a ping; raises PortLost."""
        _, result, _ = self._call("ping", self.packets.ping, dxl_id)
        return bool(result == self.sdk.COMM_SUCCESS)

    def read(self, dxl_id: int, address: int, size: int, delay_s: float) -> tuple[int, int] | None:
        """(value, status error byte) of `size` bytes at address, None if it did not answer; delay_s: its
        return delay [s]. Raises PortLost."""
        if self._call("read", self.packets.readTx, dxl_id, address, size) != self.sdk.COMM_SUCCESS:
            return None
        self._timeout(STATUS_BYTES + size, 1, delay_s)
        data, result, error = self._call("read", self.packets.readRx, dxl_id, size)
        if result != self.sdk.COMM_SUCCESS or len(data) != size:
            self._late = True
            return None
        return int.from_bytes(bytes(data[:size]), "little"), int(error)

    def write(self, dxl_id: int, address: int, size: int, value: int) -> int | None:
        """Write and wait for the status: its error byte, None if no answer; raises PortLost."""
        data = list((value % (1 << (8 * size))).to_bytes(size, "little"))
        result, error = self._call("write", self.packets.writeTxRx, dxl_id, address, size, data)
        return int(error) if result == self.sdk.COMM_SUCCESS else None

    def sync_write(self, address: int, size: int, values: dict[int, int]) -> None:
        """One sync write of `size` bytes per servo (no answer comes); raises PortLost."""
        if not values:
            return
        params = []
        for dxl_id, value in values.items():
            params += [dxl_id, *(value % (1 << (8 * size))).to_bytes(size, "little")]
        result = self._call("sync write", self.packets.syncWriteTxOnly, address, size, params, len(params))
        if result != self.sdk.COMM_SUCCESS:
            raise PortLost(f"{self.path}: sync write not sent ({self.packets.getTxRxResult(result)})")

    def sync_read(self, address: int, size: int, ids: list[int], fast: bool, delay_s: float) -> GroupRead:
        """Read `size` bytes at address from each of ids (fast: one fast sync read answer); delay_s: the
        servos' return delay [s], for the timeout. Raises PortLost."""
        out = GroupRead()
        if not ids:
            return out
        result = self._call("sync read", self.packets.syncReadTx, address, size, ids, len(ids), fast)
        if result != self.sdk.COMM_SUCCESS:
            raise PortLost(f"{self.path}: sync read not sent ({self.packets.getTxRxResult(result)})")
        answer = (fast_sync_read_bytes if fast else sync_read_bytes)(len(ids), size)[1]
        self._timeout(answer, 1 if fast else len(ids), delay_s)
        if fast:
            self._take_fast(size, ids, out)
        else:
            self._take_each(size, ids, out)
        out.missing = [i for i in ids if i not in out.data]
        self._late = bool(out.missing or out.corrupt)
        return out

    def _take_each(self, size: int, ids: list[int], out: GroupRead) -> None:
        """Status packets one per servo until every ID answered or the timeout passed."""
        wanted = set(ids)
        while wanted:
            packet, result = self._call("read", self.packets.rxPacket, False)
            if result == self.sdk.COMM_SUCCESS:
                dxl_id = packet[4]
                if dxl_id in wanted and len(packet) == STATUS_BYTES + size:
                    out.data[dxl_id] = bytes(packet[9 : 9 + size])
                    out.errors[dxl_id] = packet[8]
                    wanted.discard(dxl_id)
            elif result == self.sdk.COMM_RX_CORRUPT:
                out.corrupt += 1
                if self._port.isPacketTimeout():
                    return
            else:
                return

    def _take_fast(self, size: int, ids: list[int], out: GroupRead) -> None:
        """The one answer of a fast sync read: per servo error, ID, data, CRC (the last CRC is the packet's)."""
        packet, result = self._call("read", self.packets.rxPacket, True)
        if result == self.sdk.COMM_RX_CORRUPT:
            out.corrupt += 1
        if result != self.sdk.COMM_SUCCESS or packet[4] != BROADCAST:
            return
        at = 8
        while at + 2 + size + 2 <= len(packet):
            dxl_id = packet[at + 1]
            if dxl_id in ids:
                out.errors[dxl_id] = packet[at]
                out.data[dxl_id] = bytes(packet[at + 2 : at + 2 + size])
            at += 2 + size + 2
