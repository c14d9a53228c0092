"""Figures of the paper as matplotlib figures (Agg, no pyplot state), and atomic PNG saving.

Each ``plot_*`` function takes the frame a ``*_data`` function (or :func:`~fmdistance.analysis.pca_curve`,
:func:`~fmdistance.analysis.energy_curves`) returns, lays it out, and returns a
:class:`matplotlib.figure.Figure`; it computes nothing. :func:`save_png` writes one to a file.
matplotlib is imported on first use.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd

from ._data import UNLABELLED, axis_note, short_name
from ._io import atomic_write_bytes
from ._paper import PAPER_3PCA_ERROR, PAPER_N, PAPER_PCA_PRESERVED

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "plot_ranking",
    "plot_log_lin",
    "plot_confusion",
    "plot_pca_curve",
    "plot_map3d",
    "plot_energy_curves",
    "save_png",
    "label_colours",
    "highlight_colours",
]

_PAPER_STYLE = {"color": "#7f7f7f", "linestyle": "--"}


def _figure(width: float, height: float) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # lazy: loads matplotlib, PIL
    from matplotlib.figure import Figure  # lazy: loads matplotlib, PIL

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _zero_floor(ax) -> None:
    """Starts the y axis just below 0, so that points at 0 % error are not cut by the frame."""
    ax.set_ylim(bottom=-0.03 * max(ax.get_ylim()[1], 1.0))


def _legend_order(labels) -> list[str]:
    names = set(labels)
    return sorted(names - {UNLABELLED}) + ([UNLABELLED] if UNLABELLED in names else [])


def label_colours(labels: Sequence[str]) -> dict[str, str]:
    """A fixed colour per label (sorted), from matplotlib's tab10 or tab20 without their greys;
    unlabelled entries light grey.

    >>> label_colours(["walk", "run"])
    {'run': '#1f77b4', 'walk': '#ff7f0e'}
    """
    from matplotlib import colormaps  # lazy: loads matplotlib, PIL
    from matplotlib.colors import to_hex  # lazy: loads matplotlib, PIL

    names = sorted({str(x) for x in labels if str(x) != UNLABELLED})
    if len(names) <= 9:
        palette = [to_hex(colormaps["tab10"](i)) for i in range(10) if i != 7]
    else:
        palette = [to_hex(colormaps["tab20"](i)) for i in range(20) if i not in (14, 15)]
    out = {n: palette[i % len(palette)] for i, n in enumerate(names)}
    if UNLABELLED in {str(x) for x in labels}:
        out[UNLABELLED] = "#bbbbbb"
    return out


def save_png(fig: Figure, path: str | os.PathLike, *, dpi: int = 120) -> Path:
    """Writes a figure as PNG atomically (a temporary file in the same folder, then renamed).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> fig = plot_pca_curve(pd.DataFrame({"n_components": [1, 2], "% error": [20.0, 5.0]}))
    >>> p = save_png(fig, pathlib.Path(tempfile.mkdtemp()) / "pca.png")
    >>> p.read_bytes()[:4] == b"\\x89PNG"
    True
    """
    return atomic_write_bytes(path, lambda f: write_png(fig, f, dpi=dpi))


def write_png(fig: Figure, file, *, dpi: int = 120) -> None:
    """Draws ``fig`` as PNG into an open binary file, every text as plain text.

    Labels and take names are data: a ``$`` in one (``take_$5``) must not start
    matplotlib's math text, which fails on unbalanced ``$`` and would lose the
    whole figure. Text made while drawing (tick labels) is plain too.
    """
    import matplotlib  # lazy: loads matplotlib, PIL
    from matplotlib.text import Text  # lazy: loads matplotlib, PIL

    with matplotlib.rc_context({"text.parse_math": False, "text.usetex": False}):
        for t in fig.findobj(Text):
            t.set_parse_math(False)
        fig.savefig(file, format="png", dpi=dpi)


# ---------------------------------------------------------------------------------------------------- Figure 4
def plot_ranking(data: pd.DataFrame, *, title: str | None = None, label: str = "this library") -> Figure:
    """Figure 4: % error against the rank of the feature sets, with the paper's curve where ``data`` has it.

    Parameters
    ----------
    data : DataFrame
        :func:`~fmdistance.analysis.ranking_data`: ``rank``, ``features``, ``% error`` and optionally
        ``paper %``.
    title, label : str, optional
        The title, and the legend entry of ``% error``.

    Returns
    -------
    Figure

    Examples
    --------
    >>> data = pd.DataFrame({"rank": [1, 2], "features": ["61-LOG-cons-nqua-norm", "3-LIN-est-nqua-unnorm"],
    ...                      "% error": [4.0, 30.0], "paper %": [2.21, 37.17]})
    >>> fig = plot_ranking(data)
    >>> [line.get_ydata().tolist() for line in fig.axes[0].get_lines()]
    [[4.0, 30.0], [2.21, 37.17]]
    """
    fig = _figure(8.0, 4.8)
    ax = fig.add_subplot()
    ax.plot(data["rank"], data["% error"], marker="o", markersize=3.5, linewidth=1.5, label=label)
    if "paper %" in data and data["paper %"].notna().any():
        ax.plot(data["rank"], data["paper %"], marker="s", markersize=3, linewidth=1.2,
                label=f"paper ({PAPER_N} CMU takes)", **_PAPER_STYLE)  # fmt: skip
    if len(data):
        best = data.iloc[0]
        ax.annotate(
            f"best: {best['features']} ({best['% error']:.2f}%)",
            xy=(best["rank"], best["% error"]),
            xytext=(20, 45),
            textcoords="offset points",
            arrowprops={"arrowstyle": "->", "color": "0.3"},
            fontsize=9,
        )
    ax.set_xlabel("rank of the feature set (sorted by % error)")
    ax.set_ylabel("% error (leave-one-out 1-NN)")
    ax.set_title(title or "Classification error of the feature sets by rank (paper Figure 4)")
    _zero_floor(ax)
    ax.set_xlim(0, max(len(data), 1) + 1)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left")
    return fig


# ---------------------------------------------------------------------------------------------------- Figure 5
def _log_lin_panel(ax, data: pd.DataFrame, x: str, y: str, title: str, top: float) -> None:
    sizes = sorted(data["size"].unique())
    for i, size in enumerate(sizes):
        colour = f"C{i % 10}"
        for norm, marker in (("Y", "o"), ("N", "s")):
            part = data[(data["size"] == size) & (data["normalized"] == norm)]
            if len(part):
                ax.scatter(part[x], part[y], color=colour, marker=marker, s=30, edgecolor="k", linewidth=0.4,
                           label=f"{size}-***, {'norm' if norm == 'Y' else 'unnorm'}")  # fmt: skip
    ax.plot([0, top], [0, top], color="0.4", linestyle="--", linewidth=1, label="y = x")
    ax.text(0.97, 0.03, "points above the line:\nLOG is better", transform=ax.transAxes, fontsize=8,
            ha="right", va="bottom", color="0.3")  # fmt: skip
    ax.set_xlim(-0.03 * top, top)
    ax.set_ylim(-0.03 * top, top)
    ax.set_aspect("equal")
    ax.set_xlabel("% error with LOG (log(E + 1))")
    ax.set_ylabel("% error with LIN (E)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)


def plot_log_lin(data: pd.DataFrame, *, title: str | None = None) -> Figure:
    """Figure 5: % error of each LIN variant against its LOG twin, with y = x; a second panel for the paper.

    Parameters
    ----------
    data : DataFrame
        :func:`~fmdistance.analysis.log_lin_data`: ``size``, ``normalized``, ``LOG %``, ``LIN %`` and
        optionally ``paper LOG %``, ``paper LIN %``.
    title : str, optional

    Returns
    -------
    Figure
        One panel, or two (this library, the paper) when ``data`` has the paper's columns.

    Examples
    --------
    >>> data = pd.DataFrame({"size": [61, 3], "normalized": ["Y", "N"], "LOG %": [3.0, 12.0],
    ...                      "LIN %": [5.0, 30.0]})
    >>> fig = plot_log_lin(data)
    >>> len(fig.axes), fig.axes[0].get_xlabel()
    (1, '% error with LOG (log(E + 1))')
    """
    paper = "paper LOG %" in data and data["paper LOG %"].notna().any()
    cols = ["LOG %", "LIN %"] + (["paper LOG %", "paper LIN %"] if paper else [])
    top = float(data[cols].max().max()) * 1.08 if len(data) else 1.0
    top = max(top, 1.0)
    fig = _figure(11.5 if paper else 6.5, 5.6)
    axes = fig.subplots(1, 2 if paper else 1, squeeze=False)[0]
    _log_lin_panel(axes[0], data, "LOG %", "LIN %", "this library", top)
    if paper:
        _log_lin_panel(axes[1], data, "paper LOG %", "paper LIN %", f"paper ({PAPER_N} CMU takes)", top)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right center", fontsize=8, title="feature set")
    fig.suptitle(title or "Log vs linear energies: each point is one variant (paper Figure 5)")
    return fig


# ---------------------------------------------------------------------------------------------------- Figure 6
def plot_confusion(confusion: pd.DataFrame, *, title: str | None = None) -> Figure:
    """Figure 6: confusion matrix heatmap, counts in the cells (empty cells are 0), class names on the axes.

    Parameters
    ----------
    confusion : DataFrame
        Rows: true label, columns: predicted label (``LooResult.confusion``).
    title : str, optional

    Returns
    -------
    Figure

    Examples
    --------
    >>> conf = pd.DataFrame([[4, 1], [0, 5]], index=["run", "walk"], columns=["run", "walk"])
    >>> fig = plot_confusion(conf)
    >>> sorted(t.get_text() for t in fig.axes[0].texts)
    ['1', '4', '5']
    """
    n_rows, n_cols = confusion.shape
    width = max(5.5, 1.6 + 0.55 * n_cols + 0.09 * max((len(str(c)) for c in confusion.index), default=0))
    height = max(4.5, 1.8 + 0.5 * n_rows + 0.06 * max((len(str(c)) for c in confusion.columns), default=0))
    fig = _figure(width, height)
    ax = fig.add_subplot()
    values = confusion.to_numpy()
    im = ax.imshow(values, cmap="Blues", vmin=0, aspect="equal")
    top = values.max() if values.size else 0
    for i in range(n_rows):
        for j in range(n_cols):
            v = int(values[i, j])
            if v:
                ax.text(j, i, str(v), ha="center", va="center", fontsize=9,
                        color="white" if v > 0.6 * top else "black")  # fmt: skip
    ax.set_xticks(range(n_cols), [str(c) for c in confusion.columns], rotation=40, ha="right", fontsize=9)
    ax.set_yticks(range(n_rows), [str(c) for c in confusion.index], fontsize=9)
    ax.set_xlabel("predicted label")
    ax.set_ylabel("true label")
    ax.set_title(title or "Confusion matrix (paper Figure 6)", fontsize=11)
    fig.colorbar(im, ax=ax, shrink=0.8, label="takes")
    return fig


# ---------------------------------------------------------------------------------------------------- Figure 7
def plot_pca_curve(
    curve: pd.DataFrame, *, baseline: float | None = None, paper: bool = False, title: str | None = None
) -> Figure:
    """Figure 7: % error against the number of retained principal components.

    Parameters
    ----------
    curve : DataFrame
        :func:`~fmdistance.analysis.pca_curve`: ``n_components``, ``% error``.
    baseline : float, optional
        The % error without PCA, drawn as a horizontal line.
    paper : bool
        Also mark the paper's 3-PCA error (15.49%) and the 18 components it found enough.
    title : str, optional

    Returns
    -------
    Figure

    Examples
    --------
    >>> curve = pd.DataFrame({"n_components": [1, 2, 3], "% error": [40.0, 12.5, 5.0]})
    >>> fig = plot_pca_curve(curve, baseline=5.0, paper=True)
    >>> fig.axes[0].get_lines()[0].get_ydata().tolist()
    [40.0, 12.5, 5.0]
    """
    fig = _figure(7.5, 4.6)
    ax = fig.add_subplot()
    ax.plot(curve["n_components"], curve["% error"], marker="o", markersize=3.5, label="this library")
    if baseline is not None:
        ax.axhline(baseline, color="C2", linestyle=":", label=f"no PCA: {baseline:.2f}%")
    if paper:
        ax.plot([3], [PAPER_3PCA_ERROR], marker="s", linestyle="none", color="0.4",
                label=f"paper: 3 components, {PAPER_3PCA_ERROR:.2f}%")  # fmt: skip
        ax.axvline(PAPER_PCA_PRESERVED, color="0.6", linestyle="--", linewidth=1,
                   label=f"paper: accuracy kept from {PAPER_PCA_PRESERVED} components")  # fmt: skip
    ax.set_xlabel("number of retained principal components")
    ax.set_ylabel("% error (leave-one-out 1-NN)")
    ax.set_title(title or "Error against retained principal components (paper Figure 7)")
    _zero_floor(ax)
    ax.set_xlim(0, max(int(curve["n_components"].max()) if len(curve) else 1, 1) + 1)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=9)
    return fig


# ---------------------------------------------------------------------------------------------------- Figure 1
def _outlier_key(df: pd.DataFrame) -> list[str]:
    """"rank  name (label)" of each marked take, in rank order (the numbers drawn beside the points);
    an unlabelled take has its name only."""
    out = df[df["outlier"]]
    if "outlier_rank" in out:
        out = out.sort_values("outlier_rank", kind="stable")
        ranks = out["outlier_rank"].astype(int).tolist()
    else:
        ranks = list(range(1, len(out) + 1))
    return [
        f"{r:>2}  {short_name(n)}" + ("" if lab == UNLABELLED else f" ({lab})")
        for r, n, lab in zip(ranks, out["name"], out["label"], strict=True)
    ]


def plot_map3d(maps: Mapping[str, pd.DataFrame] | pd.DataFrame, *, title: str | None = None) -> Figure:
    """Figure 1: 3-D scatter of the takes coloured by label, outliers ringed in red and numbered by rank.

    The numbers beside the ringed points are the outliers' ranks; a key beside the legend gives each
    rank's (shortened) name and label, so that close outliers do not pile their names on each other.
    Each panel explains its three axes below it.

    Parameters
    ----------
    maps : DataFrame or mapping of panel title -> DataFrame
        :func:`~fmdistance.analysis.map_data` frames: ``name``, ``label``, three coordinate columns
        (their names label the axes), ``outlier`` and optionally ``outlier_rank``. One panel per frame.
    title : str, optional

    Returns
    -------
    Figure

    Examples
    --------
    >>> df = pd.DataFrame({"name": ["a", "b", "c"], "label": ["run", "walk", "walk"], "e_all": [0.0, 1.0, 2.0],
    ...                    "r_u/l": [0.0, 1.0, 0.5], "r_l/t": [1.0, 0.0, 0.2], "outlier": [False, False, True]})
    >>> fig = plot_map3d({"3-LOG-est-nqua-norm": df})
    >>> fig.axes[0].get_xlabel(), [t.get_text().strip() for t in fig.axes[0].texts][:1]
    ('e_all', ['1'])
    """
    from matplotlib.lines import Line2D  # lazy: loads matplotlib, PIL

    if isinstance(maps, pd.DataFrame):
        maps = {"": maps}
    labels = _legend_order(str(x) for df in maps.values() for x in df["label"])
    colours = label_colours(labels)
    fig = _figure(6.0 * len(maps) + 2.6, 7.0)
    for k, (panel, df) in enumerate(maps.items()):
        ax = fig.add_subplot(1, len(maps), k + 1, projection="3d")
        x, y, z = df.columns[2:5]
        for lab in labels:
            part = df[df["label"] == lab]
            if len(part):
                ax.scatter(part[x], part[y], part[z], color=colours[lab], s=18, depthshade=False,
                           edgecolor="k", linewidth=0.3, label=lab if k == 0 else None)  # fmt: skip
        out = df[df["outlier"]]
        if len(out):
            ax.scatter(out[x], out[y], out[z], s=130, facecolor="none", edgecolor="red", linewidth=1.6,
                       depthshade=False, label="outlier (rank)" if k == 0 else None)  # fmt: skip
            ranks = out["outlier_rank"] if "outlier_rank" in out else pd.Series(range(1, len(out) + 1), index=out.index)
            for (_, r), rank in zip(out.iterrows(), ranks, strict=True):
                ax.text(r[x], r[y], r[z], f"  {int(rank)}", color="red", fontsize=8, fontweight="bold", ha="left",
                        va="bottom")  # fmt: skip
        ax.set_xlabel(x, fontsize=9)
        ax.set_ylabel(y, fontsize=9)
        ax.set_zlabel(z, fontsize=9)
        ax.tick_params(labelsize=7)
        if panel:
            ax.set_title(panel, fontsize=10)
        ax.text2D(0.5, -0.02, "\n".join(axis_note(str(a)) for a in (x, y, z)), transform=ax.transAxes,
                  ha="center", va="top", fontsize=7, color="0.25")  # fmt: skip
    fig.legend(loc="outside right upper", fontsize=8, title="label", markerscale=1.2)
    key = next((_outlier_key(df) for df in maps.values() if df["outlier"].any()), [])
    if key:
        blank = [Line2D([], [], linestyle="none")] * len(key)
        fig.legend(blank, key, loc="outside right lower", fontsize=7, title="outliers", handlelength=0,
                   handletextpad=0, prop={"family": "monospace", "size": 7})  # fmt: skip
    if title:
        fig.suptitle(title)
    return fig


# ---------------------------------------------------------------------------------------------------- Figure 8
def highlight_colours(n: int) -> list[str]:
    """``n`` distinct colours for highlighted lines, none of them grey (grey is for "other channels").

    >>> cs = highlight_colours(12)
    >>> len(set(cs)), "#7f7f7f" in cs
    (12, False)
    """
    from matplotlib import colormaps  # lazy: loads matplotlib, PIL
    from matplotlib.colors import to_hex  # lazy: loads matplotlib, PIL

    tab10 = [to_hex(colormaps["tab10"](i)) for i in range(10) if i != 7]
    extra = [to_hex(colormaps["tab20"](i)) for i in range(1, 20, 2) if i != 15]
    extra += [to_hex(colormaps["Dark2"](i)) for i in range(8) if i != 7]
    palette = tab10 + [c for c in extra if c not in tab10]
    return [palette[i % len(palette)] for i in range(int(n))]


def plot_energy_curves(
    curves: pd.DataFrame,
    *,
    highlight: Sequence[str] | None = None,
    spikes: pd.DataFrame | None = None,
    peaks: pd.DataFrame | None = None,
    title: str | None = None,
    log: bool = False,
    glitches: pd.DataFrame | None = None,
) -> Figure:
    """Figure 8: per-frame energy of every channel (one line per DOF) against the frame number.

    Parameters
    ----------
    curves : DataFrame
        :func:`~fmdistance.analysis.energy_curves`: index ``frame``, one column per channel.
    highlight : sequence of str, optional
        Channels drawn in colour (never grey) and named in the legend (e.g.
        :func:`~fmdistance.analysis.top_channels`); the others are thin grey lines.
    spikes : DataFrame, optional
        :func:`~fmdistance.analysis.energy_spikes`: total-energy events, shaded red from ``first`` to ``last``.
    peaks : DataFrame, optional
        :func:`~fmdistance.analysis.channel_peaks`: the tallest single-channel peaks, shaded orange and
        named by channel.
    glitches : DataFrame, optional
        ``Glitches.events`` (:func:`fmdistance.glitch.find_glitches`): marked as dark violet bars
        along the top of the plot, from ``first`` to ``last``.
    log : bool
        Logarithmic energy axis.
    title : str, optional

    Returns
    -------
    Figure

    Examples
    --------
    >>> import numpy as np
    >>> curves = pd.DataFrame({"a.rx": [0.0, 1.0, 9.0, 1.0], "b.ry": [1.0, 1.0, 1.0, 1.0]},
    ...                       index=pd.Index([3, 4, 5, 6], name="frame"))
    >>> spikes = pd.DataFrame({"first": [5], "last": [5]})
    >>> peaks = pd.DataFrame({"frame": [5], "channel": ["a.rx"], "energy": [9.0]})
    >>> fig = plot_energy_curves(curves, highlight=["a.rx"], spikes=spikes, peaks=peaks)
    >>> [line.get_label() for line in fig.axes[0].get_lines()], len(fig.axes[0].patches)
    (['other channels (1)', 'a.rx'], 2)
    >>> spikes["kind"] = ["glitch"]
    >>> fig = plot_energy_curves(curves, spikes=spikes, glitches=pd.DataFrame({"first": [5], "last": [5]}))
    >>> sorted(p.get_label() for p in fig.axes[0].patches)
    ['energy spike from a glitch', 'glitch frames (capture errors)']
    """
    highlight = [c for c in (highlight or []) if c in curves.columns]
    fig = _figure(10.0, 5.0)
    ax = fig.add_subplot()
    frames = curves.index.to_numpy()
    rest = [c for c in curves.columns if c not in highlight]
    for i, c in enumerate(rest):
        ax.plot(frames, curves[c].to_numpy(), color="0.72", linewidth=0.6,
                label=f"other channels ({len(rest)})" if i == 0 else None)  # fmt: skip
    for c, colour in zip(highlight, highlight_colours(len(highlight)), strict=True):
        ax.plot(frames, curves[c].to_numpy(), linewidth=1.1, label=c, color=colour)
    if spikes is not None and len(spikes):
        labels = {"burst": "energy burst (motion)", "glitch": "energy spike from a glitch"}
        colours = {"burst": "red", "glitch": "darkviolet"}
        seen: set[str] = set()
        for _, s in spikes.iterrows():
            kind = s["kind"] if "kind" in spikes.columns else None
            label = labels.get(kind, "energy spike")
            ax.axvspan(s["first"] - 0.5, s["last"] + 0.5, color=colours.get(kind, "red"), alpha=0.15, linewidth=0,
                       label=label if label not in seen else None)  # fmt: skip
            seen.add(label)
    if glitches is not None and len(glitches):
        for i, (_, g) in enumerate(glitches.iterrows()):
            ax.axvspan(g["first"] - 0.5, g["last"] + 0.5, ymin=0.965, ymax=1.0, color="indigo", alpha=0.9,
                       linewidth=0, label="glitch frames (capture errors)" if i == 0 else None)  # fmt: skip
    if peaks is not None and len(peaks):
        for i, (_, pk) in enumerate(peaks.iterrows()):
            f = float(pk["frame"])
            ax.axvspan(f - 1.5, f + 1.5, color="orange", alpha=0.35, linewidth=0,
                       label="tallest channel peaks" if i == 0 else None)  # fmt: skip
            ax.annotate(str(pk["channel"]), xy=(f, 1.0), xycoords=("data", "axes fraction"), xytext=(2, -4),
                        textcoords="offset points", rotation=90, ha="left", va="top", fontsize=7,
                        color="#a05000")  # fmt: skip
    if log:
        ax.set_yscale("symlog", linthresh=1.0)
    ax.set_xlabel("frame (1-based, numbering of the original file)")
    ax.set_ylabel("energy per channel, (deg/s)\u00b2 or (unit/s)\u00b2")
    ax.set_title(title or "Energy against time, one line per channel (paper Figure 8)")
    ax.set_xlim(frames[0] if len(frames) else 0, frames[-1] if len(frames) else 1)
    ax.grid(True, alpha=0.3)
    fig.legend(loc="outside right upper", fontsize=8)
    return fig
