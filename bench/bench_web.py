"""Speed of ``fmdistance serve`` against a running server: the library page of 3,000 takes, the start of
playback of a 1-minute 120 fps take, and a search by file.

    python bench/bench_web.py [--entries 3000] [--repeat 5] [--chromium /usr/bin/chromium]

A library of generated takes (AMC) is indexed, then grown to ``--entries`` entries that point at
those files (symbolic links, so every entry plays), with one 1-minute take among them. The server
runs in its own process on 127.0.0.1; HTTP times are medians over ``--repeat`` requests (the first,
cold one, is shown apart where a cache fills). With Playwright and a chromium, page times are
measured in a real browser too: from navigation to the table drawn, and to the first frame played.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path


def build(folder: Path, n_entries: int) -> tuple[Path, Path, str]:
    """The library file, a query file, and the name of the 1-minute take."""
    import fmdistance
    from fmdistance.datasets import synthetic
    from fmdistance.io.cmu import asf_text
    from fmdistance.io.writers import write_amc
    from fmdistance.library import Library, index_library

    takes = folder / "takes"
    synthetic.write_demo_library(takes, per_class=5, formats=("amc",))
    long = synthetic.make_motion("walk", seed=7, seconds=60.0)
    (takes / "amc" / "50.asf").write_text(asf_text(name="fmdistance-synthetic"))
    write_amc(takes / "amc" / "50_01.amc", long)
    index_library([takes], folder / "base.fmd", fps=120, progress=False)
    base = Library.open(folder / "base.fmd")
    records = base.records()
    skeletons = {r["skeleton_key"]: base.skeleton_of(i) for i, r in enumerate(records)}
    links = folder / "links"
    links.mkdir()
    rows = []
    for i in range(n_entries):
        r = dict(records[i % len(records)]) if i else dict(next(x for x in records if x["name"] == "50_01"))
        sub = links / f"{i // 100:03d}"
        sub.mkdir(exist_ok=True)
        src = Path(r["path"])
        stem = f"{i // 100:03d}_{i % 100:02d}" if i else "50_01"
        os.symlink(src, sub / f"{stem}.amc")
        r.update(path=str(sub / f"{stem}.amc"), name=stem)
        # the label CSV's other columns, as `index --labels` stores them (style, actor, session, tempo)
        r["metadata"] = json.dumps({"style": ("calm", "brisk", "jerky", "heavy", "light")[i % 5],
                                    "actor": f"actor{i % 7 + 1}", "session": f"{i % 12 + 1:02d}",
                                    "tempo": str(60 + (i * 37) % 120)})  # fmt: skip
        rows.append(r)
    lib = Library(rows, skeletons, path=folder / "library.fmd", settings=base.settings)
    lib.save()
    query = synthetic.write_demo_take(folder / "query" / "query_run.bvh", "run", seed=4242)
    assert len(fmdistance.open_library(folder / "library.fmd")) == n_entries
    return folder / "library.fmd", query, "50_01"


class Server:
    def __init__(self, library: Path) -> None:
        cmd = [sys.executable, "-m", "fmdistance", "serve", "--library", str(library), "--port", "0"]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.url = None
        for line in self.proc.stdout:
            if " at http://" in line:
                self.url = line.split(" at ", 1)[1].split()[0].rsplit("/", 1)[0]
                break
        if self.url is None:
            raise SystemExit("the server did not start")
        threading.Thread(target=lambda: [None for _ in self.proc.stdout], daemon=True).start()

    def stop(self) -> None:
        self.proc.terminate()
        self.proc.wait(15)


def timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def ms(xs: list[float]) -> str:
    return f"{1e3 * statistics.median(xs):7.1f} ms"


def bench_http(url: str, query: Path, long_id: str, repeat: int) -> None:
    import httpx

    with httpx.Client(base_url=url, timeout=120) as c:
        r = c.get("/api/takes")
        n = r.json()["count"]
        size = len(r.content)
        t = [timed(lambda: c.get("/api/takes").raise_for_status()) for _ in range(repeat)]
        gz = "on" if "gzip" in r.headers.get("content-encoding", "") else "off"
        print(f"  GET /api/takes ({n} takes, {size / 1e6:.2f} MB JSON, gzip {gz}): {ms(t)}")
        cold = timed(lambda: c.get(f"/api/takes/{long_id}/poses").raise_for_status())
        p = c.get(f"/api/takes/{long_id}/poses").json()
        warm = [timed(lambda: c.get(f"/api/takes/{long_id}/poses").raise_for_status()) for _ in range(repeat)]
        print(f"  GET poses of a {p['n_frames'] / p['fps']:.0f} s take at {p['fps']:g} fps ({p['n_frames']} frames x "
              f"{p['n_points']} points): first {1e3 * cold:7.1f} ms (read + forward kinematics), then {ms(warm)}")
        cold_e = timed(lambda: c.get(f"/api/takes/{long_id}/energy").raise_for_status())
        print(f"  GET energy of that take: first {1e3 * cold_e:7.1f} ms")
        files = {"file": (query.name, query.read_bytes())}
        c.post("/api/search", files=files).raise_for_status()  # fits the search once
        t = [timed(lambda: c.post("/api/search", files=files).raise_for_status()) for _ in range(repeat)]
        print(f"  POST /api/search with a {query.stat().st_size / 1e6:.1f} MB BVH (k = 10): {ms(t)}")


def bench_browser(url: str, long_id: str, chromium: str, repeat: int) -> None:
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        print("  (playwright is not installed: no browser figures)")
        return
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        page = b.new_page(viewport={"width": 1400, "height": 900})
        page.goto(url + "/library")  # warm the browser cache (CSS, JS)
        page.wait_for_selector("body[data-ready]", state="attached", timeout=120000)
        t = []
        for _ in range(repeat):
            s = time.perf_counter()
            page.goto(url + "/library")
            page.wait_for_selector("body[data-ready]", state="attached", timeout=120000)
            t.append(time.perf_counter() - s)
        rows = page.locator("#takes tbody tr").count()
        print(f"  Library page, navigation to table drawn ({rows} rows on the first page): {ms(t)}")
        heights = page.evaluate("() => [...document.querySelectorAll('#takes tbody tr')].map(r => r.offsetHeight)")
        tall = page.evaluate("() => document.documentElement.scrollHeight")
        print(f"  its rows: {statistics.median(heights):.0f} px high (median; tallest {max(heights)} px), "
              f"the page {tall} px; columns: {page.locator('#takes thead th').count()}")
        # a sort (a click on a header) and a filter (typing) redraw the table: time of the handler, in the page
        click = ("() => { const t = performance.now(); document.querySelector(\"th[data-col='duration']\").click(); "
                 "return performance.now() - t; }")  # fmt: skip
        sort = [page.evaluate(click) / 1e3 for _ in range(repeat)]
        filt = []
        for k in range(repeat):
            filt.append(page.evaluate(
                "(q) => { const f = document.getElementById('filter'); const t = performance.now(); f.value = q; "
                "f.dispatchEvent(new Event('input')); return performance.now() - t; }", "0" if k % 2 else "1") / 1e3)
        print(f"  sort by a column: {ms(sort)}; filter by text: {ms(filt)} (table redrawn, in the page)")
        page.goto(url + f"/take/{long_id}")
        page.wait_for_selector("body[data-player]", state="attached", timeout=120000)
        t, first, req = [], [], []
        for _ in range(repeat):
            s = time.perf_counter()
            page.goto(url + f"/take/{long_id}")
            page.wait_for_selector("body[data-player]", state="attached", timeout=120000)
            t.append(time.perf_counter() - s)
            got = page.evaluate(
                "() => { const m = performance.getEntriesByName('fmd-first-frame')[0];"
                " const n = performance.getEntriesByType('resource').find(e => e.name.endsWith('/poses'));"
                " return [m ? m.startTime / 1000 : null, n ? (n.responseEnd - n.startTime) / 1000 : null]; }"
            )
            first.append(got[0])
            req.append(got[1])
        print(f"  Take page of the 1-minute take, navigation to first frame drawn (browser clock): "
              f"{ms([f for f in first if f is not None])}; its poses request {ms([r for r in req if r is not None])}; "
              f"as Playwright sees it {ms(t)}")
        b.close()


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--entries", type=int, default=3000)
    ap.add_argument("--repeat", type=int, default=5)
    chromium = os.environ.get("FMD_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
    ap.add_argument("--chromium", default=chromium)
    args = ap.parse_args(argv)
    folder = Path(tempfile.mkdtemp(prefix="fmdistance-bench-web-"))
    try:
        t = time.perf_counter()
        lib, query, long_name = build(folder, args.entries)
        print(f"Library of {args.entries} entries built in {time.perf_counter() - t:.1f} s ({lib})")
        s = Server(lib)
        try:
            import httpx

            takes = httpx.get(s.url + "/api/takes", params={"q": long_name}, timeout=120).json()["takes"]
            long_id = next(x["id"] for x in takes if x["name"] == long_name)
            print(f"fmdistance serve at {s.url}")
            bench_http(s.url, query, long_id, args.repeat)
            if Path(args.chromium).is_file():
                bench_browser(s.url, long_id, args.chromium, args.repeat)
            else:
                print(f"  (no chromium at {args.chromium}: no browser figures)")
        finally:
            s.stop()
    finally:
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
