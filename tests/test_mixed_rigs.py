"""A library of several rigs (humanoid and not), built in code: every command and the web app work with
default options, the default feature set is one every humanoid rig supports (named in the output),
non-humanoid takes are left out of cross-rig comparisons with a note saying how many, ``--skeleton`` picks
one rig on every command, errors name command-line options, and outliers are named by source file."""

from __future__ import annotations

import io
import json
import re

import fmdistance
import numpy as np
import pytest
import rigs
from fmdistance import features as F
from fmdistance.cli import EXIT_OK, main
from fmdistance.table import ProfileTable

pytest.importorskip("sklearn", reason="the feature transformer needs scikit-learn")

HUMANOID = ("mixamo", "smpl", "unreal")
MIXED_DEFAULT = "31-LOG-est-qua-norm"


def run(argv, capsys=None):
    out = io.StringIO()
    try:
        rc = main(argv, out=out)
    except SystemExit as e:
        rc = e.code
    err = capsys.readouterr().err if capsys is not None else ""
    return rc, out.getvalue(), err


def still_twist(role: str, axis: str, t: np.ndarray, seed: int = 0) -> np.ndarray:
    """The default motion of a role, still for twist bones: the same motion on every rig."""
    if "#" in role:
        return np.zeros_like(t)
    rng = np.random.default_rng([seed, sum(map(ord, role)) * 7 + ord(axis)])
    amp, f, ph = rng.uniform(5, 30), rng.uniform(0.3, 2.0), rng.uniform(0, 2 * np.pi)
    return amp * np.sin(2 * np.pi * f * t + ph)


@pytest.fixture(scope="module")
def zoo(tmp_path_factory):
    """Three humanoid rigs (the same three motions each, labelled 1-3, and one unlabelled take), a crab
    (two labelled takes and an unlabelled one) and a dog, indexed with default options."""
    d = tmp_path_factory.mktemp("mixed")
    takes = d / "takes"
    for conv in HUMANOID:
        for seed in (1, 2, 3):
            rigs.write_rig(takes / conv / f"take_{seed}.bvh", rigs.CONVENTIONS[conv],
                           motion_of=lambda r, a, t, s=seed: still_twist(r, a, t, s))  # fmt: skip
    rigs.write_rig(takes / "mixamo" / "take_x.bvh", rigs.MIXAMO, seed=9)
    joints, pos = rigs.crab()
    for seed in (1, 2):
        rigs.write_rig(takes / "crab" / f"take_{seed}.bvh", joints, positions=pos, seed=seed)
    rigs.write_rig(takes / "crab" / "take_x.bvh", joints, positions=pos, seed=7)
    joints, pos = rigs.quadruped()
    for seed in (1, 2):
        rigs.write_rig(takes / "dog" / f"take_{seed}.bvh", joints, positions=pos, seed=seed)
    lib = d / "zoo.fmd"
    rc, text, _ = run(["index", str(takes), "-o", str(lib), "--label-pattern", r"_(?P<label>\d)\.bvh$"])
    assert rc == EXIT_OK, text
    sigs = {p.parent.name: fmdistance.read(p).skeleton.signature for p in sorted(takes.glob("*/take_1.bvh"))}
    return {"dir": d, "takes": takes, "library": lib, "index_text": text, "sigs": sigs}


def test_index_counts_the_rigs_as_info_does(zoo):
    text = zoo["index_text"]
    m = re.search(r"note: the library holds (\d+) takes of (\d+) rigs", text)
    assert m and int(m[1]) == 15 and int(m[2]) == len(set(zoo["sigs"].values())) == 5
    for conv, sig in zoo["sigs"].items():
        rc, info, _ = run(["info", str(zoo["takes"] / conv / "take_1.bvh")])
        assert rc == EXIT_OK and f"skeleton signature {sig}" in info
        n = 4 if conv == "mixamo" else 3 if conv in ("smpl", "unreal", "crab") else 2
        assert f"{sig} {n} takes" in text
    # the not-humanoid notes name a take by its source file (names repeat across sources)
    assert str(zoo["takes"] / "crab" / "take_1.bvh") in text


# ---------------------------------------------------------------------------------------------------------------
# every command with default options


def test_evaluate_defaults_to_a_cross_rig_set_and_says_so(zoo, capsys):
    rc, text, err = run(["evaluate", "-l", str(zoo["library"])], capsys)
    assert rc == EXIT_OK, err
    assert f"compared under {MIXED_DEFAULT}" in text and "--skeleton" in text
    assert f"{MIXED_DEFAULT}: leave-one-out 1-NN error 0.00% (0 of 9 misclassified)" in text
    # the labelled crabs and dogs: 2 each (evaluate compares labelled takes)
    assert re.search(r"leaves out 2 take\(s\) of rig \w+, .*; 2 take\(s\) of rig \w+", text)
    rc, text, _ = run(["evaluate", "-l", str(zoo["library"]), "-O", "json"])
    data = json.loads(text)
    assert data["feature_set"] == MIXED_DEFAULT and data["n"] == 9 and data["unlabelled_left_out"] == 1


def test_the_unlabelled_count_is_the_same_in_evaluate_and_report(zoo, tmp_path):
    # one unlabelled humanoid take and one unlabelled crab: the crab is not compared at all
    _, ev, _ = run(["evaluate", "-l", str(zoo["library"])])
    _, rep, _ = run(["report", "-l", str(zoo["library"]), "-o", str(tmp_path / "r"), "--no-progress"])
    notes = [re.search(r"note: (\d+) of (\d+) entries are \(unlabelled\)", t) for t in (ev, rep)]
    assert all(notes) and notes[0].groups() == notes[1].groups() == ("1", "10")


def test_outliers_default_names_the_set_and_each_take_by_its_file(zoo):
    rc, text, _ = run(["outliers", "-l", str(zoo["library"]), "-k", "2"])
    assert rc == EXIT_OK and f"most unusual of 10 takes ({MIXED_DEFAULT}, k = 2" in text
    assert "crab" not in text.split("most unusual")[1] and "3 take(s) of rig" in text
    rc, text, _ = run(["outliers", "-l", str(zoo["library"]), "-k", "2", "-O", "json"])
    rows = json.loads(text)
    assert len({r["path"] for r in rows}) == len(rows) == 10 and "glitch_score" in rows[0]


def test_report_names_outliers_by_source_file(zoo, tmp_path):
    rc, text, _ = run(["report", "-l", str(zoo["library"]), "-o", str(tmp_path / "rep"), "--no-progress", "-n", "10"])
    assert rc == EXIT_OK and f"compared under {MIXED_DEFAULT}" in text
    md = (tmp_path / "rep" / "report.md").read_text()
    section = md.split("Outliers (")[1]
    for conv in HUMANOID:
        assert f"{conv}/take_1.bvh" in section  # three takes named take_1, told apart by their folder
    assert "| take_1 |" not in section


def test_sweep_search_and_fit_metric_run_with_defaults(zoo, tmp_path, capsys):
    lib = str(zoo["library"])
    rc, text, err = run(["sweep", "-l", lib, "--feature-sets", MIXED_DEFAULT, "61-LOG-cons-nqua-norm"], capsys)
    assert rc == EXIT_OK, err
    assert "per-channel sets (59, 61, 62) compare one rig" in text and "--skeleton SIG" in text
    rc, text, err = run(["search", str(zoo["takes"] / "mixamo" / "take_2.bvh"), "-l", lib, "-k", "2"], capsys)
    assert rc == EXIT_OK, err
    assert f"under {MIXED_DEFAULT}" in text
    hits = text.split("nearest of")[1].splitlines()[2:4]
    assert all("take_2.bvh" in h for h in hits) and not any("mixamo" in h for h in hits)  # the other two rigs
    # a query that is not humanoid is compared with its own rig
    rc, text, err = run(["search", "crab/take_1.bvh", "-l", lib, "-k", "2"], capsys)
    assert rc == EXIT_OK, err
    assert "not humanoid" in text and "crab/take_2.bvh" in text and "mixamo" not in text.split("nearest of")[1]
    rc, text, err = run(["fit-metric", "-l", lib, "-o", str(tmp_path / "m.fmm")], capsys)
    assert rc == EXIT_OK, err
    assert "fitted on 9 labelled of 10 entries" in text and "3 take(s) of rig" in text
    # one rig: its 3 takes of 3 classes are too few for the metric, said in words
    smpl = zoo["sigs"]["smpl"]
    rc, _, err = run(["fit-metric", "-l", lib, "-o", str(tmp_path / "m.fmm"), "--skeleton", smpl], capsys)
    assert rc == 1 and "(3) than classes (3)" in err


def test_errors_name_command_line_options(zoo, capsys):
    rc, _, err = run(["evaluate", "-l", str(zoo["library"]), "-f", "61-LOG-cons-nqua-norm"], capsys)
    assert rc == 1 and "--skeleton" in err and "-f" in err and "Traceback" not in err
    for python in ("subset", "select_entries", "ProfileTable", "feature_set="):
        assert python not in err
    for sig in set(zoo["sigs"].values()):
        assert f"--skeleton {sig}" in err
    rc, _, err = run(["outliers", "-l", str(zoo["library"]), "--skeleton", "nomatch"], capsys)
    assert rc == 1 and "no skeleton group matches" in err and "Traceback" not in err


@pytest.mark.parametrize(
    "argv",
    [
        ["evaluate"],
        ["outliers", "-k", "1"],
        ["sweep", "--feature-sets", "61-LOG-cons-nqua-norm"],
        ["search", "crab/take_2.bvh", "-k", "1"],
        ["report", "-o", "{tmp}/rep", "--no-progress"],
    ],
)
def test_skeleton_picks_one_rig_on_every_command(zoo, argv, tmp_path, capsys):
    sig = zoo["sigs"]["crab"]
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    rc, text, err = run([argv[0], "-l", str(zoo["library"]), *argv[1:], "--skeleton", sig[:6]], capsys)
    assert rc == EXIT_OK, err
    assert "compared under" not in text  # one rig: the paper's per-channel default, no note
    assert "mixamo" not in text and "dog" not in text


def test_evaluate_lists_a_summary_and_the_worst_misclassified(zoo, capsys):
    # the crab's two labelled takes are each other's neighbour and misclassified
    base = ["evaluate", "-l", str(zoo["library"]), "--skeleton", zoo["sigs"]["crab"]]
    rc, text, _ = run([*base, "--show", "1"], capsys)
    assert rc == EXIT_OK and "Misclassified: 2 of 2 (1 as 2 1, 2 as 1 1)" in text
    listed = text.split("--all lists all 2; -O json for tools):")[1].strip().splitlines()
    assert len(listed) == 2 and listed[0].split()[0] == "name"  # a header and one take
    rc, text, _ = run([*base, "--show", "1", "--all"], capsys)
    assert "--all lists" not in text and len(text.split("Misclassified:")[1].strip().splitlines()) == 4
    rc, text, _ = run([*base, "--json"], capsys)
    data = json.loads(text)
    assert len(data["misclassified"]) == 2 and data["misclassified_pairs"][0]["count"] == 1


def test_no_glitch_help_says_what_the_default_does(capsys):
    with pytest.raises(SystemExit):
        main(["outliers", "--help"])
    text = capsys.readouterr().out
    assert "(default: True)" not in text and "by default it is on" in " ".join(text.split())


def test_bare_datasets_lists_what_it_can_fetch(capsys):
    rc, text, err = run(["datasets"], capsys)
    assert rc == EXIT_OK, err
    assert "cmu" in text and "226" in text and "fmdistance datasets cmu --list" in text


# ---------------------------------------------------------------------------------------------------------------
# the API: the default, plus sets and LDA across humanoid rigs


@pytest.fixture(scope="module")
def table(zoo):
    return fmdistance.open_library(zoo["library"]).table()


def test_the_default_feature_set_rule(table):
    assert F.default_feature_set(table) == MIXED_DEFAULT
    one = table.subset(np.flatnonzero(table.meta["skeleton"] == table.meta["skeleton"].iloc[0]))
    assert F.default_feature_set(one) == F.DEFAULT_FEATURE_SET and F.default_note(one) is None
    assert "5 rigs" in F.default_note(table)


@pytest.mark.parametrize("feature_set", ["plus-LOG-cons-nqua-norm", "plus-LOG-est-qua-unnorm"])
def test_plus_sets_compare_humanoid_rigs_through_the_body_map(table, feature_set):
    from fmdistance.search import MotionSearch

    s = MotionSearch(feature_set=feature_set).fit(table)
    paths = s.table_.meta["path"].astype(str).to_numpy()
    assert len(s.table_) == 10 and not any("crab" in p or "dog" in p for p in paths)
    assert any("not humanoid" in n and "3 take(s)" in n for n in s.notes_)
    cols = s.transformer_.columns_
    assert "E/lfemur" in cols and "RPOS/lfemur.R00" in cols and not any(str(c).startswith("E/mixamo") for c in cols)
    # each smpl take's nearest take is the same motion on another rig
    for i in np.flatnonzero(["/smpl/take_" in p and "take_x" not in p for p in paths]):
        hit = s.query(int(s.kept_[i]), k=1)["path"].iloc[0]
        assert hit.rsplit("/", 1)[1] == paths[i].rsplit("/", 1)[1] and "/smpl/" not in hit
    # a crab-only library keeps comparing the crab channel by channel
    crabs = table.subset(np.flatnonzero(table.meta["path"].str.contains("/crab/")))
    assert F.FMDistance(feature_set=feature_set).fit(crabs).transform(crabs).shape[0] == 3


def test_lda_metric_on_mixed_humanoid_rigs(table):
    from fmdistance.search import MotionSearch

    fm = F.FMDistance(feature_set="plus-LOG-cons-nqua-norm", metric="lda")
    sub = F.select_entries(table, "plus-LOG-cons-nqua-norm")[0].labelled()
    z = fm.fit(sub).transform(sub)
    assert z.shape == (9, 2) and np.isfinite(z).all()
    s = MotionSearch(feature_set="plus-LOG-cons-nqua-norm", metric="lda").fit(table)
    assert len(s.table_) == 10 and "not humanoid" in " ".join(s.notes_)


def test_a_plus_set_fitted_on_one_rig_refuses_another_by_name(table):
    one = table.subset(np.flatnonzero(table.meta["path"].str.contains("/mixamo/")))
    other = table.subset(np.flatnonzero(table.meta["path"].str.contains("/smpl/")))
    fm = F.FMDistance(feature_set="plus-LOG-cons-nqua-norm").fit(one)
    with pytest.raises(F.FeatureSetError, match="one rig"):
        fm.transform(other)


def test_outlier_scores_and_map_name_the_entries_they_score(table):
    from fmdistance.analysis import map_data, outlier_scores

    s = outlier_scores(table, MIXED_DEFAULT, k=2)
    assert len(s) == 10 and (table.meta["path"].to_numpy()[s["entry"]] == s["path"].to_numpy()).all()
    m = map_data(table, outliers=[int(s.sort_values("rank")["entry"].iloc[0])])
    assert len(m) == 10 and int(m["outlier"].sum()) == 1 and m.attrs["notes"]
    assert (table.meta["path"].to_numpy()[m["entry"]] == m["path"].to_numpy()).all()


def test_from_profiles_tables_work_too(zoo):
    ps = [fmdistance.profile(p) for p in sorted(zoo["takes"].glob("*/take_1.bvh"))]
    t = ProfileTable.from_profiles(ps, labels=["a"] * len(ps))
    X, cols = F.compute_features(F.select_entries(t, "plus-LOG-cons-qua-norm")[0], "plus-LOG-cons-qua-norm")
    assert X.shape[0] == 3 and cols[0].startswith("E/")


# ---------------------------------------------------------------------------------------------------------------
# the web app


@pytest.fixture(scope="module")
def web(zoo):
    pytest.importorskip("fastapi", reason="the web extra is not installed (pip install 'fmdistance[web]')")
    pytest.importorskip("uvicorn", reason="the web extra is not installed (pip install 'fmdistance[web]')")
    httpx = pytest.importorskip("httpx", reason="the web tests talk HTTP with httpx (pip install httpx)")
    from webtools import Server

    s = Server(zoo["library"])
    try:
        with httpx.Client(base_url=s.url, timeout=60) as c:
            yield c
    finally:
        s.stop()


def test_web_map_and_outliers_answer_with_non_humanoid_takes(web):
    m = web.get("/api/map")
    assert m.status_code == 200, m.text
    m = m.json()
    takes = {t["id"]: t for t in web.get("/api/takes").json()["takes"]}
    assert len(takes) == 15 and len(m["points"]) == 10
    assert all(takes[p["id"]]["name"] == p["name"] and "/crab/" not in takes[p["id"]]["path"] for p in m["points"])
    assert m["outlier_feature_set"] == MIXED_DEFAULT and any("not humanoid" in n for n in m["notes"])
    r = web.get("/api/outliers", params={"n": 100, "k": 2})
    assert r.status_code == 200, r.text
    rows = r.json()
    assert len(rows) == 10 and r.headers["x-fmdistance-feature-set"] == MIXED_DEFAULT
    assert any("3 take(s)" in n for n in json.loads(r.headers["x-fmdistance-notes"]))
    assert all(row["path"].endswith(takes[row["id"]]["path"]) for row in rows)
    assert all("glitch_score" in row and "glitch_frames" in row for row in rows)


def test_web_outliers_agree_with_the_cli(web, zoo):
    rc, text, _ = run(["outliers", "-l", str(zoo["library"]), "-k", "2", "-n", "10", "-O", "json"])
    cli_rows = json.loads(text)
    rows = web.get("/api/outliers", params={"n": 10, "k": 2}).json()
    assert [r["path"] for r in rows] == [r["path"] for r in cli_rows]
    np.testing.assert_allclose([r["score"] for r in rows], [r["score"] for r in cli_rows], rtol=1e-9)
    one = web.get("/api/outliers", params={"n": 10, "k": 1, "skeleton": zoo["sigs"]["crab"][:6]})
    assert one.status_code == 200 and one.headers["x-fmdistance-feature-set"] == F.DEFAULT_FEATURE_SET


def test_web_neighbours_of_a_crab_under_the_default(web):
    takes = {t["path"]: t["id"] for t in web.get("/api/takes").json()["takes"]}
    crab = next(i for p, i in takes.items() if p.endswith("crab/take_1.bvh"))
    r = web.get(f"/api/takes/{crab}/neighbours", params={"k": 2})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["feature_set"] == F.DEFAULT_FEATURE_SET and "not humanoid" in body["note"]
    assert {h["id"] for h in body["hits"]} <= {i for p, i in takes.items() if "/crab/" in p}
    human = next(i for p, i in takes.items() if p.endswith("smpl/take_1.bvh"))
    body = web.get(f"/api/takes/{human}/neighbours", params={"k": 2}).json()
    assert body["feature_set"] == MIXED_DEFAULT and body["hits"][0]["name"] == "take_1"


def test_a_library_without_a_humanoid_rig_says_which_options_work(zoo, tmp_path, capsys):
    lib = tmp_path / "beasts.fmd"
    rc, text, _ = run(["index", str(zoo["takes"] / "crab"), str(zoo["takes"] / "dog"), "-o", str(lib)])
    assert rc == EXIT_OK, text
    rc, _, err = run(["outliers", "-l", str(lib), "-k", "1"], capsys)
    assert rc == 1 and "no rig of this library is humanoid" in err and "Traceback" not in err
    assert f"--skeleton {zoo['sigs']['crab']}" in err and "-f 61-LOG-cons-nqua-norm" in err
    rc, text, err = run(["outliers", "-l", str(lib), "-k", "1", "--skeleton", zoo["sigs"]["dog"]], capsys)
    assert rc == EXIT_OK, err
    assert "2 most unusual of 2 takes (61-LOG-cons-nqua-norm" in text


def test_a_warm_search_with_the_default_starts_without_pandas(zoo):
    import os
    import subprocess
    import sys

    lib = str(zoo["library"])
    assert run(["search", "smpl/take_1.bvh", "-l", lib, "-k", "2"])[0] == EXIT_OK  # fills the feature cache
    code = (
        "import sys; from fmdistance.cli import main; "
        f"rc = main(['search', 'smpl/take_1.bvh', '-l', {lib!r}, '-k', '2']); "
        "print('PANDAS', 'pandas' in sys.modules, rc)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=os.environ.copy())
    assert "PANDAS False 0" in out.stdout, out.stdout + out.stderr
    assert f"under {MIXED_DEFAULT}" in out.stdout and "compared under" in out.stdout
