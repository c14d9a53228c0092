"""The 3-D map (Figure 1) as an interactive HTML page (plotly): plotly.js inlined, in one shared file beside
the page (:data:`PLOTLY_JS`, still offline), or from plotly's CDN."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import pandas as pd

from ..errors import FMDistanceError
from ._data import axis_note
from ._figures import _legend_order, label_colours
from ._io import save_text

__all__ = ["map_html", "save_map_html", "plotly_js_text", "PLOTLY_JS", "PLOTLY_JS_MODES"]

#: The shared copy of plotly.js that pages made with ``plotly_js="dir"`` load from their own folder.
PLOTLY_JS = "plotly.min.js"
#: Where a page gets plotly.js: ``dir`` (:data:`PLOTLY_JS` beside it), ``inline`` (in the page), ``cdn``.
PLOTLY_JS_MODES = ("dir", "inline", "cdn")


_PAGE_CSS = "<style>html,body{margin:0;padding:0;height:100%;overflow:hidden}</style>"


def plotly_js_text() -> str:
    """The minified plotly.js of the installed plotly package (what :data:`PLOTLY_JS` holds)."""
    from plotly.offline import get_plotlyjs  # lazy: loads plotly, email

    return get_plotlyjs()


def _include(plotly_js: str) -> bool | str:
    if plotly_js not in PLOTLY_JS_MODES:
        raise FMDistanceError(f"plotly_js must be one of {', '.join(PLOTLY_JS_MODES)}; got {plotly_js!r}")
    return {"inline": True, "cdn": "cdn", "dir": "directory"}[plotly_js]


def map_html(
    maps: Mapping[str, pd.DataFrame] | pd.DataFrame, *, title: str = "FMDistance 3-D map", plotly_js: str = "inline"
) -> str:
    """An HTML page with one rotatable 3-D scatter per map; hovering a point names the motion and its file.

    With ``plotly_js="inline"`` the plotly.js library (some 4.5 MB) is embedded, so the page works offline
    on its own; ``"dir"`` loads it from :data:`PLOTLY_JS` beside the page (offline too, one copy for
    every page of a folder: :func:`save_map_html` writes it); ``"cdn"`` from plotly's CDN. The
    figure fills the browser window and follows it when it is resized. Points are coloured by
    label (one legend entry per label, toggling it in every panel); outliers are red diamonds
    numbered by their rank, and a note under each panel says what its three axes are.

    Parameters
    ----------
    maps : DataFrame or mapping of panel title -> DataFrame
        :func:`~fmdistance.analysis.map_data` frames.
    title : str
    plotly_js : {"inline", "dir", "cdn"}
        Where the page gets plotly.js.

    Returns
    -------
    str
        The full HTML document.

    Examples
    --------
    >>> df = pd.DataFrame({"name": ["a", "b"], "label": ["x", "y"], "e_all": [0.0, 1.0],
    ...                    "r_u/l": [0.0, 1.0], "r_l/t": [1.0, 0.0], "outlier": [False, True],
    ...                    "path": ["/m/a.bvh", "/m/b.bvh"]})
    >>> page = map_html({"3-LOG": df})
    >>> page.lower().startswith("<!doctype html>"), "plotly" in page, '"b"' in page, "b.bvh" in page
    (True, True, True, True)
    """
    include = _include(plotly_js)
    import plotly.graph_objects as go  # lazy: loads plotly, email
    from plotly.subplots import make_subplots  # lazy: loads plotly, PIL, email

    if isinstance(maps, pd.DataFrame):
        maps = {"": maps}
    panels = list(maps.items())
    labels = _legend_order(str(x) for _, df in panels for x in df["label"])
    colours = label_colours(labels)
    n = len(panels)
    gap = 0.02
    fig = make_subplots(
        rows=1, cols=n, specs=[[{"type": "scene"}] * n], subplot_titles=[p for p, _ in panels],
        horizontal_spacing=gap,
    )  # fmt: skip
    for k, (_, df) in enumerate(panels):
        x, y, z = df.columns[2:5]
        paths = df["path"].fillna("").astype(str) if "path" in df else pd.Series([""] * len(df), index=df.index)
        ranks = df["outlier_rank"] if "outlier_rank" in df else pd.Series(0, index=df.index)
        data = pd.DataFrame({"name": df["name"], "label": df["label"], "path": paths, "rank": ranks})
        hover = (
            "<b>%{customdata[0]}</b><br>label: %{customdata[1]}<br>file: %{customdata[2]}<br>"
            f"{x}: %{{x:.3f}}<br>{y}: %{{y:.3f}}<br>{z}: %{{z:.3f}}<extra></extra>"
        )
        for lab in labels:
            part = df["label"] == lab
            if not part.any():
                continue
            fig.add_trace(
                go.Scatter3d(
                    x=df.loc[part, x], y=df.loc[part, y], z=df.loc[part, z], mode="markers", name=lab,
                    legendgroup=lab, showlegend=k == 0, marker={"size": 4, "color": colours[lab], "line": {"width": 0}},
                    customdata=data[part].to_numpy(), hovertemplate=hover,
                ),
                row=1, col=k + 1,
            )  # fmt: skip
        out = df["outlier"].astype(bool)
        if out.any():
            rank = ranks[out].astype(int)
            fig.add_trace(
                go.Scatter3d(
                    x=df.loc[out, x], y=df.loc[out, y], z=df.loc[out, z], mode="markers+text",
                    name="outlier (rank)", legendgroup="outlier", showlegend=k == 0,
                    text=[str(r) if r else "" for r in rank], textposition="middle right",
                    textfont={"color": "red", "size": 11},
                    marker={"size": 7, "symbol": "diamond-open", "color": "red", "line": {"width": 2}},
                    customdata=data[out].to_numpy(),
                    hovertemplate="outlier %{customdata[3]}: " + hover,
                ),
                row=1, col=k + 1,
            )  # fmt: skip
        scene = "scene" if k == 0 else f"scene{k + 1}"
        fig.layout[scene].update(
            xaxis={"title": {"text": x, "font": {"size": 11}}, "tickfont": {"size": 9}},
            yaxis={"title": {"text": y, "font": {"size": 11}}, "tickfont": {"size": 9}},
            zaxis={"title": {"text": z, "font": {"size": 11}}, "tickfont": {"size": 9}},
            aspectmode="cube",
            camera={"eye": {"x": 1.55, "y": 1.55, "z": 1.0}},  # a little further than plotly's: axis titles fit
            domain={"x": list(fig.layout[scene].domain.x), "y": [0.13, 0.95]},  # room for the axis notes below
        )
        width = (1.0 - gap * (n - 1)) / n
        fig.add_annotation(
            text="<br>".join(axis_note(str(a)) for a in (x, y, z)), x=k * (width + gap) + width / 2, y=0.01,
            xref="paper", yref="paper", xanchor="center", yanchor="bottom", showarrow=False,
            font={"size": 11, "color": "#444"}, align="left",
        )  # fmt: skip
    fig.update_layout(
        title={"text": title, "x": 0.01, "xanchor": "left"}, autosize=True,
        legend={"title": {"text": "label"}, "orientation": "h", "x": 0.5, "xanchor": "center", "y": 0.0,
                "yanchor": "top"},
        margin={"l": 0, "r": 0, "t": 70, "b": 30},
    )  # fmt: skip
    page = fig.to_html(
        include_plotlyjs=include, full_html=True, default_width="100%", default_height="100vh",
        config={"responsive": True, "displaylogo": False},
    )  # fmt: skip
    return page.replace("<head>", "<head>" + _PAGE_CSS, 1)


def save_map_html(
    maps: Mapping[str, pd.DataFrame] | pd.DataFrame, path, *, title: str = "FMDistance 3-D map", plotly_js: str = "dir"
):
    """Writes :func:`map_html` to ``path`` atomically and returns the path; with ``plotly_js="dir"`` (the
    default) also :data:`PLOTLY_JS` beside it, once (a folder of maps shares one copy).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> df = pd.DataFrame({"name": ["a", "b"], "label": ["x", "y"], "PC1": [0.0, 1.0], "PC2": [0.0, 1.0],
    ...                    "PC3": [1.0, 0.0], "outlier": [False, False]})
    >>> out = save_map_html(df, pathlib.Path(tempfile.mkdtemp()) / "map3d.html")
    >>> out.name, sorted(p.name for p in out.parent.iterdir())
    ('map3d.html', ['map3d.html', 'plotly.min.js'])
    """
    page = save_text(map_html(maps, title=title, plotly_js=plotly_js), path)
    if plotly_js == "dir":
        js = Path(path).parent / PLOTLY_JS
        text = plotly_js_text()
        if not js.is_file() or js.stat().st_size != len(text.encode("utf-8")):
            save_text(text, js)
    return page
