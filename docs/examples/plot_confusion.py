"""
A confusion matrix
==================

The paper's Figure 6: which labels leave-one-out 1-NN confuses, for one feature set of a sweep.
On the generated library walks and slow runs overlap, as they do on real captures.
``fmdistance sweep`` runs all 114 sets; here four, to keep the page fast.
"""

import fmdistance
from _common import demo_library
from fmdistance.analysis import confusion_data, plot_confusion, sweep

table = fmdistance.open_library(demo_library()).table()
sets = ["61-LOG-cons-nqua-norm", "31-LOG-cons-qua-norm", "3-LOG-est-nqua-norm", "62-POS-norm"]
result = sweep(table, sets)
print(result)
confusion = confusion_data(result, "3-LOG-est-nqua-norm")
print(confusion)
fig = plot_confusion(confusion, title="3-LOG-est-nqua-norm, generated library")
