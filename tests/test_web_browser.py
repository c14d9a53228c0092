"""fmdistance serve in a real headless Chromium (Playwright with Debian's chromium): every page loads,
a take plays (its frames differ), a click on a map point opens that take, a dropped file gets its
neighbours, and markup in names and labels stays text. Screenshots of each page go to
``$FMD_WEB_SCREENSHOTS`` (or the test's temporary folder) to be looked at."""

from __future__ import annotations

import os
import re
import time
from pathlib import Path

import pytest

pytest.importorskip("fastapi", reason="the web extra is not installed (pip install 'fmdistance[web]')")
pytest.importorskip("uvicorn", reason="the web extra is not installed (pip install 'fmdistance[web]')")
pytest.importorskip("playwright.sync_api", reason="the browser tests need playwright (pip install playwright)")  # noqa: E501

from _browser import needs_chromium, ready  # noqa: E402
from webtools import GLITCH_FRAME, GLITCH_NAME, XSS_LABEL, XSS_STEM, Server, build_library, query_files  # noqa: E402

pytestmark = needs_chromium

# screen position of a map point (plotly's gl3d camera matrices applied to its scaled data coordinates)
PROJECT = """(id) => {
  const gd = document.getElementById('map');
  const fl = gd._fullLayout, sc = fl.scene._scene, cp = sc.glplot.cameraParams;
  let tr = null, k = -1;
  for (const t of gd._fullData) {
    const i = (t.customdata || []).indexOf(id);
    if (i >= 0 && t.name !== 'outlier') { tr = t; k = i; break; }
  }
  const v = [tr.x[k] * sc.dataScale[0], tr.y[k] * sc.dataScale[1], tr.z[k] * sc.dataScale[2], 1];
  const mul = (m, a) => [0, 1, 2, 3].map((r) => m[r] * a[0] + m[4 + r] * a[1] + m[8 + r] * a[2] + m[12 + r] * a[3]);
  const c = mul(cp.projection, mul(cp.view, mul(cp.model, v)));
  const dom = fl.scene.domain, s = fl._size;
  const w = (dom.x[1] - dom.x[0]) * s.w, h = (dom.y[1] - dom.y[0]) * s.h;
  const r = gd.getBoundingClientRect();
  return [r.left + s.l + dom.x[0] * s.w + (c[0] / c[3] + 1) / 2 * w,
          r.top + s.t + (1 - dom.y[1]) * s.h + (1 - c[1] / c[3]) / 2 * h];
}"""


@pytest.fixture(scope="module")
def shots(tmp_path_factory) -> Path:
    d = Path(os.environ.get("FMD_WEB_SCREENSHOTS") or tmp_path_factory.mktemp("screens"))
    d.mkdir(parents=True, exist_ok=True)
    return d


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    d = tmp_path_factory.mktemp("browserlib")
    info = build_library(d)
    info["queries"] = query_files(d / "queries")
    return info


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
        return {t["name"]: t["id"] for t in json.load(r)["takes"]}


def test_library_page_lists_every_take_and_filters(page, server, lib, shots):
    page.goto(server.url + "/library")
    ready(page)
    rows = page.locator("#takes tbody tr")
    assert rows.count() == lib["n_files"]
    failed = page.locator("#takes tbody tr.failed")
    assert failed.count() == 1 and "zero" in failed.inner_text()
    assert "1 failed" in page.locator("#counts").inner_text()
    # markup in a label and a name is shown as text, never run
    assert page.locator(".chip", has_text="onerror").first.inner_text().startswith(XSS_LABEL)
    assert page.locator("#takes tbody a", has_text=XSS_STEM).inner_text() == XSS_STEM
    assert page.evaluate("() => window.__xss") is None
    assert page.locator("#takes img").count() == 0
    page.screenshot(path=str(shots / "library.png"), full_page=True)
    page.fill("#filter", "glitch")
    assert rows.count() == 1 and GLITCH_NAME in rows.first.inner_text()
    page.fill("#filter", "")
    page.locator(".chip", has_text="kick").click()
    assert rows.count() == 3
    page.locator(".chip", has_text="all labels").click()
    page.locator("th[data-col=duration]").click()  # numbers sort largest first
    col = page.evaluate(
        "() => [...document.querySelectorAll('#takes thead th')].findIndex(th => th.dataset.col === 'duration') + 1"
    )
    first = page.locator(f"#takes tbody tr td:nth-child({col})").all_inner_texts()
    secs = [float(t.split()[0]) for t in first if t.strip()]
    assert secs == sorted(secs, reverse=True) and len(secs) == lib["n_files"] - 1


def test_a_click_on_a_map_point_opens_its_take(page, server, ids, shots):
    page.goto(server.url + "/map")
    ready(page)
    time.sleep(0.5)
    page.screenshot(path=str(shots / "map.png"), full_page=True)
    target = ids["03_01"]
    seen = None
    for _ in range(3):  # the camera settles after the first frames
        x, y = page.evaluate(PROJECT, target)
        page.evaluate(
            "() => { window.__hover = null; document.getElementById('map')"
            ".on('plotly_hover', (e) => { window.__hover = e.points[0].customdata; }); }"
        )
        page.mouse.move(x, y)
        time.sleep(0.4)
        seen = page.evaluate("() => window.__hover")
        if seen == target:
            break
    assert seen == target
    page.mouse.down()
    time.sleep(0.25)
    page.mouse.up()
    page.wait_for_url(f"**/take/{target}", timeout=15000)
    ready(page)
    assert page.locator("h1").inner_text().startswith("03_01")


def _canvas_png(page, selector: str) -> bytes:
    return page.locator(selector).screenshot()


def _frame(page, selector="#player") -> int:
    text = page.locator(f"{selector} .caption").inner_text()
    return int(text.split("frame", 1)[1].split("/")[0])


def test_a_take_plays_with_its_energy_and_neighbours_beside(page, server, ids, shots):
    page.goto(f"{server.url}/take/{ids[GLITCH_NAME]}")
    ready(page, "player")
    ready(page, "energy")
    ready(page, "neighbours")
    assert "frame " + str(GLITCH_FRAME) in page.locator("#spikes").inner_text()
    still = _canvas_png(page, "#player canvas")
    f0 = _frame(page)
    cursor0 = page.locator("#cursor").evaluate("(e) => e.getBoundingClientRect().left")
    page.click("#play")
    time.sleep(1.0)
    page.click("#play")  # pause
    moved = _canvas_png(page, "#player canvas")
    f1 = _frame(page)
    assert f1 > f0 + 10 and moved != still  # the skeleton moved
    assert page.locator("#cursor").evaluate("(e) => e.getBoundingClientRect().left") > cursor0
    assert page.locator("#scrub").input_value() != "0"
    # orbit (drag) and zoom (wheel) move the camera while paused
    box = page.locator("#player canvas").bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(cx, cy)
    page.mouse.down()
    page.mouse.move(cx + 120, cy + 30, steps=5)
    page.mouse.up()
    turned = _canvas_png(page, "#player canvas")
    page.mouse.wheel(0, 400)
    zoomed = _canvas_png(page, "#player canvas")
    assert turned != moved and zoomed != turned and _frame(page) == f1
    # a spike link seeks playback to its frame
    page.locator("#spikes a.spike").first.click()
    assert _frame(page) == GLITCH_FRAME
    page.locator("#scrub").fill("500")  # scrubbing to the middle shows the middle frame
    n = int(page.locator("#player .caption").inner_text().split("/")[1].split()[0])
    assert abs(_frame(page) - n / 2) <= 2
    # the neighbours, all beside the take and in sync
    k = int(page.get_attribute("body", "data-neighbours"))
    assert k == page.locator("#nbtable tbody tr").count() == 5
    page.click("#allbeside")
    page.wait_for_selector(f"body[data-beside='{k}']", state="attached", timeout=60000)
    assert page.locator("#beside canvas").count() == k
    before = [_canvas_png(page, f"#beside .player[data-id] >> nth={i}") for i in range(2)]
    page.click("#play")
    time.sleep(0.8)
    page.click("#play")
    after = [_canvas_png(page, f"#beside .player[data-id] >> nth={i}") for i in range(2)]
    assert all(a != b for a, b in zip(before, after, strict=True))
    page.locator("#scrub").fill("0")
    page.screenshot(path=str(shots / "take.png"), full_page=True)
    # another feature set and k
    page.select_option("#fs", "3-LOG-est-nqua-norm")
    page.fill("#k", "3")
    page.locator("#k").dispatch_event("change")
    page.wait_for_selector("body[data-neighbours='3']", state="attached", timeout=90000)


def test_an_older_slower_answer_does_not_replace_a_newer_one(page, server, ids):
    """Change the feature set, then k, while the first answer is held back: the page keeps the
    answer to the last request (k=3), also once the older one (k=5) arrives."""
    held = []

    def hold_first_est(route):
        if "feature_set=3-LOG-est" in route.request.url and not held:
            held.append(route)  # answered below, after the newer request
        else:
            route.continue_()

    page.route("**/neighbours*", hold_first_est)
    page.goto(f"{server.url}/take/{ids[GLITCH_NAME]}")
    ready(page, "neighbours")
    assert page.get_attribute("body", "data-neighbours") == "5"
    page.select_option("#fs", "3-LOG-est-nqua-norm")
    page.wait_for_function("() => true")  # let the change handler send its request
    assert held, "the first est request was not seen"
    page.fill("#k", "3")
    page.locator("#k").dispatch_event("change")
    page.wait_for_selector("body[data-neighbours='3']", state="attached", timeout=90000)
    with page.expect_response(lambda r: "feature_set=3-LOG-est" in r.url and "k=5" in r.url, timeout=90000):
        held[0].continue_()
    page.wait_for_timeout(500)  # time for the late answer to be (wrongly) drawn
    assert page.get_attribute("body", "data-neighbours") == "3"
    assert page.locator("#nbtable tbody tr").count() == 3


def test_a_window_of_a_take_loops(page, server, ids):
    page.goto(f"{server.url}/take/{ids['01_01']}?from=1&to=1.5")
    ready(page, "player")
    assert "loop 1.00-1.50 s" in page.locator(".transport").inner_text()
    page.click("#play")
    times = []
    for _ in range(8):
        time.sleep(0.15)
        times.append(float(page.locator("#time").inner_text().split("/")[0]))
    page.click("#play")
    assert all(1.0 - 1e-6 <= t <= 1.5 + 1e-6 for t in times) and len(set(times)) > 2


def test_a_failed_take_shows_its_error(page, server, ids):
    page.goto(f"{server.url}/take/{ids['broken_01']}")
    ready(page)
    assert "zero" in page.locator(".error").inner_text()


def test_dropping_a_file_on_search_gets_its_neighbours(page, server, lib, shots):
    q = lib["queries"]
    page.goto(server.url + "/search")
    ready(page)
    page.screenshot(path=str(shots / "search.png"), full_page=True)
    page.set_input_files("#file", str(q["bvh"]))
    page.wait_for_selector("body[data-hits='10']", state="attached", timeout=60000)
    rows = page.locator("#hits tbody tr")
    assert rows.count() == 10 and any("run" in rows.nth(i).inner_text() for i in range(3))
    assert page.locator("#qplayer canvas").count() == 1
    page.click("#play")
    time.sleep(0.3)
    page.locator("#hits .beside-btn").first.click()
    page.wait_for_selector("#beside canvas", timeout=90000)
    time.sleep(0.5)
    page.screenshot(path=str(shots / "search_results.png"), full_page=True)
    # a dropped bad file: the reader's message, naming the file and line, shown in the page
    data = q["bad"].read_text()
    handle = page.evaluate_handle(
        "(text) => { const dt = new DataTransfer(); dt.items.add(new File([text], 'broken take.bvh')); return dt; }",
        data,
    )
    page.dispatch_event("#drop", "drop", {"dataTransfer": handle})
    page.wait_for_selector("body[data-hits='error']", state="attached", timeout=90000)
    err = page.locator("#results .error").inner_text()
    assert err.startswith("broken take.bvh:6:") and "channel" in err
    page.screenshot(path=str(shots / "search_error.png"), full_page=True)
    # an AMC dropped with its ASF
    page.set_input_files("#file", [str(q["amc"]), str(q["asf"])])
    page.wait_for_selector("body[data-hits='10']", state="attached", timeout=60000)
    rows = page.locator("#hits tbody tr")
    labels = {"walk", "run", "jump", "kick", "punch", "wave"}
    assert rows.count() >= 1 and all(any(k in rows.nth(i).inner_text() for k in labels) for i in range(rows.count()))


def test_search_by_entry(page, server):
    page.goto(server.url + "/search?entry=02_02")
    page.wait_for_selector("body[data-hits='10']", state="attached", timeout=60000)
    assert page.locator("#hits tbody tr").count() == 10
    assert "02_02" not in page.locator("#hits tbody").inner_text().split()


def test_outliers_report_api_and_missing_pages(page, server, ids, shots):
    page.goto(server.url + "/outliers")
    ready(page)
    rows = page.locator("#otable tbody tr")
    assert rows.count() == 20  # every take with a profile
    # the CLI's columns: the glitch take carries a glitch score; takes are named by source file
    head = page.locator("#otable thead").inner_text()
    assert "glitch score" in head and "take (source file)" in head
    glitch = page.locator("#otable tbody tr", has_text=GLITCH_NAME)
    assert glitch.locator("a").inner_text() == f"bvh/{GLITCH_NAME}.bvh"
    page.screenshot(path=str(shots / "outliers.png"), full_page=True)
    first = rows.first.locator("a")
    name = Path(first.inner_text()).stem
    first.click()
    ready(page)
    assert page.locator("h1").inner_text().startswith(name)
    page.goto(server.url + "/report")
    page.wait_for_selector("body[data-status]", state="attached", timeout=90000)
    assert page.locator("#build").count() == 1
    page.screenshot(path=str(shots / "report.png"), full_page=True)
    page.goto(server.url + "/api")
    ready(page)
    assert page.locator(".card", has_text="/api/takes/{take_id}/poses").count() == 1
    page.screenshot(path=str(shots / "api.png"), full_page=True)
    page.goto(server.url + "/take/0123456789ab")
    assert "Not found" in page.locator("h1").inner_text()


@pytest.fixture(scope="module")
def mixed_server(tmp_path_factory):
    """A library of two humanoid rigs and a crab, built in code."""
    import rigs
    from fmdistance.library import index_library

    d = tmp_path_factory.mktemp("mixedweb")
    for conv in ("mixamo", "smpl"):
        for seed in (1, 2, 3):
            rigs.write_rig(d / "takes" / conv / f"take_{seed}.bvh", rigs.CONVENTIONS[conv], seed=seed)
    joints, pos = rigs.crab()
    for seed in (1, 2):
        rigs.write_rig(d / "takes" / "crab" / f"take_{seed}.bvh", joints, positions=pos, seed=seed)
    index_library([d / "takes"], d / "mixed.fmd", progress=False)
    s = Server(d / "mixed.fmd")
    yield s
    s.stop()


def test_outliers_and_map_pages_on_a_library_with_a_crab(page, mixed_server, shots):
    page.goto(mixed_server.url + "/outliers")
    ready(page)
    rows = page.locator("#otable tbody tr")
    assert rows.count() == 6  # the crab's 2 takes are left out, with a note saying so
    assert "Scored under 31-LOG-est-qua-norm" in page.locator("#ofs").inner_text()
    assert "2 take(s) of rig" in page.locator("#outliers .note").first.inner_text()
    files = rows.locator("td:nth-child(2) a").all_inner_texts()
    assert sorted(files) == sorted(f"{c}/take_{s}.bvh" for c in ("mixamo", "smpl") for s in (1, 2, 3))
    page.screenshot(path=str(shots / "outliers-mixed.png"), full_page=True)
    page.goto(mixed_server.url + "/map")
    ready(page)
    assert "2 take(s) of rig" in page.locator("#mapstatus .note").first.inner_text()
    marked = [t for t in page.locator("#outlist a").all_inner_texts() if t != "all scores"]
    # files, not names: the shortest end of the path no other entry shares
    assert marked and all(re.fullmatch(r"(mixamo|smpl)/take_\d\.bvh", t) for t in marked), marked
    page.screenshot(path=str(shots / "map-mixed.png"), full_page=True)
    # a crab's Take page: its neighbours under the default come from its own rig
    import json
    import urllib.request

    with urllib.request.urlopen(mixed_server.url + "/api/takes", timeout=60) as r:
        crab = next(t["id"] for t in json.load(r)["takes"] if t["path"].endswith("crab/take_1.bvh"))
    page.goto(mixed_server.url + f"/take/{crab}")
    page.wait_for_selector("body[data-neighbours]", state="attached", timeout=60000)
    assert page.locator("body").get_attribute("data-neighbours") == "1"
    assert "take_2" in page.locator("#neighbours").inner_text() and "not humanoid" in page.locator(
        "#neighbours").inner_text()
    page.screenshot(path=str(shots / "take-crab.png"), full_page=True)
