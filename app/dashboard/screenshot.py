"""The README's screenshot: the real dashboard (demo stack) in headless Chromium, saved as a PNG.

    python3 -m app.dashboard.screenshot [-o web_assets/screenshot.png] [--wait 8] [--motion wave]

Runs the demo stack on free ports, opens the page, lets the demo motion run for `--wait` seconds
so that the plots and trails fill, closes viser's "software WebGL" notice and saves the page.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from app.dashboard.assets import DashboardError
from app.paths import output_dir

log = logging.getLogger("app.dashboard")


def canvas_colours(png: bytes) -> tuple[int, float]:
    """(distinct colours, std of the grey levels) of a PNG image: a blank canvas has one colour."""
    import io

    from PIL import Image

    image = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    flat = image.reshape(-1, 3)
    distinct = len(np.unique(flat[:: max(1, len(flat) // 200_000)], axis=0))
    return distinct, float(image.mean(axis=2).std())


def dismiss_notices(page: Any) -> None:
    """Close viser's software-rendering notification (it covers part of the 3D view)."""
    notice = page.get_by_text("Software WebGL rendering detected")
    try:
        notice.first.wait_for(timeout=10_000)
        close = notice.first.locator("xpath=ancestor::*[.//button][1]//button").first
        close.evaluate("button => button.click()")  # a pointer click waits for its animation to settle
        notice.first.wait_for(state="hidden", timeout=10_000)
    except Exception as e:  # not shown (a real GPU), or already gone
        log.debug("screenshot: no notice to close: %s", e)


def save_screenshot(page: Any, path: Path) -> bytes:
    """Save the whole page as a PNG at path; returns the PNG bytes (CSS animations, such as the
    notice's fade-out, are finished at once rather than waited for)."""
    dismiss_notices(page)
    png = page.screenshot(path=str(path), animations="disabled")
    return bytes(png)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("-o", "--output", type=Path, default=output_dir("web_assets") / "screenshot.png")
    p.add_argument("--wait", type=float, default=8.0, help="seconds of demo motion before the shot (default 8)")
    p.add_argument("--motion", default="wave", help="demo motion during the shot (default: wave)")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    from app.dashboard.app import DashboardConfig
    from app.dashboard.browser import headless_browser, open_dashboard
    from app.dashboard.server import ServerConfig
    from app.glove.node import GloveConfig
    from app.stack import Stack, StackConfig
    from app.transport.session import SessionConfig, free_tcp_port

    config = StackConfig(
        session=SessionConfig(listen=(f"tcp/127.0.0.1:{free_tcp_port()}",)),
        glove=GloveConfig(motion=args.motion),
        dashboard=DashboardConfig(server=ServerConfig(port=free_tcp_port())),
    )
    with Stack(config) as stack, headless_browser() as browser:
        assert stack.dashboard is not None
        client = open_dashboard(browser, stack.dashboard.url)
        time.sleep(args.wait)
        png = save_screenshot(client.page, args.output)
    distinct = canvas_colours(png)[0]
    if distinct < 50:
        raise DashboardError(f"the screenshot looks blank ({distinct} colours); is WebGL working?")
    print(f"wrote {args.output} ({len(png) // 1024} KiB, {distinct} colours)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
