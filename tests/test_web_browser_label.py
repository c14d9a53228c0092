"""The Label page in a real headless Chromium: suggestions listed by confidence, a take played beside its support,
one suggestion accepted and one corrected, both saved into the labels CSV (with a backup), a skip saving nothing;
and two saves sent at once through the API both land."""

from __future__ import annotations

import csv
import json
import os
import threading
import urllib.request
from pathlib import Path

import pytest

pytest.importorskip("fastapi", reason="the web extra is not installed (pip install 'fmdistance[web]')")
pytest.importorskip("uvicorn", reason="the web extra is not installed (pip install 'fmdistance[web]')")
pytest.importorskip("playwright.sync_api", reason="the browser tests need playwright (pip install playwright)")  # noqa: E501

from _browser import needs_chromium  # noqa: E402
from fmdistance.datasets import synthetic  # noqa: E402
from fmdistance.library import index_library  # noqa: E402
from webtools import Server  # noqa: E402

pytestmark = needs_chromium  # browser and page: tests/_browser.py, through conftest.py


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    d = tmp_path_factory.mktemp("labelweb")
    made = synthetic.write_demo_library(d / "takes", per_class=4, formats=("bvh",), glitches=False)
    index_library([d / "takes"], d / "library.fmd", progress=False)
    unlabelled = {p.stem: kind for i, (p, kind) in enumerate(made) if i % 4 == 3}
    with open(d / "labels.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["trial", "label", "actor"])
        for i, (p, kind) in enumerate(made):
            w.writerow([p.stem, "" if p.stem in unlabelled else kind, f"a{i % 2}"])
    return {"library": d / "library.fmd", "csv": d / "labels.csv", "unlabelled": unlabelled}


@pytest.fixture(scope="module")
def server(lib):
    s = Server(lib["library"], "--labels", str(lib["csv"]))
    yield s
    s.stop()


def _labels(path) -> dict[str, str]:
    return {r["trial"]: r["label"] for r in csv.DictReader(open(path, encoding="utf-8"))}


def test_accept_and_correct_suggestions_in_the_browser(page, server, lib, tmp_path):
    page.goto(server.url + "/label?threshold=0.5")
    page.wait_for_selector("body[data-ready]", state="attached", timeout=120000)
    rows = page.locator("#ltable tbody tr")
    assert rows.count() == len(lib["unlabelled"])
    conf = [float(t.rstrip("%")) for t in page.locator("#ltable tbody tr td:nth-child(3)").all_inner_texts()]
    assert conf == sorted(conf, reverse=True)
    assert "Expected calibration error" in page.locator("#ece").inner_text()
    assert page.locator("#coverage tbody tr").count() >= 5
    page.wait_for_function("() => document.getElementById('reliability').naturalWidth > 0", timeout=60000)
    support = rows.nth(0).locator("td.support").inner_text()
    assert "http" not in support and support.count(",") == rows.nth(0).locator("td.support a").count() - 1
    assert "null" not in page.locator("#summary").inner_text()
    # play the first take beside its support
    rows.nth(0).locator("button.play").click()
    page.wait_for_selector("body[data-player]", state="attached", timeout=60000)
    assert int(page.evaluate("() => document.body.dataset.player")) >= 2
    first, second, third = (rows.nth(i).get_attribute("data-name") for i in range(3))
    best = rows.nth(0).locator("button.accept").inner_text().removeprefix("accept ")
    rows.nth(0).locator("button.accept").click()
    page.wait_for_selector("#ltable tbody tr[data-state=saved]", timeout=30000)
    rows.nth(1).locator("input.fix").fill("my-correction")
    rows.nth(1).locator("button.correct").click()
    page.wait_for_function("() => document.querySelectorAll('#ltable tbody tr[data-state=saved]').length == 2",
                           timeout=30000)  # fmt: skip
    rows.nth(2).locator("button.skip").click()
    assert rows.nth(2).get_attribute("data-state") == "skipped"
    shots = Path(os.environ.get("FMD_WEB_SCREENSHOTS") or tmp_path)
    shots.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(shots / "label.png"), full_page=True)
    assert not page.errors, page.errors  # (the page fixture checks it again when the test ends)
    saved = _labels(lib["csv"])
    assert saved[first] == best and saved[second] == "my-correction" and saved[third] == ""
    before = _labels(str(lib["csv"]) + ".bak")  # the file before the last save: the accepted label, not the correction
    assert before[first] == best and before[second] == ""
    # the other columns are kept
    assert {r["trial"]: r["actor"] for r in csv.DictReader(open(lib["csv"], encoding="utf-8"))}[first] in ("a0", "a1")


def test_two_saves_at_once_both_land(server, lib):
    with urllib.request.urlopen(server.url + "/api/takes", timeout=60) as r:
        ids = {t["name"]: t["id"] for t in json.load(r)["takes"]}
    names = sorted(lib["unlabelled"])[-2:]
    start = threading.Barrier(2)
    answers = []

    def post(name: str) -> None:
        body = json.dumps({"labels": {ids[name]: f"both-{name}"}}).encode()
        req = urllib.request.Request(server.url + "/api/label/save", data=body, method="POST",
                                     headers={"Content-Type": "application/json"})  # fmt: skip
        start.wait()
        with urllib.request.urlopen(req, timeout=60) as r:
            answers.append(json.load(r))

    threads = [threading.Thread(target=post, args=(n,)) for n in names]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(answers) == 2
    saved = _labels(lib["csv"])
    assert all(saved[n] == f"both-{n}" for n in names)
