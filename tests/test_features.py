"""The paper's feature sets (fmdistance.features) against a direct computation from the raw energies.

The reference below is written from the paper (Figure 3, equations 3-6) with plain loops over
channel names and its own CMU body-part table; it shares nothing with the package but the est
weights, which are tested on their own.
"""

from __future__ import annotations

import dataclasses
import json
import math
import pickle
import re
import warnings
from pathlib import Path

import fmdistance
import numpy as np
import pytest
from conftest import DATA, needs_cmu
from fmdistance import features as F
from fmdistance.datasets.synthetic import CLASSES, make_motion
from fmdistance.errors import FMDistanceError, FMDistanceWarning
from fmdistance.io.cmu import standard_skeleton
from fmdistance.motion import Channel, Joint, Motion, Skeleton
from fmdistance.table import ProfileTable
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.neighbors import KNeighborsClassifier
from sklearn.pipeline import make_pipeline

PAPER = Path(__file__).resolve().parents[1].parent / "shared" / "paper" / "fmdistance-paper.txt"

# ---------------------------------------------------------------------------------------------------------------
# the CMU skeleton, written out independently of the package

LEG = ["femur", "tibia", "foot", "toes"]
ARM = ["clavicle", "humerus", "radius", "wrist", "hand", "fingers", "thumb"]
SPINE = ["lowerback", "upperback", "thorax", "lowerneck", "upperneck", "head"]
CMU29 = (
    ["root"] + [f"l{b}" for b in LEG] + [f"r{b}" for b in LEG] + SPINE + [f"l{b}" for b in ARM] + [f"r{b}" for b in ARM]
)
UPPER = set(SPINE) | {f"{s}{b}" for s in "lr" for b in ARM}
LIMBS = {f"{s}{b}" for s in "lr" for b in LEG + ARM}
LEFT = {f"l{b}" for b in LEG + ARM} | {"lhipjoint"}
RIGHT = {f"r{b}" for b in LEG + ARM} | {"rhipjoint"}

# the CMU BVH conversions' names (e.g. /work/shared/data/cmu/bvh/02/02_01.bvh)
BVH_NAME = {"root": "Hips", "lowerback": "LowerBack", "upperback": "Spine", "thorax": "Spine1"}
BVH_NAME |= {"lowerneck": "Neck", "upperneck": "Neck1", "head": "Head"}
for _s, _S in (("l", "Left"), ("r", "Right")):
    BVH_NAME |= {f"{_s}hipjoint": f"{_S[0]}HipJoint", f"{_s}femur": f"{_S}UpLeg", f"{_s}tibia": f"{_S}Leg"}
    BVH_NAME |= {f"{_s}foot": f"{_S}Foot", f"{_s}toes": f"{_S}ToeBase", f"{_s}clavicle": f"{_S}Shoulder"}
    BVH_NAME |= {f"{_s}humerus": f"{_S}Arm", f"{_s}radius": f"{_S}ForeArm", f"{_s}wrist": f"{_S}Hand"}
    BVH_NAME |= {f"{_s}hand": f"{_S}FingerBase", f"{_s}fingers": f"{_S}HandIndex1", f"{_s}thumb": f"{_S[0]}Thumb"}
CMU_OF_BVH = {v: k for k, v in BVH_NAME.items()}


def cmu_name(joint: str) -> str:
    return CMU_OF_BVH.get(joint, joint)


def reference(p: fmdistance.EnergyProfile, name: str) -> np.ndarray:
    """One entry's features, straight from the paper's definitions."""
    parts = name.split("-")
    size = int(parts[0])
    chans = p.skeleton.channels
    root = p.skeleton.joints[p.skeleton.root].name
    if parts[1] == "POS":
        pose = [p.mean_pose[i] for i, c in enumerate(chans) if c.kind == "rotation"]
        at = {c.axis: p.mean_pose[i] for i, c in enumerate(chans) if c.joint == root and c.kind == "translation"}
        return np.array(pose + [at.get(a, 0.0) for a in "xyz"])
    log, est, qua = parts[1] == "LOG", parts[2] == "est", parts[3] == "qua"
    m = F.joint_weights(p.skeleton) if est else {}
    energy = p.quaternion if qua else p.euler
    angles = []
    for i, c in enumerate(chans):
        if c.kind == "rotation":
            angles.append((c.joint, (m[c.joint] if est else 1.0) * float(energy[i])))
    t = {"x": 0.0, "y": 0.0, "z": 0.0}
    for i, c in enumerate(chans):
        if c.joint == root and c.kind == "translation":
            t[c.axis] = float(p.euler[i])  # times the body mass, 1
    vertical = t[p.up_axis]
    horizontal = sum(v for a, v in t.items() if a != p.up_axis)
    if size in (3, 4):
        e = dict.fromkeys(("total", "upper", "lower", "limbs", "trunk", "right", "left"), 0.0)
        for joint, x in angles:
            j = cmu_name(joint)
            e["total"] += x
            e["upper" if j in UPPER else "lower"] += x
            e["limbs" if j in LIMBS else "trunk"] += x
            if j in LEFT:
                e["left"] += x
            elif j in RIGHT:
                e["right"] += x
        if log:  # equation 6 and the 4-LOG r_r/l of Figure 3
            out = [
                math.log(e["total"] + 1),
                math.log((e["upper"] + 1) / (e["lower"] + 1)),
                math.log((e["limbs"] + 1) / (e["trunk"] + 1)),
                math.log((e["right"] + 1) / (e["left"] + 1)),
            ]
        else:  # the documented zero guard: denominators below 1 count as 1
            out = [
                e["total"],
                e["upper"] / max(e["lower"], 1.0),
                e["limbs"] / max(e["trunk"], 1.0),
                e["right"] / max(e["left"], 1.0),
            ]
        return np.array(out[:size])
    if size in (29, 31):
        per = dict.fromkeys(CMU29, 0.0)
        for joint, x in angles:
            if cmu_name(joint) in per:
                per[cmu_name(joint)] += x
        values = [per[j] for j in CMU29] + ([horizontal, vertical] if size == 31 else [])
    else:
        values = [x for _, x in angles] + {59: [], 61: [horizontal, vertical], 62: [t["x"], t["y"], t["z"]]}[size]
    return np.array([math.log(v + 1) if log else v for v in values])


def reference_matrix(profiles, name: str) -> np.ndarray:
    return np.vstack([reference(p, name) for p in profiles])


# ---------------------------------------------------------------------------------------------------------------
# data


def bvh_style(m: Motion) -> Motion:
    """The same motion on a CMU-BVH-named skeleton (LHipJoint/RHipJoint get 3 still rotation channels)."""
    old = m.skeleton
    chans = [Channel(BVH_NAME[c.joint], c.kind, c.axis) for c in old.channels]
    joints = []
    extra = 0
    for j in old.joints:
        cols, order = j.columns, j.rotation_order
        if j.name in ("lhipjoint", "rhipjoint"):
            cols = tuple(range(len(chans), len(chans) + 3))
            chans += [Channel(BVH_NAME[j.name], "rotation", a) for a in "zyx"]
            order, extra = "ZYX", extra + 3
        joints.append(Joint(BVH_NAME[j.name], j.parent, j.offset, cols, order, j.end_sites))
    skel = Skeleton(tuple(joints), tuple(chans), old.angle_unit, old.length_unit, old.length_scale, old.root)
    data = np.hstack([m.channels, np.zeros((m.n_frames, extra))])
    return Motion(channels=data, skeleton=skel, fps=m.fps, fps_source=m.fps_source)


KINDS = [k for k in CLASSES for _ in range(3)]


@pytest.fixture(scope="module")
def motions():
    return [make_motion(k, seed=100 + i, seconds=2.0) for i, k in enumerate(KINDS)]


@pytest.fixture(scope="module")
def profiles(motions):
    ps = [fmdistance.profile(m) for m in motions]
    # one entry whose vertical axis is z: horizontal/vertical follow each entry's up_axis
    ps[1] = dataclasses.replace(ps[1], up_axis="z")
    return ps


@pytest.fixture(scope="module")
def table(profiles):
    return ProfileTable.from_profiles(profiles, labels=KINDS, names=[f"{k}{i}" for i, k in enumerate(KINDS)])


@pytest.fixture(scope="module")
def twins(motions):
    return [fmdistance.profile(bvh_style(m)) for m in motions[::3]]


@pytest.fixture(scope="module")
def mixed(profiles, twins):
    ps = profiles[::3] + twins
    return ps, ProfileTable.from_profiles(ps, names=[f"amc{i}" for i in range(6)] + [f"bvh{i}" for i in range(6)])


# ---------------------------------------------------------------------------------------------------------------
# names


def test_feature_sets_are_the_papers_114_in_table_order():
    assert len(F.FEATURE_SETS) == len(set(F.FEATURE_SETS)) == 114
    assert F.FEATURE_SETS[:2] == ("3-LOG-cons-nqua-norm", "3-LOG-est-nqua-norm")
    assert F.FEATURE_SETS[-2:] == ("62-POS-norm", "62-POS-unnorm")
    if not PAPER.is_file():
        pytest.skip(f"paper text not found at {PAPER}: only the count and ends were checked")
    in_paper = re.findall(r"^(\d+-(?:LOG|LIN|POS)[\w-]*)\t", PAPER.read_text(), flags=re.M)
    assert tuple(in_paper) == F.FEATURE_SETS


def test_parse_feature_set():
    s = F.parse_feature_set("61-LIN-est-qua-unnorm")
    assert (s.size, s.transform, s.weights, s.quaternion, s.normalized) == (61, "LIN", "est", True, False)
    assert (s.kind, s.cross_skeleton, s.variant) == ("per_channel", False, "quaternion")
    assert F.parse_feature_set("31-LOG-cons-nqua-norm").kind == "per_joint"
    assert F.parse_feature_set("4-LOG-cons-nqua-norm").cross_skeleton
    pos = F.parse_feature_set("62-POS-norm")
    assert (pos.transform, pos.weights, pos.quaternion, pos.normalized) == ("POS", None, None, True)
    assert all(F.parse_feature_set(n).name == n for n in F.FEATURE_SETS)


@pytest.mark.parametrize(
    "bad",
    [
        "61-LOG-cons-nqua",
        "60-LOG-cons-nqua-norm",
        "61-log-cons-nqua-norm",
        "3-POS-norm",
        "61-POS-cons-norm",
        "",
        "62-LOG-cons-nqua-norm-x",
        61,
        None,
    ],
)
def test_parse_errors_list_the_valid_forms(bad):
    with pytest.raises(F.FeatureSetError, match=r"valid forms: '<3\|4\|29\|31\|59\|61\|62>-<LOG\|LIN>") as e:
        F.parse_feature_set(bad)
    assert isinstance(e.value, FMDistanceError) and isinstance(e.value, ValueError)
    with pytest.raises(F.FeatureSetError):
        F.FMDistance(feature_set=bad).fit(np.zeros((2, 186)))


# ---------------------------------------------------------------------------------------------------------------
# every feature set against the reference


@pytest.mark.parametrize("name", F.FEATURE_SETS)
def test_feature_set_matches_direct_computation(name, profiles, table):
    ref = reference_matrix(profiles, name)
    x, cols = F.compute_features(table, name)
    assert x.shape == ref.shape and len(cols) == ref.shape[1]
    np.testing.assert_allclose(x, ref, rtol=1e-11, atol=1e-12)
    size = int(name.split("-")[0])
    if size in (29, 31, 59, 61, 62):
        assert x.shape[1] == size  # the CMU counts, on the CMU skeleton
    z = F.FMDistance(feature_set=name).fit(table).transform(table)
    if name.endswith("-norm"):
        sd = ref.std(axis=0)
        expect = (ref - ref.mean(axis=0)) / np.where(sd > 1e-12 * np.maximum(1, abs(ref.mean(axis=0))), sd, 1.0)
        np.testing.assert_allclose(z, expect, atol=1e-9)
        np.testing.assert_allclose(z.mean(axis=0), 0.0, atol=1e-9)
        np.testing.assert_allclose(z.std(axis=0), 1.0, atol=1e-9)
    else:
        np.testing.assert_array_equal(z, x)


def test_columns(table):
    assert F.compute_features(table, "3-LOG-cons-nqua-norm")[1] == ["e_all", "r_u/l", "r_l/t"]
    assert F.compute_features(table, "4-LIN-cons-nqua-norm")[1] == [
        "E_total",
        "E_upper/E_lower",
        "E_limbs/E_trunk",
        "E_right/E_left",
    ]
    assert F.compute_features(table, "29-LOG-cons-nqua-norm")[1] == CMU29
    assert F.compute_features(table, "31-LOG-cons-nqua-norm")[1] == CMU29 + ["root_horizontal", "root_vertical"]
    rot = [c.name for c in table.skeletons[table.meta.skeleton[0]].channels if c.kind == "rotation"]
    assert len(rot) == 59 and rot[:3] == ["root.rx", "root.ry", "root.rz"]
    assert F.compute_features(table, "59-LOG-cons-nqua-norm")[1] == rot
    assert F.compute_features(table, "61-LOG-cons-nqua-norm")[1] == rot + ["root_horizontal", "root_vertical"]
    assert F.compute_features(table, "62-LIN-cons-qua-norm")[1] == rot + ["root.tx", "root.ty", "root.tz"]
    assert F.compute_features(table, "62-POS-norm")[1] == rot + ["root.tx", "root.ty", "root.tz"]


def test_list_of_profiles_and_table_agree(profiles, table):
    for name in ("4-LOG-est-qua-norm", "31-LIN-est-nqua-unnorm", "62-POS-norm"):
        np.testing.assert_array_equal(F.compute_features(profiles, name)[0], F.compute_features(table, name)[0])


def still(p: fmdistance.EnergyProfile, joints) -> fmdistance.EnergyProfile:
    """The profile with every channel of ``joints`` at zero energy."""
    e, q = p.euler.copy(), p.quaternion.copy()
    for i, c in enumerate(p.channels):
        if c.joint in joints:
            e[i] = q[i] = 0.0
    return dataclasses.replace(p, euler=e, quaternion=q)


def test_constant_features_and_zero_denominators_give_no_nan(profiles):
    ps = [still(p, {"lfingers", "rfingers"}) for p in profiles]
    ps[0] = still(ps[0], LEFT)  # the whole left body still: E_left = 0
    tab = ProfileTable.from_profiles(ps)
    for name in F.FEATURE_SETS:
        x, cols = F.compute_features(tab, name)
        assert np.all(np.isfinite(x)), name
        z = F.FMDistance(feature_set=name).fit_transform(tab)
        assert np.all(np.isfinite(z)), name
        np.testing.assert_allclose(x, reference_matrix(ps, name), rtol=1e-11, atol=1e-12)
        if name.startswith("59-") and name.endswith("-norm"):
            k = cols.index("lfingers.rx")
            assert np.all(z[:, k] == 0.0)
    x, _ = F.compute_features(tab, "4-LIN-cons-nqua-unnorm")
    e_right = sum(ps[0].euler[i] for i, c in enumerate(ps[0].channels) if c.kind == "rotation" and c.joint in RIGHT)
    assert x[0, 3] == pytest.approx(e_right)  # E_right / max(E_left, 1) with E_left = 0
    x, _ = F.compute_features(tab, "4-LOG-cons-nqua-unnorm")
    assert x[0, 3] == pytest.approx(math.log(e_right + 1))


def test_constant_column_scale_is_one(profiles):
    fm = F.FMDistance(feature_set="62-POS-norm").fit([profiles[0]] * 3)
    assert np.all(fm.scale_ == 1.0)
    np.testing.assert_allclose(fm.transform([profiles[0]]), 0.0, atol=1e-9)


def test_bad_energies_are_refused(profiles):
    bad = dataclasses.replace(profiles[0], euler=-profiles[0].euler)
    with pytest.raises(F.FeatureSetError, match=">= 0"):
        F.compute_features([bad], "61-LOG-cons-nqua-norm")
    nan = profiles[0].quaternion.copy()
    nan[3] = np.nan
    with pytest.raises(F.FeatureSetError, match="NaN"):
        F.compute_features([dataclasses.replace(profiles[0], quaternion=nan)], "61-LOG-cons-qua-norm")
    with pytest.raises(F.FeatureSetError, match="empty"):
        F.compute_features([], "3-LOG-cons-nqua-norm")
    with pytest.raises(F.FeatureSetError, match="unmapped must be one of \\['drop', 'warn', 'error'\\]"):
        F.compute_features(profiles, "3-LOG-cons-nqua-norm", unmapped="ignore")


# ---------------------------------------------------------------------------------------------------------------
# several skeletons in one library


def test_body_part_and_per_joint_sets_work_across_skeletons(mixed):
    ps, tab = mixed
    assert len(tab.groups()) == 2
    for name in [n for n in F.FEATURE_SETS if F.parse_feature_set(n).cross_skeleton]:
        x, _ = F.compute_features(tab, name)
        np.testing.assert_allclose(x, reference_matrix(ps, name), rtol=1e-11, atol=1e-12)
        # the BVH-named twin of a take has the same features (its LHipJoint/RHipJoint do not move)
        np.testing.assert_allclose(x[:6], x[6:], rtol=1e-12, atol=1e-12)
        z = F.FMDistance(feature_set=name).fit(tab).transform(tab)
        if name.endswith("-norm"):
            sd = x.std(axis=0)
            x = (x - x.mean(axis=0)) / np.where(sd > 1e-12 * np.maximum(1, abs(x.mean(axis=0))), sd, 1.0)
        np.testing.assert_allclose(z, x, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize(
    "name", ["59-LOG-cons-nqua-norm", "61-LOG-cons-nqua-norm", "62-LIN-est-qua-unnorm", "62-POS-norm"]
)
def test_per_channel_sets_refuse_several_skeletons(name, mixed):
    _, tab = mixed
    with pytest.raises(FMDistanceError, match="2 skeleton groups") as e:
        F.compute_features(tab, name)
    msg = str(e.value)
    for sig in tab.groups():
        assert f"skeleton {sig}: 6 entries" in msg
    assert "'amc0'" in msg and "'bvh0'" in msg and "62 channels" in msg and "68 channels" in msg
    with pytest.raises(FMDistanceError, match="skeleton groups"):
        F.FMDistance(feature_set=name).fit(tab)


def test_per_channel_transform_refuses_another_skeleton(profiles, twins):
    fm = F.FMDistance(feature_set="61-LOG-cons-nqua-norm").fit(profiles)
    with pytest.raises(FMDistanceError, match="the rigs differ") as e:
        fm.transform(twins)
    # in plain words: which rig, which sets compare across rigs, and one to use
    msg = str(e.value)
    assert f"skeleton {profiles[0].skeleton.signature}" in msg and f"skeleton {twins[0].skeleton.signature}" in msg
    assert "(3, 4, 29, 31)" in msg and msg.endswith("use e.g. 31-LOG-cons-nqua-norm")
    # within the other skeleton it works, with that skeleton's channels (31 joints x 3 + 5 rotations)
    fm = F.FMDistance(feature_set="59-LOG-cons-nqua-norm").fit(twins)
    assert fm.get_feature_names_out()[0] == "Hips.rx" and len(fm.get_feature_names_out()) == 65


def named_skeleton(names, parents, *, dofs=3) -> Skeleton:
    """A skeleton of rotating joints (the first also translating), 10 units per bone."""
    chans, joints = [], []
    for k, (n, p) in enumerate(zip(names, parents, strict=True)):
        cols = []
        if k == 0:
            cols += [len(chans) + i for i in range(3)]
            chans += [Channel(n, "translation", a) for a in "xyz"]
        cols += [len(chans) + i for i in range(dofs)]
        chans += [Channel(n, "rotation", a) for a in "zyx"[:dofs]]
        joints.append(Joint(n, p, (0.0, 0.0, 0.0) if p is None else (0.0, 10.0, 0.0), tuple(cols), "ZYX"[:dofs]))
    return Skeleton(tuple(joints), tuple(chans))


def random_profile(skel: Skeleton, seed: int) -> fmdistance.EnergyProfile:
    rng = np.random.default_rng(seed)
    k = len(skel.channels)
    e = rng.uniform(0, 100, k)
    return fmdistance.EnergyProfile(skel, e, e * rng.uniform(0.5, 1.5, k), rng.normal(0, 30, k), 100, 120.0, "file")


MIXAMO = [
    "Hips",
    "Spine",
    "Spine1",
    "Spine2",
    "Neck",
    "Head",
    "LeftShoulder",
    "LeftArm",
    "LeftForeArm",
    "LeftHand",
    "LeftHandIndex1",
    "LeftHandIndex2",
    "RightShoulder",
    "RightArm",
    "RightForeArm",
    "RightHand",
    "LeftUpLeg",
    "LeftLeg",
    "LeftFoot",
    "LeftToeBase",
    "RightUpLeg",
    "RightLeg",
    "RightFoot",
    "RightToeBase",
]
MIXAMO_PARENTS = [None, 0, 1, 2, 3, 4, 3, 6, 7, 8, 9, 10, 3, 12, 13, 14, 0, 16, 17, 18, 0, 20, 21, 22]


def test_missing_cmu_joints_drop_out_with_a_note(profiles):
    skel = named_skeleton(["mixamorig:" + n for n in MIXAMO], MIXAMO_PARENTS)
    ps = [random_profile(skel, s) for s in range(3)]
    # a library of one rig: 29/31 use that rig's own joints, nothing is missing
    x, cols = F.compute_features(ps, "31-LIN-cons-nqua-unnorm")
    assert cols[:3] == ["mixamorig:Hips", "mixamorig:Spine", "mixamorig:Spine1"] and len(cols) == 24 + 2
    # beside the CMU skeleton: compared on the CMU joints both have; the rest drop out, named
    mixed = ProfileTable.from_profiles(ps + profiles[:3])
    fm = F.FMDistance(feature_set="29-LOG-cons-nqua-norm").fit(mixed)
    names = list(fm.get_feature_names_out())
    assert "upperneck" not in names and "lhand" not in names and "lfemur" in names and len(names) == 23
    assert any("upperneck" in n and "lhand" in n and "rthumb" in n for n in fm.notes_)
    with pytest.raises(F.FeatureSetError, match=r"left out: .*upperneck \(not in rig") as e:
        F.compute_features(mixed, "29-LOG-cons-nqua-norm", unmapped="error")
    assert "body_map=FILE" in str(e.value) and "unmapped='warn'" not in str(e.value)
    with pytest.warns(FMDistanceWarning, match="compared on the 23 canonical joints"):
        x, cols = F.compute_features(mixed, "31-LIN-cons-nqua-unnorm", unmapped="warn")
    assert cols == names + ["root_horizontal", "root_vertical"]
    # the body-part sets of the two rigs sum the same joints only
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        F.compute_features(ps, "4-LOG-est-qua-norm", unmapped="warn")
    cov = F.feature_coverage(skel)
    assert cov["left_out"] == ["mixamorig:LeftHandIndex2"] and cov["unplaced"] == [] and "upperneck" in cov["missing"]


def test_unplaced_moving_joints_drop_out_or_raise():
    skel = named_skeleton([*MIXAMO, "Tail"], [*MIXAMO_PARENTS, 0])
    ps = [random_profile(skel, s) for s in range(2)]
    with pytest.raises(F.FeatureSetError, match=r"cannot place \('Tail': 'tail' is not a body part"):
        F.compute_features(ps, "3-LOG-cons-nqua-norm", unmapped="error")
    with pytest.warns(FMDistanceWarning, match="left out"):
        x, _ = F.compute_features(ps, "3-LIN-cons-nqua-unnorm", unmapped="warn")
    x_drop, _ = F.compute_features(ps, "3-LIN-cons-nqua-unnorm")
    np.testing.assert_array_equal(x, x_drop)
    e = ps[0].euler
    total = sum(e[i] for i, c in enumerate(skel.channels) if c.kind == "rotation" and c.joint != "Tail")
    assert x[0, 0] == pytest.approx(total)
    # an override places it
    over = {"Tail": {"upper_lower": "lower", "limb_trunk": "trunk", "side": "centre"}}
    x2, _ = F.compute_features(ps, "3-LIN-cons-nqua-unnorm", body_map=over, unmapped="error")
    assert x2[0, 0] == pytest.approx(
        total + sum(e[i] for i, c in enumerate(skel.channels) if c.kind == "rotation" and c.joint == "Tail")
    )


# ---------------------------------------------------------------------------------------------------------------
# body map


def places(bm, name):
    p = bm[name]
    return p.upper_lower, p.limb_trunk, p.side, p.canonical


def test_body_map_cmu_asf_names():
    skel = standard_skeleton().skeleton
    bm = F.body_map(skel)
    assert bm.unplaced == () and len(bm.placements) == 31
    for j in skel.joint_names:
        ul, lt, side, canonical = places(bm, j)
        assert canonical == j and bm[j].source == "cmu"
        assert ul == ("upper" if j in UPPER else "lower")
        assert lt == ("limb" if j in LIMBS else "trunk")
        assert side == ("left" if j in LEFT else "right" if j in RIGHT else "centre")
    assert F.CMU_ROTATING_JOINTS == tuple(CMU29)
    assert F.body_map(standard_skeleton()) is bm  # an AsfSkeleton is accepted, results are cached


def test_body_map_cmu_bvh_names(twins):
    bm = F.body_map(twins[0].skeleton)
    assert bm.unplaced == ()
    for j in twins[0].skeleton.joint_names:
        assert bm[j].canonical == CMU_OF_BVH[j], j
        assert places(bm, j)[:3] == places(F.body_map(standard_skeleton().skeleton), CMU_OF_BVH[j])[:3]


@needs_cmu
def test_body_map_of_a_real_cmu_bvh_file():
    skel, _ = fmdistance.io.bvh.bvh_skeleton(DATA / "bvh" / "02" / "02_01.bvh")
    bm = F.body_map(skel)
    assert bm.unplaced == () and {j: bm[j].canonical for j in skel.joint_names} == {
        j: CMU_OF_BVH[j] for j in skel.joint_names
    }
    assert F.feature_coverage(skel) == {
        "unplaced": [],
        "missing": [],
        "left_out": ["LHipJoint", "RHipJoint"],
        "merged": [],
    }


def test_body_map_mixamo():
    bm = F.placement_for_names(["mixamorig:" + n for n in MIXAMO + ["HeadTop_End"]], MIXAMO_PARENTS + [5])
    assert bm.unplaced == ()
    expect = {
        "Hips": "root",
        "Spine": "lowerback",
        "Spine1": "upperback",
        "Spine2": "thorax",
        "Neck": "lowerneck",
        "Head": "head",
        "LeftShoulder": "lclavicle",
        "LeftArm": "lhumerus",
        "LeftForeArm": "lradius",
        "LeftHand": "lwrist",
        "LeftHandIndex1": "lfingers",
        "LeftHandIndex2": None,
        "RightHand": "rwrist",
        "LeftUpLeg": "lfemur",
        "LeftLeg": "ltibia",
        "LeftFoot": "lfoot",
        "LeftToeBase": "ltoes",
        "RightUpLeg": "rfemur",
        "HeadTop_End": None,
    }
    for j, c in expect.items():
        assert bm["mixamorig:" + j].canonical == c, j
    assert places(bm, "mixamorig:LeftHandIndex2")[:3] == ("upper", "limb", "left")
    assert places(bm, "mixamorig:RightToeBase")[:3] == ("lower", "limb", "right")
    assert places(bm, "mixamorig:Spine1")[:3] == ("upper", "trunk", "centre")
    assert places(bm, "mixamorig:Hips")[:3] == ("lower", "trunk", "centre")


BIPED = [
    "Bip01",
    "Bip01 Pelvis",
    "Bip01 Spine",
    "Bip01 Spine1",
    "Bip01 Neck",
    "Bip01 Head",
    "Bip01 L Clavicle",
    "Bip01 L UpperArm",
    "Bip01 L Forearm",
    "Bip01 L Hand",
    "Bip01 L Finger0",
    "Bip01 L Finger01",
    "Bip01 L Finger1",
    "Bip01 R Clavicle",
    "Bip01 L Thigh",
    "Bip01 L Calf",
    "Bip01 L Foot",
    "Bip01 L Toe0",
    "Bip01 L Toe0Nub",
    "Bip01 R Thigh",
    "Bip01 Ponytail1",
]
BIPED_PARENTS = [None, 0, 1, 2, 3, 4, 4, 6, 7, 8, 9, 10, 9, 4, 1, 14, 15, 16, 17, 1, 5]


def test_body_map_biped():
    bm = F.placement_for_names(BIPED, BIPED_PARENTS)
    expect = {
        "Bip01": "root",
        "Bip01 Pelvis": "root",
        "Bip01 Spine": "lowerback",
        "Bip01 Spine1": "thorax",
        "Bip01 Neck": "lowerneck",
        "Bip01 Head": "head",
        "Bip01 L Clavicle": "lclavicle",
        "Bip01 L UpperArm": "lhumerus",
        "Bip01 L Forearm": "lradius",
        "Bip01 L Hand": "lwrist",
        "Bip01 L Finger0": "lthumb",
        "Bip01 L Finger01": None,
        "Bip01 L Finger1": "lfingers",
        "Bip01 R Clavicle": "rclavicle",
        "Bip01 L Thigh": "lfemur",
        "Bip01 L Calf": "ltibia",
        "Bip01 L Foot": "lfoot",
        "Bip01 L Toe0": "ltoes",
        "Bip01 L Toe0Nub": None,
        "Bip01 R Thigh": "rfemur",
    }
    for j, c in expect.items():
        assert bm[j].canonical == c, j
    assert places(bm, "Bip01 L Thigh")[:3] == ("lower", "limb", "left")
    assert places(bm, "Bip01 R Clavicle")[:3] == ("upper", "limb", "right")
    assert bm.unplaced == ("Bip01 Ponytail1",) and "ponytail" in bm.reasons["Bip01 Ponytail1"]


SMPL_PARENTS = [None, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21]
SMPL_CANON = [
    "root",
    "lfemur",
    "rfemur",
    "lowerback",
    "ltibia",
    "rtibia",
    "upperback",
    "lfoot",
    "rfoot",
    "thorax",
    "ltoes",
    "rtoes",
    "lowerneck",
    "lclavicle",
    "rclavicle",
    "head",
    "lhumerus",
    "rhumerus",
    "lradius",
    "rradius",
    "lwrist",
    "rwrist",
    "lhand",
    "rhand",
]


@pytest.mark.parametrize(
    "names",
    [
        [
            "Pelvis",
            "L_Hip",
            "R_Hip",
            "Spine1",
            "L_Knee",
            "R_Knee",
            "Spine2",
            "L_Ankle",
            "R_Ankle",
            "Spine3",
            "L_Foot",
            "R_Foot",
            "Neck",
            "L_Collar",
            "R_Collar",
            "Head",
            "L_Shoulder",
            "R_Shoulder",
            "L_Elbow",
            "R_Elbow",
            "L_Wrist",
            "R_Wrist",
            "L_Hand",
            "R_Hand",
        ],
        [
            "pelvis",
            "lhip",
            "rhip",
            "spine1",
            "lknee",
            "rknee",
            "spine2",
            "lankle",
            "rankle",
            "spine3",
            "lfoot",
            "rfoot",
            "neck",
            "lcollar",
            "rcollar",
            "head",
            "lshoulder",
            "rshoulder",
            "lelbow",
            "relbow",
            "lwrist",
            "rwrist",
            "lhand",
            "rhand",
        ],
        [
            "pelvis",
            "l_hip",
            "r_hip",
            "spine1",
            "l_knee",
            "r_knee",
            "spine2",
            "l_ankle",
            "r_ankle",
            "spine3",
            "l_foot",
            "r_foot",
            "neck",
            "l_collar",
            "r_collar",
            "head",
            "l_shoulder",
            "r_shoulder",
            "l_elbow",
            "r_elbow",
            "l_wrist",
            "r_wrist",
            "l_hand",
            "r_hand",
        ],
    ],
    ids=["SMPL", "smpl-lower", "smpl-underscore"],
)
def test_body_map_smpl_like(names):
    bm = F.placement_for_names(names, SMPL_PARENTS)
    assert bm.unplaced == ()
    assert [bm[n].canonical for n in names] == SMPL_CANON
    assert places(bm, names[1])[:3] == ("lower", "limb", "left")  # hip
    assert places(bm, names[16])[:3] == ("upper", "limb", "left")  # shoulder
    assert places(bm, names[3])[:3] == ("upper", "trunk", "centre")  # spine


@pytest.mark.parametrize(
    ("name", "parent_names", "canonical", "side"),
    [
        ("thigh.L", [], "lfemur", "left"),  # Blender
        ("DEF-upper_arm.R", [], "rhumerus", "right"),  # Rigify
        ("upperarm_twist_01_l", ["upperarm_l"], "lhumerus", "left"),  # Unreal twist bone, summed
        ("calf_r", [], "rtibia", "right"),  # Unreal
        ("ball_l", [], "ltoes", "left"),
        ("KneeLeft", [], "ltibia", "left"),  # Kinect
        ("ShoulderLeft", [], "lhumerus", "left"),  # Kinect: no separate upper arm
        ("lShldr", ["lCollar"], "lhumerus", "left"),  # Daz/Poser
        ("lShin", [], "ltibia", "left"),
        ("LeftLowerArm", [], "lradius", "left"),  # Unity humanoid
        ("LeftUpperLeg", [], "lfemur", "left"),
        ("CC_Base_R_Forearm", [], "rradius", "right"),  # Character Creator
        ("LeftEye", [], None, "left"),
    ],
)
def test_body_map_other_conventions(name, parent_names, canonical, side):
    names = ["Hips", *parent_names, name]
    bm = F.placement_for_names(names)
    assert bm.unplaced == ()
    assert bm[name].canonical == canonical and bm[name].side == side


def test_unplaceable_joints_are_reported_not_guessed():
    bm = F.placement_for_names(["Hips", "Wing", "Hand", "L_R_Arm", "LeftThing", "Spine"])
    assert bm.unplaced == ("Wing", "Hand", "L_R_Arm", "LeftThing")
    assert "wing" in bm.reasons["Wing"] and "without a side" in bm.reasons["Hand"]
    assert "both a left and a right" in bm.reasons["L_R_Arm"] and "thing" in bm.reasons["LeftThing"]
    assert "Wing" not in bm and bm["Spine"].canonical == "lowerback"
    frame = bm.to_frame()
    assert set(frame["joint"]) == {"Hips", "Wing", "Hand", "L_R_Arm", "LeftThing", "Spine"}


def test_body_map_overrides_files(tmp_path):
    csv_file = tmp_path / "map.csv"
    csv_file.write_text(
        "joint,upper_lower,limb_trunk,side,canonical\nWing,upper,limb,left,lhumerus\nHips,lower,trunk,center,\n"
    )
    json_file = tmp_path / "map.json"
    json_file.write_text(
        json.dumps({"Wing": {"upper_lower": "upper", "limb_trunk": "limb", "side": "left", "canonical": "lhumerus"}})
    )
    json_list = tmp_path / "list.json"
    json_list.write_text(json.dumps([{"joint": "Wing", "upper_lower": "upper", "limb_trunk": "limb", "side": "l"}]))
    for f in (csv_file, json_file, json_list):
        over = F.load_body_map_overrides(f)
        assert over["Wing"].source == "override" and over["Wing"].side == "left"
        skel = named_skeleton(["Hips", "Wing"], [None, 0])
        bm = F.body_map(skel, f)
        assert bm.unplaced == () and bm["Wing"].source == "override"
        assert F.body_map(skel, over)["Wing"] == bm["Wing"]
    assert F.load_body_map_overrides(csv_file)["Hips"].side == "centre"
    assert F.load_body_map_overrides(csv_file)["Hips"].canonical is None
    # an override wins over the rules
    skel = named_skeleton(["Hips", "LeftUpLeg"], [None, 0])
    bm = F.body_map(skel, {"LeftUpLeg": {"upper_lower": "lower", "limb_trunk": "limb", "side": "right"}})
    assert bm["LeftUpLeg"].side == "right" and bm["LeftUpLeg"].canonical is None


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("joint,upper_lower,side\nWing,upper,left\n", "missing"),
        ("joint,upper_lower,limb_trunk,side\nWing,middle,limb,left\n", "upper_lower 'middle'"),
        ("joint,upper_lower,limb_trunk,side,canonical\nWing,upper,limb,left,wing\n", "not a CMU joint"),
        ("joint,upper_lower,limb_trunk,side\nWing,upper,limb,left\nWing,upper,limb,left\n", "listed twice"),
        ("joint,upper_lower,limb_trunk,side\nWing,upper,,left\n", r"map.csv:2: 'limb_trunk' is missing"),
    ],
)
def test_body_map_override_errors(tmp_path, text, match):
    f = tmp_path / "map.csv"
    f.write_text(text)
    with pytest.raises(F.FeatureSetError, match=match):
        F.load_body_map_overrides(f)


def test_body_map_override_file_errors(tmp_path):
    with pytest.raises(F.FeatureSetError, match="cannot read"):
        F.load_body_map_overrides(tmp_path / "none.csv")
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(F.FeatureSetError, match=r"bad.json:1:2: not valid JSON"):
        F.load_body_map_overrides(tmp_path / "bad.json")
    with pytest.raises(F.FeatureSetError, match="path to a CSV/JSON"):
        F.body_map(standard_skeleton().skeleton, 3)


# ---------------------------------------------------------------------------------------------------------------
# est weights


def limb_order(w, cmu=lambda j: j):
    return [w[cmu(f"{s}{b}")] for s in "lr" for b in ("femur", "humerus", "tibia", "radius")]


@pytest.mark.parametrize("which", ["standard", "synthetic", "bvh-style"])
def test_est_weights_follow_the_papers_ordering(which, twins):
    skel = {
        "standard": standard_skeleton().skeleton,
        "synthetic": make_motion("walk").skeleton,
        "bvh-style": twins[0].skeleton,
    }[which]
    w = F.joint_weights(skel)
    name = (lambda j: BVH_NAME[j]) if which == "bvh-style" else (lambda j: j)
    for s in "lr":
        hip, shoulder, knee, elbow = (w[name(f"{s}{b}")] for b in ("femur", "humerus", "tibia", "radius"))
        assert hip > shoulder > knee > elbow > w[name(f"{s}wrist")] > 0
    assert np.mean([w[name(j)] for j in CMU29]) == pytest.approx(1.0)
    assert all(w[name(j)] > 0 for j in CMU29)
    assert F.BODY_MASS == 1.0


def test_est_weights_do_not_depend_on_units():
    skel = standard_skeleton().skeleton
    scaled = Skeleton(
        tuple(
            dataclasses.replace(
                j,
                offset=tuple(2.54 * o for o in j.offset),
                end_sites=tuple(tuple(2.54 * v for v in e) for e in j.end_sites),
            )
            for j in skel.joints
        ),
        skel.channels,
    )
    w, w2 = F.joint_weights(skel), F.joint_weights(scaled)
    assert all(w2[j] == pytest.approx(w[j]) for j in w)
    raw, raw2 = F.joint_weights(skel, normalize=False), F.joint_weights(scaled, normalize=False)
    assert raw2["lfemur"] == pytest.approx(2.54**2 * raw["lfemur"])
    assert raw["root"] == pytest.approx(
        sum(m * float(np.sum(x**2)) for _, m, x in F._weights.segment_masses(skel, F.body_map(skel)))
    )
    assert sum(m for _, m, _ in F._weights.segment_masses(skel, F.body_map(skel))) == pytest.approx(1.0)


@needs_cmu
def test_est_weights_on_a_real_cmu_skeleton():
    from fmdistance.io.asf import read_asf

    w = F.joint_weights(read_asf(DATA / "asfamc" / "02" / "02.asf"))
    assert w["lfemur"] > w["lhumerus"] > w["ltibia"] > w["lradius"]
    assert w["rfemur"] > w["rhumerus"] > w["rtibia"] > w["rradius"]


# ---------------------------------------------------------------------------------------------------------------
# real data: an AMC and its BVH twin


@needs_cmu
def test_29_features_of_an_amc_and_its_bvh_twin_agree():
    amc = fmdistance.profile(DATA / "asfamc" / "02" / "02_01.amc", fps=120)
    bvh = fmdistance.profile(DATA / "bvh" / "02" / "02_01.bvh", skip_frames=1)
    assert amc.n_frames == bvh.n_frames
    tab = ProfileTable.from_profiles([amc, bvh], names=["amc", "bvh"])
    x, cols = F.compute_features(tab, "29-LOG-cons-qua-unnorm")
    one_or_three = [j for j in CMU29 if sum(c.joint == j and c.kind == "rotation" for c in amc.channels) in (1, 3)]
    assert len(one_or_three) == 21
    k = [cols.index(j) for j in one_or_three]
    np.testing.assert_allclose(x[0, k], x[1, k], atol=1e-3)
    assert x[0, k].max() > 5  # they move
    x31, _ = F.compute_features(tab, "31-LOG-cons-qua-unnorm")
    np.testing.assert_allclose(x31[0, -2:], x31[1, -2:], atol=1e-3)


# ---------------------------------------------------------------------------------------------------------------
# the transformer


def pack(profiles) -> np.ndarray:
    return np.vstack([np.concatenate([p.euler, p.quaternion, p.mean_pose]) for p in profiles])


@pytest.fixture(scope="module")
def train_test():
    """48 takes to fit on (8 per class) and 24 others to classify."""
    kinds = [k for k in CLASSES for _ in range(8)]
    train = [fmdistance.profile(make_motion(k, seed=5000 + i)) for i, k in enumerate(kinds)]
    test = [fmdistance.profile(make_motion(k, seed=7000 + i)) for i, k in enumerate(CLASSES * 4)]
    return ProfileTable.from_profiles(train, labels=kinds), train, test, np.array(CLASSES * 4)


def reference_1nn(train, labels, test, name: str) -> np.ndarray:
    """1-NN labels from the reference features, normalised on the training takes for -norm sets."""
    a, b = reference_matrix(train, name), reference_matrix(test, name)
    if name.endswith("-norm"):
        mean, sd = a.mean(axis=0), a.std(axis=0)
        sd = np.where(sd > 1e-12 * np.maximum(1, abs(mean)), sd, 1.0)
        a, b = (a - mean) / sd, (b - mean) / sd
    d = ((b[:, None, :] - a[None, :, :]) ** 2).sum(axis=2)
    return np.asarray(labels)[np.argmin(d, axis=1)]


@pytest.mark.parametrize(
    ("feature_set", "at_least", "at_most"),
    [("4-LOG-cons-qua-norm", 0.6, 0.9), ("29-LOG-est-qua-norm", 0.8, 1.0), ("61-LOG-cons-nqua-norm", 0.9, 1.0)],
)
def test_pipeline_classifies_synthetic_takes(feature_set, at_least, at_most, train_test):
    """The scikit-learn pipeline predicts what a 1-NN on the reference features predicts, and is as
    accurate as the feature set allows: 4 numbers per take confuse some classes, 61 hardly any."""
    table, train, test, truth = train_test
    clf = make_pipeline(F.FMDistance(feature_set=feature_set), KNeighborsClassifier(1))
    clf.fit(table, table.labels)
    predicted = clf.predict(test)
    assert predicted.tolist() == reference_1nn(train, table.labels, test, feature_set).tolist()
    accuracy = np.mean(predicted == truth)
    assert at_least <= accuracy <= at_most, accuracy
    # the same through packed arrays (the default skeleton is the standard CMU one, same layout)
    clf_a = make_pipeline(F.FMDistance(feature_set=feature_set), KNeighborsClassifier(1))
    clf_a.fit(pack(train), table.labels)
    assert list(clf_a.predict(pack(test))) == list(predicted)


def table_profiles(table):
    skel = table.skeletons[table.meta.skeleton[0]]
    return [
        fmdistance.EnergyProfile(
            skel,
            table.euler[i],
            table.quaternion[i],
            table.mean_pose[i],
            100,
            120.0,
            "file",
            up_axis=table.meta.up_axis[i],
        )
        for i in range(len(table))
    ]


def test_transformer_fitted_attributes(table):
    fm = F.FMDistance(feature_set="31-LOG-est-qua-norm")
    with pytest.raises(NotFittedError):
        fm.transform(table)
    assert fm.fit(table) is fm
    assert fm.spec_.name == "31-LOG-est-qua-norm" and fm.skeleton_signature_ is None
    assert list(fm.get_feature_names_out()) == CMU29 + ["root_horizontal", "root_vertical"]
    assert fm.mean_.shape == fm.scale_.shape == (31,) and not hasattr(fm, "n_features_in_")
    fm.set_output(transform="pandas")
    df = fm.transform(table)
    assert list(df.columns) == list(fm.get_feature_names_out())
    fm = F.FMDistance(feature_set="62-LIN-cons-nqua-unnorm").fit(table)
    assert np.all(fm.mean_ == 0) and np.all(fm.scale_ == 1)
    assert fm.skeleton_signature_ == table.meta.skeleton[0]
    with pytest.raises(F.FeatureSetError):
        fm.set_params(feature_set="61-LOG-cons-nqua-norm").transform(table)


def test_array_mode_behaves_like_an_estimator(profiles, table):
    X = pack(table_profiles(table))
    fm = F.FMDistance(feature_set="62-LOG-est-qua-norm")
    z = fm.fit_transform(X)
    assert fm.n_features_in_ == 186 and z.dtype == np.float64
    # the array mode equals the table mode for the same profiles (up axis y for all: the array has one)
    same = [dataclasses.replace(p, up_axis="y") for p in profiles]
    np.testing.assert_allclose(z, F.FMDistance(feature_set="62-LOG-est-qua-norm").fit_transform(same), atol=1e-12)
    np.testing.assert_allclose(fm.transform(X.astype(np.float32)), fm.transform(X), atol=1e-4)
    np.testing.assert_allclose(fm.transform(X[::-1]), z[::-1])  # order invariance
    np.testing.assert_allclose(np.vstack([fm.transform(X[i : i + 1]) for i in range(len(X))]), z)  # subsets
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(fm)).transform(X), z)
    np.testing.assert_array_equal(clone(fm).fit(X).transform(X), z)  # idempotent, clone keeps parameters
    np.testing.assert_array_equal(fm.transform(X.tolist()), z)  # lists of lists
    with pytest.raises(ValueError, match="3 x 62 = 186 columns"):
        F.FMDistance().fit(X[:, :-1])
    with pytest.raises(ValueError, match="features"):
        fm.transform(X[:, :-3])
    bad = X.copy()
    bad[0, 5] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        fm.transform(bad)
    bad[0, 5] = -1.0
    with pytest.raises(ValueError, match=">= 0"):
        fm.transform(bad)
    bad = X.copy()
    bad[0, -1] = -1.0  # a mean pose may be negative (and 62-LOG does not use it)
    np.testing.assert_array_equal(fm.transform(bad), z)


def test_array_mode_other_skeleton_and_up_axis(twins):
    skel = twins[0].skeleton
    X = pack(twins)
    fm = F.FMDistance(feature_set="61-LIN-cons-nqua-unnorm", skeleton=skel, up_axis="z").fit(X)
    zup = [dataclasses.replace(p, up_axis="z") for p in twins]
    np.testing.assert_allclose(fm.transform(X), reference_matrix(zup, "61-LIN-cons-nqua-unnorm"), rtol=1e-12)
    with pytest.raises(FMDistanceError, match="up_axis"):
        F.FMDistance(skeleton=skel, up_axis="w").fit(X)


def test_float32_noise_on_a_still_joint_is_not_a_difference():
    """The same take from two exporters: one writes a still joint's energy as exact zeros, the other
    (float32 storage: FBX, glTF) as about 1e-11. The z-normalisation must treat that column as constant,
    not blow the noise up to whole standard deviations (it did: distance 4.2 between a GLB and its BVH)."""
    takes = [fmdistance.profile(make_motion(k, seed=s)) for k in ("walk", "run", "kick") for s in (1, 2)]
    chans = takes[0].skeleton.channels
    joint = chans[[c.kind for c in chans].index("rotation", 9)].joint  # a joint below the root, held still
    still = [i for i, c in enumerate(chans) if c.joint == joint and c.kind == "rotation"]
    for p in takes:
        p.quaternion[still] = 0.0
        p.euler[still] = 0.0
    noisy = takes[0].quaternion.copy()
    noisy[still] = 3e-11 * np.arange(1, len(still) + 1)  # float32 rounding where the others hold zeros
    copy = dataclasses.replace(takes[0], quaternion=noisy, euler=takes[0].euler.copy())
    table = ProfileTable.from_profiles([*takes, copy], names=[f"t{i}" for i in range(len(takes))] + ["copy"])
    for fs in ("61-LOG-cons-qua-norm", "31-LOG-cons-qua-norm", "plus-LOG-cons-qua-norm"):
        z = F.FMDistance(feature_set=fs).fit_transform(table)
        assert np.linalg.norm(z[-1] - z[0]) < 1e-4, fs  # the copy is the take
        assert np.linalg.norm(z[1] - z[0]) > 0.1, fs  # while real differences stay
