"""
Error against PCA components
============================

The paper's Figure 7: leave-one-out 1-NN error of ``61-LOG-cons-nqua-norm`` after projecting the
features on their first N principal components, for every N. A few components keep most of the
accuracy. ``fmdistance evaluate --pca N`` and ``search --pca N`` use such a projection.
"""

import fmdistance
from _common import demo_library
from fmdistance.analysis import pca_curve, plot_pca_curve

table = fmdistance.open_library(demo_library()).table()
curve = pca_curve(table, "61-LOG-cons-nqua-norm", max_components=20)
print(curve.head(8).to_string(index=False))
baseline = fmdistance.leave_one_out(table, "61-LOG-cons-nqua-norm")
print(baseline)
error = 100 * baseline.errors / baseline.n  # % error without PCA
fig = plot_pca_curve(curve, baseline=error, title="61-LOG-cons-nqua-norm, generated library")
