"""A sphinx-gallery image scraper for the Figures fmdistance's plot functions return.

They are made without pyplot (no window manager, so nothing leaks in a server), which the matplotlib
scraper cannot see; this one saves each Figure of the example's globals once.
"""

from __future__ import annotations


def scrape(block, block_vars, gallery_conf, **kwargs):
    from matplotlib.figure import Figure
    from sphinx_gallery.scrapers import figure_rst

    paths = []
    for value in list(block_vars["example_globals"].values()):
        if not isinstance(value, Figure) or getattr(value, "_fmd_scraped", False):
            continue
        value._fmd_scraped = True  # seen: pyplot's figures are the matplotlib scraper's (it runs after this)
        if getattr(value.canvas, "manager", None) is None:
            path = next(block_vars["image_path_iterator"])
            value.savefig(path, dpi=100)
            paths.append(path)
    return figure_rst(paths, gallery_conf["src_dir"])


def _get_sg_image_scraper():
    return scrape
