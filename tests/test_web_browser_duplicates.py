"""The Duplicates page in a real headless Chromium: groups of copies listed with their kind and evidence,
two takes played side by side on one clock (the trimmed copy at its offset), the map marking copies."""

from __future__ import annotations

import json
import urllib.request

import pytest

pytest.importorskip("fastapi", reason="the web extra is not installed (pip install 'fmdistance[web]')")
pytest.importorskip("uvicorn", reason="the web extra is not installed (pip install 'fmdistance[web]')")
pytest.importorskip("playwright.sync_api", reason="the browser tests need playwright (pip install playwright)")

from _browser import needs_chromium, ready  # noqa: E402
from webtools import Server  # noqa: E402

pytestmark = needs_chromium  # browser and page: tests/_browser.py, through conftest.py


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    from fmdistance.datasets import synthetic
    from fmdistance.duplicates._copies import trimmed
    from fmdistance.io.writers import write_bvh
    from fmdistance.library import index_library

    d = tmp_path_factory.mktemp("dupweb")
    (d / "takes").mkdir()
    for i, kind in enumerate(("walk", "run", "wave", "jump", "kick")):
        m = synthetic.make_motion(kind, seed=40 + i, seconds=4.0, glitches=False)
        write_bvh(d / "takes" / f"{kind}.bvh", m)
        if kind == "run":
            write_bvh(d / "takes" / "run_piece.bvh", trimmed(m, 1.0, 3.0))
    index_library([d / "takes"], d / "lib.fmd", jobs=1)
    s = Server(d / "lib.fmd")
    yield s
    s.stop()


def test_api_lists_the_trimmed_copy(server):
    with urllib.request.urlopen(server.url + "/api/duplicates", timeout=120) as r:
        d = json.load(r)
    assert [p["kind"] for p in d["pairs"]] == ["trim"]
    p = d["pairs"][0]
    assert p["path_a"].endswith("run.bvh") and p["path_b"].endswith("run_piece.bvh")
    assert abs(p["offset_s"] - 1.0) < 0.02 and d["thresholds"]["copy_tolerance"] > 0


def test_duplicates_page_plays_both_takes_in_step(page, server):
    page.goto(server.url + "/duplicates")
    ready(page, timeout=120000)
    assert page.locator(".group").count() == 1
    row = page.locator(".group tbody tr").first
    assert "trim" in row.inner_text() and "run_piece.bvh" in row.inner_text()
    assert "copy frame error <=" in page.locator("#dsummary").inner_text()
    row.locator("button.play").click()
    ready(page, "playing")
    page.wait_for_selector("#player-b canvas")
    page.locator("#dplay").click()  # pause, then step the clock by the text it shows
    text = page.locator("#dtime").inner_text()
    t, tb = float(text.split(" s")[0]), float(text.split("at ")[1].split(" s")[0])
    assert abs((t - tb) - 1.0) < 0.02 or tb == 0.0  # the piece runs 1 s behind the clock: its offset
    shot_a = page.locator("#player-a canvas").screenshot()
    shot_b = page.locator("#player-b canvas").screenshot()
    assert shot_a and shot_b and shot_a != shot_b


def test_map_marks_copies(page, server):
    page.goto(server.url + "/map?copies=1")
    ready(page, timeout=120000)
    assert page.evaluate("() => document.body.dataset.copies") == "2"
