"""One report of a library: the sweep beside the paper, confusion matrix, PCA curve, 3-D map, outliers."""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path

from ..errors import FMDistanceError
from ..features import FEATURE_SETS, PLUS_SETS
from ..table import ProfileTable
from ._data import log_lin_data, ranking_data
from ._figures import (
    plot_log_lin,
    plot_ranking,
    save_png,
)
from ._interactive import PLOTLY_JS_MODES
from ._io import save_text
from ._outliers import outlier_scores
from ._paper import PAPER_BEST
from ._render import _commit, _render_html, _render_md, _Section, markdown_table
from ._report_parts import (  # noqa: F401
    MAP_FEATURE_SET,
    OUTLIER_COLUMNS,
    Progress,
    ReportPart,
    _count_text,
    _glitches_of_entry,
    _ordinal,
    _profile_of_entry,
    _quiet,
    confusion_part,
    energy_part,
    entry_files,
    label_part,
    map_part,
    outlier_part,
    pca_part,
    pca_rows,
    report_intro,
    sweep_part,
)
from ._sweep import SweepResult, sweep

__all__ = [
    "build_report",
    "sweep_figures",
    "markdown_table",
    "REPORT_FILES",
    "ReportPart",
    "report_intro",
    "sweep_part",
    "confusion_part",
    "pca_part",
    "pca_rows",
    "map_part",
    "outlier_part",
    "energy_part",
    "render_report",
    "write_report",
]

#: What :func:`build_report` writes into its folder.
REPORT_FILES = (
    "report.html",
    "report.md",
    "map3d.html",
    "plotly.min.js",
    "sweep.csv",
    "outliers.csv",
    "pca.csv",
    "ranking.png",
    "log_lin.png",
    "confusion.png",
    "pca.png",
    "reliability.png",
    "label_coverage.csv",
    "map3d.png",
    "energy.png",
)


def sweep_figures(result: SweepResult, folder: str | os.PathLike, *, label: str | None = None) -> list[Path]:
    """Writes the sweep's ranking curve (``ranking.png``, Figure 4) and log-vs-linear scatter
    (``log_lin.png``, Figure 5), each beside the paper's, into ``folder``; returns their paths.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> import fmdistance
    >>> from fmdistance.analysis import sweep
    >>> from fmdistance.datasets import synthetic
    >>> from fmdistance.table import ProfileTable
    >>> kinds = [k for k in ("walk", "run") for _ in range(3)]
    >>> ps = [fmdistance.profile(synthetic.make_motion(k, seed=i)) for i, k in enumerate(kinds)]
    >>> r = sweep(ProfileTable.from_profiles(ps, labels=kinds), ["29-LOG-est-qua-norm", "29-LIN-est-qua-norm"])
    >>> [p.name for p in sweep_figures(r, tempfile.mkdtemp())]
    ['ranking.png', 'log_lin.png']
    """
    folder = Path(folder)
    label = label or f"this library ({result.n} takes)"
    return [
        save_png(plot_ranking(ranking_data(result), label=label), folder / "ranking.png"),
        save_png(plot_log_lin(log_lin_data(result)), folder / "log_lin.png"),
    ]


def render_report(title: str, intro: list[str], parts: Iterable[ReportPart]) -> dict[str, str | bytes]:
    """Every file of the report: ``report.md``, ``report.html`` (figures embedded), the figures and
    the data files of the parts; the parts' notes in a last section."""
    parts = list(parts)
    sections = [sec for part in parts for sec in part.sections]
    images = {k: v for part in parts for k, v in part.images.items()}
    notes = [n for part in parts for n in part.notes]
    if notes:
        sec = _Section("Notes")
        for n in notes:
            sec.text(n)
        sections.append(sec)
    files: dict[str, str | bytes] = dict(images)
    for part in parts:
        files.update(part.files)
    files["report.md"] = _render_md(title, intro, sections)
    files["report.html"] = _render_html(title, intro, sections, images)
    return files


def write_report(files: Mapping[str, str | bytes], out_dir: str | os.PathLike) -> Path:
    """Writes the report's files into a temporary folder beside ``out_dir``, then moves them into it
    (``report.html`` last); returns ``out_dir / "report.html"``."""
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.tmp-", dir=out_dir.parent))
    try:
        for name, data in files.items():
            if isinstance(data, bytes):
                (tmp / name).write_bytes(data)
            else:
                save_text(data, tmp / name)
        for p in tmp.iterdir():
            os.chmod(p, 0o644)
        _commit(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out_dir / "report.html"


def build_report(
    table: ProfileTable,
    out_dir: str | os.PathLike,
    *,
    feature_set: str = PAPER_BEST,
    title: str = "FMDistance analysis",
    sweep_result: SweepResult | None = None,
    feature_sets: Iterable[str] = (*FEATURE_SETS, *PLUS_SETS),
    exclude_same=None,
    copies=None,
    n_outliers: int = 10,
    k: int = 5,
    max_components: int | None = None,
    spike_threshold: float = 10.0,
    lead: Iterable[str] = (),
    preface: Iterable[ReportPart] = (),
    progress: Progress | None = None,
    body_map=None,
    unmapped: str = "drop",
    plotly_js: str = "dir",
) -> Path:
    """Writes one self-contained HTML report and its markdown twin into ``out_dir``; returns the HTML path.

    Contents: the sweep in the layout of the paper's Tables 1-4 beside the paper's numbers, the ranking
    curve and the log-vs-linear scatter (Figures 4, 5), the confusion matrix (Figure 6) and PCA curve
    (Figure 7) of ``feature_set``, the 3-D maps (Figure 1: 3-LOG-est-nqua-norm and the first three
    principal components of ``feature_set``) with the outliers marked (also as an interactive
    ``map3d.html``), the outlier table, and the energy against time of the top outlier (Figure 8, when its
    file can be read) with its energy spikes and tallest channel peaks. Figures are embedded in
    ``report.html`` as PNG and also written beside it for ``report.md``; the data behind them goes to
    ``sweep.csv``, ``pca.csv`` and ``outliers.csv`` (:data:`REPORT_FILES`). Everything is written to a
    temporary folder first, then renamed into ``out_dir`` (the page last). Without labels the
    classification sections are left out. Wherever the paper's numbers are shown beside this library's,
    the report says so when the data are not like the paper's (its 226 takes of 12 classes).

    Each part is made by a stage function of this module (:func:`report_intro`, :func:`sweep_part`,
    :func:`confusion_part`, :func:`pca_part`, :func:`map_part`, :func:`outlier_part`,
    :func:`energy_part`), then :func:`render_report` and :func:`write_report`.

    Parameters
    ----------
    table : ProfileTable
    out_dir : path-like
    feature_set : str
        The set of the confusion matrix, PCA curve, PCA map and outlier distances.
    title : str
    sweep_result : SweepResult, optional
        A sweep already computed on ``table`` (e.g. by a ``reproduce`` command), else one is run.
    feature_sets : iterable of str
        What to sweep when ``sweep_result`` is not given (default: the paper's 114 and the plus sets,
        which the report marks as not in the paper).
    exclude_same : str, optional
        The sweep's protocol (:func:`~fmdistance.analysis.sweep`): neighbours only from entries whose
        meta column differs. The report states the protocol beside the numbers.
    copies : str, optional
        A meta column of each entry's group of copies (``report --dedupe``:
        :func:`~fmdistance.duplicates.with_copy_groups`): a query's copies are never its neighbours in
        the sweep and the PCA curve (the protocol stated says so).
    n_outliers, k : int
        How many outliers to list and mark, and the neighbour of the distance score.
    max_components : int, optional
        Last point of the PCA curve (default: all components).
    spike_threshold : float
        :func:`~fmdistance.analysis.energy_spikes` threshold for the top outlier.
    lead : iterable of str
        Paragraphs placed before everything else (e.g. what of the paper's data ``reproduce`` found).
    preface : iterable of ReportPart
        Sections placed first (e.g. the per-class table of ``reproduce``); their files are written too.
    progress : callable, optional
        Called as ``progress(stage, done, total)`` while each part is made (``done == 0`` when a stage
        starts; ``total`` None when unknown).
        The user's mapping file and what to do with joints it cannot map, as for
        :func:`~fmdistance.features.compute_features`.
    plotly_js : {"dir", "inline", "cdn"}
        Where ``map3d.html`` gets plotly.js: ``dir`` (default) a shared ``plotly.min.js`` beside it (works
        offline), ``inline`` inside the page (some 4.5 MB more), ``cdn`` plotly's CDN (needs the network).

    Returns
    -------
    Path
        ``out_dir / "report.html"``.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> import fmdistance
    >>> from fmdistance.datasets import synthetic
    >>> from fmdistance.table import ProfileTable
    >>> kinds = [k for k in synthetic.CLASSES for _ in range(3)]
    >>> ps = [fmdistance.profile(synthetic.make_motion(k, seed=i)) for i, k in enumerate(kinds)]
    >>> t = ProfileTable.from_profiles(ps, labels=kinds, names=[f"take{i:02d}" for i in range(len(kinds))])
    >>> page = build_report(t, pathlib.Path(tempfile.mkdtemp()) / "report", feature_sets=["61-LOG-cons-nqua-norm"])
    >>> page.name, sorted(p.name for p in page.parent.glob("*.md"))
    ('report.html', ['report.md'])
    """
    say = progress or _quiet
    if plotly_js not in PLOTLY_JS_MODES:
        raise FMDistanceError(f"plotly_js must be one of {', '.join(PLOTLY_JS_MODES)}; got {plotly_js!r}")
    if len(table) < 2:
        raise FMDistanceError("a report needs a library of at least 2 entries")
    parts = list(preface)
    result: SweepResult | None = None
    if table.n_labelled >= 2:
        if sweep_result is None:
            names = list(feature_sets)
            say("leave-one-out 1-NN of every feature set", 0, len(names))
            sweep_result = sweep(
                table, names, body_map=body_map, unmapped=unmapped,
                progress=lambda d, t, _n: say("leave-one-out 1-NN of every feature set", d, t),
                exclude_same=exclude_same, copies=copies,
            )  # fmt: skip
        result = sweep_result
        if feature_set in result.skipped:
            raise FMDistanceError(
                f"{feature_set} cannot be computed on this library ({result.skipped[feature_set]}); "
                "choose another feature set (-f NAME)"
            )
        say("tables and figures of the sweep", 0, None)
        parts.append(sweep_part(result))
        say("confusion matrix", 0, None)
        parts.append(confusion_part(result, feature_set))
        say("PCA curve", 0, None)
        parts.append(pca_part(table, result, feature_set, max_components, progress=say, body_map=body_map,
                              unmapped=unmapped, exclude_same=exclude_same, copies=copies))  # fmt: skip
        say("label calibration", 0, None)
        group = exclude_same if isinstance(exclude_same, str) else None
        parts.append(label_part(table, feature_set, group_column=group, copies=copies))
    else:
        left_out = ReportPart()
        left_out.section("Classification error of every feature set (paper Tables 1-4)").text(
            f"Left out: the library has {table.n_labelled} labelled take(s); classification needs at least 2."
        )
        parts.append(left_out)

    say("outlier scores", 0, None)
    k_eff = max(1, min(int(k), len(table) - 1))
    scores = outlier_scores(table, feature_set, k=k_eff, body_map=body_map, unmapped=unmapped)
    ranked = scores.sort_values("rank")
    marked = [int(e) for e in ranked["entry"].head(int(n_outliers))]  # by entry: names repeat across sources
    say("3-D maps", 0, None)
    parts.append(map_part(table, feature_set, marked, title=title, body_map=body_map, unmapped=unmapped,
                          plotly_js=plotly_js))  # fmt: skip
    parts.append(outlier_part(scores, n_outliers, k_eff, feature_set))
    if marked:
        top_file = entry_files(ranked)[0]
        say(f"energy of the top outlier, {top_file}", 0, None)
        parts.append(energy_part(table, marked[0], spike_threshold=spike_threshold, shown=top_file))

    say("writing the report", 0, None)
    files = render_report(title, [*lead, *report_intro(table, result)], parts)
    return write_report(files, out_dir)
