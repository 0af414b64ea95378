"""The upload gate of one browser client: uploads are refused before viser buffers them.

viser 1.1.1 keeps every part of an upload in memory until the last one arrives, for any client
that names one of its upload buttons, whatever the button's disabled state and whatever size the
client declared (the size is compared only once every part is there). A locked page could so make
the server hold a 240 MiB upload that never completes. `UploadGate` stands in front of viser's two
upload handlers of one client (`FileTransferStartUpload`, `FileTransferPart`) and passes a message
on only if

- the client is unlocked (a locked client's upload is refused at its first message, nothing kept);
- the declared size is at most MAX_FILE_BYTES (refused at the first message, nothing kept);
- the parts received so far add up to at most the declared size (else the upload is dropped);
- it belongs to the client's one upload in progress (a new upload drops an unfinished one).

So one client's uploads hold at most MAX_FILE_BYTES (plus the one websocket message being read).
Each refusal calls `refused(text)`, which the controls show on that client's page. The gate uses
viser internals (`GuiApi._handle_file_transfer_*`, `_drop_uploads_from_client`, the client's
websocket interface): it checks they are there and fails at once if a viser release renames them.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from viser import _messages

from app.dashboard.assets import DashboardError
from app.dashboard.files import check_size

_INTERNALS = (
    "_websock_interface",
    "_handle_file_transfer_start",
    "_handle_file_transfer_part",
    "_drop_uploads_from_client",
)


class UploadGate:
    """Gates one client's uploads (see the module docstring); installed on construction."""

    def __init__(self, client: Any, locked: Callable[[], bool], refused: Callable[[str], None]) -> None:
        """client: a viser ClientHandle; locked(): whether the client is locked now; refused(text): tell it why."""
        gui = client.gui
        missing = [name for name in _INTERNALS if not hasattr(gui, name)]
        if missing:
            raise DashboardError(f"viser's upload handling changed (no {', '.join(missing)}): pin viser 1.1")
        self._gui, self._locked, self._refused = gui, locked, refused
        self._open: tuple[str, int, int] | None = None  # the upload in progress: transfer, declared, received [bytes]
        self.refusals = 0
        interface = gui._websock_interface
        interface.unregister_handler(_messages.FileTransferStartUpload, gui._handle_file_transfer_start)
        interface.register_handler(_messages.FileTransferStartUpload, self._on_start)
        interface.unregister_handler(_messages.FileTransferPart, gui._handle_file_transfer_part)
        interface.register_handler(_messages.FileTransferPart, self._on_part)

    def _on_start(self, client_id: Any, message: _messages.FileTransferStartUpload) -> None:
        if self._locked():
            return self._refuse(client_id, "locked: enter the passcode first (nothing was uploaded)")
        try:
            check_size(message.size_bytes, "the upload")
        except DashboardError as e:
            return self._refuse(client_id, f"{e} (refused before any of it was received)")
        self._gui._drop_uploads_from_client(client_id)  # one upload at a time
        self._open = (message.transfer_uuid, message.size_bytes, 0)
        self._gui._handle_file_transfer_start(client_id, message)

    def _on_part(self, client_id: Any, message: _messages.FileTransferPart) -> None:
        if self._open is None or message.transfer_uuid != self._open[0]:
            return  # not the upload in progress (viser would not know it either)
        transfer, declared, received = self._open
        received += len(message.content)
        if received > declared:
            return self._refuse(client_id, f"the upload sent more than the {declared} bytes it announced")
        self._open = (transfer, declared, received)
        self._gui._handle_file_transfer_part(client_id, message)

    def _refuse(self, client_id: Any, text: str) -> None:
        self._gui._drop_uploads_from_client(client_id)
        self._open = None
        self.refusals += 1
        self._refused(f"upload refused: {text}")
