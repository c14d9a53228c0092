"""The demo in one call: generate a labelled library, index it, evaluate feature sets, search it."""

from __future__ import annotations

import csv
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from ..evaluation import LooResult

__all__ = ["DemoResult", "demo", "DEMO_FEATURE_SETS"]

#: The feature sets the demo evaluates: the paper's best, its best 3-number set, the mean pose.
DEMO_FEATURE_SETS = ("61-LOG-cons-nqua-norm", "3-LOG-est-nqua-norm", "62-POS-norm")


@dataclass(frozen=True)
class DemoResult:
    """What :func:`demo` made and found.

    Attributes
    ----------
    folder : Path
        Everything below it: ``takes/``, ``labels.csv``, ``library.fmd``, ``query/``.
    takes : list of (Path, str)
        The generated takes and their labels.
    labels, library : Path
        The labels file and the library file.
    index_summary : str
        What indexing did (:meth:`~fmdistance.library.IndexReport.summary`).
    evaluations : dict
        Feature set -> :class:`~fmdistance.evaluation.LooResult`, in :data:`DEMO_FEATURE_SETS` order.
    query : Path
        A new take of ``query_kind``, not in the library.
    query_kind : str
    neighbours : DataFrame
        Its nearest library takes under the first feature set: ``rank``, ``name``, ``label``, ``distance``.
    """

    folder: Path
    takes: list[tuple[Path, str]]
    labels: Path
    library: Path
    index_summary: str
    evaluations: dict[str, LooResult]
    query: Path
    query_kind: str
    neighbours: pd.DataFrame

    @property
    def feature_set(self) -> str:
        """The feature set of the search (the first evaluated)."""
        return next(iter(self.evaluations))

    def report(self) -> str:
        """The demo's four steps as text, with the commands to try next."""
        from ..datasets import synthetic  # lazy: loads email, http

        classes = sorted({label for _, label in self.takes}, key=synthetic.CLASSES.index)
        per_class = len(self.takes) // max(len(classes), 1)
        best = self.evaluations[self.feature_set]

        def indent(text: str) -> str:
            return "   " + text.replace("\n", "\n   ")

        lines = [
            f"1. Generated {per_class} takes of each of {len(classes)} motions ({', '.join(classes)}) as ASF/AMC "
            f"files in {self.folder / 'takes'}",
            f"2. Indexed them into {self.library} (labels from {self.labels.name})",
            indent(self.index_summary),
            "3. Leave-one-out 1-NN classification (the paper's section 4.1):",
            *(indent(r.summary()) for r in self.evaluations.values()),
            indent(f"Confusion matrix of {self.feature_set} (rows: true, columns: predicted):"),
            indent(best.confusion.to_string()),
            f"4. Searched the library for a new take, {self.query} (a {self.query_kind}):",
            indent(self.neighbours[["rank", "name", "label", "distance"]].to_string(index=False)),
            "",
            "Each take was reduced to one mean kinetic energy per channel (smoothed, differentiated,",
            "squared, averaged, log(x+1)), so takes of any length compare in a few microseconds; the",
            "same motions land next to each other. Try it on your own files:",
            f"  fmdistance index {self.folder / 'takes'} -o {self.library} --labels {self.labels}",
            f"  fmdistance evaluate --library {self.library} --feature-set 29-LOG-cons-qua-norm",
            f"  fmdistance search {self.query} --library {self.library} -k 5",
        ]
        return "\n".join(lines)


def demo(
    folder: str | os.PathLike | None = None,
    *,
    per_class: int = 8,
    feature_sets: tuple[str, ...] = DEMO_FEATURE_SETS,
    query_kind: str = "run",
    k: int = 5,
) -> DemoResult:
    """Generates ``per_class`` ASF/AMC takes of each :data:`~fmdistance.datasets.synthetic.CLASSES`,
    indexes them with their labels, evaluates ``feature_sets`` by leave-one-out 1-NN and searches
    the library for a new take of ``query_kind`` under the first set.

    Parameters
    ----------
    folder : path-like, optional
        Where to write (default: a new temporary folder).
    per_class : int
        Takes per class.
    feature_sets : tuple of str
        The sets to evaluate; the first is also the search's.
    query_kind : str
        The class of the new take searched for.
    k : int
        Neighbours listed.

    Returns
    -------
    DemoResult

    Examples
    --------
    >>> import tempfile
    >>> r = demo(tempfile.mkdtemp(), per_class=4, feature_sets=("61-LOG-cons-nqua-norm",))
    >>> len(r.takes), r.evaluations["61-LOG-cons-nqua-norm"].n, r.neighbours["label"].iloc[0]
    (24, 24, 'run')
    """
    from ..datasets import synthetic  # lazy: loads email, http
    from ..errors import FMDistanceError  # lazy: loads email, http, urllib
    from ..evaluation import leave_one_out  # lazy: loads email, http, urllib
    from ..io.writers import atomic_write  # lazy: loads email, http, urllib
    from ..library import Library, index_library  # lazy: loads pyarrow
    from ..profile import profile  # lazy: loads pyarrow
    from ..search import MotionSearch  # lazy: loads pyarrow

    if isinstance(per_class, bool) or not isinstance(per_class, int) or per_class < 1:
        raise FMDistanceError(f"per_class must be a whole number >= 1, got {per_class!r}")
    if query_kind not in synthetic.CLASSES:
        raise FMDistanceError(f"query_kind must be one of {synthetic.CLASSES}, got {query_kind!r}")
    if not feature_sets:
        raise FMDistanceError("give at least one feature set")
    folder = Path(folder) if folder is not None else Path(tempfile.mkdtemp(prefix="fmdistance-demo-"))
    folder.mkdir(parents=True, exist_ok=True)
    takes = synthetic.write_demo_library(folder / "takes", per_class=per_class, formats=("amc",))
    labels = folder / "labels.csv"
    with atomic_write(labels) as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["trial", "label"])
        w.writerows((p.stem, label) for p, label in takes)
    lib_path = folder / "library.fmd"
    report = index_library([folder / "takes"], lib_path, labels=labels, fps=120, progress=False)
    table = Library.open(lib_path).table()
    evaluations = {fs: leave_one_out(table, fs) for fs in feature_sets}
    query = synthetic.write_demo_take(folder / "query" / "99_01.amc", query_kind, seed=424242)
    search = MotionSearch(feature_set=feature_sets[0]).fit(table)
    neighbours = search.query(profile(query, fps=120), k=k)
    return DemoResult(folder, takes, labels, lib_path, report.summary(), evaluations, query, query_kind, neighbours)
