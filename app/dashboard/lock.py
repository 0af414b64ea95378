"""The passcode lock of the controls: per browser client, checked on the server in every callback.

When the dashboard is served beyond loopback, each client starts locked: it sees the scene, the
plots and the status, but every control registered with its `ClientLock` is disabled, and, since
a client can send any message over the websocket whatever its page shows, the registered
callbacks do nothing for a locked client. Entering the passcode unlocks that client only.

    lock = ClientLock(passcode, client.client_id, refused=lambda text: ...)
    lock.on(record_button, record)        # disabled while locked; record(event) runs only unlocked
    lock.register(joint_dropdown)         # disabled while locked (a guarded callback reads its value)

`Passcode` is the server's side: the code, which clients entered it, and the failed attempts
(compared in constant time; counted and logged rate-limited). Wrong attempts are limited per
FAILURE_WINDOW_S twice: at most MAX_FAILURES_PER_ADDRESS from one client address, and at most
MAX_FAILURES over all addresses; beyond a limit, attempts are refused without being compared. The
overall limit refuses only addresses that have failed in the window themselves, so a flood from one
address (or many) never locks out an operator who has not mistyped.
"""

from __future__ import annotations

import hmac
import ipaddress
import logging
import secrets
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

from app.dashboard.assets import DashboardError
from app.transport.ratelimit import RejectLog

log = logging.getLogger("app.dashboard")

MIN_PASSCODE_CHARS = 8
MAX_FAILURES = 30  # wrong passcodes allowed per window, over all addresses
MAX_FAILURES_PER_ADDRESS = 5  # wrong passcodes allowed per window from one client address
FAILURE_WINDOW_S = 60.0


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and localhost; any other address or name reaches other machines."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def random_passcode() -> str:
    """A fresh passcode to print at start: 12 URL-safe characters (72 bits)."""
    return secrets.token_urlsafe(9)


def check_passcode(code: str) -> None:
    """Refuse a passcode nobody should rely on: short, or with spaces or control characters."""
    if len(code) < MIN_PASSCODE_CHARS or not code.isprintable() or any(c.isspace() for c in code):
        raise DashboardError(
            f"passcode: expected at least {MIN_PASSCODE_CHARS} printable characters without spaces, "
            f"got {len(code)} characters; or leave --passcode out to get a random one printed"
        )


class Passcode:
    """The server's passcode and the clients that entered it. Thread-safe.

    code None: no lock, every client is unlocked."""

    def __init__(
        self,
        code: str | None,
        *,
        max_failures: int = MAX_FAILURES,
        max_failures_per_address: int = MAX_FAILURES_PER_ADDRESS,
        window_s: float = FAILURE_WINDOW_S,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if code is not None:
            check_passcode(code)
        self._code = None if code is None else code.encode()
        self.max_failures, self.max_failures_per_address = max_failures, max_failures_per_address
        self.window_s, self._clock = window_s, clock
        self._lock = threading.Lock()
        self._unlocked: set[int] = set()
        self._recent: deque[tuple[float, str]] = deque()  # (clock(), address) of the failures in the window
        self._per_address: dict[str, int] = {}  # address -> its failures in the window
        self.failures = 0  # wrong or refused attempts since start
        self._rejects = RejectLog(log, "dashboard passcode", period_s=5.0, clock=clock)

    @property
    def required(self) -> bool:
        return self._code is not None

    def unlocked(self, client_id: int) -> bool:
        if self._code is None:
            return True
        with self._lock:
            return client_id in self._unlocked

    def enter(self, client_id: int, attempt: str, address: str = "") -> str | None:
        """Try a passcode for one client from its address (the websocket's remote host): None if it is
        unlocked now, else why not."""
        if self._code is None:
            return None
        now = self._clock()
        kind: str | None
        reason: str | None
        with self._lock:
            while self._recent and now - self._recent[0][0] > self.window_s:
                _, gone = self._recent.popleft()
                self._per_address[gone] -= 1
                if not self._per_address[gone]:
                    del self._per_address[gone]
            own = self._per_address.get(address, 0)
            if own >= self.max_failures_per_address:  # free again when this address's oldest failure leaves
                until = next(t for t, a in self._recent if a == address)
            elif own and len(self._recent) >= self.max_failures:  # ... when the oldest failure of all leaves
                until = self._recent[0][0]
            else:
                until = None
            if until is not None:
                self.failures += 1
                wait = self.window_s - (now - until)
                kind, reason = "rate_limited", f"too many wrong passcodes; try again in {wait:.0f} s"
            elif hmac.compare_digest(attempt.encode(), self._code):
                self._unlocked.add(client_id)
                kind = reason = None
            else:
                self.failures += 1
                self._recent.append((now, address))
                self._per_address[address] = own + 1
                kind, reason = "wrong", "wrong passcode: it is the one the server printed at start (or --passcode)"
        if kind is None:
            log.info("dashboard: client %d (%s) unlocked the controls", client_id, address or "address unknown")
        else:
            self._rejects.note(kind, f"client {client_id} ({address or 'address unknown'})")
        return reason

    def forget(self, client_id: int) -> None:
        """A client left: its unlock goes with it (a reload is a new client)."""
        with self._lock:
            self._unlocked.discard(client_id)


class ClientLock:
    """One client's lock: the handles it disables and the guard on their callbacks."""

    def __init__(self, passcode: Passcode, client_id: int, refused: Callable[[str], None]) -> None:
        """refused(text): called when a locked client's message is ignored (shows why)."""
        self.passcode, self.client_id, self._refused = passcode, client_id, refused
        self._handles: list[Any] = []
        self._shown: bool | None = None  # the locked state the handles show

    @property
    def locked(self) -> bool:
        return not self.passcode.unlocked(self.client_id)

    def register(self, *handles: Any) -> None:
        """Disable these viser handles while the client is locked (inputs whose value only a guarded
        callback reads)."""
        for handle in handles:
            handle.disabled = self.locked
            self._handles.append(handle)

    def on(self, handle: Any, callback: Callable[[Any], None]) -> None:
        """Register `handle` (viser input, button or upload button; viser cannot disable a button
        group) and attach `callback` to it (on_upload / on_click / on_update), run only for a user
        event of an unlocked client."""
        self.register(handle)
        attach = getattr(handle, "on_upload", None) or getattr(handle, "on_click", None) or handle.on_update
        attach(self.guard(callback))

    def guard(self, callback: Callable[[Any], None]) -> Callable[[Any], None]:
        """callback, run only for a user event of an unlocked client (a locked one is told why)."""

        def guarded(event: Any) -> None:
            if event.client is None:  # a server-side assignment (the dashboard showing a value)
                return
            if self.locked:
                self._refused("locked: enter the passcode first (nothing was changed)")
                return
            callback(event)

        return guarded

    def show(self) -> bool:
        """Enable or disable the handles for the current state (the dashboard thread); True if it changed."""
        locked = self.locked
        if locked == self._shown:
            return False
        for handle in self._handles:
            handle.disabled = locked
        self._shown = locked
        return True
