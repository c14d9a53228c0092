"""Screenshots of ``fmdistance serve`` for the guide, taken in headless Chromium (Playwright) on a
generated library: ``python docs/_scripts/screenshots.py OUT_DIR`` writes ``library.png``, ``map.png``
and ``take.png``. Run by ``scripts/docs`` before Sphinx; the images go into the build, not into git.
Without Playwright, Chromium or the web extra it draws placeholders that say so (and prints why)."""

from __future__ import annotations

import json
import os
import queue
import shutil
import subprocess
import sys
import tempfile
import threading
import urllib.request
from pathlib import Path

PAGES = ("library", "map", "take")


def chromium() -> str | None:
    for c in (os.environ.get("FMD_CHROMIUM"), "/usr/bin/chromium", shutil.which("chromium"),
              shutil.which("chromium-browser")):  # fmt: skip
        if c and Path(c).is_file() and os.access(c, os.X_OK):
            return c
    return None


def placeholders(out: Path, why: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    print(f"screenshots: not taken ({why}); placeholders drawn instead")
    for name in PAGES:
        fig, ax = plt.subplots(figsize=(8, 2))
        ax.axis("off")
        ax.text(0.5, 0.5, f"screenshot of the {name} page not taken:\n{why}", ha="center", va="center")
        fig.savefig(out / f"{name}.png", dpi=80)
        plt.close(fig)


def start_server(library: Path) -> tuple[subprocess.Popen, str]:
    cmd = [sys.executable, "-m", "fmdistance", "serve", "--library", str(library), "--port", "0"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: queue.Queue[str] = queue.Queue()
    threading.Thread(target=lambda: [lines.put(x) for x in proc.stdout], daemon=True).start()
    while True:
        try:
            line = lines.get(timeout=60)
        except queue.Empty:
            proc.kill()
            raise RuntimeError("fmdistance serve did not start within 60 s") from None
        if " at http://" in line:
            return proc, line.split(" at ", 1)[1].split()[0].rsplit("/", 1)[0]


def take(out: Path) -> None:
    import fmdistance
    from fmdistance.datasets import synthetic
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory() as d:
        made = synthetic.write_demo_library(Path(d) / "takes", per_class=4, formats=("amc", "bvh"))
        library = Path(d) / "library.fmd"
        fmdistance.index_library([Path(d) / "takes"], library, labels={p.stem: k for p, k in made}, fps=120,
                                 progress=False)  # fmt: skip
        proc, url = start_server(library)
        try:
            with urllib.request.urlopen(url + "/api/takes") as r:
                takes = json.load(r)["takes"]
            entry = next(t["id"] for t in takes if t.get("label") == "kick")
            with sync_playwright() as pw:
                browser = pw.chromium.launch(executable_path=chromium(), args=["--no-sandbox", "--use-gl=swiftshader"])
                page = browser.new_page(viewport={"width": 1280, "height": 800})
                for name, path, ready in (("library", "/library", ("ready",)), ("map", "/map", ("ready",)),
                                          ("take", f"/take/{entry}", ("player", "energy", "neighbours"))):  # fmt: skip
                    page.goto(url + path)
                    for attr in ready:
                        page.wait_for_selector(f"body[data-{attr}]", state="attached", timeout=90000)
                    page.wait_for_timeout(800)  # let the 3-D views draw their first frames
                    page.screenshot(path=str(out / f"{name}.png"))
                browser.close()
        finally:
            proc.terminate()
            proc.wait(15)
    print(f"screenshots: {', '.join(PAGES)} taken in headless chromium into {out}")


def main() -> int:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "docs/_generated/screens")
    out.mkdir(parents=True, exist_ok=True)
    missing = [m for m in ("playwright", "fastapi", "uvicorn") if not _importable(m)]
    if missing:
        placeholders(out, f"{', '.join(missing)} not installed")
    elif chromium() is None:
        placeholders(out, "no chromium found (apt-get install chromium, or set FMD_CHROMIUM)")
    else:
        take(out)
    return 0


def _importable(name: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(name) is not None


if __name__ == "__main__":
    raise SystemExit(main())
