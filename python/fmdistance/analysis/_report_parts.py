"""The parts of a library report, each a stage that writes its own figures and tables."""

from __future__ import annotations

import datetime as _dt
import os
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .._version import __version__
from ..errors import FMDistanceError
from ..evaluation import resolve_protocol
from ..glitch import glitches_of
from ..profile import profile
from ..table import ProfileTable
from ._data import UNLABELLED, channel_peaks, confusion_data, display_labels, log_lin_data, map_data, ranking_data
from ._figures import (
    plot_confusion,
    plot_energy_curves,
    plot_log_lin,
    plot_map3d,
    plot_pca_curve,
    plot_ranking,
)
from ._glitch import label_spikes
from ._interactive import PLOTLY_JS, map_html, plotly_js_text
from ._outliers import energy_curves, energy_spikes, top_channels
from ._paper import PAPER_BEST, PAPER_CLASSES, PAPER_N, paper_caveat
from ._render import _png_bytes, _Section
from ._sweep import TABLE_CAPTIONS, SweepResult, pca_curve

MAP_FEATURE_SET = "3-LOG-est-nqua-norm"


def _profile_of_entry(table: ProfileTable, i: int):
    meta = table.meta.iloc[i]
    path = meta.get("path")
    if not isinstance(path, str) or not Path(path).is_file():
        raise FMDistanceError(f"the file of {meta.get('name')!r} is not available ({path!r})")
    kwargs: dict[str, Any] = {"curves": True}
    if meta.get("fps_source") not in (None, "file") and pd.notna(meta.get("fps")):
        kwargs["fps"] = float(meta["fps"])
    if isinstance(meta.get("asf"), str) and Path(meta["asf"]).is_file():
        kwargs["asf"] = meta["asf"]
    if pd.notna(meta.get("skip_frames", None)):
        kwargs["skip_frames"] = int(meta["skip_frames"])
    if isinstance(meta.get("up_axis"), str):
        kwargs["up_axis"] = meta["up_axis"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return profile(path, **kwargs)


def _glitches_of_entry(table: ProfileTable, i: int, p):
    """The glitches of entry ``i`` (profiled as ``p``), or None when its file cannot be read again."""
    meta = table.meta.iloc[i]
    asf = meta.get("asf") if isinstance(meta.get("asf"), str) else None
    try:
        return glitches_of(meta["path"], p, asf=asf, format=meta.get("format") or None)
    except (FMDistanceError, OSError):
        return None


def _ordinal(k: int) -> str:
    return f"{k}{'th' if 10 <= k % 100 <= 20 else {1: 'st', 2: 'nd', 3: 'rd'}.get(k % 10, 'th')}"


def _count_text(counts: pd.Series) -> str:
    return ", ".join(f"{k} {v}" for k, v in counts.items())


# ------------------------------------------------------------------------------------------------ stages
#: ``progress(stage, done, total)``: a stage starts with ``done == 0``; ``total`` is None when unknown.
Progress = Callable[[str, int, "int | None"], None]


def _quiet(_stage: str, _done: int, _total: int | None) -> None:
    pass


@dataclass
class ReportPart:
    """What one stage adds to a report: sections (in page order), PNG figures, data files and notes.

    ``images`` are embedded in ``report.html`` and written beside it for ``report.md``; ``files``
    (CSV, HTML) are written beside it; ``notes`` go to the report's last section.
    """

    sections: list[_Section] = field(default_factory=list)
    images: dict[str, bytes] = field(default_factory=dict)
    files: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def section(self, title: str) -> _Section:
        sec = _Section(title)
        self.sections.append(sec)
        return sec

    def figure(self, name: str, fig) -> None:
        self.images[name] = _png_bytes(fig)

    def csv(self, name: str, df: pd.DataFrame) -> None:
        self.files[name] = df.to_csv(index=False)


def report_intro(table: ProfileTable, result: SweepResult | None = None) -> list[str]:
    """The report's first paragraphs: what the library holds, what the paper's columns are, and whether
    they compare like for like.

    >>> import fmdistance
    >>> from fmdistance.datasets import synthetic
    >>> ps = [fmdistance.profile(synthetic.make_motion(k, seed=i)) for i, k in enumerate(["walk", "walk", "run"])]
    >>> report_intro(ProfileTable.from_profiles(ps, labels=["walk", None, "run"]))[0]
    '3 takes: 2 labelled in 2 classes (run 1, walk 1), 1 unlabelled; 1 skeleton group(s).'
    """
    labels = pd.Series(display_labels(table.meta["label"] if "label" in table.meta else [None] * len(table)))
    counts = labels[labels != UNLABELLED].value_counts().sort_index().sort_values(ascending=False, kind="stable")
    n_unlab = int((labels == UNLABELLED).sum())
    n_lab = int(counts.sum())
    classes = f"{n_lab} labelled in {len(counts)} classes ({_count_text(counts)})" if n_lab else "none labelled"
    intro = [
        f"{len(table)} takes: {classes}" + (f", {n_unlab} unlabelled" if n_unlab and len(counts) else "")
        + f"; {len(table.groups())} skeleton group(s)."
    ]
    if result is not None:
        caveat = paper_caveat(result.n, len(result.classes))
        intro.append(
            f"The 'paper %' columns are the paper's numbers (Onuma, Faloutsos, Hodgins, CMU-CS-07-164: {PAPER_N} CMU "
            f"takes of {len(PAPER_CLASSES)} classes); 'diff' is this library minus the paper, in percentage points. "
            + (f"Here they are {caveat}: they compare only as far as the data are alike." if caveat else
               "This library has as many takes and classes as the paper's.")
        )  # fmt: skip
    intro.append(f"Made by fmdistance {__version__} on {_dt.datetime.now().isoformat(timespec='seconds')}.")
    return intro


def sweep_part(result: SweepResult) -> ReportPart:
    """The sweep in the layout of the paper's Tables 1-4 beside its numbers, the ranking curve (Figure 4)
    and the log-vs-linear scatter (Figure 5); ``sweep.csv``."""
    part = ReportPart()
    caveat = paper_caveat(result.n, len(result.classes))
    sec = part.section("Classification error of every feature set (paper Tables 1-4)")
    sec.text(result.summary().replace("\n", "; "))
    if caveat:
        sec.text(f"The paper % and diff columns are {caveat}.")
    if result.skipped:
        sec.text("Skipped: " + ", ".join(result.skipped) + ".")
    for name, df in result.tables().items():
        sec.table(df, {"% error": ".2f", "paper %": ".2f", "diff": "+.2f"}, caption=f"{name}, {TABLE_CAPTIONS[name]}")
    part.figure("ranking.png", plot_ranking(ranking_data(result), label=f"this library ({result.n} takes)"))
    sec.image("ranking.png", "ranking of the feature sets (Figure 4)")
    sec.table(result.ranking().head(10), {"diff": "+.2f"}, caption="The 10 best feature sets")
    pairs = log_lin_data(result)
    if len(pairs):
        part.figure("log_lin.png", plot_log_lin(pairs))
        sec.image("log_lin.png", "log vs linear (Figure 5)")
        better = int((pairs["LOG %"] < pairs["LIN %"]).sum())
        paper_better = int((pairs["paper LOG %"] < pairs["paper LIN %"]).sum())
        sec.text(
            f"LOG has the lower error in {better} of {len(pairs)} LOG/LIN pairs "
            f"(paper: {paper_better} of {len(pairs)}{'; ' + caveat if caveat else ''})."
        )
    beyond = result.beyond_paper()
    if len(beyond):
        sec = part.section("Beyond the paper: the plus feature sets (not in the paper)")
        best = beyond.attrs.get("best_paper")
        sec.text(
            "These sets are not in the paper (fmdistance.features._plus: joint-angle energies, mean rotation "
            "matrices and the root's signed motion in the body's heading frame, each block balanced on the library)"
            + (f"; 'vs best paper' is each one's error minus that of the best paper set here, {best[0]} "
               f"({best[1]:.2f}%)." if best else ".")
            + f" Protocol: {result.protocol}."
        )  # fmt: skip
        sec.table(beyond, {"% error": ".2f", "vs best paper": "+.2f"}, caption="plus sets, best first")
    part.csv("sweep.csv", result.frame())
    return part


def confusion_part(result: SweepResult, feature_set: str) -> ReportPart:
    """The confusion matrix (Figure 6), per-class recall and the misclassified takes of one feature set."""
    part = ReportPart()
    sec = part.section(f"Confusion matrix of {feature_set} (paper Figure 6)")
    loo = result.result(feature_set)
    sec.text(loo.summary())
    conf = confusion_data(result, feature_set)
    part.figure("confusion.png", plot_confusion(conf, title=f"{feature_set}: rows true, columns predicted"))
    sec.image("confusion.png", "confusion matrix (Figure 6)")
    table_conf = pd.DataFrame(conf.to_numpy(), columns=[str(c) for c in conf.columns])
    table_conf.insert(0, "true \\ predicted", [str(c) for c in conf.index])
    sec.table(table_conf, caption="counts; rows: true label, columns: predicted")
    recall = loo.recall.rename("recall").reset_index().rename(columns={"index": "label"})
    recall["takes"] = [int((loo.predictions["label"] == c).sum()) for c in recall.iloc[:, 0]]
    sec.table(recall, {"recall": ".3f"}, caption="per-class recall")
    wrong = loo.predictions[loo.predictions["label"] != loo.predictions["predicted"]]
    if len(wrong):
        sec.table(wrong, {"distance": ".3f"}, caption="misclassified takes")
    return part


def pca_rows(curve: pd.DataFrame, baseline: float) -> pd.DataFrame:
    """The rows of a PCA curve worth a table: 1-5 components, every 5th after, the first at most
    ``baseline`` (the error without PCA), the lowest error and the last.

    >>> curve = pd.DataFrame({"n_components": range(1, 41), "% error": [40.0 - k for k in range(40)]})
    >>> pca_rows(curve, 10.0)["n_components"].tolist()
    [1, 2, 3, 4, 5, 10, 15, 20, 25, 30, 31, 35, 40]
    """
    k = curve["n_components"].astype(int)
    keep = (k <= 5) | (k % 5 == 0) | (k == k.max())
    reached = curve.index[curve["% error"] <= baseline]
    if len(reached):
        keep |= curve.index == reached[0]
    keep |= curve.index == curve["% error"].idxmin()
    return curve[keep].reset_index(drop=True)


def pca_part(
    table: ProfileTable,
    result: SweepResult,
    feature_set: str,
    max_components: int | None = None,
    *,
    progress: Progress = _quiet,
    body_map=None,
    unmapped: str = "drop",
    exclude_same=None,
    copies=None,
) -> ReportPart:
    """Leave-one-out error against retained principal components (Figure 7), on the sweep's protocol
    (``exclude_same``, ``copies``: :func:`~fmdistance.analysis.pca_curve`); ``pca.csv`` has every row."""
    part = ReportPart()
    sec = part.section(f"Error against retained principal components of {feature_set} (paper Figure 7)")
    curve = pca_curve(table, feature_set, max_components, body_map=body_map, unmapped=unmapped,
                      progress=lambda d, t, _w: progress("PCA curve", d, t), exclude_same=exclude_same,
                      copies=copies)  # fmt: skip
    baseline = result.error(feature_set)
    paper = feature_set == PAPER_BEST
    part.figure("pca.png", plot_pca_curve(curve, baseline=baseline, paper=paper))
    sec.image("pca.png", "PCA curve (Figure 7)")
    best_k = curve.loc[curve["% error"] <= baseline, "n_components"]
    caveat = paper_caveat(result.n, len(result.classes)) if paper else None
    sec.text(
        f"Without PCA: {baseline:.2f}%. "
        + (f"The error is at most that from {int(best_k.min())} component(s) on; " if len(best_k) else "")
        + f"with 3 components: {curve['% error'].iloc[min(2, len(curve) - 1)]:.2f}%."
        + (f" The paper's points in the figure are {caveat}." if caveat else "")
        + f" Protocol: {curve.attrs['protocol']}."
    )
    rows = pca_rows(curve, baseline)
    caption = "error by number of components" + (
        f" (selected rows of {len(curve)}; every row in pca.csv)" if len(rows) < len(curve) else ""
    )
    sec.table(rows, caption=caption)
    part.csv("pca.csv", curve)
    return part


def entry_files(scores: pd.DataFrame) -> list[str]:
    """How the report names entries: the source file relative to the folder all the entries share (take
    names repeat across sources), or the name where there is no path.

    >>> entry_files(pd.DataFrame({"name": ["take_1", "take_1"], "path": ["/d/a/take_1.bvh", "/d/b/take_1.bvh"]}))
    ['a/take_1.bvh', 'b/take_1.bvh']
    """
    names = scores["name"].astype(str).tolist() if "name" in scores else [""] * len(scores)
    if "path" not in scores:
        return names
    paths = [str(p) if isinstance(p, str) and p else "" for p in scores["path"]]
    real = [p for p in paths if p]
    root = ""
    if len(real) > 1:
        try:
            root = os.path.commonpath(real)
        except ValueError:  # paths on different drives
            root = ""
    elif len(real) == 1:
        root = os.path.dirname(real[0])
    return [os.path.relpath(p, root) if p and root else (p or n) for p, n in zip(paths, names, strict=True)]


OUTLIER_COLUMNS = ["rank", "file", "label", "kth_distance", "distance_z", "log_energy", "energy_z", "glitch_score",
                   "glitch_frames", "score", "distance_rank", "energy_rank", "glitch_rank", "reason"]  # fmt: skip


def outlier_part(scores: pd.DataFrame, n: int, k: int, feature_set: str) -> ReportPart:
    """The ``n`` most unusual takes of :func:`~fmdistance.analysis.outlier_scores` with what each column
    means; ``outliers.csv`` has every take."""
    part = ReportPart()
    sec = part.section(f"Outliers ({feature_set}, k = {k})")
    sec.text(
        f"kth_distance: distance to the {_ordinal(k)} nearest other take; log_energy: log(E_total + 1) with "
        "E_total the sum of the mean Euler energies of all rotation channels ((deg/s)^2, the paper's e_all with "
        "constant weights); distance_z, energy_z: robust z-scores of kth_distance and log_energy over the library "
        "(median, 1.4826 MAD); glitch_score: log(1 + severity) of the take's glitch frames, whose pose jumps away "
        "and back (capture errors, against the take's own scale; 0 without glitches), glitch_frames: how many; "
        "score: the largest of the three; rank 1 is the most unusual."
    )
    ranked = scores.sort_values("rank")
    ranked = ranked.assign(file=entry_files(ranked))
    top = ranked.head(int(n)).reset_index(drop=True)
    shown = top[[c for c in OUTLIER_COLUMNS if c in top.columns]].copy()
    shown["label"] = display_labels(shown["label"])
    sec.table(shown, {"kth_distance": ".3f", "log_energy": ".3f", "distance_z": ".2f", "energy_z": ".2f",
                      "glitch_score": ".2f", "score": ".2f"})  # fmt: skip
    part.csv("outliers.csv", ranked)
    part.notes.extend(scores.attrs.get("notes", []))  # e.g. how many takes a rig that is not humanoid left out
    return part


def label_part(table: ProfileTable, feature_set: str, *, group_column: str | None = None,
               copies: str | None = None) -> ReportPart:  # fmt: skip
    """How far ``fmdistance label``'s confidence can be trusted on this library: the cross-validated
    calibration of :class:`~fmdistance.labeling.LabelClassifier` on the labelled takes (grouped by
    ``group_column`` when given, and copies of one take - the meta column ``copies`` - kept in one fold),
    its expected calibration error, the coverage/accuracy table and the reliability diagram
    (``reliability.png``, ``label_coverage.csv``)."""
    from ..labeling import LabelClassifier  # lazy: loads scipy, sklearn, rich
    from ..labeling._figure import plot_reliability  # lazy: loads scipy, sklearn, rich

    part = ReportPart()
    sec = part.section(f"Label suggestions: how far the confidence can be trusted ({feature_set})")
    try:
        groups = None
        if copies is not None:  # a take's copies never on both sides of a fold
            groups = resolve_protocol(table, exclude_same=group_column, copies=copies).exclude
        clf = LabelClassifier(feature_set=feature_set, group_column=group_column).fit(table, groups=groups)
    except FMDistanceError as e:
        sec.text(f"Left out: {e}")
        return part
    folds = len(set(clf.folds_.tolist()))
    whole = " and ".join(w for w in (f"{group_column} groups" if group_column else "", "copies" if copies else "") if w)
    how = f"{folds} folds keeping {whole} whole" if whole else f"{folds} stratified folds"
    sec.text(
        f"Each labelled take's label suggested from the others by cross-validation ({how}), its confidence "
        f"calibrated on the other folds only: out-of-fold accuracy {clf.oof_right_.mean():.3f}, expected "
        f"calibration error {clf.ece_:.3f} (10 bins). At a confidence level, the share of takes at or above "
        "it and how many of them are right:"
    )
    cov = clf.coverage()
    sec.table(cov, {"confidence_at_least": ".2f", "coverage": ".3f", "accuracy": ".3f"})
    part.figure("reliability.png", plot_reliability(clf.oof_confidence_, clf.oof_right_))
    sec.image("reliability.png", "reliability diagram: the share right against the confidence, bin by bin")
    part.csv("label_coverage.csv", cov)
    return part


def map_part(
    table: ProfileTable, feature_set: str, marked: list, *, title: str, body_map=None, unmapped: str = "drop",
    plotly_js: str = "dir",
) -> ReportPart:
    """The 3-D maps (Figure 1) of 3-LOG-est-nqua-norm and of the first 3 principal components of
    ``feature_set``, outliers marked: ``map3d.png`` and the interactive ``map3d.html`` (its plotly.js as
    ``plotly_js`` says: :func:`~fmdistance.analysis.map_html`; ``dir`` writes ``plotly.min.js`` beside)."""
    part = ReportPart()
    maps: dict[str, pd.DataFrame] = {}
    for panel, fs, pca in (
        (MAP_FEATURE_SET, MAP_FEATURE_SET, False),
        (f"first 3 principal components of {feature_set}", feature_set, True),
    ):
        try:
            maps[panel] = map_data(table, fs, pca=pca, outliers=marked, body_map=body_map, unmapped=unmapped)
        except (FMDistanceError, ValueError) as e:
            part.notes.append(f"map {panel}: {str(e).splitlines()[0]}")
    if maps:
        sec = part.section("3-D maps (paper Figure 1)")
        fig_title = f"Takes coloured by label; the top {len(marked)} outliers ringed and numbered by rank"
        part.figure("map3d.png", plot_map3d(maps, title=fig_title))
        sec.image("map3d.png", "3-D maps (Figure 1)")
        sec.link("map3d.html", "Interactive 3-D map (rotate, zoom; hover a point for its name and file)")
        part.files["map3d.html"] = map_html(maps, title=f"{title}: 3-D maps", plotly_js=plotly_js)
        if plotly_js == "dir":
            part.files[PLOTLY_JS] = plotly_js_text()
    return part


def energy_part(
    table: ProfileTable, name: str | int, *, spike_threshold: float = 10.0, n_peaks: int = 5, shown: str | None = None
) -> ReportPart:
    """Energy against time (Figure 8) of one take (a row of ``table``, or a name), with its total-energy
    spikes and tallest channel peaks; a note instead when its file cannot be read. ``shown``: how the
    report names it (default: the name)."""
    part = ReportPart()
    if isinstance(name, int | np.integer):
        hits = np.array([int(name)]) if 0 <= int(name) < len(table) else np.zeros(0, dtype=int)
        name = (shown or str(table.meta["name"].iloc[int(name)])) if len(hits) else str(name)
    else:
        hits = np.flatnonzero(table.meta["name"].astype(str).to_numpy() == name)
        name = shown or name
    try:
        if not len(hits):
            raise FMDistanceError(f"no entry is named {name!r}")
        p = _profile_of_entry(table, int(hits[0]))
    except (FMDistanceError, OSError) as e:
        part.notes.append(f"energy of {name}: {e}")
        return part
    sec = part.section(f"Energy against time of the top outlier, {name} (paper Figure 8)")
    curves = energy_curves(p)
    spikes = energy_spikes(p, spike_threshold)
    glitches = _glitches_of_entry(table, int(hits[0]), p)
    events = glitches.events if glitches is not None else None
    if glitches is not None:
        spikes = label_spikes(spikes, glitches)
    peaks = channel_peaks(curves, n_peaks)
    part.figure("energy.png", plot_energy_curves(curves, highlight=top_channels(curves, 8), spikes=spikes,
                                                 peaks=peaks, glitches=events,
                                                 title=f"{name}: energy of every channel"))  # fmt: skip
    sec.image("energy.png", f"energy against time of {name} (Figure 8)")
    sec.text(
        f"Red: energy spikes of motion, frames whose total energy over all channels has a robust z-score (over the "
        f"frames of the take) above {spike_threshold:g}; violet: spikes that glitch frames cause (pose jumps away "
        f"and back: capture errors, the bars along the top). Orange: the {len(peaks)} tallest single-channel "
        "peaks. Frame numbers are 1-based frames of the file."
    )
    if events is not None and len(events):
        sec.table(events, {"displacement": ".3f", "angle": ".1f", "z": ".1f"}, caption="glitches")
    if len(spikes):
        sec.table(spikes, {"energy": ".3g", "z": ".1f", "ratio": ".1f"}, caption="total-energy spikes")
    else:
        sec.text("No total-energy spikes above the threshold.")
    if len(peaks):
        sec.table(peaks, {"energy": ".3g", "ratio": ".1f"}, caption="tallest single-channel peaks")
    return part
