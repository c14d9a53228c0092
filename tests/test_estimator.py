"""FMDistance as a scikit-learn estimator, on realistic wide tables.

scikit-learn's ``check_estimator`` feeds small random arrays with a few columns; FMDistance needs
packed profiles (``[euler | quaternion | mean_pose]``, 3 x K columns for a K-channel skeleton),
so each of those checks is written here again for the property it tests, on tables of generated
takes: 186 columns on the CMU skeleton and 204 on a CMU-BVH-named one. The test names say which
scikit-learn check each one stands for.
"""

from __future__ import annotations

import copy
import inspect
import pickle

import fmdistance
import numpy as np
import pandas as pd
import pytest
from fmdistance.datasets.synthetic import CLASSES, make_motion
from fmdistance.features import FMDistance
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.pipeline import make_pipeline
from sklearn.utils.validation import check_is_fitted
from test_features import bvh_style, pack

KINDS = [k for k in CLASSES for _ in range(4)]
SETS = ["61-LOG-cons-nqua-norm", "4-LIN-est-qua-unnorm", "29-LOG-est-qua-norm", "62-POS-norm"]


@pytest.fixture(scope="module")
def motions():
    return [make_motion(k, seed=300 + i, seconds=2.5) for i, k in enumerate(KINDS)]


@pytest.fixture(scope="module", params=["cmu-186", "bvh-204"])
def wide(request, motions):
    """(skeleton, X, y): 24 takes of the six classes as packed profiles."""
    if request.param == "cmu-186":
        ps = [fmdistance.profile(m) for m in motions]
        skel = None  # the default: the standard CMU skeleton, same layout as the generated one
    else:
        ps = [fmdistance.profile(bvh_style(m)) for m in motions]
        skel = ps[0].skeleton
    X = pack(ps)
    assert X.shape == (24, 186 if skel is None else 204)
    return skel, X, np.array(KINDS)


@pytest.fixture(params=SETS)
def estimator(request, wide):
    return FMDistance(feature_set=request.param, skeleton=wide[0])


def test_fit_score_takes_y(estimator, wide):
    _, X, y = wide
    assert list(inspect.signature(type(estimator).fit).parameters)[1:3] == ["X", "y"]
    np.testing.assert_array_equal(clone(estimator).fit(X, y).transform(X), clone(estimator).fit(X).transform(X))
    np.testing.assert_array_equal(clone(estimator).fit_transform(X, y), clone(estimator).fit(X).transform(X))


def test_estimators_overwrite_params(estimator, wide):
    _, X, _ = wide
    before = copy.deepcopy(estimator.get_params())
    estimator.fit(X)
    assert estimator.get_params() == before
    assert estimator.get_params()["skeleton"] is wide[0]  # the very object given


def test_dont_overwrite_parameters(estimator, wide):
    before = dict(vars(estimator))
    estimator.fit(wide[1])
    added = set(vars(estimator)) - set(before)
    assert added and all(a.endswith("_") and not a.startswith("_") for a in added), added
    assert all(vars(estimator)[k] is v for k, v in before.items())


def test_estimators_fit_returns_self(estimator, wide):
    assert estimator.fit(wide[1]) is estimator
    assert estimator.fit(wide[1], wide[2]) is estimator


def _readonly(tmp_path, X: np.ndarray) -> np.memmap:
    path = tmp_path / "X.dat"
    mm = np.memmap(path, dtype=X.dtype, mode="w+", shape=X.shape)
    mm[:] = X
    mm.flush()
    del mm
    return np.memmap(path, dtype=X.dtype, mode="r", shape=X.shape)


def test_readonly_memmap_input(estimator, wide, tmp_path):
    X = wide[1]
    ro = _readonly(tmp_path, X)
    assert not ro.flags.writeable
    z = clone(estimator).fit(ro).transform(ro)
    np.testing.assert_array_equal(z, clone(estimator).fit(X).transform(X))
    np.testing.assert_array_equal(ro, X)  # not written to


def test_n_features_in_after_fitting(estimator, wide):
    X = wide[1]
    estimator.fit(X)
    assert estimator.n_features_in_ == X.shape[1]
    with pytest.raises(ValueError, match=f"{X.shape[1]} features"):
        estimator.transform(X[:, :-3])


def test_positive_only_tag_during_fit(estimator, wide):
    """Not positive-only: a mean pose may be negative; energies may not, and say so."""
    X = wide[1].copy()
    assert not estimator.__sklearn_tags__().input_tags.positive_only
    k = X.shape[1] // 3
    X[:, 2 * k :] = -np.abs(X[:, 2 * k :]) - 1.0
    clone(estimator).fit(X).transform(X)  # negative mean poses are fine
    X[3, 0] = -1.0
    with pytest.raises(ValueError, match=">= 0"):
        clone(estimator).fit(X)


@pytest.mark.parametrize("dtype", [np.float32, np.float64, np.int64])
def test_estimators_dtypes(estimator, wide, dtype):
    X = wide[1]
    Xd = np.round(X).astype(dtype) if dtype is np.int64 else X.astype(dtype)
    z = clone(estimator).fit(Xd).transform(Xd)
    ref = clone(estimator).fit(Xd.astype(np.float64)).transform(Xd.astype(np.float64))
    assert z.dtype == np.float64 and z.shape[0] == len(X)
    np.testing.assert_allclose(z, ref, rtol=1e-6, atol=1e-6)


def test_dtype_object(estimator, wide):
    X = wide[1]
    z = clone(estimator).fit(X.astype(object)).transform(X.astype(object))
    np.testing.assert_array_equal(z, clone(estimator).fit(X).transform(X))
    bad = X.astype(object)
    bad[0, 0] = "walk"
    with pytest.raises(ValueError, match="could not convert|walk"):
        clone(estimator).fit(bad)


def test_pipeline_consistency(estimator, wide):
    X = wide[1]
    piped = make_pipeline(clone(estimator)).fit(X).transform(X)
    np.testing.assert_array_equal(piped, clone(estimator).fit_transform(X))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_estimators_nan_inf(estimator, wide, bad):
    X = wide[1].copy()
    fitted = clone(estimator).fit(X)
    X[5, 7] = bad
    with pytest.raises(ValueError, match="NaN|infinity|inf"):
        clone(estimator).fit(X)
    with pytest.raises(ValueError, match="NaN|infinity|inf"):
        fitted.transform(X)


@pytest.mark.parametrize("readonly", [False, True], ids=["array", "readonly_memmap"])
def test_estimators_pickle(estimator, wide, readonly, tmp_path):
    X = _readonly(tmp_path, wide[1]) if readonly else wide[1]
    fitted = clone(estimator).fit(X)
    again = pickle.loads(pickle.dumps(fitted))
    np.testing.assert_array_equal(again.transform(X), fitted.transform(X))
    assert type(again) is FMDistance and again.get_params()["feature_set"] == estimator.feature_set


def test_f_contiguous_array_estimator(estimator, wide):
    X = wide[1]
    F = np.asfortranarray(X)
    assert F.flags.f_contiguous and not F.flags.c_contiguous
    np.testing.assert_allclose(clone(estimator).fit(F).transform(F), clone(estimator).fit(X).transform(X), rtol=1e-12)


def test_transformer_data_not_an_array(estimator, wide):
    X = wide[1]
    z = clone(estimator).fit(X).transform(X)
    np.testing.assert_array_equal(clone(estimator).fit(X.tolist()).transform(X.tolist()), z)
    df = pd.DataFrame(X)
    np.testing.assert_array_equal(clone(estimator).fit(df).transform(df), z)


@pytest.mark.parametrize("readonly", [False, True], ids=["array", "readonly_memmap"])
def test_transformer_general(estimator, wide, readonly, tmp_path):
    X = _readonly(tmp_path, wide[1]) if readonly else wide[1]
    a = clone(estimator).fit_transform(X)
    b = clone(estimator).fit(X).transform(X)
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    n_out = len(clone(estimator).fit(X).get_feature_names_out())
    assert a.shape == (len(X), n_out)
    assert clone(estimator).fit(X).transform(X[:5]).shape == (5, n_out)  # another number of rows


def test_transformer_preserve_dtypes(estimator, wide):
    assert estimator.__sklearn_tags__().transformer_tags.preserves_dtype == ["float64"]
    assert clone(estimator).fit_transform(wide[1].astype(np.float64)).dtype == np.float64


def test_methods_sample_order_invariance(estimator, wide):
    X = wide[1]
    fitted = clone(estimator).fit(X)
    perm = np.random.default_rng(0).permutation(len(X))
    np.testing.assert_allclose(fitted.transform(X[perm]), fitted.transform(X)[perm], rtol=1e-12)


def test_methods_subset_invariance(estimator, wide):
    X = wide[1]
    fitted = clone(estimator).fit(X)
    whole = fitted.transform(X)
    parts = np.vstack([fitted.transform(X[s : s + 5]) for s in range(0, len(X), 5)])
    np.testing.assert_allclose(parts, whole, rtol=1e-12)


def test_fit2d_1sample(estimator, wide):
    """One take fits: a normalised set has nothing to scale by (every column's scale is 1)."""
    X = wide[1]
    one = clone(estimator).fit(X[:1])
    z = one.transform(X[:1])
    if estimator.feature_set.endswith("-norm"):
        assert np.all(one.scale_ == 1.0)
        np.testing.assert_allclose(z, 0.0, atol=1e-9)
    else:
        np.testing.assert_array_equal(z, clone(estimator).fit(X).transform(X[:1]))


def test_dict_unchanged(estimator, wide):
    X = wide[1]
    estimator.fit(X)
    before = {k: copy.deepcopy(v) for k, v in vars(estimator).items()}
    estimator.transform(X)
    estimator.get_feature_names_out()
    after = vars(estimator)
    assert before.keys() == after.keys()
    for k, v in before.items():
        if isinstance(v, np.ndarray):
            np.testing.assert_array_equal(after[k], v)
        else:
            assert after[k] == v, k


def test_fit_idempotent(estimator, wide):
    X = wide[1]
    other = X[::-1][:10]
    fitted = clone(estimator).fit(X)
    z = fitted.transform(X)
    fitted.fit(other).fit(X)  # fitting again on other data, then on X, forgets the other data
    np.testing.assert_array_equal(fitted.transform(X), z)


def test_fit_check_is_fitted(estimator, wide):
    with pytest.raises(NotFittedError):
        check_is_fitted(estimator)
    with pytest.raises(NotFittedError):
        estimator.transform(wide[1])
    check_is_fitted(estimator.fit(wide[1]))


def test_n_features_in(estimator, wide):
    assert not hasattr(estimator, "n_features_in_")
    estimator.fit(wide[1])
    assert estimator.n_features_in_ == wide[1].shape[1]


def test_fit2d_predict1d(estimator, wide):
    X = wide[1]
    fitted = clone(estimator).fit(X)
    with pytest.raises(ValueError, match="2D array|Reshape"):
        fitted.transform(X[0])
