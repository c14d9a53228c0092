"""Analyses of a labelled library, as in section 4 of the paper: the sweep, figures, outliers, a report.

* :func:`sweep` - leave-one-out 1-NN % error of all 114 feature sets (Tables 1-4) -> :class:`SweepResult`
  (``tables()``, ``ranking()``, beside :data:`PAPER_ERRORS`); :func:`pca_curve` (Figure 7).
* :func:`outlier_scores`, :func:`outliers` - unusual takes of a library (neighbour distance, energy,
  glitches); :func:`energy_spikes` - frames of one take where the energy spikes, :func:`label_spikes` -
  which of them glitches cause (:mod:`fmdistance.glitch`), :func:`glitch_scores` - per take;
  :func:`energy_curves` (Figure 8), :func:`channel_peaks`.
* Figure data: :func:`ranking_data` (Figure 4), :func:`log_lin_data` (Figure 5), :func:`confusion_data`
  (Figure 6), :func:`map_data` (Figure 1); figures: ``plot_*`` (matplotlib, Agg), :func:`save_png`,
  :func:`map_html` / :func:`save_map_html` (interactive plotly page, works offline).
* :func:`build_report` - one HTML page and a markdown file with all of it.
* :func:`demo` - generate a labelled library, index, evaluate and search it (``fmdistance demo``).

matplotlib and plotly are imported only by the functions that draw.

>>> from fmdistance import analysis
>>> len(analysis.PAPER_ERRORS), analysis.PAPER_ERRORS["61-LOG-cons-nqua-norm"]
(114, 2.21)
"""

from ._data import (
    UNLABELLED,
    axis_note,
    channel_peaks,
    confusion_data,
    display_labels,
    log_lin_data,
    map_data,
    ranking_data,
    short_name,
)
from ._demo import DEMO_FEATURE_SETS, DemoResult, demo
from ._figures import (
    highlight_colours,
    label_colours,
    plot_confusion,
    plot_energy_curves,
    plot_log_lin,
    plot_map3d,
    plot_pca_curve,
    plot_ranking,
    save_png,
)
from ._glitch import glitch_scores, label_spikes
from ._interactive import PLOTLY_JS, PLOTLY_JS_MODES, map_html, plotly_js_text, save_map_html
from ._io import save_text
from ._outliers import energy_curves, energy_spikes, frame_numbers, outlier_scores, outliers, top_channels
from ._paper import (
    PAPER_3PCA_ERROR,
    PAPER_BEST,
    PAPER_CLASSES,
    PAPER_CONFUSION,
    PAPER_ERRORS,
    PAPER_N,
    PAPER_OUTLIERS,
    PAPER_PCA_PRESERVED,
    paper_caveat,
)
from ._report import REPORT_FILES, build_report, markdown_table, sweep_figures
from ._reproduce import ReproduceResult, reproduce
from ._stats import robust_z
from ._sweep import TABLE_CAPTIONS, TABLE_SIZES, SweepResult, pca_curve, sweep

__all__ = [
    "demo",
    "DemoResult",
    "DEMO_FEATURE_SETS",
    "reproduce",
    "ReproduceResult",
    "sweep",
    "SweepResult",
    "pca_curve",
    "TABLE_SIZES",
    "TABLE_CAPTIONS",
    "outlier_scores",
    "outliers",
    "energy_spikes",
    "label_spikes",
    "glitch_scores",
    "energy_curves",
    "frame_numbers",
    "top_channels",
    "robust_z",
    "ranking_data",
    "log_lin_data",
    "confusion_data",
    "map_data",
    "channel_peaks",
    "axis_note",
    "short_name",
    "display_labels",
    "UNLABELLED",
    "plot_ranking",
    "plot_log_lin",
    "plot_confusion",
    "plot_pca_curve",
    "plot_map3d",
    "plot_energy_curves",
    "label_colours",
    "highlight_colours",
    "save_png",
    "save_text",
    "map_html",
    "plotly_js_text",
    "PLOTLY_JS",
    "PLOTLY_JS_MODES",
    "save_map_html",
    "build_report",
    "sweep_figures",
    "markdown_table",
    "REPORT_FILES",
    "PAPER_ERRORS",
    "PAPER_N",
    "PAPER_BEST",
    "PAPER_CLASSES",
    "PAPER_CONFUSION",
    "PAPER_3PCA_ERROR",
    "PAPER_PCA_PRESERVED",
    "PAPER_OUTLIERS",
    "paper_caveat",
]
