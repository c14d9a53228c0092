"""The registry of feature-set families: complete and consistent, and the one way sets are parsed and computed
(a toy family registered here works end to end: features, the transformer, search, the command line)."""

from __future__ import annotations

import argparse
import ast
import json
import re
from pathlib import Path

import fmdistance
import numpy as np
import pytest
from fmdistance import features as F
from fmdistance._argtypes import FAMILIES_HELP
from fmdistance.cli import build_parser, main
from fmdistance.datasets import synthetic
from fmdistance.features import _families
from fmdistance.features._family import PROFILE_FIELDS, FeatureFamily, Inputs
from fmdistance.features._layout import _Plan, rotation_columns
from fmdistance.io.writers import write_bvh
from fmdistance.library import Library, index_library
from fmdistance.search import MotionSearch
from fmdistance.table import ProfileTable

KINDS = ("walk", "run", "wave")


@pytest.fixture(scope="module")
def profiles() -> list:
    return [fmdistance.profile(synthetic.make_motion(k, seed=40 + i)) for i, k in enumerate(KINDS * 2)]


# ---------------------------------------------------------------------------------------------------------------
# complete and consistent


def test_every_family_is_registered_once_and_its_names_parse_to_it() -> None:
    fams = _families.families()
    assert fams[: len(_families.FAMILIES)] == _families.FAMILIES
    assert len({f.name for f in fams}) == len(fams)
    names = _families.set_names()
    assert len(names) == len(set(names)) == sum(len(f.names) for f in fams)
    for f in fams:
        assert f.names and f.forms and f.docs and f.source in ("paper", "beyond the paper")
        assert set(f.needs) <= set(PROFILE_FIELDS) and f.needs
        for name in f.names:
            spec = F.parse_feature_set(name)
            assert (spec.name, spec.family) == (name, f.name)
            assert _families.family_of(spec) is f
            assert spec.in_paper == (f.name == "paper")
            if spec.cross_skeleton:  # compared across rigs: the family says which joints a rig offers
                assert f.canonical_joints is not None
        assert {F.parse_feature_set(example).family for _, example, _ in f.docs} == {f.name}
        assert f.forms in _families.forms() and f"{f.name} ({len(f.names)}," in _families.help_text()


def test_the_public_lists_are_the_families_names() -> None:
    by = _families.by_name
    assert F.FEATURE_SETS == by("paper").names and len(F.FEATURE_SETS) == 114
    assert (F.ROT_POS_SETS, F.PLUS_SETS, F.POSE_SETS, F.MOVE_SETS, F.MARKER_SETS) == tuple(
        by(n).names for n in ("rot-pos", "plus", "pose", "move", "marker")
    )


@pytest.mark.parametrize("family", [f.name for f in _families.FAMILIES])
def test_every_set_of_a_family_computes_with_as_many_columns_as_names(family, profiles) -> None:
    f = _families.by_name(family)
    table = ProfileTable.from_profiles(profiles)
    for name in f.names:
        x, cols = F.compute_features(table, name)
        assert x.shape == (len(profiles), len(cols)) and len(set(cols)) == len(cols) and np.isfinite(x).all()
        mean, scale = _families.fit_scaling(F.parse_feature_set(name), x, cols)
        assert mean.shape == scale.shape == (len(cols),) and (scale > 0).all()


def test_a_name_of_no_family_lists_every_familys_forms() -> None:
    with pytest.raises(F.FeatureSetError) as e:
        F.parse_feature_set("nope-LOG-norm")
    for f in _families.families():
        assert f.forms in str(e.value)
    with pytest.raises(F.FeatureSetError, match="POS exists only as 62-POS; valid forms: '<3"):
        F.parse_feature_set("3-POS-norm")


def test_the_registry_refuses_a_second_family_of_a_name_or_of_anothers_sets() -> None:
    paper = _families.by_name("paper")
    with pytest.raises(F.FeatureSetError, match="registered already"):
        _families.register(paper)
    with pytest.raises(F.FeatureSetError, match="set names of another family: 3-LOG-cons-nqua-norm"):
        _families.register(toy_family(name="toy2", names=("3-LOG-cons-nqua-norm",)))
    with pytest.raises(F.FeatureSetError, match="cannot be removed"):
        _families.unregister("paper")
    assert _families.by_name("toy2") is None


def test_compute_dispatches_on_no_kind_or_family_name() -> None:
    """The computation asks the registry, never ``spec.kind == ...`` or ``spec.family == ...``."""
    src = Path(F.__file__).parent / "_compute.py"
    compared = []
    for node in ast.walk(ast.parse(src.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Compare):
            for side in (node.left, *node.comparators):
                spec = isinstance(side, ast.Attribute) and isinstance(side.value, ast.Name) and side.value.id == "spec"
                if spec and side.attr in ("kind", "family", "transform", "size"):
                    compared.append(f"line {node.lineno}: .{side.attr}")
    assert compared == []


# ---------------------------------------------------------------------------------------------------------------
# a toy family: one definition (what a family module holds) and one registration call


def toy_family(*, name: str = "toy", names: tuple[str, ...] | None = None, calls: list | None = None) -> FeatureFamily:
    """``toy-<LOG|LIN>-<norm|unnorm>``: one column per joint with rotation channels, its Euler energy
    (the channels summed), ``log(x + 1)`` for LOG. ``calls`` records each hook that ran."""
    calls = [] if calls is None else calls
    pattern = re.compile(rf"^{name}-(?P<t>LOG|LIN)-(?P<n>norm|unnorm)$")

    def parse(text: str) -> F.FeatureSpec | None:
        m = pattern.match(text)
        if m is None:
            return None
        return F.FeatureSpec(m.group(0), 0, m["t"], None, None, m["n"] == "norm", name, "per_joint", False)

    def plan(skeleton, spec, overrides, unmapped, layout) -> _Plan:
        calls.append("plan")
        cols = rotation_columns(skeleton)
        joints = tuple(skeleton.channels[i].joint for i in cols)
        own = tuple(dict.fromkeys(joints))
        matrix = np.array([[j == o for o in own] for j in joints], dtype=float)
        names_ = tuple(skeleton.channels[i].name for i in cols)
        return _Plan(cols, names_, joints, (None, None, None), ("", "", ""), own, matrix, None, ())

    def columns(spec, plan) -> list[str]:
        calls.append("columns")
        return [f"{name}/{j}" for j in plan.joint_names]

    def features(spec, plan, inputs: Inputs) -> np.ndarray:
        calls.append("features")
        x = inputs.euler[:, plan.rot_cols] @ plan.joint_matrix
        return np.log1p(x) if spec.log else x

    return FeatureFamily(
        name=name, source="beyond the paper", forms=f"'{name}-<LOG|LIN>-<norm|unnorm>'",
        names=names or tuple(f"{name}-{t}-{n}" for t in ("LOG", "LIN") for n in ("norm", "unnorm")),
        parse=parse, plan=plan, columns=columns, features=features, needs=("euler",),
        docs=((name, f"{name}-LOG-norm", "each joint's Euler energy"),),
    )  # fmt: skip


@pytest.fixture
def toy():
    calls: list[str] = []
    family = _families.register(toy_family(calls=calls))  # the one registration call
    try:
        yield family, calls
    finally:
        _families.unregister(family.name)


@pytest.fixture(scope="module")
def library(tmp_path_factory) -> tuple[Path, ProfileTable]:
    d = tmp_path_factory.mktemp("toy")
    (d / "takes").mkdir()
    for i, k in enumerate(KINDS * 3):
        write_bvh(d / "takes" / f"{k}_{i:02d}.bvh", synthetic.make_motion(k, seed=70 + i))
    out = d / "lib.fmd"
    index_library([d / "takes"], out, label_pattern=r"(?P<label>[a-z]+)_\d+", progress=False)
    return out, Library.open(out).table()


def test_a_registered_toy_family_works_end_to_end(toy, library, capsys) -> None:
    family, calls = toy
    path, table = library
    assert "toy-LOG-norm" in _families.set_names() and "toy (4, e.g. toy-LOG-norm)" in _families.help_text()
    spec = F.parse_feature_set(" toy-LIN-unnorm ")
    assert (spec.name, spec.family, spec.log, spec.normalized) == ("toy-LIN-unnorm", "toy", False, False)
    x, cols = F.compute_features(table, "toy-LIN-unnorm")
    assert calls.count("features") == 1 and "columns" in calls
    # the values: each joint's Euler energy, from the stored profiles themselves
    skel = table.skeletons[str(table.meta["skeleton"].iloc[0])]
    joints = list(dict.fromkeys(c.joint for c in skel.channels if c.kind == "rotation"))
    assert cols == [f"toy/{j}" for j in joints]
    euler = np.vstack(table.euler)
    want = np.column_stack([euler[:, [k for k, c in enumerate(skel.channels) if c.joint == j
                                      and c.kind == "rotation"]].sum(axis=1) for j in joints])  # fmt: skip
    np.testing.assert_allclose(x, want, rtol=1e-12)
    x_log, _ = F.compute_features(table, "toy-LOG-norm")
    np.testing.assert_allclose(x_log, np.log1p(want), rtol=1e-12)
    # the transformer and search: z-scaled (no scaling of its own), each take nearest to itself
    fm = F.FMDistance(feature_set="toy-LOG-norm").fit(table)
    mean, scale = F.normalisation(x_log)
    np.testing.assert_allclose(fm.transform(table), (x_log - mean) / scale, rtol=1e-12)
    search = MotionSearch(feature_set="toy-LOG-norm").fit(table)
    for i in range(len(table)):
        res = search.query(table.subset([i]), k=2)
        assert int(res["index"].iloc[0]) == i and res["distance"].iloc[0] == pytest.approx(0.0, abs=1e-9)
    # the command line takes the name (the same neighbours as the search above), and its help lists the family
    q = 1
    want = [str(table.meta["name"].iloc[j]) for j in search.query(q, k=2)["index"]]
    capsys.readouterr()
    rc = main(["search", str(table.meta["path"].iloc[q]), "-l", str(path), "-f", "toy-LOG-norm", "-k", "2", "--json"])
    assert rc == 0 and [r["name"] for r in json.loads(capsys.readouterr().out)] == want
    with pytest.raises(SystemExit):
        main(["search", "--help"])
    assert "toy (4, e.g. toy-LOG-norm)" in " ".join(capsys.readouterr().out.split())


def test_the_full_parser_lists_the_families_in_its_help_texts() -> None:
    """What sphinx-argparse reads for the CLI reference: the help itself, the families filled in."""
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    helps = [a.help for a in sub.choices["search"]._actions if "--feature-set" in a.option_strings]
    assert helps and _families.help_text() in helps[0] and FAMILIES_HELP not in helps[0]


def test_an_unregistered_family_is_unknown_everywhere(toy, library) -> None:
    family, _ = toy
    _families.unregister(family.name)
    with pytest.raises(F.FeatureSetError, match="unknown feature set 'toy-LOG-norm'"):
        F.compute_features(library[1], "toy-LOG-norm")
    _families.register(family)  # the fixture removes it again
