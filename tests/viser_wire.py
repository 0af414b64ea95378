"""A viser client without a browser: the page's websocket, spoken as viser 1.1's client speaks it.

The server sends windows of messages (16 bytes of sizes, zstd-compressed msgpack, then binary
buffers); the client sends one msgpack message per frame, first a camera pose (the server counts a
client as connected from then on). `WireClient` keeps the GUI elements the server created
(label -> uuid) and the markdown it sent, and sends any message a crafted client could.
"""

from __future__ import annotations

import threading
from typing import Any

import msgspec
import viser
import zstandard
from deadlines import wait_until
from viser import _messages
from websockets.sync.client import connect


class WireClient:
    """One client connection on ws://127.0.0.1:port; a reader thread decodes what the server sends."""

    def __init__(self, port: int) -> None:
        self._ws = connect(
            f"ws://127.0.0.1:{port}",
            subprotocols=[f"viser-v{viser.__version__}"],
            max_size=None,  # type: ignore[list-item]
        )
        self._lock = threading.Lock()
        self._uuids: dict[str, str] = {}  # label -> uuid of the GUI elements created so far
        self.texts: list[str] = []  # every markdown content the server sent (notices)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        # the page's first camera pose: the server counts a client as connected from it on
        self.send(
            _messages.ViewerCameraMessage(
                (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 1.0, 0.01, 100.0, 480, 640, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)
            )
        )

    def _read(self) -> None:
        unzip = zstandard.ZstdDecompressor()
        try:
            for frame in self._ws:
                assert isinstance(frame, bytes)
                size, compressed = int.from_bytes(frame[:8], "little"), int.from_bytes(frame[8:16], "little")
                window = msgspec.msgpack.decode(unzip.decompress(frame[16 : 16 + compressed], max_output_size=size))
                for m in window["messages"]:
                    self._note(m)
        except Exception:  # the connection closed
            return

    def _note(self, m: dict[str, Any]) -> None:
        with self._lock:
            label = (m.get("props") or {}).get("label") if isinstance(m.get("props"), dict) else None
            if m["type"].startswith("Gui") and "uuid" in m and label:
                self._uuids.setdefault(label, m["uuid"])
            content = (m.get("updates") or {}).get("_markdown") if m["type"] == "GuiUpdateMessage" else None
            if isinstance(content, str):
                self.texts.append(content)

    def uuid(self, label: str, timeout: float = 60.0) -> str:
        """The uuid of the GUI element labelled `label`, once the server has created it."""
        assert wait_until(lambda: label in self._uuids, timeout), f"no GUI element labelled {label!r}"
        with self._lock:
            return self._uuids[label]

    def said(self, text: str) -> bool:
        """Whether a markdown the server sent contains text."""
        with self._lock:
            return any(text in t for t in self.texts)

    def send(self, message: _messages.Message) -> None:
        self._ws.send(msgspec.msgpack.encode(message.as_serializable_dict()))

    def update(self, label: str, updates: dict[str, Any]) -> None:
        """What the page sends when the element labelled `label` changes ({"value": True}: a click)."""
        self.send(_messages.GuiUpdateMessage(uuid=self.uuid(label), updates=updates))

    def close(self) -> None:
        self._ws.close()
        self._reader.join(5.0)
