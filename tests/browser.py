"""Headless Chromium for the dashboard's tests, screenshot and benchmark (Playwright, the system browser).

Test tooling, not part of the package: `open_dashboard` wraps the page's websocket worker
(`window.Worker`) to count what the page receives and to send what a crafted client could, and
reads viser's own message names (`message_batch`, `SceneNodeUpdateMessage`, `Gui*Message`), which
may change with viser's releases. `handmap bench --dashboard` loads this file from the checkout.

WebGL (viser's 3D view) without a GPU is software rendering: Mesa's llvmpipe through EGL
(`--use-angle=gl-egl`; Debian's `libegl1` and `libgl1-mesa-dri`, which the test command installs), or,
where Mesa is missing, Chromium's own SwiftShader (`--enable-unsafe-swiftshader`, without which
headless Chromium has no WebGL). llvmpipe draws the moving demo scene about twice as often, and a
pointer click, which waits for the page's next frames, takes a third of the time.

Playwright launches every browser with a fresh temporary profile of its own (it refuses
`--user-data-dir` with `launch`) and removes it when the browser closes. Playwright is a development dependency
(`pip install -e '.[dev]'`) and drives `/usr/bin/chromium` (Debian's apt package), or where that is
missing the Chromium of `python3 -m playwright install --with-deps chromium` (Ubuntu; it downloads
a browser, which fails on machines without internet access).

    with headless_browser() as browser:
        client = open_dashboard(browser, "http://127.0.0.1:8080")
        client.page.screenshot(path="shot.png")
        client.structure()        # ['folder Camera', '  image', 'folder Status', ...]
"""

from __future__ import annotations

import base64
import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import psutil

from app.dashboard.assets import DashboardError

CHROMIUM = os.environ.get("HANDMAP_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = (
    "--headless",
    "--no-sandbox",
    "--enable-unsafe-swiftshader",  # WebGL falls back to SwiftShader ...
    "--use-angle=gl-egl",  # ... where Mesa's llvmpipe is missing (the module's docstring)
    "--ignore-gpu-blocklist",  # (without it Chromium blocks llvmpipe: no WebGL 2 at all)
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)
VIEWPORT = {"width": 1600, "height": 1000}


def renice_browsers(niceness: int, root_pid: int | None = None, cpus: set[int] | None = None) -> int:
    """Set the niceness (and, with cpus, the CPU affinity) of every thread of the Chromium processes
    descending from root_pid (default: this process); returns how many threads were changed.

    Chromium sets its own thread priorities: run as root, its display-critical threads get nice -8,
    above a nice-0 control loop. Call again now and then: Chromium starts threads as it goes.
    """
    changed = 0
    try:
        descendants = psutil.Process(root_pid).children(recursive=True)
    except psutil.Error:
        return 0
    for process in descendants:
        try:
            if "chrom" not in process.name():
                continue
            tasks = [thread.id for thread in process.threads()]
        except psutil.Error:  # it ended
            continue
        for tid in tasks:
            try:
                if os.getpriority(os.PRIO_PROCESS, tid) != niceness:
                    os.setpriority(os.PRIO_PROCESS, tid, niceness)
                    changed += 1
                if cpus is not None and os.sched_getaffinity(tid) != cpus:
                    os.sched_setaffinity(tid, cpus)
            except OSError:  # the thread ended, or no permission
                pass
    return changed


def chromium_executable(playwright: Any) -> str:
    """The browser to drive: CHROMIUM (`$HANDMAP_CHROMIUM`, default Debian's /usr/bin/chromium), else,
    with HANDMAP_CHROMIUM unset, the Chromium that `python -m playwright install --with-deps chromium`
    put in Playwright's own folder (what works on Ubuntu, whose apt chromium is a snap stub)."""
    if Path(CHROMIUM).exists():
        return CHROMIUM
    own = str(playwright.chromium.executable_path)
    if "HANDMAP_CHROMIUM" not in os.environ and Path(own).exists():
        return own
    raise DashboardError(
        f"no browser at {CHROMIUM}: apt-get install -y chromium (Debian), python3 -m playwright install "
        "--with-deps chromium (Ubuntu), or set HANDMAP_CHROMIUM to a Chromium"
    )


@contextlib.contextmanager
def headless_browser(nice: int | None = None) -> Iterator[Any]:
    """A Playwright Chromium browser; closed on exit. Pages: `open_dashboard`.

    nice: start the browser at this niceness; Chromium still raises its display threads (see
    `renice_browsers`, which a caller repeats to keep them down).
    """
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        raise DashboardError("playwright is not installed: python3 -m pip install -e '.[dev]'") from None
    profile = tempfile.mkdtemp(prefix="handmap-chromium-")  # holds the `nice` wrapper
    try:
        with sync_playwright() as p:
            executable = chromium_executable(p)
            if nice is not None:
                wrapper = Path(profile) / "chromium-nice.sh"
                wrapper.write_text(f'#!/bin/sh\nexec nice -n {int(nice)} "{executable}" "$@"\n')
                wrapper.chmod(0o755)
                executable = str(wrapper)
            browser = p.chromium.launch(
                executable_path=executable,
                headless=True,
                args=list(CHROMIUM_ARGS),  # Playwright gives every launch a fresh profile of its own
            )
            try:
                yield browser
            finally:
                browser.close()
    finally:
        shutil.rmtree(profile, ignore_errors=True)


# Counts, inside the page, the message batches viser's websocket worker hands to the page, their
# messages, and the updates of the robots' feature points (one per scene update that moved a hand),
# and keeps the names of the meshes the page was sent.
# Listening from Playwright instead ("framereceived") would copy every frame to this process.
# It also keeps the worker and the uuid of every GUI element by label, so that a test can put a
# message on the page's own websocket that the page's widgets would never send (`send_gui_update`),
# and every GUI element the page was sent, in order, for `DashboardPage.structure`.
_INSTRUMENT = """
(() => {
  const Native = window.Worker;
  window.__handmap = { batches: 0, messages: 0, scene: 0 };
  window.__handmapMeshes = [];
  window.__handmapGui = { worker: null, uuids: {}, elements: [], byUuid: {}, removed: [] };
  window.Worker = class extends Native {
    constructor(...args) {
      super(...args);
      window.__handmapGui.worker = this;
      this.addEventListener("message", (e) => {
        const d = e.data;
        if (!d || d.type !== "message_batch") return;
        window.__handmap.batches += 1;
        window.__handmap.messages += d.messages.length;
        for (const m of d.messages) {
          if (m.type === "SceneNodeUpdateMessage" && m.name.endsWith("/robot/points")) window.__handmap.scene += 1;
          if (m.type === "MeshMessage") window.__handmapMeshes.push(m.name);
          if (m.uuid && m.props && typeof m.props.label === "string") window.__handmapGui.uuids[m.props.label] = m.uuid;
          if (m.type === "GuiRemoveMessage") window.__handmapGui.removed.push(m.uuid);
          else if (m.type === "GuiUpdateMessage" && m.updates) {
            const group = window.__handmapGui.byUuid[m.uuid];  // tabs are added to a group one by one
            if (group && m.updates._tab_labels) group.tabs = m.updates._tab_labels;
            if (group && m.updates._tab_container_ids) group.tab_ids = m.updates._tab_container_ids;
          } else if (m.type.startsWith("Gui") && m.uuid && m.props) {
            const p = m.props;
            const element = {
              type: m.type, uuid: m.uuid, container: m.container_uuid || "root",
              label: typeof p.label === "string" ? p.label : null,
              tabs: p._tab_labels || null, tab_ids: p._tab_container_ids || null,
              series: Array.isArray(p.series) ? p.series.map((s) => (s && s.label) || "") : null,
            };
            window.__handmapGui.elements.push(element);
            window.__handmapGui.byUuid[m.uuid] = element;
          }
        }
      });
    }
  };
})();
"""


# The 3D view's own pixels as a PNG data URL. The WebGL canvas keeps no drawing buffer between
# frames (preserveDrawingBuffer is off), so the copy is made in an animation-frame callback queued
# after the renderer's: the frame just drawn, before the browser presents and clears it. Unlike an
# element screenshot, this never waits for the canvas to stop changing (software WebGL redraws it).
_VIEW_PNG = """
() => new Promise((resolve) => requestAnimationFrame(() => {
  const views = [...document.querySelectorAll("canvas")].filter((c) => !c.closest(".u-wrap") && c.width && c.height);
  if (!views.length) return resolve(null);  // (uPlot draws the plots on canvases of its own)
  const view = views.reduce((a, b) => (a.width * a.height >= b.width * b.height ? a : b));
  const copy = document.createElement("canvas");
  copy.width = view.width;
  copy.height = view.height;
  copy.getContext("2d").drawImage(view, 0, 0);
  resolve(copy.toDataURL("image/png"));
}))
"""


_RENDERER = """
(() => {
  const gl = document.createElement("canvas").getContext("webgl2");
  if (!gl) return "no WebGL 2";
  const info = gl.getExtension("WEBGL_debug_renderer_info");
  return gl.getParameter(info ? info.UNMASKED_RENDERER_WEBGL : gl.RENDERER);
})()
"""


@dataclass
class DashboardPage:
    """A browser page on the dashboard."""

    page: Any

    def received(self) -> dict[str, int]:
        """What the page has received so far: message batches (websocket frames), messages, and
        scene updates (updates of the robot's feature points)."""
        return {k: int(v) for k, v in self.page.evaluate("window.__handmap").items()}

    def mesh_names(self) -> set[str]:
        """The scene names of the meshes the page was sent (e.g. /robot/palm/ffknuckle/mesh)."""
        return set(self.page.evaluate("window.__handmapMeshes"))

    def send_gui_update(self, label: str, updates: dict[str, Any]) -> None:
        """Send, on this page's websocket, the message a client sends when the GUI element labelled
        `label` changes (e.g. {"value": "../x.csv"}, {"value": True} for a button click): what a
        crafted client can send whatever the widget offers or whether it is disabled."""
        self.page.evaluate(
            """([label, updates]) => {
                const gui = window.__handmapGui;
                const uuid = gui.uuids[label];
                if (uuid === undefined) throw new Error("no GUI element labelled " + label);
                gui.worker.postMessage({ type: "send", message: { type: "GuiUpdateMessage", uuid, updates } });
            }""",
            [label, updates],
        )

    def structure(self) -> list[str]:
        """The page's GUI, one line per element in the order the server created it, indented by
        nesting: its kind and label (`folder Status`, `  button Engage`), a tab group's tab labels, a
        plot's series. Values and texts are left out: they change as data arrives."""
        gui = self.page.evaluate("({elements: window.__handmapGui.elements, removed: window.__handmapGui.removed})")
        return structure_lines(gui["elements"], set(gui["removed"]))

    def renderer(self) -> str:
        """The page's WebGL renderer, e.g. "ANGLE (Mesa/X.org, llvmpipe (LLVM 15.0.6 256 bits), OpenGL ES 3.2)"."""
        return str(self.page.evaluate(_RENDERER))

    def view_png(self) -> bytes | None:
        """The 3D view's pixels as it last drew them (PNG bytes), or None before the view exists."""
        url = self.page.evaluate(_VIEW_PNG)
        return None if url is None else base64.b64decode(url.split(",", 1)[1])

    def close(self) -> None:
        self.page.context.close()


def structure_lines(elements: list[dict[str, Any]], removed: set[str]) -> list[str]:
    """The lines of `DashboardPage.structure` from the GUI creation messages the page received."""
    depth: dict[str, int] = {"root": -1}
    tabs: dict[str, str] = {}  # a tab's container id -> its label, until its first element is listed
    lines, seen = [], set()
    for e in elements:
        if e["uuid"] in seen or e["uuid"] in removed:
            continue
        seen.add(e["uuid"])
        if e["container"] in tabs:  # the first element of a tab: the tab's own line
            lines.append("  " * depth[e["container"]] + f"tab {tabs.pop(e['container'])}")
        level = depth.get(e["container"], -1) + 1
        depth[e["uuid"]] = level
        words = [e["type"].removeprefix("Gui").removesuffix("Message").lower()]
        if e["label"]:
            words.append(e["label"])
        if e["tabs"]:
            words.append(" | ".join(e["tabs"]))
            for tab_id, label in zip(e["tab_ids"] or (), e["tabs"], strict=False):
                depth[tab_id], tabs[tab_id] = level + 1, label
        if e["series"]:
            words.append(", ".join(e["series"]))
        lines.append("  " * level + " ".join(words))
    return lines


def open_dashboard(
    browser: Any, url: str, timeout_s: float = 60.0, viewport: dict | None = None, load_timeout_s: float | None = None
) -> DashboardPage:
    """A new page (its own context, so its own camera) on the dashboard, once its GUI is built.

    timeout_s [s] is the page's default timeout for every action; load_timeout_s [s] bounds the
    loading (default: timeout_s). A page that does not load is closed, so that it leaves no client
    on the server, and the error is raised.
    """
    context = browser.new_context(viewport=viewport or VIEWPORT)
    context.set_default_timeout(timeout_s * 1000)
    context.add_init_script(_INSTRUMENT)
    loading_ms = (timeout_s if load_timeout_s is None else load_timeout_s) * 1000
    try:
        page = context.new_page()
        page.goto(url, timeout=loading_ms)
        page.get_by_role("tab", name="Mapping").first.wait_for(timeout=loading_ms)  # the first hand's controls
    except Exception:  # Playwright's errors, or the browser gone: no half-open client left behind
        context.close()
        raise
    return DashboardPage(page)
