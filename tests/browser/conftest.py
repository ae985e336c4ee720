"""Browser tests: Debian's chromium (``/usr/bin/chromium``, installed by ``make setup``) driven by Playwright's
Python API through that executable. No browser is ever downloaded; the flags keep chromium from reaching for
the network (this machine has none but loopback), without which it stalls."""

from __future__ import annotations

import os
import tempfile

import pytest

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync")
VIEWPORT = {"width": 1280, "height": 800}


@pytest.fixture
def browser_page():
    """A fresh headless chromium page (its own --user-data-dir), closed after the test."""
    if not os.access(CHROMIUM, os.X_OK):
        pytest.skip(f"{CHROMIUM} is not installed (make setup installs Debian's chromium)")
    sync_api = pytest.importorskip("playwright.sync_api")
    os.environ.setdefault("PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD", "1")
    with tempfile.TemporaryDirectory(prefix="exoframe-chromium-") as profile_dir, sync_api.sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(profile_dir, executable_path=CHROMIUM, headless=True,
                                                   args=list(CHROMIUM_FLAGS), viewport=VIEWPORT)
        page = ctx.new_page()
        page.set_default_timeout(60_000)
        try:
            yield page
        finally:
            ctx.close()
