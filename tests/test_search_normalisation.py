"""The normalisation of a search is fitted on the library only (issue 23): no query changes it."""

from __future__ import annotations

import json
from pathlib import Path

import fmdistance
import numpy as np
import pytest
from fmdistance.cli import main
from fmdistance.datasets import synthetic
from fmdistance.io.writers import write_bvh
from fmdistance.library import index_library
from fmdistance.search import MotionSearch, pairwise_sq_distances
from fmdistance.table import ProfileTable

KINDS = ["walk", "kick", "wave", "run"]
CROSS = "31-LOG-cons-qua-norm"


@pytest.fixture(scope="module")
def library(tmp_path_factory) -> tuple[ProfileTable, list, Path]:
    """Generated BVH takes (one rig) and two AMC queries of another rig."""
    d = tmp_path_factory.mktemp("norm")
    (d / "takes").mkdir()
    for i, k in enumerate(KINDS * 2):
        write_bvh(d / "takes" / f"{k}_{i:02d}.bvh", synthetic.make_motion(k, seed=30 + i))
    out = d / "lib.fmd"
    index_library([d / "takes"], out, label_pattern=r"(?P<label>[a-z]+)_\d+", progress=False)
    queries = [fmdistance.profile(synthetic.write_demo_take(d / f"q/{n:02d}_01.amc", k, seed=n))
               for n, k in ((7, "kick"), (8, "run"))]  # fmt: skip
    return fmdistance.library.Library.open(out).table(), queries, out


@pytest.mark.parametrize("metric", ["euclidean", "lda"])
def test_two_queries_of_another_rig_leave_the_library_distances_alone(library, metric) -> None:
    table, queries, _ = library
    assert queries[0].skeleton.signature not in set(table.meta["skeleton"])
    seen = []
    for q in queries:  # a new search per query: nothing is shared between them
        s = MotionSearch(feature_set=CROSS, metric=metric).fit(table)
        before = s.features_.copy()
        res = s.query(q, k=3)
        assert "normalised on the library" in res.attrs["note"] and len(res) == 3
        np.testing.assert_array_equal(s.features_, before)  # the library's own search is untouched
        across = s.across_rigs(ProfileTable.from_profiles([q]))
        assert across is s.across_rigs(ProfileTable.from_profiles([q]))  # made once per rig
        seen.append(pairwise_sq_distances(across.features_, across.features_))
        # the statistics are the library's: its normalised features have mean 0 (the query's are not in them)
        if metric == "euclidean":
            np.testing.assert_allclose(across.features_.mean(axis=0), 0.0, atol=1e-9)
            q_features = across.transform(ProfileTable.from_profiles([q]))
            nearest_sq = pairwise_sq_distances(q_features, across.features_).min()
            np.testing.assert_allclose(res["distance"].iloc[0] ** 2, nearest_sq, rtol=1e-9)
    np.testing.assert_allclose(seen[0], seen[1], rtol=1e-12, atol=1e-12)


def test_the_command_line_search_does_not_refit_with_the_query(library, capsys) -> None:
    table, queries, out = library
    path = queries[1].path
    assert main(["search", str(path), "-l", str(out), "-f", CROSS, "-k", "4", "-O", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    expected = MotionSearch(feature_set=CROSS).fit(table).query(queries[1], k=4)
    assert [r["name"] for r in rows] == expected["name"].tolist()
    np.testing.assert_allclose([r["distance"] for r in rows], expected["distance"], rtol=1e-6)


def test_an_entry_as_the_query_is_left_out_of_its_own_results(library) -> None:
    table, _, _ = library
    s = MotionSearch(feature_set="61-LOG-cons-nqua-norm").fit(table)
    d = pairwise_sq_distances(s.features_, s.features_)
    for i in (0, 3, len(table) - 1):
        res = s.query(i, k=3)
        order = [j for j in np.lexsort((np.arange(len(d)), d[i])) if j != i][:3]
        assert res["index"].tolist() == order and i not in res["index"].tolist()
        np.testing.assert_allclose(res["distance"], np.sqrt(d[i, order]), rtol=1e-9)


def test_a_name_two_entries_share_is_refused(tmp_path: Path) -> None:
    from fmdistance.search import resolve_query

    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        write_bvh(tmp_path / sub / "walk_01.bvh", synthetic.make_motion("walk", seed=1))
    out = tmp_path / "lib.fmd"
    index_library([tmp_path], out, progress=False)
    table = fmdistance.library.Library.open(out).table()
    with pytest.raises(fmdistance.errors.FMDistanceError, match="names 2 library entries"):
        resolve_query(table, "walk_01")
    assert resolve_query(table, "a/walk_01.bvh") in (0, 1)
