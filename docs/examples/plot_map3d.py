"""
The 3-D map of a library
========================

The paper's Figure 1: every take of a library as a point, placed by the three body-part energies of
``3-LOG-est-nqua-norm`` (total energy, upper/lower and limbs/trunk ratios) and coloured by its label.
Here the library is generated: 36 takes of six actions (``fmdistance demo`` makes the same one).
``fmdistance report`` draws it too, with an interactive HTML version.
"""

import fmdistance
from _common import demo_library
from fmdistance.analysis import map_data, plot_map3d

table = fmdistance.open_library(demo_library()).table()
print(table)
points = map_data(table, "3-LOG-est-nqua-norm")
print(points.head())
fig = plot_map3d(points, title="3-LOG-est-nqua-norm, generated library")
