"""
Find a motion in a long take
============================

``fmdistance find`` compares a query with every window of every take of a library, so a kick is found
inside a long session of walks, runs and waves. Here a generated session of twelve actions is
indexed with the generated library; a kick of the library is the query. The figure shows the
session's energy against time, where its two kicks really are (green) and where ``find`` put its hits
in the session (red, with their rank).
"""

import fmdistance
import matplotlib.pyplot as plt
import numpy as np
from _common import WORK, demo_library
from fmdistance.analysis import energy_curves
from fmdistance.subsequence import WindowSearch, write_demo_session

session, truth = write_demo_session(WORK / "session" / "amc" / "07_01.amc", seed=1)
print("the session holds:", ", ".join(f"{k} {a:.1f}-{b:.1f} s" for k, a, b in truth))
demo = demo_library()
library = WORK / "with_session.fmd"
table = fmdistance.open_library(demo).table()
labels = dict(zip(table.meta["name"], table.labels, strict=True))
fmdistance.index_library([WORK / "demo", WORK / "session"], library, labels=labels, fps=120, progress=False)

query = "04_02"  # a kick of the library
hits = WindowSearch().fit(library).find(query, k=10)
print(hits[["rank", "name", "label", "start_s", "end_s", "distance", "match"]].to_string(index=False))

p = fmdistance.profile(session, fps=120, curves=True)
curves = energy_curves(p)
fig, ax = plt.subplots(figsize=(9, 3.4), layout="constrained")
angles = [c for c in curves.columns if c.rsplit(".", 1)[-1].startswith("r")]  # the rotation channels
times = (curves.index.to_numpy() - 1) / p.fps  # the index is the 1-based frame of the file
ax.plot(times, np.log1p(curves[angles].sum(axis=1)), color="0.2", lw=1)
for kind, a, b in truth:
    if kind == "kick":
        ax.axvspan(a, b, color="tab:green", alpha=0.25, lw=0)
for _, h in hits[hits["name"] == session.stem].iterrows():
    ax.axvspan(h["start_s"], h["end_s"], color="tab:red", alpha=0.25, lw=0)
    ax.text((h["start_s"] + h["end_s"]) / 2, ax.get_ylim()[1] * 0.92, f"#{h['rank']}", ha="center", color="tab:red")
ax.set(xlabel="time (s)", ylabel="log(1 + joint-angle energy)",
       title=f"find {query} in a generated session: true kicks green, hits red")
