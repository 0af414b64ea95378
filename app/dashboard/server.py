"""The viser web server: bound to loopback unless asked, on the requested port or the next free one.

viser binds 0.0.0.0 by default; here the default host is 127.0.0.1 (nothing is reachable from
another machine unless `--host 0.0.0.0` is given). When the requested port is taken, viser binds
the next free one; this module says so in the log, and `url()` is the address actually served.
Served beyond loopback, the controls need a passcode (lock.py) unless `no_passcode` says otherwise.

A client message viser cannot apply (a property it does not know, a value of the wrong type) makes
viser's handler raise in an asyncio task nobody awaits, and asyncio logs a traceback per message;
`MESSAGE_ERRORS` turns those into one counted line per reason per 5 s instead.
"""

from __future__ import annotations

import logging
import traceback
from dataclasses import dataclass
from pathlib import Path

import viser
from viser.theme import TitlebarConfig, TitlebarImage

from app.dashboard.assets import DashboardError, Theme, logo_data_url
from app.dashboard.lock import check_passcode, is_loopback
from app.transport.ratelimit import RejectLog
from app.validate import check_fields

log = logging.getLogger("app.dashboard")

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8080


@dataclass(frozen=True)
class ServerConfig:
    """Where the dashboard listens."""

    host: str = DEFAULT_HOST  # interface to bind; 0.0.0.0 for every interface
    port: int = DEFAULT_PORT  # requested port; the next free one is used when it is taken
    passcode: str | None = None  # each client's controls stay locked until it enters this (None: no lock)
    no_passcode: bool = False  # say so to serve beyond loopback with the controls open to every client

    def __post_init__(self) -> None:
        check_fields(self, DashboardError)
        if not 0 <= self.port <= 65535:
            raise DashboardError(f"port {self.port}: expected 0..65535 (0: any free port), e.g. {DEFAULT_PORT}")
        if not self.host:
            raise DashboardError(f"host: expected an address such as {DEFAULT_HOST} or 0.0.0.0")
        if self.passcode is not None and self.no_passcode:
            raise DashboardError("passcode and no_passcode: give one of them (--passcode X or --no-passcode)")
        if self.passcode is not None:
            check_passcode(self.passcode)
        elif not self.no_passcode and not is_loopback(self.host):
            raise DashboardError(
                f"host {self.host} serves other machines: set a passcode for the controls (--passcode X), "
                "or say --no-passcode to leave them open to everyone who can reach the page"
            )


def start_server(config: ServerConfig, theme: Theme) -> viser.ViserServer:
    """Start viser on config.host and the requested port (or the next free one, logged) with the theme."""
    logging.getLogger("websockets").setLevel(logging.WARNING)  # one line per browser connection is noise
    if MESSAGE_ERRORS not in logging.getLogger("asyncio").filters:
        logging.getLogger("asyncio").addFilter(MESSAGE_ERRORS)
    try:
        server = viser.ViserServer(host=config.host, port=config.port, label=theme.title, verbose=False)
    except OSError as e:
        raise DashboardError(f"cannot serve the dashboard on {config.host}:{config.port}: {e}") from None
    port = server.get_port()
    if config.port not in (0, port):
        log.warning("dashboard: port %d is taken; serving on port %d instead", config.port, port)
    logo = logo_data_url()
    image: TitlebarImage | None = None
    if logo is not None:
        image = TitlebarImage(image_url_light=logo, image_url_dark=None, image_alt="handmap", href=None)
    server.gui.configure_theme(
        titlebar_content=TitlebarConfig(buttons=None, image=image),
        control_width=theme.control_width,  # type: ignore[arg-type]  # validated by Theme
        dark_mode=theme.dark_mode,
        show_logo=False,
        show_share_button=False,
        brand_color=theme.brand,
    )
    return server


class ClientMessageErrors(logging.Filter):
    """On the "asyncio" logger: a traceback of viser's message handling becomes a counted, rate-limited line
    (reason: the exception's type; detail: where viser raised); every other record passes."""

    def __init__(self) -> None:
        super().__init__()
        self.count = 0  # client messages viser's handlers raised on (all run on viser's one event loop thread)
        self._rejects = RejectLog(log, "dashboard: client messages viser could not apply")

    def filter(self, record: logging.LogRecord) -> bool:
        exc = record.exc_info[1] if record.exc_info else None
        if exc is None or "WebsockMessageHandler._handle_incoming_message()" not in record.getMessage():
            return True
        self.count += 1
        where = traceback.extract_tb(exc.__traceback__)[-1]
        self._rejects.note(type(exc).__name__, f"{exc!r} at {Path(where.filename).name}:{where.lineno}: {where.line}")
        return False


MESSAGE_ERRORS = ClientMessageErrors()


def url(server: viser.ViserServer) -> str:
    """The http:// address the dashboard is served on (localhost for 0.0.0.0)."""
    host = server.get_host()
    return f"http://{'127.0.0.1' if host == '0.0.0.0' else host}:{server.get_port()}"


def client_address(client: viser.ClientHandle) -> str:
    """The host a client's websocket comes from (a reverse proxy's, behind one); "" if viser does not say."""
    try:  # viser 1.1 keeps the connection only in its server's internals
        connection = client._viser_server._websock_server._live_connections[client.client_id]
        return str(connection.remote_address[0])
    except (AttributeError, KeyError, IndexError, TypeError):
        return ""
