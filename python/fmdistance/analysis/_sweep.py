"""The paper's sweep over feature sets (Tables 1-4) and the PCA curve (Figure 7), from stored profiles."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..errors import FMDistanceError
from ..evaluation import LooResult, labelled_table, resolve_protocol
from ..features import FEATURE_SETS, FeatureSetError, compute_features, parse_feature_set, select_entries
from ..features._families import family_of, fit_scaling
from ..search import nearest
from ..table import ProfileTable
from ._paper import PAPER_ERRORS
from ._stats import normalise

__all__ = ["SweepResult", "sweep", "pca_curve", "TABLE_SIZES", "TABLE_CAPTIONS"]

#: The feature-set sizes of each of the paper's Tables 1-4.
TABLE_SIZES: dict[str, tuple[int, ...]] = {
    "Table 1": (3, 4),
    "Table 2": (29, 31),
    "Table 3": (59, 61),
    "Table 4": (62,),
}
#: The paper's caption of each table (what it holds).
TABLE_CAPTIONS: dict[str, str] = {
    "Table 1": "part A: 3 and 4 features",
    "Table 2": "part B: 29 and 31 features",
    "Table 3": "part C: 59 and 61 features",
    "Table 4": "part D: 62 features and 62-POS",
}
_LAYOUT = ["features", "m_j", "quaternion", "normalized", "% error"]
_M_J = {"cons": "constant", "est": "estimated", None: "N/A"}


def _yes_no(v: bool | None) -> str:
    return "N/A" if v is None else ("Y" if v else "N")


@dataclass(frozen=True, eq=False)
class SweepResult:
    """Leave-one-out 1-NN errors of many feature sets on one labelled library.

    Attributes
    ----------
    results : DataFrame
        One row per feature set, in sweep order (the paper's table order for
        :data:`~fmdistance.features.FEATURE_SETS`): ``features``, ``size``, ``transform``, ``m_j``,
        ``quaternion``, ``normalized``, ``n``, ``errors``, ``% error`` (NaN where the set could not be
        computed, see ``skipped``).
    names, labels : ndarray
        The labelled entries evaluated, in table order.
    neighbours, distances : dict
        Feature set -> (n,) index of each entry's nearest other entry and the distance to it (for a
        set in ``subsets``, one per entry it evaluated).
    skipped : dict
        Feature set -> why it could not be computed on this library (e.g. a per-channel set on
        several skeletons).
    seconds : float
        Time the sweep took.
    subsets : dict
        Feature set -> the indices (into ``names``) of the entries it evaluated, for sets that leave
        some out (body-part and per-joint sets leave out rigs that are not humanoid).
    notes : tuple of str
        What the feature sets left out.

    Examples
    --------
    >>> import fmdistance
    >>> from fmdistance.datasets import synthetic
    >>> from fmdistance.table import ProfileTable
    >>> kinds = [k for k in ("walk", "run", "wave") for _ in range(3)]
    >>> ps = [fmdistance.profile(synthetic.make_motion(k, seed=i)) for i, k in enumerate(kinds)]
    >>> r = sweep(ProfileTable.from_profiles(ps, labels=kinds), ["61-LOG-cons-nqua-norm", "3-LIN-est-nqua-unnorm"])
    >>> r.ranking()[["rank", "features", "errors", "paper %"]].values.tolist()
    [[1, '61-LOG-cons-nqua-norm', 1, 2.21], [2, '3-LIN-est-nqua-unnorm', 7, 37.17]]
    >>> list(r.tables())
    ['Table 1', 'Table 3']
    """

    results: pd.DataFrame
    names: np.ndarray
    labels: np.ndarray
    neighbours: dict[str, np.ndarray]
    distances: dict[str, np.ndarray]
    skipped: dict[str, str] = field(default_factory=dict)
    seconds: float = 0.0
    subsets: dict[str, np.ndarray] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    #: Which protocol produced the numbers (:class:`~fmdistance.evaluation.Protocol`).
    protocol: str = "leave-one-out (neighbours: every other entry)"

    # ------------------------------------------------------------------ summaries
    @property
    def n(self) -> int:
        """Labelled entries evaluated."""
        return len(self.names)

    @property
    def classes(self) -> list[str]:
        return sorted(set(self.labels.tolist()))

    @property
    def feature_sets(self) -> list[str]:
        return self.results["features"].tolist()

    def error(self, feature_set: str) -> float:
        """% error of one feature set (rounded to 2 decimals like the paper)."""
        row = self._row(feature_set)
        return float(row["% error"])

    def _row(self, feature_set: str) -> pd.Series:
        hit = self.results.index[self.results["features"] == feature_set]
        if len(hit) == 0:
            raise FMDistanceError(f"feature set {feature_set!r} is not in this sweep")
        return self.results.loc[hit[0]]

    def frame(self, *, paper: bool = True) -> pd.DataFrame:
        """All results in sweep order; with ``paper``, the paper's ``paper %`` and ``diff`` (ours - paper)."""
        df = self.results.copy()
        if paper:
            df["paper %"] = df["features"].map(PAPER_ERRORS)
            df["diff"] = (df["% error"] - df["paper %"]).round(2)
        return df

    def tables(self, *, paper: bool = True) -> dict[str, pd.DataFrame]:
        """The paper's Tables 1-4 layout: features, m_j, quaternion, normalized, % error (+ paper %, diff).

        Tables with no feature set of this sweep are left out.
        """
        df = self.frame(paper=paper)
        cols = _LAYOUT + (["paper %", "diff"] if paper else [])
        out = {}
        for name, sizes in TABLE_SIZES.items():
            part = df[df["size"].isin(sizes)]
            if len(part):
                out[name] = part[cols].reset_index(drop=True)
        return out

    def ranking(self, *, paper: bool = True) -> pd.DataFrame:
        """Feature sets by % error, best first (ties keep sweep order), with a ``rank`` column 1, 2, ...

        With ``paper``: ``paper %``, ``paper rank`` (the set's rank among the same sets in the paper,
        ties sharing the lower rank) and ``diff``. Skipped sets are left out.
        """
        df = self.frame(paper=paper)
        df = df[df["% error"].notna()]
        df = df.sort_values("% error", kind="stable").reset_index(drop=True)
        df.insert(0, "rank", np.arange(1, len(df) + 1))
        cols = ["rank", "features", "% error", "errors", "n"]
        if not df["in paper"].all():
            cols.append("in paper")
        if paper:
            df["paper rank"] = df["paper %"].rank(method="min").astype("Int64")
            cols += ["paper %", "paper rank", "diff"]
        return df[cols]

    def beyond_paper(self) -> pd.DataFrame:
        """The sets this sweep holds that the paper does not (the ``plus`` family), best first, each beside
        the best paper set of this sweep (``vs best paper``: its error minus that set's, in points)."""
        df = self.frame(paper=False)
        ours = df[~df["in paper"] & df["% error"].notna()].sort_values("% error", kind="stable")
        paper = df[df["in paper"] & df["% error"].notna()]
        cols = ["features", "transform", "m_j", "quaternion", "normalized", "n", "errors", "% error"]
        out = ours[cols].reset_index(drop=True)
        if len(paper):
            best = paper.sort_values("% error", kind="stable").iloc[0]
            out["vs best paper"] = (out["% error"] - float(best["% error"])).round(2)
            out.attrs["best_paper"] = (str(best["features"]), float(best["% error"]))
        return out

    def best(self) -> str:
        """The feature set with the lowest error (the first in sweep order on ties)."""
        return str(self.ranking(paper=False)["features"].iloc[0])

    def result(self, feature_set: str) -> LooResult:
        """The full :class:`~fmdistance.evaluation.LooResult` of one feature set (predictions, confusion...)."""
        if feature_set not in self.neighbours:
            reason = self.skipped.get(feature_set, "it is not in this sweep")
            raise FMDistanceError(f"no result for {feature_set!r}: {reason}")
        nb = self.neighbours[feature_set]
        if feature_set in self.subsets:
            k = self.subsets[feature_set]
            local = np.searchsorted(k, nb)
            local = np.where(nb >= 0, local, -1)
            return LooResult.from_neighbours(
                feature_set, self.names[k], self.labels[k], local, self.distances[feature_set], protocol=self.protocol
            )
        return LooResult.from_neighbours(
            feature_set, self.names, self.labels, nb, self.distances[feature_set], protocol=self.protocol
        )

    def confusion(self, feature_set: str) -> pd.DataFrame:
        """Confusion counts of one feature set (rows: true label, columns: predicted)."""
        return self.result(feature_set).confusion

    def summary(self) -> str:
        """A few lines: entries, classes, best set and its error."""
        ok = self.results["% error"].notna().sum()
        best = self.best() if ok else None
        lines = [
            f"1-NN over {ok} feature set(s) on {self.n} labelled takes of {len(self.classes)} classes "
            f"({self.seconds:.2f} s); protocol: {self.protocol}"
        ]
        if best is not None:
            lines.append(f"best: {best} at {self.error(best):.2f}% error")
        lines.extend(f"note: {n}" for n in self.notes)
        if self.skipped:
            first, why = next(iter(self.skipped.items()))
            lines.append(
                f"skipped {len(self.skipped)} feature set(s) this library cannot give, e.g. {first}: "
                f"{why.splitlines()[0].rstrip(':')}"
            )
        return "\n".join(lines)


def _base_key(name: str) -> str:
    return name.rsplit("-", 1)[0]  # the name without -norm / -unnorm


def sweep(
    table: ProfileTable,
    feature_sets: Iterable[str] = FEATURE_SETS,
    *,
    body_map=None,
    unmapped: str = "drop",
    on_error: str = "skip",
    progress: Callable[[int, int, str], None] | None = None,
    exclude_same=None,
    copies=None,
) -> SweepResult:
    """Leave-one-out 1-NN % error of many feature sets (the paper's Tables 1-4), from stored profiles.

    Each entry with a label is classified by the label of its nearest other labelled entry,
    exactly as :func:`~fmdistance.evaluation.leave_one_out` does (normalisation fitted on all
    labelled entries; ties to the lower table index), so every number equals that function's for
    the same feature set. Each feature matrix is computed once and serves both its ``norm`` and
    ``unnorm`` variants; nothing is read from files.

    Parameters
    ----------
    table : ProfileTable
        A labelled library (``Library.open(path).table()``); unlabelled entries are left out.
    feature_sets : iterable of str
        Names of :data:`~fmdistance.features.FEATURE_SETS` (default: all 114).
    body_map : optional
        The user's mapping file or overrides, as for :func:`~fmdistance.features.compute_features`.
    unmapped : {"drop", "warn", "error"}
        As for :func:`~fmdistance.features.compute_features`. Body-part and per-joint sets leave
        out rigs that are not humanoid (``SweepResult.subsets``, ``notes``).
    on_error : {"skip", "raise"}
        What to do with a feature set the library cannot give (e.g. a per-channel set on a library
        of several skeletons): record it in ``SweepResult.skipped`` with NaN error, or raise.
    progress : callable, optional
        Called as ``progress(done, total, feature_set)`` after each feature set.
    exclude_same : str or sequence, optional
        A meta column (or one value per entry): each query's neighbours come only from entries whose
        value differs, as in :func:`~fmdistance.evaluation.leave_one_out`; ``n`` and ``errors`` then
        count the queries that have a candidate. Nothing in a sweep is learned, so it needs no
        ``groups``.
    copies : str or sequence, optional
        A meta column (or one value per entry) of each entry's group of copies (``sweep --dedupe``:
        :func:`~fmdistance.duplicates.with_copy_groups`): a query's copies are never its neighbours.

    Returns
    -------
    SweepResult

    Examples
    --------
    >>> import fmdistance
    >>> from fmdistance.datasets import synthetic
    >>> from fmdistance.evaluation import leave_one_out
    >>> from fmdistance.table import ProfileTable
    >>> kinds = [k for k in synthetic.CLASSES for _ in range(3)]
    >>> ps = [fmdistance.profile(synthetic.make_motion(k, seed=i)) for i, k in enumerate(kinds)]
    >>> table = ProfileTable.from_profiles(ps, labels=kinds)
    >>> r = sweep(table)
    >>> len(r.results), r.n
    (114, 18)
    >>> r.result("4-LIN-est-qua-unnorm").errors == leave_one_out(table, "4-LIN-est-qua-unnorm").errors
    True
    """
    if on_error not in ("skip", "raise"):
        raise FMDistanceError(f"on_error must be 'skip' or 'raise', got {on_error!r}")
    t0 = time.perf_counter()
    names_in = list(dict.fromkeys(feature_sets))
    specs = [parse_feature_set(n) for n in names_in]
    sub = labelled_table(table, "a sweep")
    proto = resolve_protocol(sub, exclude_same=exclude_same, copies=copies)
    codes = proto.exclude if proto.excludes else None
    y = sub.meta["label"].astype(str).to_numpy()
    names = sub.meta["name"].to_numpy() if "name" in sub.meta else np.arange(len(sub))
    bases: dict[str, tuple[np.ndarray, np.ndarray] | str] = {}
    rows, neighbours, distances, skipped, subsets = [], {}, {}, {}, {}
    notes: dict[str, None] = {}
    everything = np.arange(len(y))
    for spec in specs:
        key = _base_key(spec.name)
        if key not in bases:
            try:
                sel, kept, left = select_entries(sub, spec, body_map=body_map)
                if len(kept) < 2:
                    raise FeatureSetError(f"{spec.name} can compare fewer than 2 of the labelled takes")
                x_all, cols = compute_features(sel, spec, body_map=body_map, unmapped=unmapped)
                bases[key] = (x_all, kept, cols)
                notes.update(dict.fromkeys(n.replace(spec.name, "body-part and per-joint sets") for n in left))
            except FeatureSetError as e:
                if on_error == "raise":
                    raise
                bases[key] = str(e)
        base = bases[key]
        row = {
            "features": spec.name,
            "size": spec.size,
            "transform": spec.transform,
            "m_j": _M_J[spec.weights],
            "quaternion": _yes_no(spec.quaternion),
            "normalized": _yes_no(spec.normalized),
            "in paper": spec.in_paper,
            "n": len(y),
            "errors": pd.NA,
            "% error": np.nan,
        }
        if isinstance(base, str):
            skipped[spec.name] = base
        else:
            x, kept, cols = base
            if family_of(spec).scaling is not None:  # its own, fitted on the library (the plus blocks balanced)
                mean, scale = fit_scaling(spec, x, cols)
                X = np.ascontiguousarray((x - mean) / scale, dtype=np.float64)
            else:
                X = np.ascontiguousarray(normalise(x) if spec.normalized else x, dtype=np.float64)
            idx, dist = nearest(X, X, 1, exclude_self=True, groups=None if codes is None else codes[kept])
            yk = y[kept]
            nb = idx[:, 0]
            ok = nb >= 0  # -1: no candidate under the protocol
            neighbours[spec.name], distances[spec.name] = np.where(ok, kept[np.maximum(nb, 0)], -1), dist[:, 0]
            if len(kept) < len(everything):
                subsets[spec.name] = kept
            errors = int((yk[nb[ok]] != yk[ok]).sum())
            row["n"] = int(ok.sum())
            row["errors"] = errors
            row["% error"] = round(100.0 * errors / max(int(ok.sum()), 1), 2) if ok.any() else np.nan
        rows.append(row)
        if progress is not None:
            progress(len(rows), len(specs), spec.name)
    results = pd.DataFrame(rows)
    results["errors"] = results["errors"].astype("Int64")
    return SweepResult(
        results, names, y, neighbours, distances, skipped, time.perf_counter() - t0, subsets, tuple(notes),
        proto.describe(),
    )


def pca_curve(
    table: ProfileTable,
    feature_set: str = "61-LOG-cons-nqua-norm",
    max_components: int | None = None,
    *,
    body_map=None,
    unmapped: str = "drop",
    progress: Callable[[int, int, str], None] | None = None,
    exclude_same=None,
    copies=None,
) -> pd.DataFrame:
    """Leave-one-out 1-NN % error against the number of retained principal components (Figure 7).

    PCA is fitted once on the (normalised) features of the labelled entries, as
    :class:`~fmdistance.search.MotionSearch` fits it; keeping the first ``k`` components of that
    fit is PCA with ``k`` components, so each point equals ``leave_one_out(table, feature_set,
    pca=k)``.

    Parameters
    ----------
    table : ProfileTable
    feature_set : str
    max_components : int, optional
        The last ``k`` (default and at most: the feature count, or the entry count if smaller). With
        all components the distances are those without PCA.
    progress : callable, optional
        Called as ``progress(k, k_max, "k components")`` after each point.
    exclude_same, copies : str or sequence, optional
        The protocol, as for :func:`sweep` (``n`` then counts the queries that have a candidate).

    Returns
    -------
    DataFrame
        ``n_components`` (1 ... max), ``errors``, ``n``, ``% error``; ``attrs["protocol"]``: its description.

    Examples
    --------
    >>> import fmdistance
    >>> from fmdistance.datasets import synthetic
    >>> from fmdistance.table import ProfileTable
    >>> kinds = [k for k in synthetic.CLASSES for _ in range(3)]
    >>> ps = [fmdistance.profile(synthetic.make_motion(k, seed=i)) for i, k in enumerate(kinds)]
    >>> curve = pca_curve(ProfileTable.from_profiles(ps, labels=kinds), max_components=5)
    >>> curve.columns.tolist(), curve["n_components"].tolist()
    (['n_components', 'errors', 'n', '% error'], [1, 2, 3, 4, 5])
    """
    from sklearn.decomposition import PCA  # lazy: loads scipy, sklearn, rich

    spec = parse_feature_set(feature_set)
    sub = labelled_table(table, "a PCA curve")
    sub = select_entries(sub, spec, body_map=body_map)[0]
    y = sub.meta["label"].astype(str).to_numpy()
    x = compute_features(sub, spec, body_map=body_map, unmapped=unmapped)[0]
    X = normalise(x) if spec.normalized else x
    n_max = min(X.shape)
    k_max = n_max if max_components is None else int(max_components)
    if k_max < 1:
        raise FMDistanceError(f"max_components must be >= 1, got {max_components!r}")
    k_max = min(k_max, n_max)
    proto = resolve_protocol(sub, exclude_same=exclude_same, copies=copies)
    codes = proto.exclude if proto.excludes else None
    Z = PCA(n_components=k_max, svd_solver="full").fit_transform(X)
    rows = []
    for k in range(1, k_max + 1):
        Zk = np.ascontiguousarray(Z[:, :k])
        nb = nearest(Zk, Zk, 1, exclude_self=True, groups=codes)[0][:, 0]
        ok = nb >= 0  # -1: no candidate under the protocol
        errors, n = int((y[nb[ok]] != y[ok]).sum()), int(ok.sum())
        rows.append({"n_components": k, "errors": errors, "n": n,
                     "% error": round(100.0 * errors / n, 2) if n else np.nan})  # fmt: skip
        if progress is not None:
            progress(k, k_max, f"{k} component(s)")
    curve = pd.DataFrame(rows)
    curve.attrs["protocol"] = proto.describe()
    return curve
