"""The built documentation site (``bash scripts/docs``) in headless Chromium: the index page and a
gallery page load without script errors and their figures are drawn (images that decoded to a real
size), the generated references are there, and no internal link is broken. Skips when the site is not
built here; under CI (``.ci/run`` builds it first) a skip fails."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SITE = ROOT / "docs" / "_build" / "html"
BUILT = (SITE / "index.html").is_file() and (SITE / "auto_examples" / "index.html").is_file()
pytestmark = pytest.mark.skipif(not BUILT, reason=f"the documentation site is not built ({SITE}: bash scripts/docs)")

# every image of a page: its natural size once loaded (0 x 0 when it failed to load)
IMAGES = "() => [...document.images].map((i) => [i.getAttribute('src'), i.complete, i.naturalWidth, i.naturalHeight])"


# browser: the shared headless Chromium (tests/_browser.py, through conftest.py)


def _open(browser, page_path: Path):
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(page_path.as_uri())
    page.wait_for_load_state("load")
    return page, errors


def _drawn(page) -> list:
    """The page's figures that loaded, with a real size (ignoring the theme's logos and icons)."""
    return [i for i in page.evaluate(IMAGES) if i[1] and i[2] >= 100 and i[3] >= 100]


def test_the_index_page_opens_and_links_the_guide_gallery_and_references(browser):
    page, errors = _open(browser, SITE / "index.html")
    assert "fmdistance" in page.title()
    hrefs = page.evaluate("() => [...document.querySelectorAll('a')].map((a) => a.getAttribute('href'))")
    for target in ("guide/getting-started.html", "guide/searching.html", "auto_examples/index.html",
                   "api/index.html", "cli.html"):  # fmt: skip
        assert target in hrefs, target
    page.goto((SITE / "auto_examples" / "index.html").as_uri())
    thumbs = [i for i in _drawn(page) if "sphx_glr_plot_" in i[0]]  # not the "no image" default
    assert len(thumbs) >= 8, page.evaluate(IMAGES)  # a thumbnail per example, from the figure it drew
    page.close()
    assert not errors, errors


@pytest.mark.parametrize("example", ["plot_map3d", "plot_confusion", "plot_paper_sweep"])
def test_a_gallery_page_shows_the_figures_its_script_drew(browser, example):
    page, errors = _open(browser, SITE / "auto_examples" / f"{example}.html")
    figures = [i for i in _drawn(page) if "sphx_glr_" in i[0]]
    assert figures, page.evaluate(IMAGES)
    assert all(w >= 300 and h >= 200 for _src, _ok, w, h in figures)
    assert page.locator("div.sphx-glr-script-out, pre").count() > 0  # the script's printed output
    page.close()
    assert not errors, errors


def test_the_browser_app_page_shows_its_screenshots(browser):
    page, errors = _open(browser, SITE / "guide" / "browser.html")
    shots = [i for i in _drawn(page) if any(s in i[0] for s in ("take.png", "library.png", "map.png"))]
    assert len(shots) == 3, page.evaluate(IMAGES)
    page.close()
    assert not errors, errors


def test_the_references_are_generated_from_the_code():
    import fmdistance
    from fmdistance.cli import build_parser

    api = (SITE / "api" / "generated" / "fmdistance.html").read_text(encoding="utf-8")
    for name in fmdistance.__all__:
        assert f">{name}<" in api or f"fmdistance.{name}" in api, name
    cli = (SITE / "cli.html").read_text(encoding="utf-8")
    commands = next(a for a in build_parser()._actions if a.dest == "command").choices
    for command in commands:
        assert command in cli, command
    assert "--feature-set" in cli and "--library" in cli


def test_the_site_has_no_broken_internal_link():
    sys.path.insert(0, str(ROOT / "docs" / "_scripts"))
    try:
        from check_links import broken_links
    finally:
        sys.path.pop(0)
    assert broken_links(SITE) == []
