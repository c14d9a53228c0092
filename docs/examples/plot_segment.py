"""
Segment a long take
===================

``fmdistance segment`` cuts a take at the change points of its sliding-window energies (PELT) and,
with a library, labels each segment by its nearest labelled entry (``unknown`` when it is farther than
the library's own neighbours usually are). Here a generated session of twelve actions is segmented
against the generated library.
"""

from _common import WORK, demo_library
from fmdistance.subsequence import segment, write_demo_session

session, truth = write_demo_session(WORK / "segment" / "amc" / "08_01.amc", seed=2)
print("the session holds:", ", ".join(f"{k} {a:.1f}-{b:.1f} s" for k, a, b in truth))
seg = segment(session, library=demo_library(), penalty=1, fps=120)
print(seg.table().to_string(index=False))
fig = seg.plot()
