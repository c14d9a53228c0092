"""One report of a library: the sweep beside the paper, confusion matrix, PCA curve, 3-D map, outliers."""

from __future__ import annotations

import base64
import datetime as _dt
import html
import io
import os
import shutil
import tempfile
import warnings
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .. import __version__
from ..errors import FMDistanceError
from ..features import FEATURE_SETS
from ..table import ProfileTable
from ._data import UNLABELLED, confusion_data, log_lin_data, map_data, ranking_data
from ._io import save_text
from ._outliers import energy_curves, energy_spikes, outlier_scores, top_channels
from ._paper import PAPER_BEST, PAPER_N
from ._stats import labelled_indices
from ._sweep import TABLE_CAPTIONS, SweepResult, pca_curve, sweep

__all__ = ["build_report", "sweep_figures", "markdown_table", "REPORT_FILES"]

#: What :func:`build_report` writes into its folder.
REPORT_FILES = (
    "report.html",
    "report.md",
    "map3d.html",
    "sweep.csv",
    "outliers.csv",
    "pca.csv",
    "ranking.png",
    "log_lin.png",
    "confusion.png",
    "pca.png",
    "map3d.png",
    "energy.png",
)
MAP_FEATURE_SET = "3-LOG-est-nqua-norm"


# ------------------------------------------------------------------------------------------------ formatting
def _cell(v: Any, fmt: str | None) -> str:
    if v is None or (isinstance(v, float) and np.isnan(v)) or v is pd.NA:
        return ""
    if fmt is not None and isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool):
        return format(v, fmt)
    return str(v)


def _formatted(df: pd.DataFrame, formats: Mapping[str, str] | None = None) -> pd.DataFrame:
    formats = dict(formats or {})
    out = pd.DataFrame(index=range(len(df)))
    for c in df.columns:
        fmt = formats.get(str(c), ".2f" if pd.api.types.is_float_dtype(df[c]) else None)
        out[str(c)] = [_cell(v, fmt) for v in df[c].tolist()]
    return out


def _md(text: object) -> str:
    """Text from the data (labels, take names) for markdown: raw HTML in it is shown, never rendered.

    >>> _md("<b>walk</b> & run")
    '&lt;b&gt;walk&lt;/b&gt; &amp; run'
    """
    return html.escape(str(text), quote=False)


def markdown_table(df: pd.DataFrame, formats: Mapping[str, str] | None = None, *, index: bool = False) -> str:
    """A GitHub-flavoured markdown table of a DataFrame (floats with 2 decimals unless ``formats`` says).

    >>> print(markdown_table(pd.DataFrame({"features": ["61-LOG-cons-nqua-norm"], "% error": [2.212]})))
    | features | % error |
    | --- | ---: |
    | 61-LOG-cons-nqua-norm | 2.21 |
    """
    if index:
        df = df.reset_index()
    numeric = [pd.api.types.is_numeric_dtype(df[c]) and not pd.api.types.is_bool_dtype(df[c]) for c in df.columns]
    f = _formatted(df, formats)
    esc = lambda s: _md(s).replace("|", "\\|")  # noqa: E731
    lines = ["| " + " | ".join(esc(c) for c in f.columns) + " |"]
    lines.append("| " + " | ".join("---:" if n else "---" for n in numeric) + " |")
    for row in f.itertuples(index=False):
        lines.append("| " + " | ".join(esc(v) for v in row) + " |")
    return "\n".join(lines)


def _html_table(df: pd.DataFrame, formats: Mapping[str, str] | None = None, *, index: bool = False) -> str:
    if index:
        df = df.reset_index()
    return _formatted(df, formats).to_html(index=False, border=0, classes="t", escape=True)


def _png_bytes(fig) -> bytes:
    from ._figures import write_png

    buf = io.BytesIO()
    write_png(fig, buf, dpi=110)  # labels drawn as plain text ('$' is not math)
    return buf.getvalue()


# ------------------------------------------------------------------------------------------------ content model
@dataclass
class _Section:
    title: str
    #: ("text", str), ("table", (df, formats, caption)), ("image", (file, alt)) or ("link", (file, text))
    blocks: list[tuple[str, Any]] = field(default_factory=list)

    def text(self, s: str) -> None:
        self.blocks.append(("text", s))

    def table(self, df: pd.DataFrame, formats: Mapping[str, str] | None = None, *, caption: str = "") -> None:
        self.blocks.append(("table", (df, formats, caption)))

    def image(self, name: str, alt: str) -> None:
        self.blocks.append(("image", (name, alt)))

    def link(self, name: str, text: str) -> None:
        self.blocks.append(("link", (name, text)))


def _render_md(title: str, intro: list[str], sections: list[_Section]) -> str:
    alt = lambda s: _md(s).replace("[", "\\[").replace("]", "\\]")  # noqa: E731
    out = [f"# {_md(title)}", ""] + [line for s in intro for line in (_md(s), "")]
    for sec in sections:
        out += [f"## {_md(sec.title)}", ""]
        for kind, v in sec.blocks:
            if kind == "text":
                out += [_md(v), ""]
            elif kind == "table":
                df, fmts, caption = v
                if caption:
                    out += [f"**{_md(caption)}**", ""]
                out += [markdown_table(df, fmts), ""]
            elif kind == "image":
                out += [f"![{alt(v[1])}]({v[0]})", ""]
            elif kind == "link":
                out += [f"[{alt(v[1])}]({v[0]})", ""]
    return "\n".join(out).rstrip() + "\n"


_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;
color:#222;line-height:1.45}
h1{font-size:1.7em}h2{margin-top:2em;border-bottom:1px solid #ddd;padding-bottom:.2em}
table.t{border-collapse:collapse;font-size:.85em;margin:.5em 0 1.2em}
table.t th,table.t td{padding:.2em .6em;border-bottom:1px solid #eee;text-align:right}
table.t th{background:#f4f4f4}table.t td:first-child,table.t th:first-child{text-align:left}
.tables{display:flex;flex-wrap:wrap;gap:1.5em}img{max-width:100%;height:auto}
.cap{font-weight:600;margin-top:1em}code{background:#f4f4f4;padding:0 .2em}
"""


def _render_html(title: str, intro: list[str], sections: list[_Section], images: Mapping[str, bytes]) -> str:
    esc = html.escape
    body = [f"<h1>{esc(title)}</h1>"] + [f"<p>{esc(s)}</p>" for s in intro]
    for sec in sections:
        body.append(f"<h2>{esc(sec.title)}</h2>")
        in_tables = False
        for kind, v in sec.blocks:
            if kind == "table" and not in_tables:
                body.append('<div class="tables">')
                in_tables = True
            elif kind != "table" and in_tables:
                body.append("</div>")
                in_tables = False
            if kind == "text":
                body.append(f"<p>{esc(v)}</p>")
            elif kind == "table":
                df, fmts, caption = v
                cap = f'<div class="cap">{esc(caption)}</div>' if caption else ""
                body.append(f"<div>{cap}{_html_table(df, fmts)}</div>")
            elif kind == "image":
                name, alt = v
                data = base64.b64encode(images[name]).decode("ascii")
                body.append(f'<p><img src="data:image/png;base64,{data}" alt="{esc(alt)}"></p>')
            elif kind == "link":
                body.append(f'<p><a href="{esc(v[0])}">{esc(v[1])}</a></p>')
        if in_tables:
            body.append("</div>")
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{esc(title)}</title><style>{_CSS}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n"
    )


# ------------------------------------------------------------------------------------------------ writing
def _commit(tmp: Path, out_dir: Path, last: str = "report.html") -> None:
    """Moves the files of ``tmp`` into ``out_dir``: one rename of the folder if it is new, else file by file
    (each an atomic replace, the report page last)."""
    os.chmod(tmp, 0o755)
    if not out_dir.exists():
        try:
            os.rename(tmp, out_dir)
            return
        except OSError:
            out_dir.mkdir(parents=True, exist_ok=True)
    names = sorted(p.name for p in tmp.iterdir())
    for name in [n for n in names if n != last] + ([last] if last in names else []):
        os.replace(tmp / name, out_dir / name)
    shutil.rmtree(tmp, ignore_errors=True)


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
    from ._figures import plot_log_lin, plot_ranking, save_png

    folder = Path(folder)
    label = label or f"this library ({result.n} takes)"
    return [
        save_png(plot_ranking(ranking_data(result), label=label), folder / "ranking.png"),
        save_png(plot_log_lin(log_lin_data(result)), folder / "log_lin.png"),
    ]


def _profile_of_entry(table: ProfileTable, i: int):
    from ..profile import profile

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


def _ordinal(k: int) -> str:
    return f"{k}{'th' if 10 <= k % 100 <= 20 else {1: 'st', 2: 'nd', 3: 'rd'}.get(k % 10, 'th')}"


def _count_text(counts: pd.Series) -> str:
    return ", ".join(f"{k} {v}" for k, v in counts.items())


def build_report(
    table: ProfileTable,
    out_dir: str | os.PathLike,
    *,
    feature_set: str = PAPER_BEST,
    title: str = "FMDistance analysis",
    sweep_result: SweepResult | None = None,
    feature_sets: Iterable[str] = FEATURE_SETS,
    n_outliers: int = 10,
    k: int = 5,
    max_components: int | None = None,
    spike_threshold: float = 10.0,
    progress: Callable[[str], None] | None = None,
) -> Path:
    """Writes one self-contained HTML report and its markdown twin into ``out_dir``; returns the HTML path.

    Contents: the sweep in the layout of the paper's Tables 1-4 beside the paper's numbers, the ranking
    curve and the log-vs-linear scatter (Figures 4, 5), the confusion matrix (Figure 6) and PCA curve
    (Figure 7) of ``feature_set``, the 3-D maps (Figure 1: 3-LOG-est-nqua-norm and the first three
    principal components of ``feature_set``) with the outliers marked (also as an interactive
    ``map3d.html``), the outlier table, and the energy against time of the top outlier (Figure 8, when its
    file can be read) with its energy spikes. Figures are embedded in ``report.html`` as PNG and also
    written beside it for ``report.md``; the data behind them goes to ``sweep.csv``, ``pca.csv`` and
    ``outliers.csv`` (:data:`REPORT_FILES`). Everything is written to a temporary folder first, then
    renamed into ``out_dir`` (the page last). Without labels the classification sections are left out.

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
        What to sweep when ``sweep_result`` is not given.
    n_outliers, k : int
        How many outliers to list and mark, and the neighbour of the distance score.
    max_components : int, optional
        Last point of the PCA curve (default: all components).
    spike_threshold : float
        :func:`~fmdistance.analysis.energy_spikes` threshold for the top outlier.
    progress : callable, optional
        Called with a short message as each part is made.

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
    from ._figures import (
        plot_confusion,
        plot_energy_curves,
        plot_log_lin,
        plot_map3d,
        plot_pca_curve,
        plot_ranking,
    )
    from ._interactive import map_html

    say = progress or (lambda _m: None)
    out_dir = Path(out_dir)
    if len(table) < 2:
        raise FMDistanceError("a report needs a library of at least 2 entries")
    n_labelled = len(labelled_indices(table.meta["label"])) if "label" in table.meta else 0
    labelled = n_labelled >= 2
    images: dict[str, bytes] = {}
    sections: list[_Section] = []
    notes: list[str] = []

    def figure(name: str, fig) -> None:
        images[name] = _png_bytes(fig)

    labels = table.meta["label"] if "label" in table.meta else pd.Series([None] * len(table))
    counts = labels.where(labels.notna() & (labels.astype(str) != ""), UNLABELLED).astype(str).value_counts()
    groups = table.groups()
    intro = [
        f"{len(table)} takes, {n_labelled} labelled, {len(counts) - (UNLABELLED in counts)} classes "
        f"({_count_text(counts)}); {len(groups)} skeleton group(s).",
        f"The 'paper %' columns are the paper's numbers (Onuma, Faloutsos, Hodgins, CMU-CS-07-164: {PAPER_N} CMU "
        "takes of 12 classes); 'diff' is this library minus the paper, in percentage points. They compare "
        "only as far as the libraries are alike.",
        f"Made by fmdistance {__version__} on {_dt.datetime.now().isoformat(timespec='seconds')}.",
    ]

    result: SweepResult | None = None
    sec = _Section("Classification error of every feature set (paper Tables 1-4)")
    sections.append(sec)
    if labelled:
        say("sweep")
        result = sweep_result if sweep_result is not None else sweep(table, feature_sets)
        sec.text(result.summary().replace("\n", "; "))
        if result.skipped:
            sec.text("Skipped: " + ", ".join(result.skipped) + ".")
        if feature_set in result.skipped:
            raise FMDistanceError(
                f"{feature_set} cannot be computed on this library ({result.skipped[feature_set]}); "
                "choose another feature_set"
            )
        for name, df in result.tables().items():
            fmts = {"% error": ".2f", "paper %": ".2f", "diff": "+.2f"}
            sec.table(df, fmts, caption=f"{name}, {TABLE_CAPTIONS[name]}")
        figure("ranking.png", plot_ranking(ranking_data(result), label=f"this library ({result.n} takes)"))
        sec.image("ranking.png", "ranking of the feature sets (Figure 4)")
        sec.table(result.ranking().head(10), {"diff": "+.2f"}, caption="The 10 best feature sets")
        pairs = log_lin_data(result)
        if len(pairs):
            figure("log_lin.png", plot_log_lin(pairs))
            sec.image("log_lin.png", "log vs linear (Figure 5)")
            better = int((pairs["LOG %"] < pairs["LIN %"]).sum())
            paper_better = int((pairs["paper LOG %"] < pairs["paper LIN %"]).sum())
            sec.text(
                f"LOG has the lower error in {better} of {len(pairs)} LOG/LIN pairs "
                f"(paper: {paper_better} of {len(pairs)})."
            )
    else:
        sec.text(f"Left out: the library has {n_labelled} labelled take(s); classification needs at least 2.")

    if result is not None:
        say("confusion matrix")
        sec = _Section(f"Confusion matrix of {feature_set} (paper Figure 6)")
        sections.append(sec)
        loo = result.result(feature_set)
        sec.text(loo.summary())
        conf = confusion_data(result, feature_set)
        figure("confusion.png", plot_confusion(conf, title=f"{feature_set}: rows true, columns predicted"))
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

        say("PCA curve")
        sec = _Section(f"Error against retained principal components of {feature_set} (paper Figure 7)")
        sections.append(sec)
        curve = pca_curve(table, feature_set, max_components)
        figure("pca.png", plot_pca_curve(curve, baseline=result.error(feature_set), paper=feature_set == PAPER_BEST))
        sec.image("pca.png", "PCA curve (Figure 7)")
        best_k = curve.loc[curve["% error"] <= result.error(feature_set), "n_components"]
        sec.text(
            f"Without PCA: {result.error(feature_set):.2f}%. "
            + (f"The error is at most that from {int(best_k.min())} component(s) on; " if len(best_k) else "")
            + f"with 3 components: {curve['% error'].iloc[min(2, len(curve) - 1)]:.2f}%."
        )
        sec.table(curve, caption="error by number of components")

    say("outliers")
    k_eff = max(1, min(int(k), len(table) - 1))
    scores = outlier_scores(table, feature_set, k=k_eff)
    top = scores.sort_values("rank").head(int(n_outliers)).reset_index(drop=True)
    marked = top["name"].astype(str).tolist()

    say("3-D maps")
    sec = _Section("3-D maps (paper Figure 1)")
    maps: dict[str, pd.DataFrame] = {}
    for panel, fs, pca in (
        (MAP_FEATURE_SET, MAP_FEATURE_SET, False),
        (f"first 3 principal components of {feature_set}", feature_set, True),
    ):
        try:
            maps[panel] = map_data(table, fs, pca=pca, outliers=marked)
        except (FMDistanceError, ValueError) as e:
            notes.append(f"map {panel}: {str(e).splitlines()[0]}")
    if maps:
        sections.append(sec)
        figure("map3d.png", plot_map3d(maps, title=f"Takes coloured by label; the top {len(marked)} outliers ringed"))
        sec.image("map3d.png", "3-D maps (Figure 1)")
        sec.link("map3d.html", "Interactive 3-D map (rotate, zoom; hover a point for its name)")
        html_map = map_html(maps, title=f"{title}: 3-D maps")
    else:
        html_map = None

    sec = _Section(f"Outliers ({feature_set}, k = {k_eff})")
    sections.append(sec)
    sec.text(
        f"kth_distance: distance to the {_ordinal(k_eff)} nearest other take; log_energy: log(E_total + 1) with "
        "E_total the sum of the mean Euler energies of all rotation channels ((deg/s)^2, the paper's e_all with "
        "constant weights); distance_z, energy_z: robust z-scores over the library (median, 1.4826 MAD); "
        "score: the larger of the two; rank 1 is the most unusual."
    )
    cols = ["rank", "name", "label", "kth_distance", "distance_z", "total_energy", "energy_z", "score",
            "distance_rank", "energy_rank", "reason"]  # fmt: skip
    sec.table(top[cols], {"kth_distance": ".3f", "total_energy": ".3g", "distance_z": ".2f", "energy_z": ".2f",
                          "score": ".2f"})  # fmt: skip

    say("energy of the top outlier")
    if len(top):
        name = str(top["name"].iloc[0])
        i = int(np.flatnonzero(scores["name"].astype(str).to_numpy() == name)[0])
        sec = _Section(f"Energy against time of the top outlier, {name} (paper Figure 8)")
        try:
            p = _profile_of_entry(table, i)
        except (FMDistanceError, OSError) as e:
            notes.append(f"energy of {name}: {e}")
        else:
            sections.append(sec)
            curves = energy_curves(p)
            spikes = energy_spikes(p, spike_threshold)
            figure("energy.png", plot_energy_curves(curves, highlight=top_channels(curves, 8), spikes=spikes,
                                                    title=f"{name}: energy of every channel"))  # fmt: skip
            sec.image("energy.png", f"energy against time of {name} (Figure 8)")
            sec.text(
                f"Energy spikes: frames whose total energy over all channels has a robust z-score (over the "
                f"frames of the take) above {spike_threshold:g}; frame numbers are 1-based frames of the file."
            )
            if len(spikes):
                sec.table(spikes, {"energy": ".3g", "z": ".1f", "ratio": ".1f"})
            else:
                sec.text("No spikes above the threshold.")
    if notes:
        sec = _Section("Notes")
        sections.append(sec)
        for n in notes:
            sec.text(n)

    say("writing")
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.tmp-", dir=out_dir.parent))
    try:
        for name, data in images.items():
            (tmp / name).write_bytes(data)
        if html_map is not None:
            save_text(html_map, tmp / "map3d.html")
        if result is not None:
            result.frame().to_csv(tmp / "sweep.csv", index=False)
            if "pca.png" in images:
                curve.to_csv(tmp / "pca.csv", index=False)
        scores.sort_values("rank").to_csv(tmp / "outliers.csv", index=False)
        save_text(_render_md(title, intro, sections), tmp / "report.md")
        save_text(_render_html(title, intro, sections, images), tmp / "report.html")
        for p in tmp.iterdir():
            os.chmod(p, 0o644)
        _commit(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out_dir / "report.html"
