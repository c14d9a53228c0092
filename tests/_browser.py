"""The browser tests' headless Chromium (Playwright with Debian's chromium), shared by every browser test
file: ``tests/conftest.py`` registers ``browser`` and ``page``, so each pytest(-xdist) worker launches one
Chromium for its whole session, however many browser test files it runs. Each test still gets a context of
its own (``page``): no cookies, storage or page state pass from one test to the next."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

#: the arguments every test's Chromium runs with (no sandbox in a container; WebGL on the CPU for the 3D map)
ARGS = ("--no-sandbox", "--use-gl=swiftshader", "--ignore-gpu-blocklist")
NO_CHROMIUM = "no chromium found (apt-get install chromium, or set FMD_CHROMIUM to its path)"


def find_chromium() -> str | None:
    """``$FMD_CHROMIUM``, Debian's ``/usr/bin/chromium``, or a ``chromium`` on the PATH (None without one)."""
    found = (os.environ.get("FMD_CHROMIUM"), "/usr/bin/chromium", shutil.which("chromium"),
             shutil.which("chromium-browser"))  # fmt: skip
    for c in found:
        if c and Path(c).is_file() and os.access(c, os.X_OK):
            return c
    return None


CHROMIUM = find_chromium()
#: a browser test file's ``pytestmark``: it skips (and fails under CI) without chromium
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason=NO_CHROMIUM)


@pytest.fixture(scope="session")
def browser():
    """One headless Chromium for the worker's session (closed at its end)."""
    sync_api = pytest.importorskip("playwright.sync_api", reason="the browser tests need playwright "
                                   "(pip install playwright)")  # fmt: skip
    if CHROMIUM is None:
        pytest.skip(NO_CHROMIUM)
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=list(ARGS))
        yield b
        b.close()


@pytest.fixture()
def page(browser):
    """A page in a fresh context (1400 x 950) of the shared browser; the page's script errors are collected
    in ``page.errors`` and fail the test when it ends."""
    ctx = browser.new_context(viewport={"width": 1400, "height": 950})
    pg = ctx.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.errors = errors
    yield pg
    ctx.close()
    assert not errors, errors


def ready(pg, attr: str = "ready", timeout: float = 60000) -> None:
    """Wait until the page sets ``data-<attr>`` on its body (the app's signal that a part is drawn)."""
    pg.wait_for_selector(f"body[data-{attr}]", state="attached", timeout=timeout)
