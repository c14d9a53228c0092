"""The 3-D map (Figure 1) as one self-contained interactive HTML page (plotly, the library embedded)."""

from __future__ import annotations

from collections.abc import Mapping

import pandas as pd

from ._io import save_text

__all__ = ["map_html", "save_map_html"]


def map_html(maps: Mapping[str, pd.DataFrame] | pd.DataFrame, *, title: str = "FMDistance 3-D map") -> str:
    """An HTML page with one rotatable 3-D scatter per map; hovering a point names the motion.

    The plotly.js library is embedded (``include_plotlyjs=True``), so the page works offline.
    Points are coloured by label (one legend entry per label, toggling it in every panel);
    outliers are drawn as red diamonds with their names.

    Parameters
    ----------
    maps : DataFrame or mapping of panel title -> DataFrame
        :func:`~fmdistance.analysis.map_data` frames.
    title : str

    Returns
    -------
    str
        The full HTML document.

    Examples
    --------
    >>> df = pd.DataFrame({"name": ["a", "b"], "label": ["x", "y"], "e_all": [0.0, 1.0],
    ...                    "r_u/l": [0.0, 1.0], "r_l/t": [1.0, 0.0], "outlier": [False, True]})
    >>> page = map_html({"3-LOG": df})
    >>> page.lower().startswith("<!doctype html>"), "plotly" in page, '"b"' in page
    (True, True, True)
    """
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    from ._figures import _legend_order, label_colours

    if isinstance(maps, pd.DataFrame):
        maps = {"": maps}
    panels = list(maps.items())
    labels = _legend_order(str(x) for _, df in panels for x in df["label"])
    colours = label_colours(labels)
    fig = make_subplots(
        rows=1,
        cols=len(panels),
        specs=[[{"type": "scene"}] * len(panels)],
        subplot_titles=[p for p, _ in panels],
        horizontal_spacing=0.02,
    )
    for k, (_, df) in enumerate(panels):
        x, y, z = df.columns[2:5]
        hover = (
            "<b>%{customdata[0]}</b><br>label: %{customdata[1]}<br>"
            f"{x}: %{{x:.3f}}<br>{y}: %{{y:.3f}}<br>{z}: %{{z:.3f}}<extra></extra>"
        )
        for lab in labels:
            part = df[df["label"] == lab]
            if not len(part):
                continue
            fig.add_trace(
                go.Scatter3d(
                    x=part[x], y=part[y], z=part[z], mode="markers", name=lab, legendgroup=lab,
                    showlegend=k == 0, marker={"size": 4, "color": colours[lab], "line": {"width": 0}},
                    text=part["name"], customdata=part[["name", "label"]].to_numpy(), hovertemplate=hover,
                ),
                row=1, col=k + 1,
            )  # fmt: skip
        out = df[df["outlier"]]
        if len(out):
            fig.add_trace(
                go.Scatter3d(
                    x=out[x], y=out[y], z=out[z], mode="markers+text", name="outlier", legendgroup="outlier",
                    showlegend=k == 0, text=out["name"], textposition="top center", textfont={"color": "red"},
                    marker={"size": 7, "symbol": "diamond-open", "color": "red", "line": {"width": 2}},
                    customdata=out[["name", "label"]].to_numpy(), hovertemplate=hover,
                ),
                row=1, col=k + 1,
            )  # fmt: skip
        scene = "scene" if k == 0 else f"scene{k + 1}"
        fig.layout[scene].update(xaxis_title=x, yaxis_title=y, zaxis_title=z)
    fig.update_layout(title=title, height=700, legend={"title": "label"}, margin={"l": 0, "r": 0, "t": 60, "b": 0})
    return fig.to_html(include_plotlyjs=True, full_html=True)


def save_map_html(maps: Mapping[str, pd.DataFrame] | pd.DataFrame, path, *, title: str = "FMDistance 3-D map"):
    """Writes :func:`map_html` to ``path`` atomically and returns the path.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> df = pd.DataFrame({"name": ["a", "b"], "label": ["x", "y"], "PC1": [0.0, 1.0], "PC2": [0.0, 1.0],
    ...                    "PC3": [1.0, 0.0], "outlier": [False, False]})
    >>> save_map_html(df, pathlib.Path(tempfile.mkdtemp()) / "map3d.html").name
    'map3d.html'
    """
    return save_text(map_html(maps, title=title), path)
