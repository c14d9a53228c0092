"""Issue 8, the report and search: labels and names are data, never markup ('$' is not math text, HTML
is not rendered), and an entry index out of range says so."""

from __future__ import annotations

import io

import numpy as np
import pytest
from fmdistance import analysis
from fmdistance.analysis import _figures
from fmdistance.datasets import synthetic
from fmdistance.errors import FMDistanceError
from fmdistance.evaluation import leave_one_out
from fmdistance.library import Library, index_library
from fmdistance.search import MotionSearch

HOSTILE = ["take_$5", "<script>alert(1)</script>", "$\\frac{", "a|b & <i>c</i>"]


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    """24 generated takes whose labels and names carry '$', HTML and '|'."""
    d = tmp_path_factory.mktemp("hostile_labels")
    takes = synthetic.write_demo_library(d / "takes", per_class=4, formats=("amc",))
    labels = {p.stem: f"{label} {HOSTILE[i % len(HOSTILE)]}" for i, (p, label) in enumerate(takes)}
    index_library([d / "takes"], d / "lib.fmd", labels=labels, fps=120)
    t = Library.open(d / "lib.fmd").table()
    t.meta["name"] = [f"{n}{HOSTILE[i % len(HOSTILE)]}" for i, n in enumerate(t.meta["name"])]
    return t


def test_report_with_dollar_and_html_in_labels(table, tmp_path) -> None:
    """A '$' in a label crashed report (matplotlib math text) and wrote nothing; report.md carried raw HTML."""
    page = analysis.build_report(table, tmp_path / "r", feature_sets=["61-LOG-cons-nqua-norm", "62-POS-norm"],
                                 n_outliers=4)  # fmt: skip
    md = (page.parent / "report.md").read_text(encoding="utf-8")
    html = page.read_text(encoding="utf-8")
    assert "<script>" not in md and "<i>" not in md and "&lt;script&gt;" in md
    assert "<script>alert" not in html and "&lt;script&gt;alert(1)&lt;/script&gt;" in html
    assert "take_$5" in md  # shown as it is
    assert sorted(p.name for p in page.parent.glob("*.png"))  # the figures were drawn


def test_every_figure_draws_labels_as_plain_text(table) -> None:
    from matplotlib.text import Text

    labels = list(table.meta["label"])
    confusion = leave_one_out(table, "61-LOG-cons-nqua-norm").confusion
    fig = _figures.plot_confusion(confusion, title="confusion of take_$5")
    buf = io.BytesIO()
    _figures.write_png(fig, buf)
    assert buf.getvalue().startswith(b"\x89PNG")
    texts = [t.get_text() for t in fig.findobj(Text)]
    assert any("$" in t for t in texts) and all(not t.get_parse_math() for t in fig.findobj(Text))
    assert set(labels) & {t.get_text() for t in fig.findobj(Text)}


def test_query_index_out_of_range_says_so(table) -> None:
    s = MotionSearch(feature_set="61-LOG-cons-nqua-norm").fit(table)
    n = len(table)
    for bad in (5000, n, -1):
        with pytest.raises(FMDistanceError, match=rf"query entry index {bad} is out of range: the library has {n}"):
            s.query(bad)
    with pytest.raises(FMDistanceError, match="exclude entry index 999 is out of range"):
        s.query(table.subset([0]), exclude=999)
    res = s.query(n - 1, k=3)
    assert len(res) == 3 and n - 1 not in set(res["index"]) and np.all(np.diff(res["distance"]) >= 0)
