"""Property tests (hypothesis): ``nearest`` against a brute-force sort, and the readers against the
writers on skeletons and values drawn at random."""

from __future__ import annotations

import math

import fmdistance
import numpy as np
import pytest
from fmdistance.io.cmu import asf_text
from fmdistance.io.writers import write_amc, write_bvh
from fmdistance.motion import Channel, Joint, Motion, Skeleton
from fmdistance.search import nearest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

SETTINGS = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


# --------------------------------------------------------------------------- nearest


@st.composite
def tied_library(draw):
    """Small integer coordinates (many exact ties), some rows repeated, a k from 1 to n."""
    n = draw(st.integers(1, 30))
    d = draw(st.integers(1, 4))
    X = draw(arrays(np.float64, (n, d), elements=st.integers(-2, 2).map(float)))
    exclude_self = draw(st.booleans()) and n >= 2
    k = draw(st.integers(1, n - 1 if exclude_self else n))
    return X, k, exclude_self


@SETTINGS
@given(tied_library())
def test_nearest_equals_a_brute_force_sort(case):
    X, k, exclude_self = case
    idx, dist = nearest(X, X, k, exclude_self=exclude_self)
    for i, q in enumerate(X):
        d2 = ((X - q) ** 2).sum(axis=1)  # exact on small integers
        order = sorted((j for j in range(len(X)) if not (exclude_self and j == i)), key=lambda j: (d2[j], j))[:k]
        assert idx[i].tolist() == order
        np.testing.assert_array_equal(dist[i], np.sqrt(d2[order]))


@SETTINGS
@given(
    base=arrays(np.float64, st.tuples(st.integers(1, 12), st.integers(1, 8)),
                elements=st.floats(-1e3, 1e3, allow_nan=False, width=64)),  # fmt: skip
    picks=st.lists(st.integers(0, 11), min_size=2, max_size=40),
    k=st.integers(1, 40),
    q=st.integers(0, 11),
)
def test_copies_of_a_row_tie_and_come_in_index_order(base, picks, k, q):
    """Real values: the same row several times over has one distance to every query."""
    rows = [p % len(base) for p in picks]
    X = base[rows]
    k = min(k, len(X))
    query = base[q % len(base)][None, :] + 0.25
    idx, dist = nearest(X, query, k)
    got = idx[0].tolist()
    assert len(set(got)) == k and np.all(np.diff(dist[0]) >= 0)
    for a, b in zip(got[:-1], got[1:], strict=True):
        if rows[a] == rows[b]:
            assert a < b and dist[0][got.index(a)] == dist[0][got.index(b)]
    # what is left out is no nearer than the last one returned
    left = [j for j in range(len(X)) if j not in got]
    if left:
        d_left = np.sqrt(((X[left] - query) ** 2).sum(axis=1))
        assert np.all(d_left >= dist[0][-1] * (1 - 1e-12))
        # and a copy of a returned row is only left out behind copies with lower indices
        for j in left:
            same = [g for g in got if rows[g] == rows[j]]
            assert all(g < j for g in same)


# --------------------------------------------------------------------------- readers and writers

AXES = "xyz"


@st.composite
def bvh_skeleton(draw):
    """A random joint tree: the root translates and rotates, other joints rotate about 0 to 3 axes
    in any order (a few translate too); every leaf has an End Site."""
    n = draw(st.integers(1, 7))
    parents = [None] + [draw(st.integers(0, i - 1)) for i in range(1, n)]
    offset = st.tuples(*[st.floats(-50, 50, allow_nan=False).map(lambda v: round(v, 3))] * 3)
    channels: list[Channel] = []
    joints = []
    for i in range(n):
        name = f"j{i}"
        cols = []
        moves = i == 0 or draw(st.integers(0, 9)) == 0
        if moves:
            for a in AXES:
                cols.append(len(channels))
                channels.append(Channel(name, "translation", a))
        order = "".join(draw(st.permutations("XYZ"))[: draw(st.integers(0 if i else 1, 3))])
        for a in order:
            cols.append(len(channels))
            channels.append(Channel(name, "rotation", a.lower()))
        ends = (draw(offset),) if i not in parents[1:] else ()
        joints.append(Joint(name, parents[i], (0.0, 0.0, 0.0) if i == 0 else draw(offset), tuple(cols), order, ends))
    return Skeleton(tuple(joints), tuple(channels))


@st.composite
def bvh_motion(draw):
    skel = draw(bvh_skeleton())
    frames = draw(st.integers(1, 12))
    values = draw(arrays(np.float64, (frames, len(skel.channels)),
                         elements=st.floats(-1e4, 1e4, allow_nan=False, width=64)))  # fmt: skip
    fps = draw(st.sampled_from([24.0, 30.0, 60.0, 120.0, 240.0]))
    return Motion(channels=values, skeleton=skel, fps=fps, fps_source="argument")


def rounded(x: np.ndarray, places: int = 6) -> np.ndarray:
    """What a reader must give back for values a writer printed with ``places`` decimals."""
    return np.vectorize(lambda v: float(f"{v:.{places}f}"))(x)


@SETTINGS
@given(m=bvh_motion())
def test_bvh_round_trip(m, tmp_path_factory):
    path = write_bvh(tmp_path_factory.mktemp("bvh") / "take.bvh", m)
    back = fmdistance.read(path)

    def tree(skel):  # joint -> (parent, rotation order, offset, end sites): BVH keeps joints depth first
        names = skel.joint_names
        return {j.name: (None if j.parent is None else names[j.parent], j.rotation_order, j.offset, j.end_sites)
                for j in skel.joints}  # fmt: skip

    got, want = tree(back.skeleton), tree(m.skeleton)
    assert got.keys() == want.keys()
    for name, (parent, order, offset, ends) in want.items():
        assert got[name][:2] == (parent, order)
        np.testing.assert_allclose(got[name][2], offset, atol=1e-6)
        np.testing.assert_allclose(np.reshape(got[name][3], (-1, 3)), np.reshape(ends, (-1, 3)), atol=1e-6)
    assert back.n_frames == m.n_frames and back.fps == pytest.approx(m.fps, rel=1e-9)
    # the same channels (the writer puts translations first), the printed values exactly
    assert sorted(back.skeleton.channel_names) == sorted(m.skeleton.channel_names)
    where = [back.skeleton.channel_names.index(c) for c in m.skeleton.channel_names]
    np.testing.assert_array_equal(back.channels[:, where], rounded(m.channels))


_ASF = asf_text(name="property-test")


@SETTINGS
@given(
    frames=st.integers(1, 10),
    data=st.data(),
    unit=st.sampled_from(["deg", "rad"]),
)
def test_amc_round_trip(frames, data, unit, tmp_path_factory):
    from fmdistance.io.asf import parse_asf

    asf_src = _ASF if unit == "deg" else _ASF.replace("angle deg", "angle rad")
    skel = parse_asf(asf_src, path="<test>").skeleton
    values = data.draw(arrays(np.float64, (frames, len(skel.channels)),
                              elements=st.floats(-1e3, 1e3, allow_nan=False, width=64)))  # fmt: skip
    folder = tmp_path_factory.mktemp("amc")
    (folder / "07.asf").write_text(asf_src)
    m = Motion(channels=values, skeleton=skel, fps=120.0, fps_source="argument")
    back = fmdistance.read(write_amc(folder / "07_01.amc", m, precision=9), fps=120)
    assert back.skeleton.channel_names == skel.channel_names and back.skeleton.angle_unit == unit
    np.testing.assert_array_equal(back.channels, rounded(values, 9))
    assert back.n_frames == frames and math.isclose(back.fps, 120.0)
