"""Which Chromium the browser tests drive (tests/browser.py): the system's, else the one
`python3 -m playwright install --with-deps chromium` installs (Ubuntu), never a silent substitute
for an explicit HANDMAP_CHROMIUM; and which WebGL its pages get."""

from pathlib import Path

import browser
import pytest

from app.dashboard.assets import DashboardError

pytestmark = pytest.mark.browser

sync_api = pytest.importorskip("playwright.sync_api")


def test_without_a_system_chromium_playwrights_own_is_used_or_the_error_says_how_to_get_one(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(browser, "CHROMIUM", str(tmp_path / "no-system-chromium"))
    monkeypatch.delenv("HANDMAP_CHROMIUM", raising=False)
    monkeypatch.setenv("PLAYWRIGHT_BROWSERS_PATH", str(tmp_path / "playwright-browsers"))
    with sync_api.sync_playwright() as p:
        with pytest.raises(DashboardError, match=r"apt-get install -y chromium .*playwright install --with-deps"):
            browser.chromium_executable(p)
        own = Path(p.chromium.executable_path)  # where `playwright install chromium` puts it
        own.parent.mkdir(parents=True)
        own.write_text("")
        assert browser.chromium_executable(p) == str(own)
        monkeypatch.setenv("HANDMAP_CHROMIUM", str(tmp_path / "no-system-chromium"))
        with pytest.raises(DashboardError, match="no browser at"):
            browser.chromium_executable(p)


def test_webgl_is_mesa_s_llvmpipe_and_without_mesa_chromium_s_swiftshader(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """llvmpipe where Debian's libegl1 and libgl1-mesa-dri are installed (what the test command installs);
    without an EGL vendor library (hidden from glvnd here) the page still has WebGL, SwiftShader's."""
    if not list(Path("/usr/lib").glob("*/dri/swrast_dri.so")):
        pytest.skip("no Mesa software driver: apt-get install -y libegl1 libgl1-mesa-dri")
    with browser.headless_browser() as b:
        assert "llvmpipe" in browser.DashboardPage(b.new_page()).renderer()
    monkeypatch.setenv("__EGL_VENDOR_LIBRARY_FILENAMES", str(tmp_path / "no-egl-vendor.json"))
    with browser.headless_browser() as b:
        assert "SwiftShader" in browser.DashboardPage(b.new_page()).renderer()
