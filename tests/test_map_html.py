"""Where the interactive 3-D map gets plotly.js (issue 27): one shared ``plotly.min.js`` beside the pages
by default (offline, and the page itself small), inline or from the CDN on request."""

from __future__ import annotations

import io
import re

import pandas as pd
import pytest
from fmdistance import analysis
from fmdistance.analysis import PLOTLY_JS, map_html, plotly_js_text, save_map_html
from fmdistance.cli import EXIT_OK, EXIT_USAGE, main
from fmdistance.errors import FMDistanceError
from fmdistance.library import index_library

pytest.importorskip("plotly", reason="the plot extra is not installed")


def _map(n: int = 6) -> pd.DataFrame:
    return pd.DataFrame({"name": [f"t{i}" for i in range(n)], "label": ["a", "b"] * (n // 2),
                         "PC1": range(n), "PC2": range(n), "PC3": range(n), "outlier": [False] * n})  # fmt: skip


def test_the_default_page_loads_one_shared_copy_beside_it(tmp_path):
    js = plotly_js_text()
    one = save_map_html(_map(), tmp_path / "map3d.html")
    two = save_map_html(_map(8), tmp_path / "other.html")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["map3d.html", "other.html", PLOTLY_JS]
    assert (tmp_path / PLOTLY_JS).read_text(encoding="utf-8") == js
    for page in (one, two):
        text = page.read_text(encoding="utf-8")
        assert f'<script charset="utf-8" src="{PLOTLY_JS}"></script>' in text
        assert js[:2000] not in text and page.stat().st_size < 100_000  # the library is not inlined
        assert not re.search(r'<script[^>]+src="https?://', text)  # works offline


def test_inline_and_cdn_on_request(tmp_path):
    inline = map_html(_map(), plotly_js="inline")
    assert plotly_js_text() in inline and len(inline) > 1_000_000
    cdn = save_map_html(_map(), tmp_path / "m.html", plotly_js="cdn").read_text(encoding="utf-8")
    assert re.search(r'<script[^>]+src="https://cdn\.plot\.ly/', cdn) and not (tmp_path / PLOTLY_JS).exists()
    with pytest.raises(FMDistanceError, match="plotly_js must be one of dir, inline, cdn"):
        map_html(_map(), plotly_js="web")


def test_report_writes_a_small_map3d_and_one_plotly_js(tmp_path):
    from fmdistance.datasets import synthetic

    made = synthetic.write_demo_library(tmp_path / "takes", per_class=2, formats=("bvh",))
    lib = tmp_path / "lib.fmd"
    index_library([tmp_path / "takes"], lib, labels={p.stem: k for p, k in made}, progress=False)
    out = io.StringIO()
    argv = ["report", "-l", str(lib), "-o", str(tmp_path / "r"), "--no-progress"]
    assert main(argv, out=out) == EXIT_OK
    folder = tmp_path / "r"
    assert (folder / "map3d.html").stat().st_size < 300_000 and (folder / PLOTLY_JS).is_file()
    assert set(p.name for p in folder.iterdir()) == set(analysis.REPORT_FILES) and "plotly.min.js" in out.getvalue()
    assert main([*argv[:3], "-o", str(tmp_path / "r2"), "--plotly-js", "cdn", "--no-progress"], out=io.StringIO()) == 0
    assert not (tmp_path / "r2" / PLOTLY_JS).exists() and "cdn.plot.ly" in (tmp_path / "r2" / "map3d.html").read_text()
    with pytest.raises(SystemExit) as e:
        main([*argv, "--plotly-js", "web"], out=io.StringIO())
    assert e.value.code == EXIT_USAGE
