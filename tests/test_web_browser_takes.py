"""The Take and Library pages in a real headless Chromium (issue 27): one duration for a take (header and
player), the label CSV's columns as real columns (sorted, filtered, colouring the map), a compact paged
table of 3,000 takes, and a take of a rig that is not humanoid shown with one line saying why.

Screenshots are kept as test artefacts in ``tmp/artefacts/web_takes/`` of the repository (or
``$FMD_ARTEFACTS/web_takes``), to be looked at."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

pytest.importorskip("fastapi", reason="the web extra is not installed (pip install 'fmdistance[web]')")
pytest.importorskip("uvicorn", reason="the web extra is not installed (pip install 'fmdistance[web]')")
pytest.importorskip("playwright.sync_api", reason="the browser tests need playwright (pip install playwright)")  # noqa: E501

from _browser import needs_chromium, ready  # noqa: E402
from webtools import BIND_NAME, Server, build_metadata_library, grow_library  # noqa: E402

pytestmark = needs_chromium
BIG = 3000


@pytest.fixture(scope="module")
def shots() -> Path:
    root = os.environ.get("FMD_ARTEFACTS") or Path(__file__).resolve().parents[1] / "tmp" / "artefacts"
    d = Path(root) / "web_takes"
    d.mkdir(parents=True, exist_ok=True)
    return d


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    return build_metadata_library(tmp_path_factory.mktemp("browsermeta"))


@pytest.fixture(scope="module")
def server(lib):
    s = Server(lib["library"])
    yield s
    s.stop()


@pytest.fixture(scope="module")
def ids(server):
    import json
    import urllib.request

    with urllib.request.urlopen(server.url + "/api/takes", timeout=60) as r:
        return {t["name"]: t for t in json.load(r)["takes"]}


@pytest.fixture(scope="module")
def big(lib, tmp_path_factory):
    path = grow_library(lib["library"], tmp_path_factory.mktemp("big") / "big.fmd", BIG)
    s = Server(path)
    yield s
    s.stop()


def _seconds(text: str) -> float:
    return float(re.match(r"\s*([0-9.]+) s", text).group(1))


# ------------------------------------------------------------------------------------------------ item 1
def test_the_take_page_shows_one_duration(page, server, ids, shots):
    t = ids[BIND_NAME]
    page.goto(f"{server.url}/take/{t['id']}")
    ready(page, "player")
    header = page.locator("#duration").inner_text()
    player = page.locator("#time").inner_text()  # "0.00 / 5.72 s, frame 1"
    assert _seconds(header) == _seconds(player.split("/", 1)[1]) == round(t["duration"], 2)
    assert "(frames \u2212 1) / fps" in header
    frames = page.locator("#frames").inner_text()
    profiled = f"(the profile: {t['profiled_frames']}, from frame {t['skip_frames'] + 1})"
    assert frames.startswith(f"{t['n_frames']} {profiled}")
    page.screenshot(path=str(shots / "take-duration.png"), full_page=True)


# ------------------------------------------------------------------------------------------------ item 6
def test_the_map_is_coloured_by_a_metadata_column(page, big, shots):
    page.goto(big.url + "/map?colour=style&outliers=0")
    ready(page)
    assert page.locator("#colour").input_value() == "style"
    names = page.evaluate("() => document.getElementById('map')._fullData.map((t) => t.name)")
    assert sorted(names) == ["brisk", "calm", "heavy", "jerky", "light"]
    page.select_option("#colour", "tempo")  # numbers: one trace on a colour scale
    page.wait_for_function("() => document.getElementById('map')._fullData[0].name === 'tempo'")
    page.screenshot(path=str(shots / "map-by-style.png"), full_page=True)


# ------------------------------------------------------------------------------------------------ items 6, 7
def test_a_library_of_3000_takes_is_compact_sorted_filtered_and_paged(page, big, shots):
    page.goto(big.url + "/library")
    ready(page)
    rows = page.locator("#takes tbody tr")
    assert rows.count() == 100 and page.locator("body").get_attribute("data-rows") == str(BIG)
    heads = page.locator("#takes thead th").all_inner_texts()
    assert {"style", "actor", "session", "tempo"} <= set(heads) and "metadata" not in heads
    assert not any(t.startswith("{") for t in page.locator("#takes tbody td").all_inner_texts())
    heights = page.evaluate(
        "() => [...document.querySelectorAll('#takes tbody tr')].map((r) => r.getBoundingClientRect().height)"
    )
    line = page.evaluate("() => parseFloat(getComputedStyle(document.querySelector('#takes tbody td')).lineHeight)")
    assert max(heights) < 2 * line  # one line a row
    page.screenshot(path=str(shots / "library-3000.png"))

    def column(name):
        k = heads.index(name) + 1
        return page.locator(f"#takes tbody tr td:nth-child({k})").all_inner_texts()

    page.locator("th[data-col='meta:tempo']").click()  # a number column: largest first
    tempo = [float(x) for x in column("tempo")]
    assert tempo == sorted(tempo, reverse=True) and tempo[0] == 179
    page.locator("th[data-col='meta:tempo']").click()
    assert [float(x) for x in column("tempo")][0] == 60
    page.select_option("#where-style", "brisk")
    assert page.locator("body").get_attribute("data-rows") == str(BIG // 5)
    assert set(column("style")) == {"brisk"} and "f.style=brisk" in page.url
    page.select_option("#where-actor", "actor3")
    n = sum(1 for i in range(BIG) if i % 5 == 1 and i % 7 == 2)
    assert page.locator("body").get_attribute("data-rows") == str(n)
    page.select_option("#where-actor", "")
    page.click("#next")
    assert page.locator("#pageinfo").inner_text().startswith(f"rows 101\u2013200 of {BIG // 5}, page 2 of 6")
    page.click("#last")
    assert rows.count() == BIG // 5 - 500
    page.select_option("#pagesize", "500")
    assert rows.count() == 500 and "page 1 of 2" in page.locator("#pageinfo").inner_text()
    page.screenshot(path=str(shots / "library-3000-filtered.png"))


# ------------------------------------------------------------------------------------------------ item 8
def test_a_rig_that_is_not_humanoid_gets_one_line(page, server, ids, shots):
    crab = ids["crab_01"]
    page.goto(f"{server.url}/take/{crab['id']}")
    ready(page, "player")
    ready(page, "neighbours")
    note = page.locator("#neighbours .note")
    assert "crab_01 is not humanoid" in note.inner_text() and page.locator(".error").count() == 0
    details = page.locator("#details").inner_text()
    assert f"{crab['n_frames']}" in details and "most energetic" in details  # the take's numbers
    page.screenshot(path=str(shots / "crab.png"), full_page=True)
    page.select_option("#fs", "29-LOG-cons-qua-norm")  # another set that compares humans only
    err = page.locator("#neighbours .error")
    err.wait_for()
    why = err.locator(".why").inner_text()
    assert why.startswith("crab_01 is not humanoid") and len(why) <= 161
    line = page.evaluate("() => parseFloat(getComputedStyle(document.querySelector('#neighbours .error')).lineHeight)")
    assert err.bounding_box()["height"] < 7 * line  # the reason, wrapped in the narrow column, and "more"
    assert err.locator("details").count() == 1
    page.screenshot(path=str(shots / "crab-error.png"), full_page=True)
    # a file that could not be indexed: one line too, beside what is known of it
    page.goto(f"{server.url}/take/{ids['broken_01']['id']}")
    ready(page)
    box = page.locator(".error")
    assert box.count() == 1 and box.bounding_box()["height"] < 3 * line
    page.screenshot(path=str(shots / "failed.png"), full_page=True)
