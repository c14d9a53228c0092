"""The report's rendering: tables as markdown and HTML, the sections model, the HTML page, and the
atomic commit of a report folder (:mod:`._report` builds the parts)."""

from __future__ import annotations

import base64
import html
import io
import os
import shutil
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ._figures import write_png


# ------------------------------------------------------------------------------------------------ formatting
def _cell(v: Any, fmt: str | None) -> str:
    if v is None or (isinstance(v, float) and np.isnan(v)) or v is pd.NA:
        return ""
    if fmt is not None and isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool):
        return format(v, fmt)
    return str(v)


def _formatted(df: pd.DataFrame, formats: Mapping[str, str] | None = None) -> pd.DataFrame:
    formats = dict(formats or {})
    out = pd.DataFrame(index=range(len(df)))
    for c in df.columns:
        fmt = formats.get(str(c), ".2f" if pd.api.types.is_float_dtype(df[c]) else None)
        out[str(c)] = [_cell(v, fmt) for v in df[c].tolist()]
    return out


def _md(text: object) -> str:
    """Text from the data (labels, take names) for markdown: raw HTML in it is shown, never rendered.

    >>> _md("<b>walk</b> & run")
    '&lt;b&gt;walk&lt;/b&gt; &amp; run'
    """
    return html.escape(str(text), quote=False)


def markdown_table(df: pd.DataFrame, formats: Mapping[str, str] | None = None, *, index: bool = False) -> str:
    """A GitHub-flavoured markdown table of a DataFrame (floats with 2 decimals unless ``formats`` says).

    >>> print(markdown_table(pd.DataFrame({"features": ["61-LOG-cons-nqua-norm"], "% error": [2.212]})))
    | features | % error |
    | --- | ---: |
    | 61-LOG-cons-nqua-norm | 2.21 |
    """
    if index:
        df = df.reset_index()
    numeric = [pd.api.types.is_numeric_dtype(df[c]) and not pd.api.types.is_bool_dtype(df[c]) for c in df.columns]
    f = _formatted(df, formats)
    esc = lambda s: _md(s).replace("|", "\\|")  # noqa: E731
    lines = ["| " + " | ".join(esc(c) for c in f.columns) + " |"]
    lines.append("| " + " | ".join("---:" if n else "---" for n in numeric) + " |")
    for row in f.itertuples(index=False):
        lines.append("| " + " | ".join(esc(v) for v in row) + " |")
    return "\n".join(lines)


def _html_table(df: pd.DataFrame, formats: Mapping[str, str] | None = None, *, index: bool = False) -> str:
    """An HTML table: numbers right-aligned, text left-aligned, everything escaped."""
    if index:
        df = df.reset_index()
    numeric = [pd.api.types.is_numeric_dtype(df[c]) and not pd.api.types.is_bool_dtype(df[c]) for c in df.columns]
    f = _formatted(df, formats)
    align = ['class="n"' if n else 'class="s"' for n in numeric]
    head = "".join(f"<th {a}>{html.escape(str(c))}</th>" for a, c in zip(align, f.columns, strict=True))
    rows = [
        "<tr>" + "".join(f"<td {a}>{html.escape(str(v))}</td>" for a, v in zip(align, row, strict=True)) + "</tr>"
        for row in f.itertuples(index=False)
    ]
    return f'<table class="t"><thead><tr>{head}</tr></thead><tbody>' + "".join(rows) + "</tbody></table>"


def _png_bytes(fig) -> bytes:
    buf = io.BytesIO()
    write_png(fig, buf, dpi=110)  # labels drawn as plain text ('$' is not math)
    return buf.getvalue()


# ------------------------------------------------------------------------------------------------ content model
@dataclass
class _Section:
    title: str
    #: ("text", str), ("table", (df, formats, caption)), ("image", (file, alt)) or ("link", (file, text))
    blocks: list[tuple[str, Any]] = field(default_factory=list)

    def text(self, s: str) -> None:
        self.blocks.append(("text", s))

    def table(self, df: pd.DataFrame, formats: Mapping[str, str] | None = None, *, caption: str = "") -> None:
        self.blocks.append(("table", (df, formats, caption)))

    def image(self, name: str, alt: str) -> None:
        self.blocks.append(("image", (name, alt)))

    def link(self, name: str, text: str) -> None:
        self.blocks.append(("link", (name, text)))


def _render_md(title: str, intro: list[str], sections: list[_Section]) -> str:
    alt = lambda s: _md(s).replace("[", "\\[").replace("]", "\\]")  # noqa: E731
    out = [f"# {_md(title)}", ""] + [line for s in intro for line in (_md(s), "")]
    for sec in sections:
        out += [f"## {_md(sec.title)}", ""]
        for kind, v in sec.blocks:
            if kind == "text":
                out += [_md(v), ""]
            elif kind == "table":
                df, fmts, caption = v
                if caption:
                    out += [f"**{_md(caption)}**", ""]
                out += [markdown_table(df, fmts), ""]
            elif kind == "image":
                out += [f"![{alt(v[1])}]({v[0]})", ""]
            elif kind == "link":
                out += [f"[{alt(v[1])}]({v[0]})", ""]
    return "\n".join(out).rstrip() + "\n"


_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;
color:#222;line-height:1.45}
h1{font-size:1.7em}h2{margin-top:2em;border-bottom:1px solid #ddd;padding-bottom:.2em}
table.t{border-collapse:collapse;font-size:.85em;margin:.5em 0 1.2em}
table.t th,table.t td{padding:.2em .6em;border-bottom:1px solid #eee}
table.t th{background:#f4f4f4}table.t .n{text-align:right}table.t .s{text-align:left}
.tables{display:flex;flex-wrap:wrap;gap:1.5em}img{max-width:100%;height:auto}
.cap{font-weight:600;margin-top:1em}code{background:#f4f4f4;padding:0 .2em}
"""


def _render_html(title: str, intro: list[str], sections: list[_Section], images: Mapping[str, bytes]) -> str:
    esc = html.escape
    body = [f"<h1>{esc(title)}</h1>"] + [f"<p>{esc(s)}</p>" for s in intro]
    for sec in sections:
        body.append(f"<h2>{esc(sec.title)}</h2>")
        in_tables = False
        for kind, v in sec.blocks:
            if kind == "table" and not in_tables:
                body.append('<div class="tables">')
                in_tables = True
            elif kind != "table" and in_tables:
                body.append("</div>")
                in_tables = False
            if kind == "text":
                body.append(f"<p>{esc(v)}</p>")
            elif kind == "table":
                df, fmts, caption = v
                cap = f'<div class="cap">{esc(caption)}</div>' if caption else ""
                body.append(f"<div>{cap}{_html_table(df, fmts)}</div>")
            elif kind == "image":
                name, alt = v
                data = base64.b64encode(images[name]).decode("ascii")
                body.append(f'<p><img src="data:image/png;base64,{data}" alt="{esc(alt)}"></p>')
            elif kind == "link":
                body.append(f'<p><a href="{esc(v[0])}">{esc(v[1])}</a></p>')
        if in_tables:
            body.append("</div>")
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{esc(title)}</title><style>{_CSS}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n"
    )


# ------------------------------------------------------------------------------------------------ writing
def _commit(tmp: Path, out_dir: Path, last: str = "report.html") -> None:
    """Moves the files of ``tmp`` into ``out_dir``: one rename of the folder if it is new, else file by file
    (each an atomic replace, the report page last)."""
    os.chmod(tmp, 0o755)
    if not out_dir.exists():
        try:
            os.rename(tmp, out_dir)
            return
        except OSError:
            out_dir.mkdir(parents=True, exist_ok=True)
    names = sorted(p.name for p in tmp.iterdir())
    for name in [n for n in names if n != last] + ([last] if last in names else []):
        os.replace(tmp / name, out_dir / name)
    shutil.rmtree(tmp, ignore_errors=True)
