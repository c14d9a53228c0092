"""
The paper's sweep beside its numbers
====================================

The paper's Tables 1-4 and Figure 4: the leave-one-out 1-NN error of all 114 feature sets, ranked,
beside the error the paper reports for each. ``fmdistance reproduce --data cmu/`` runs it on the
paper's 226 CMU trials (downloading what is missing). Here it runs on the CMU AMC files beside the
checkout that the paper's list labels (with the paper's 5-frame filter, as ``reproduce`` does), or,
without them, on the generated library; either way not the paper's 226 takes, and it says so.
"""

import fmdistance
from _common import CMU, WORK, demo_library
from fmdistance.analysis import PAPER_ERRORS, paper_caveat, plot_ranking, ranking_data, sweep
from fmdistance.datasets import paper226_labels

if (CMU / "asfamc").is_dir():
    library = WORK / "cmu-amc.fmd"
    labels = paper226_labels()
    fmdistance.index_library([CMU / "asfamc"], library, labels=labels, time_base="paper", progress=False)
    what = "the shared CMU AMC files the paper's list labels"
else:
    print(f"note: {CMU} is not there (the shared CMU files); the generated library is used instead")
    library = demo_library()
    what = "the generated library"

table = fmdistance.open_library(library).table().labelled()
result = sweep(table)
print(f"{what}: {table.n_labelled} labelled takes of {table.meta['label'].nunique()} classes")
print(paper_caveat(result.n, result.classes) or "like for like with the paper")
frame = result.frame()  # with the paper's error of each set ("paper %") and the difference
best = frame.sort_values(["% error", "features"])[["features", "% error", "paper %", "diff"]]
print(best.head(12).to_string(index=False))
print(f"{len(PAPER_ERRORS)} sets have a paper figure")
fig = plot_ranking(ranking_data(result), title=f"all 114 feature sets ranked: {what}")
