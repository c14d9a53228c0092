"""The rig layer on rigs built in code (BVH text of the usual conventions, nonsense names, a crab, dogs)
and on the shared CMU files: joint maps, humanoid or not, feature sets across rigs, est weights that do
not depend on the file format, the mapping file, and the command line."""

from __future__ import annotations

import dataclasses
import glob
import io
import json
import os
import warnings

import fmdistance
import numpy as np
import pytest
import rigs
from conftest import DATA, needs_cmu
from fmdistance import features as F
from fmdistance.cli import EXIT_INPUT, EXIT_OK, main
from fmdistance.errors import FMDistanceError, FMDistanceWarning
from fmdistance.io.cmu import standard_skeleton
from fmdistance.rig import map_rig, rest_pose
from fmdistance.table import ProfileTable

pytest.importorskip("sklearn", reason="the feature transformer needs scikit-learn")


def run(argv):
    out = io.StringIO()
    try:
        rc = main(argv, out=out)
    except SystemExit as e:
        rc = e.code
    return rc, out.getvalue()


def no_twist(role: str, axis: str, t: np.ndarray, seed: int = 0) -> np.ndarray:
    """The default motion of a role, still for twist bones (so merged twist bones add nothing)."""
    if "#" in role:
        return np.zeros_like(t)
    rng = np.random.default_rng([seed, sum(map(ord, role)) * 7 + ord(axis)])
    amp, f, ph = rng.uniform(5, 30), rng.uniform(0.3, 2.0), rng.uniform(0, 2 * np.pi)
    return amp * np.sin(2 * np.pi * f * t + ph)


def rig_file(tmp_path, name: str, rig, **kw):
    return rigs.write_rig(tmp_path / f"{name}.bvh", rig, z_up=name in rigs.Z_UP, **kw)


@pytest.fixture(scope="module")
def rig_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("rigs")


def expected(role: str) -> str | None:
    return rigs.EXPECTED.get(role.split("#")[0])


# ---------------------------------------------------------------------------------------------------------------
# names


@pytest.mark.parametrize("convention", sorted(rigs.CONVENTIONS))
def test_names_map_every_convention(convention, rig_dir):
    rig = rigs.CONVENTIONS[convention]
    m = fmdistance.read(rig_file(rig_dir, convention, rig))
    rm = map_rig(m.skeleton)
    assert rm.humanoid, rm.reason
    for j in rig:
        if j.role == "x":
            continue
        got = rm[j.name]
        assert got.canonical == expected(j.role), (j.name, got)
        side = {"L": "left", "R": "right"}.get(j.role[0]) if j.role[1:2] == "." else None
        bm = F.body_map(m.skeleton)
        assert bm[j.name].side == (side or "centre"), j.name
    assert dict(rm.core)["left thigh"] is not None and rm.missing_core == ()


def test_rigify_and_unreal_details(rig_dir):
    rm = map_rig(fmdistance.read(rig_file(rig_dir, "rigify", rigs.RIGIFY)).skeleton)
    # the neck and head are named as spine bones: the tree tells them apart
    assert [rm[f"DEF-spine.{k:03d}"].canonical for k in (4, 5, 6)] == ["lowerneck", "upperneck", "head"]
    assert rm["DEF-spine.006"].source == "topology"
    assert rm["DEF-thigh.L.001"].canonical == "lfemur"  # a split thigh is summed with the thigh
    assert rm.unmapped == ("DEF-breast.L",) and "breast" in rm["DEF-breast.L"].note
    rm = map_rig(fmdistance.read(rig_file(rig_dir, "unreal", rigs.UNREAL)).skeleton)
    assert rm["upperarm_twist_01_l"].canonical == "lhumerus" and rm["thigh_twist_01_r"].canonical == "rfemur"
    assert rm.unmapped == ("ik_hand_root",)


@pytest.mark.parametrize(
    "name",
    [
        "LEFTUPLEG", "leftupleg", "left_up_leg", "Left-UpLeg", "l_thigh", "L.Thigh", "thigh_L", "Thigh.L",
        "Armature|LeftUpLeg", "mixamorig1:LeftUpLeg", "CC_Base_L_Thigh", "DEF-thigh.L", "Bip001 L Thigh",
        "UpperLeg_L", "LeftUpperLeg", "upperleg_l", "lThigh", "LeftUpLeg_jnt",
    ],
)  # fmt: skip
def test_case_prefix_and_separator_variations(name):
    bm = F.placement_for_names(["Hips", name])
    assert bm[name].canonical == "lfemur" and bm[name].side == "left"


def test_a_prefix_shared_by_every_joint_is_dropped(rig_dir):
    # MotionBuilder's 'Character1_' (the HumanIK rig has it); here on the Unity names too
    rig = [dataclasses.replace(j, name="Rig_" + j.name, parent="Rig_" + j.parent if j.parent else None)
           for j in rigs.UNITY]  # fmt: skip
    rm = map_rig(fmdistance.read(rig_file(rig_dir, "prefixed", rig)).skeleton)
    assert rm["Rig_LeftUpperLeg"].canonical == "lfemur" and rm["Rig_Head"].canonical == "head" and rm.humanoid


# ---------------------------------------------------------------------------------------------------------------
# topology

_CORE_ROLES = {"hips", "spine0", "spine1", "spine2", "neck", "neck1", "head", "clav", "arm", "fore", "hand", "up",
               "leg", "foot", "toe", "palm"}  # fmt: skip


@pytest.mark.parametrize("convention", ["mixamo", "smpl", "humanik", "unreal", "unity", "rigify", "suffix"])
def test_topology_maps_nonsense_names(convention, rig_dir):
    rig = rigs.scrambled(rigs.CONVENTIONS[convention])
    rm = map_rig(fmdistance.read(rig_file(rig_dir, f"scrambled-{convention}", rig)).skeleton)
    assert rm.humanoid and "hips" in rm.topology
    checked = 0
    for j in rig:
        base = j.role.split("#")[0]
        if j.role != "x" and base.split(".")[-1] in _CORE_ROLES:
            assert rm[j.name].canonical == expected(j.role), (j.name, j.role, rm[j.name])
            checked += 1
    assert checked >= 20
    if convention == "mixamo":  # with several fingers: the thumb and the one next to it
        by_role = {j.role: j.name for j in rig}
        assert rm[by_role["L.thumb1"]].canonical == "lthumb" and rm[by_role["R.index1"]].canonical == "rfingers"


def _placed(rig, transform):
    return {j.name: transform(rigs.position(j.role)) for j in rig if j.role != "x"}


@pytest.mark.parametrize(
    ("how", "swapped"),
    [
        ("facing -Z (turned half round)", False),
        ("mirrored (left and right swapped)", True),
        ("lying on its back, Z up", False),
    ],
)
def test_topology_left_and_right_from_the_feet(how, swapped, rig_dir):
    rig = rigs.scrambled(rigs.MIXAMO)
    transform = {
        "facing -Z (turned half round)": lambda p: np.array([-p[0], p[1], -p[2]]),
        "mirrored (left and right swapped)": lambda p: np.array([-p[0], p[1], p[2]]),
        "lying on its back, Z up": lambda p: np.array([p[0], -p[2], p[1]]),
    }[how]
    rm = map_rig(fmdistance.read(rig_file(rig_dir, "turned", rig, positions=_placed(rig, transform))).skeleton)
    for j in rig:
        c = expected(j.role)
        if c and j.role.split(".")[-1] in ("up", "arm", "foot"):
            want = ({"l": "r", "r": "l"}[c[0]] + c[1:]) if swapped else c
            assert rm[j.name].canonical == want, (how, j.name)


def test_names_with_a_side_orient_the_tree(rig_dir):
    # nonsense names, but the arms say their side: the tree follows them even when mirrored
    rig = rigs.scrambled(rigs.MIXAMO)
    names = {j.role: j.name for j in rig}
    rename = {names["L.arm"]: "LeftArm", names["R.arm"]: "RightArm"}
    rig = [dataclasses.replace(j, name=rename.get(j.name, j.name), parent=rename.get(j.parent, j.parent)) for j in rig]
    pos = _placed(rig, lambda p: np.array([-p[0], p[1], p[2]]))
    pos = {rename.get(k, k): v for k, v in pos.items()}
    rm = map_rig(fmdistance.read(rig_file(rig_dir, "hinted", rig, positions=pos)).skeleton)
    assert rm["LeftArm"].canonical == "lhumerus" and rm[names["L.up"]].canonical == "lfemur"


# ---------------------------------------------------------------------------------------------------------------
# humanoid or not


def test_crab_and_dogs_are_not_humanoid(rig_dir):
    joints, pos = rigs.crab()
    rm = map_rig(fmdistance.read(rig_file(rig_dir, "crab", joints, positions=pos)).skeleton)
    assert not rm.humanoid and "only 3 of the 11 core joints" in rm.reason and "failed" in rm.topology
    joints, pos = rigs.quadruped()
    rm = map_rig(fmdistance.read(rig_file(rig_dir, "dog", joints, positions=pos)).skeleton)
    assert not rm.humanoid and "quadruped" in rm.topology
    joints, pos = rigs.quadruped("biped")  # Biped names on a dog: the rest pose gives it away
    rm = map_rig(fmdistance.read(rig_file(rig_dir, "dog-biped", joints, positions=pos)).skeleton)
    assert not rm.humanoid and "11 of the 11" in rm.reason and "quadruped" in rm.reason
    assert "leave it out" in rm.summary() and "59, 61, 62" in rm.summary()


def test_a_rest_pose_that_is_no_body_is_not_held_against_names():
    # every offset along +Y (offsets written along each bone's own axis): names decide
    names = [j.name for j in rigs.MIXAMO]
    parents = [names.index(j.parent) if j.parent else None for j in rigs.MIXAMO]
    joints = tuple(fmdistance.Joint(n, p, (0.0, 10.0, 0.0) if p is not None else (0.0, 0.0, 0.0))
                   for n, p in zip(names, parents, strict=True))  # fmt: skip
    rm = map_rig(fmdistance.Skeleton(joints, ()))
    assert rm.humanoid and "not upright" in rm.reason


# ---------------------------------------------------------------------------------------------------------------
# feature sets on other rigs


@pytest.fixture(scope="module")
def takes(rig_dir):
    """Profiles of the same two motions (seeds 1 and 2) on several rigs, twist bones still."""
    out = {}
    for conv in ("mixamo", "unreal", "smpl", "unity"):
        for seed in (1, 2):
            f = rig_file(rig_dir, f"{conv}-{seed}", rigs.CONVENTIONS[conv],
                         motion_of=lambda r, a, t, s=seed: no_twist(r, a, t, s))  # fmt: skip
            out[conv, seed] = fmdistance.profile(f)
    return out


def table_of(profiles, names):
    return ProfileTable.from_profiles(profiles, names=names)


def test_a_library_of_one_rig_uses_its_own_joints(takes):
    ps = [takes["unreal", 1], takes["unreal", 2]]
    moving = list(dict.fromkeys(c.joint for c in ps[0].skeleton.channels if c.kind == "rotation"))
    x, cols = F.compute_features(ps, "31-LOG-cons-qua-unnorm")
    assert cols == moving + ["root_horizontal", "root_vertical"] and "ik_hand_root" in cols
    fm = F.FMDistance(feature_set="29-LOG-est-qua-norm").fit(ps)
    assert fm.layout_.mode == "own" and fm.notes_ == []
    # 3/4 leave the joint the map cannot place out, with a note; warn also warns; error stops
    fm = F.FMDistance(feature_set="4-LOG-cons-qua-norm").fit(ps)
    assert any("ik_hand_root" in n and "left out" in n for n in fm.notes_)
    with pytest.warns(FMDistanceWarning, match="ik_hand_root"):
        F.compute_features(ps, "4-LOG-cons-qua-norm", unmapped="warn")
    with pytest.raises(F.FeatureSetError, match="ik_hand_root") as e:
        F.compute_features(ps, "3-LOG-cons-qua-norm", unmapped="error")
    assert "body_map=FILE" in str(e.value) and "unmapped='warn'" not in str(e.value)


CROSS = [n for n in F.FEATURE_SETS if F.parse_feature_set(n).cross_skeleton and "-cons-" in n]


@pytest.mark.parametrize("name", CROSS)
def test_the_same_motion_on_two_rigs_has_the_same_features(name, takes):
    ps = [takes["mixamo", 1], takes["mixamo", 2], takes["unreal", 1], takes["unreal", 2]]
    x, cols = F.compute_features(table_of(ps, ["m1", "m2", "u1", "u2"]), name)
    np.testing.assert_allclose(x[:2], x[2:], rtol=1e-9, atol=1e-9)
    assert not np.allclose(x[0], x[1])  # the two motions differ
    if F.parse_feature_set(name).kind == "per_joint":
        assert "lfemur" in cols and "upperneck" not in cols  # neither rig has an upper neck


def test_rigs_are_compared_on_the_joints_all_have(takes):
    ps = [takes["mixamo", 1], takes["smpl", 1], takes["mixamo", 2], takes["smpl", 2]]
    tab = table_of(ps, ["m1", "s1", "m2", "s2"])
    fm = F.FMDistance(feature_set="29-LOG-cons-qua-norm").fit(tab)
    cols = list(fm.get_feature_names_out())
    for c in ("lthumb", "lfingers", "lhand", "upperneck"):
        assert c not in cols
    assert {"root", "lfemur", "rradius", "lwrist", "head", "thorax"} <= set(cols)
    note = " ".join(fm.notes_)
    assert "lthumb (not in rig" in note and "lhand (not in rig" in note
    assert "/smpl-1.bvh" in note and "/mixamo-1.bvh" in note
    x = fm.transform(tab)
    np.testing.assert_allclose(x[0], x[1], atol=1e-9)  # same motion, same joints compared
    with pytest.raises(F.FeatureSetError, match="lthumb"):
        F.compute_features(tab, "31-LOG-cons-qua-norm", unmapped="error")
    with pytest.warns(FMDistanceWarning, match="compared on the"):
        F.compute_features(tab, "3-LOG-cons-qua-norm", unmapped="warn")
    # a fitted cross-rig transformer takes a third rig only if it has every joint it compares
    assert fm.transform([takes["unity", 1]]).shape == (1, len(cols))


def test_a_transformer_of_one_rig_refuses_another(takes):
    fm = F.FMDistance(feature_set="31-LOG-cons-qua-norm").fit([takes["mixamo", 1], takes["mixamo", 2]])
    with pytest.raises(F.FeatureSetError, match="own joints"):
        fm.transform([takes["smpl", 1]])


# ---------------------------------------------------------------------------------------------------------------
# non-humanoid takes in a library


@pytest.fixture(scope="module")
def zoo(rig_dir, takes):
    joints, pos = rigs.crab()
    crabs = [fmdistance.profile(rig_file(rig_dir, f"crab-{s}", joints, positions=pos, seed=s)) for s in (1, 2, 3)]
    ps = [takes["mixamo", 1], takes["mixamo", 2], takes["unreal", 1], takes["unreal", 2], *crabs]
    labels = ["a", "b", "a", "b", "crab", "crab", "crab"]
    return ProfileTable.from_profiles(ps, labels=labels, names=["m1", "m2", "u1", "u2", "c1", "c2", "c3"])


def test_body_part_and_per_joint_sets_leave_non_humanoid_takes_out(zoo):
    from fmdistance.analysis import outliers, sweep
    from fmdistance.evaluation import leave_one_out
    from fmdistance.search import MotionSearch

    with pytest.raises(F.FeatureSetError, match=r"not humanoid: rig \w+ \(3 entries, e.g. \w+/crab-1.bvh\)") as e:
        F.compute_features(zoo, "31-LOG-cons-qua-norm")
    assert "skeleton=SIG" in str(e.value) and "59, 61, 62" in str(e.value)
    sub, kept, notes = F.select_entries(zoo, "4-LOG-est-qua-norm")
    assert kept.tolist() == [0, 1, 2, 3] and "3 take(s)" in notes[0] and "/crab-1.bvh" in notes[0]
    assert F.select_entries(zoo, "61-LOG-cons-nqua-norm")[1].tolist() == list(range(7))
    s = MotionSearch(feature_set="29-LOG-cons-qua-norm").fit(zoo)
    assert len(s.table_) == 4 and "not humanoid" in " ".join(s.notes_)
    assert s.query(0, k=1)["name"].tolist() == ["u1"]  # the same motion on the other rig
    with pytest.raises(FMDistanceError, match="not searched"):
        s.query(5)
    r = leave_one_out(zoo, "3-LOG-cons-qua-norm")
    assert r.n == 4 and r.errors == 0 and "not humanoid" in " ".join(r.notes)
    sw = sweep(zoo, ["31-LOG-cons-qua-norm", "61-LOG-cons-qua-norm"])
    assert sw.result("31-LOG-cons-qua-norm").n == 4 and "61-LOG-cons-qua-norm" in sw.skipped
    assert sw.subsets["31-LOG-cons-qua-norm"].tolist() == [0, 1, 2, 3] and sw.notes
    top = outliers(zoo, 3, feature_set="4-LOG-cons-qua-norm", k=1)
    assert not set(top["name"]) & {"c1", "c2", "c3"} and top.attrs["notes"]
    # within its own rig the crab is compared channel by channel
    crabs = zoo.subset([4, 5, 6])
    assert F.compute_features(crabs, "61-LOG-cons-nqua-norm")[0].shape[0] == 3
    with pytest.raises(F.FeatureSetError, match="no entry is humanoid"):
        F.select_entries(crabs, "31-LOG-cons-qua-norm")


def test_search_for_a_query_of_another_rig_compares_on_common_joints(takes, tmp_path):
    from fmdistance.search import MotionSearch, restrict_for_query

    lib = table_of([takes["mixamo", 1], takes["mixamo", 2]], ["m1", "m2"])
    tab, q, note = restrict_for_query(lib, "29-LOG-cons-qua-norm", takes["unreal", 2])
    assert tab is lib and q is takes["unreal", 2] and "not in the library" in note  # the library alone
    res = MotionSearch(feature_set="29-LOG-cons-qua-norm").fit(tab).query(q, k=2)
    assert res["name"].tolist()[0] == "m2"
    joints, pos = rigs.crab()
    crab = fmdistance.profile(rigs.write_rig(tmp_path / "crab-q.bvh", joints, positions=pos))
    with pytest.raises(FMDistanceError, match="not humanoid"):
        restrict_for_query(lib, "3-LOG-cons-qua-norm", crab)


# ---------------------------------------------------------------------------------------------------------------
# the mapping file


def test_mapping_file_maps_a_rig_nothing_else_can(rig_dir, tmp_path):
    # nonsense names and no rest pose: neither names nor the tree can say anything
    rig = rigs.scrambled(rigs.SUFFIX)
    zero = {j.name: np.zeros(3) for j in rig}
    f = rig_file(rig_dir, "blind", rig, positions=zero)
    skel = fmdistance.read(f).skeleton
    assert not map_rig(skel).humanoid
    csv = tmp_path / "map.csv"
    rows = ["joint,canonical"] + [f"{j.name},{expected(j.role) or ''}" for j in rig if j.role != "spine0"]
    rows.append("j01,")  # the spine: left out on purpose
    csv.write_text("\n".join(rows) + "\n")
    bm = F.body_map(skel, csv)
    assert bm.humanoid and bm["j06"].canonical == expected(rig[6].role) and "j01" in bm.ignored
    assert bm["j06"].source == "override" and bm.unplaced == ()
    js = tmp_path / "map.json"
    js.write_text(json.dumps({j.name: expected(j.role) for j in rig if j.role != "spine0"} | {"j01": None}))
    assert F.body_map(skel, js).placements == bm.placements
    p = fmdistance.profile(f)
    x, cols = F.compute_features([p, p], "4-LOG-cons-qua-norm", body_map=csv)
    assert x.shape == (2, 4)
    # patterns: exact names win, patterns apply in file order
    pat = tmp_path / "pat.csv"
    pat.write_text("joint,canonical\nj0*,\nj00,root\n")
    bm = F.body_map(skel, pat)
    assert bm["j00"].canonical == "root" and "j02" in bm.ignored and "j10" not in bm.ignored


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("joint\nWing\n", "must have joint and canonical"),
        ("joint,canonical\nWing,wing\n", "not a CMU joint"),
        ("joint,canonical\nWing,lfemur\nWing,ltibia\n", "map.csv:3: joint 'Wing' is listed twice"),
        ("joint,canonical,upper_lower\nWing,lfemur,upper\n", "missing"),
    ],
)
def test_mapping_file_errors_name_the_line(tmp_path, text, match):
    f = tmp_path / "map.csv"
    f.write_text(text)
    with pytest.raises(F.FeatureSetError, match=match):
        F.load_body_map_overrides(f)


# ---------------------------------------------------------------------------------------------------------------
# est weights: lengths that do not depend on the file format


def _bvh_conversion(skel):
    """The skeleton as the CMU BVH converter writes it: the thorax and wrist bones lose their length."""
    names = skel.joint_names
    lose = {names.index(n) for n in ("thorax", "lwrist", "rwrist")}
    joints = tuple(
        dataclasses.replace(j, offset=(0.0, 0.0, 0.0)) if j.parent in lose else j for j in skel.joints
    )
    return dataclasses.replace(skel, joints=joints)


def test_lost_bones_are_put_back_from_body_proportions():
    skel = standard_skeleton().skeleton
    # a body of other proportions: longer arms, shorter spine (each chain scaled as a whole)
    factor = {"humerus": 1.2, "radius": 1.2, "wrist": 1.2, "hand": 1.2, "fingers": 1.2, "thumb": 1.2,
              "lowerback": 0.9, "upperback": 0.9, "thorax": 0.9}  # fmt: skip
    bones = {}
    for i, j in enumerate(skel.joints):
        for k in skel.joints:
            if k.parent == i:
                base = j.name[1:] if j.name[:1] in "lr" and j.name[1:] in factor else j.name
                bones[k.name] = factor.get(base, 1.0)
    scaled = [dataclasses.replace(j, offset=tuple(bones.get(j.name, 1.0) * o for o in j.offset)) for j in skel.joints]
    body = dataclasses.replace(skel, joints=tuple(scaled))
    lossy = _bvh_conversion(body)
    rp = rest_pose(lossy, map_rig(lossy))
    assert [r[:2] for r in rp.repaired] == [("thorax", "thorax"), ("lwrist", "lwrist"), ("rwrist", "rwrist")]
    w, w2 = F.joint_weights(body), F.joint_weights(lossy)
    # equal up to the direction given to the lost thorax (the next bone's: the neck leans 3 degrees)
    assert max(abs(w2[j] - w[j]) / w[j] for j in F.CMU_ROTATING_JOINTS) < 1e-3
    assert rest_pose(body, map_rig(body)).repaired == ()


def test_an_end_joint_written_without_an_end_site_still_weighs_its_bone():
    # glTF and FBX write no end sites; where the BVH converter also put the thumb at the wrist's
    # place (zero wrist bone), the thumb has neither an offset nor an end site to measure
    body = standard_skeleton().skeleton
    bare = _bvh_conversion(body)
    bare = dataclasses.replace(bare, joints=tuple(dataclasses.replace(j, end_sites=()) for j in bare.joints))
    w, w2 = F.joint_weights(body), F.joint_weights(bare)
    for j in ("lthumb", "rthumb", "lfingers", "rfingers", "head", "ltoes", "rtoes"):
        assert 0.5 < w2[j] / w[j] < 2.0, (j, w[j], w2[j])
    repaired = {r[0] for r in rest_pose(bare, map_rig(bare)).repaired}
    assert {"lthumb", "rthumb"} <= repaired


@needs_cmu
def test_amc_and_bvh_of_the_same_body_get_the_same_est_weights():
    from fmdistance.io.amc import amc_skeleton, find_asf
    from fmdistance.io.bvh import bvh_skeleton

    worst, n = 0.0, 0
    for amc in sorted(glob.glob(str(DATA / "asfamc" / "*" / "*.amc"))):
        subject, trial = amc.split(os.sep)[-2], os.path.basename(amc)[:-4]
        bvh = DATA / "bvh" / subject / f"{trial}.bvh"
        if not bvh.exists() or find_asf(amc) is None:  # without its ASF an AMC gets the standard body
            continue
        wa = F.joint_weights(amc_skeleton(amc)[0])
        skel, _ = bvh_skeleton(bvh)
        bm = F.body_map(skel)
        assert bm.humanoid and map_rig(skel).humanoid
        wb = {bm[j].canonical: w for j, w in F.joint_weights(skel).items() if j in bm.placements and bm[j].canonical}
        worst = max(worst, max(abs(wb[c] - wa[c]) / wa[c] for c in F.CMU_ROTATING_JOINTS))
        n += 1
    assert n >= 10
    assert worst < 0.01  # 0.95 before bones lost by the converter were put back


@needs_cmu
def test_amc_and_bvh_map_to_the_same_joints_also_by_topology():
    from fmdistance.io.bvh import bvh_skeleton

    asf = fmdistance.read(DATA / "asfamc" / "02" / "02_01.amc").skeleton
    bvh, _ = bvh_skeleton(DATA / "bvh" / "02" / "02_01.bvh")
    for skel in (asf, bvh):
        rm = map_rig(skel)
        rot = {c.joint for c in skel.channels if c.kind == "rotation"}
        assert {rm[j].canonical for j in rot} >= set(F.CMU_ROTATING_JOINTS) - {None}
        renamed = {j.name: f"bone{i:02d}" for i, j in enumerate(skel.joints)}
        blind = dataclasses.replace(
            skel,
            joints=tuple(dataclasses.replace(j, name=renamed[j.name]) for j in skel.joints),
            channels=tuple(dataclasses.replace(c, joint=renamed[c.joint]) for c in skel.channels),
        )
        rb = map_rig(blind)
        assert rb.humanoid and all(rb[renamed[m.joint]].canonical == m.canonical for m in rm.joints)


# ---------------------------------------------------------------------------------------------------------------
# the command line


def test_info_prints_the_map_joint_by_joint(rig_dir):
    rc, text = run(["info", str(rig_file(rig_dir, "unreal", rigs.UNREAL))])
    assert rc == EXIT_OK
    assert "rig: humanoid: 11 of the 11 core joints map" in text
    line = [x for x in text.splitlines() if x.strip().startswith("thigh_twist_01_l ")][-1]
    assert "lfemur" in line and "lower limb" in line
    assert "ik_hand_root" in text and "not mapped" in text
    joints, pos = rigs.crab()
    rc, text = run(["info", str(rig_file(rig_dir, "crab", joints, positions=pos))])
    assert rc == EXIT_OK and "rig: not humanoid: only 3 of the 11" in text and "tree: failed: no chest" in text


def test_info_with_a_mapping_file(rig_dir, tmp_path):
    rig = rigs.scrambled(rigs.SUFFIX)
    f = rig_file(rig_dir, "blind", rig, positions={j.name: np.zeros(3) for j in rig})
    m = tmp_path / "map.csv"
    m.write_text("joint,canonical\n" + "".join(f"{j.name},{expected(j.role) or ''}\n" for j in rig))
    rc, text = run(["info", str(f), "--body-map", str(m)])
    assert rc == EXIT_OK and "rig: humanoid" in text and "mapping file" in text


@pytest.fixture(scope="module")
def zoo_library(tmp_path_factory):
    d = tmp_path_factory.mktemp("zoo")
    for conv in ("mixamo", "unreal"):
        for seed in (1, 2, 3):
            rigs.write_rig(d / "takes" / conv / f"{conv}_{seed}.bvh", rigs.CONVENTIONS[conv],
                           motion_of=lambda r, a, t, s=seed: no_twist(r, a, t, s))  # fmt: skip
    joints, pos = rigs.crab()
    for seed in (1, 2):
        rigs.write_rig(d / "takes" / "crab" / f"crab_{seed}.bvh", joints, positions=pos, seed=seed)
    lib = d / "zoo.fmd"
    rc, text = run(["index", str(d / "takes"), "-o", str(lib), "--label-pattern", r"_(?P<label>\d)\.bvh$"])
    assert rc == EXIT_OK, text
    return d, lib, text


def test_index_records_whether_each_take_is_humanoid(zoo_library):
    d, lib, text = zoo_library
    assert "note: rig" in text and "crab_1" in text and "not humanoid" in text
    e = fmdistance.open_library(lib).entries
    assert e.loc[e["name"].str.startswith("crab"), "humanoid"].tolist() == [False, False]
    assert e.loc[~e["name"].str.startswith("crab"), "humanoid"].all()
    assert e["rig"].str.contains("core joints").all()
    assert fmdistance.open_library(lib).settings["unmapped"] == "drop"
    assert "humanoid" in fmdistance.open_library(lib).groups().columns


def test_commands_leave_non_humanoid_takes_out_with_a_note(zoo_library, tmp_path):
    d, lib, _ = zoo_library
    rc, text = run(["search", "mixamo_1", "-l", str(lib), "-f", "31-LOG-cons-qua-norm", "-k", "2"])
    assert rc == EXIT_OK and "note: 31-LOG-cons-qua-norm leaves out 2 take(s)" in text
    assert "unreal_1" in text.split("nearest")[1].splitlines()[2]
    rc, text = run(["evaluate", "-l", str(lib), "-f", "4-LOG-cons-qua-norm", "-O", "json"])
    assert rc == EXIT_OK and json.loads(text)["n"] == 6 and json.loads(text)["notes"]
    rc, text = run(["sweep", "-l", str(lib), "--feature-sets", "29-LOG-cons-qua-norm", "3-LOG-est-nqua-norm"])
    assert rc == EXIT_OK and "note: body-part and per-joint sets leaves out 2 take(s)" in text
    rc, text = run(["outliers", "-l", str(lib), "-f", "31-LOG-cons-qua-norm", "-k", "1", "-n", "3"])
    assert rc == EXIT_OK and "crab" not in text.split("most unusual")[1] and "note:" in text
    rc, text = run(["report", "-l", str(lib), "-o", str(tmp_path / "rep"), "-f", "31-LOG-cons-qua-norm",
                    "--unmapped", "drop"])  # fmt: skip
    assert rc == EXIT_OK and (tmp_path / "rep" / "report.html").exists()
    # within the crab's own rig, a per-channel set works
    rc, text = run(["search", "crab_1", "-l", str(lib), "-f", "61-LOG-cons-nqua-norm", "-k", "1"])
    assert rc == EXIT_OK and "crab_2" in text


def test_unmapped_error_and_body_map_on_the_command_line(zoo_library, tmp_path, capsys):
    d, lib, _ = zoo_library
    rc, _ = run(["evaluate", "-l", str(lib), "-f", "4-LOG-cons-qua-norm", "--unmapped", "error"])
    err = capsys.readouterr().err
    assert rc == EXIT_INPUT and "ik_hand_root" in err and "--body-map" in err and "Traceback" not in err
    assert "unmapped='warn'" not in err
    m = tmp_path / "map.csv"
    m.write_text("joint,canonical\nik_hand_root,\n")
    for cmd in (["evaluate"], ["sweep", "--feature-sets", "4-LOG-cons-qua-norm"], ["outliers", "-k", "1"]):
        rc, text = run([cmd[0], "-l", str(lib), *cmd[1:], "-f" if cmd[0] != "sweep" else "--feature-sets",
                        "4-LOG-cons-qua-norm", "--body-map", str(m), "--unmapped", "error"])  # fmt: skip
        assert rc == EXIT_OK, (cmd, capsys.readouterr().err)
    rc, _ = run(["search", "unreal_1", "-l", str(lib), "-f", "3-LOG-cons-qua-norm", "--body-map", str(m),
                 "--unmapped", "error"])  # fmt: skip
    assert rc == EXIT_OK
    rc, _ = run(["evaluate", "-l", str(lib), "--unmapped", "sometimes"])
    assert rc == 2
    # the library's own mapping file and policy are the defaults
    lib2 = tmp_path / "zoo2.fmd"
    rc, text = run(["index", str(d / "takes"), "-o", str(lib2), "--body-map", str(m), "--unmapped", "error",
                    "--label-pattern", r"_(?P<label>\d)\.bvh$"])  # fmt: skip
    assert rc == EXIT_OK, text
    assert fmdistance.open_library(lib2).settings["body_map"] == str(m)
    rc, _ = run(["evaluate", "-l", str(lib2), "-f", "4-LOG-cons-qua-norm"])
    assert rc == EXIT_OK
    rc, _ = run(["index", str(d / "takes"), "-o", str(tmp_path / "zoo3.fmd"), "--unmapped", "error"])
    assert rc == EXIT_INPUT and "ik_hand_root" in capsys.readouterr().err
    assert not (tmp_path / "zoo3.fmd").exists()


def test_a_library_written_before_the_rig_columns_opens(zoo_library, tmp_path):
    import pyarrow.parquet as pq

    _, lib, _ = zoo_library
    t = pq.read_table(lib)
    old = tmp_path / "old.fmd"
    pq.write_table(t.drop_columns(["humanoid", "rig"]).replace_schema_metadata(t.schema.metadata), old)
    e = fmdistance.open_library(old).entries
    assert e["humanoid"].isna().all() and len(e) == 8


def test_unmapped_choices_agree():
    from fmdistance._argtypes import UNMAPPED_CHOICES

    assert UNMAPPED_CHOICES == F.UNMAPPED


def test_no_warning_for_a_clean_cross_rig_comparison(takes):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        F.compute_features([takes["mixamo", 1], takes["unity", 1]], "4-LOG-cons-qua-norm", unmapped="warn")
