"""Which Chromium the browser tests drive (tests/browser.py): the system's, else the one
`python3 -m playwright install --with-deps chromium` installs (Ubuntu), never a silent substitute
for an explicit HANDMAP_CHROMIUM."""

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
