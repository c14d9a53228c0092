"""
Energy against time, with glitches
==================================

The paper's Figure 8: the kinetic energy of a take frame by frame. A capture error shows as a spike
that jumps away and back. Here a generated walk gets a one-frame flip of the left foot; the
glitch detector (:func:`fmdistance.glitch.find_glitches`) finds it, and the energy spikes are marked
``glitch`` or ``burst`` (vigorous motion). With the CMU files beside the checkout, the paper's noisy
ballet take 05_06 is drawn too. ``fmdistance energy FILE -o energy.png`` draws the same figure.
"""

import tempfile
from pathlib import Path

import fmdistance
from _common import CMU
from fmdistance.analysis import (
    channel_peaks,
    energy_curves,
    energy_spikes,
    label_spikes,
    plot_energy_curves,
    top_channels,
)
from fmdistance.datasets import synthetic
from fmdistance.glitch import glitches_of
from fmdistance.io.writers import write_bvh


def draw(path, title):
    p = fmdistance.profile(path, curves=True, time_base="paper")
    glitches = glitches_of(path, p)
    spikes = label_spikes(energy_spikes(p), glitches)
    print(title, "-", len(glitches.events), "glitch event(s); spikes:")
    print(spikes.to_string(index=False) if len(spikes) else "none")
    curves = energy_curves(p)
    return plot_energy_curves(curves, highlight=top_channels(curves), spikes=spikes, peaks=channel_peaks(curves),
                              glitches=glitches.events, title=title)


m = synthetic.make_motion("walk", seed=3, glitches=False)
m.channels[200, m.skeleton.channel_names.index("lfoot.rx")] += 90.0  # a one-frame flip at frame 201
take = Path(tempfile.mkdtemp()) / "walk_glitch.bvh"
write_bvh(take, m)
fig = draw(take, "generated walk, left foot flipped at frame 201")

# %%
# The paper's noisy take, when the CMU files are beside the checkout:
ballet = CMU / "asfamc" / "05" / "05_06.amc"
if ballet.is_file():
    fig2 = draw(ballet, "CMU 05_06 (ballet): the right leg flips")
else:
    print(f"skipped: {ballet} is not there (the shared CMU files are not beside this checkout)")
