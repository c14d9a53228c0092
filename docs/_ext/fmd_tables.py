"""Pages of the documentation made from the code when the build starts, so they cannot drift.

``_generated/feature_sets.md``: every registered feature-set family's columns on the CMU skeleton, from
:func:`fmdistance.features.compute_features` on generated takes. The guide includes it.

``_generated/demo.txt``: what ``fmdistance demo`` prints, run on this build's code.

``api/generated/MODULE.rst``: one page per public module (:data:`API_MODULES`) documenting every name of
its ``__all__`` (autodoc, numpydoc), with a summary table.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

def _profiles(folder: Path) -> list:
    import fmdistance
    from fmdistance.datasets import synthetic

    paths = [synthetic.write_demo_take(folder / "amc" / f"0{i}_01.amc", kind, seed=i)
             for i, kind in enumerate(("walk", "run"), 1)]  # fmt: skip
    return [fmdistance.profile(p, fps=120) for p in paths]


def _names(columns: list[str]) -> str:
    """The columns, grouped by block prefix where there is one (``E/``, ``RPOS/`` ...)."""
    groups: dict[str, list[str]] = {}
    for c in columns:
        head, sep, tail = c.partition("/")
        block = sep and head.isupper()  # a block of the plus and pose sets: E/, RPOS/, ROOT/, PM/, CT/
        groups.setdefault(head if block else "", []).append(tail if block else c)
    parts = []
    for key, names in groups.items():
        joints = list(dict.fromkeys(n.rsplit(".", 1)[0] for n in names))
        if len(names) == 9 * len(joints) and all(n.rsplit(".", 1)[-1].startswith("R") for n in names):
            shown = "9 per joint (`.R00` to `.R22`) of " + ", ".join(f"`{j}`" for j in joints)  # mean rotations
        else:
            shown = ", ".join(f"`{n}`" for n in names)
        parts.append(f"**{key}** ({len(names)}): {shown}" if key else shown)
    return "<br>".join(parts)


def feature_set_table() -> str:
    """A Markdown table of every registered family's columns on the CMU (ASF/AMC) skeleton
    (:mod:`fmdistance.features._families`: each family's rows, what it is and the profile fields it reads)."""
    from fmdistance.features import compute_features
    from fmdistance.features._families import families

    with tempfile.TemporaryDirectory() as d:
        profiles = _profiles(Path(d))
        rows = ["| family | source | what it is | reads | columns on the CMU skeleton |",
                "| --- | --- | --- | --- | --- |"]  # fmt: skip
        for fam in families():
            for label, name, what in fam.docs:
                _X, columns = compute_features(profiles, name)
                cell = f"{len(columns)}: {_names(columns)}"
                if "-LOG-" in name:
                    _X, lin = compute_features(profiles, name.replace("-LOG-", "-LIN-"))
                    if lin != columns:
                        cell += f"<br>LIN: {_names(lin)}"
                reads = ", ".join(f"`{f}`" for f in fam.needs)
                rows.append(f"| `{label}` | {fam.source} | {what} | {reads} | {cell} |")
    counts = ", ".join(f"{len(f.names)} {f.name}" for f in families())
    head = (f"Generated from the registry of feature-set families and `fmdistance.features.compute_features` "
            f"when these pages were built: {counts} sets. The `LOG`/`LIN`, `cons`/`est`, `qua`/`nqua` and "
            "`norm`/`unnorm` parts change the numbers, not the columns (but for the names of the LIN ratios of 3 "
            "and 4). *Reads*: the stored profile fields a family's sets are made from."
            "\n\n")  # fmt: skip
    return head + "\n".join(rows) + "\n"


#: the public modules of the API reference, in the order of its table of contents
API_MODULES = (
    "fmdistance", "fmdistance.io", "fmdistance.motion", "fmdistance.profile", "fmdistance.table",
    "fmdistance.library", "fmdistance.rig", "fmdistance.features", "fmdistance.search", "fmdistance.evaluation",
    "fmdistance.subsequence", "fmdistance.analysis", "fmdistance.datasets", "fmdistance.datasets.synthetic",
    "fmdistance.datasets.styled", "fmdistance.kinematics", "fmdistance.glitch", "fmdistance.bindpose",
    "fmdistance.checks", "fmdistance.rotations", "fmdistance.errors", "fmdistance.labeling",
    "fmdistance.duplicates", "fmdistance.web",
)  # fmt: skip


def public_names(module) -> list[str]:
    """``__all__``, else the module's own public functions and classes (not what it imports)."""
    import inspect

    if hasattr(module, "__all__"):
        return list(module.__all__)
    return [n for n, v in vars(module).items() if not n.startswith("_") and (inspect.isfunction(v) or
            inspect.isclass(v)) and getattr(v, "__module__", None) == module.__name__]  # fmt: skip


def module_page(name: str) -> str:
    """The reST of one module's page."""
    import importlib
    import inspect

    module = importlib.import_module(name)
    names = public_names(module)
    parent, _, last = name.rpartition(".")
    # fmdistance.profile is also the function fmdistance.profile: the module page then makes no target
    shadowed = bool(parent) and not inspect.ismodule(getattr(importlib.import_module(parent), last, None))
    lines = [name, "=" * len(name), "", f".. automodule:: {name}", "   :no-members:",
             *(["   :no-index:"] if shadowed else []), "",
             f".. currentmodule:: {name}", ""]  # fmt: skip
    # the package's own names are documented once, on the page of the module they come from
    elsewhere = {n: home for n in names if name == "fmdistance" and (home := _home(n, getattr(module, n)))}
    if names:
        shown = [f"~{elsewhere[n].removeprefix(name + '.')}.{n}" if n in elsewhere else n for n in names]
        lines += [".. autosummary::", "   :nosignatures:", "", *(f"   {n}" for n in shown), ""]
    for n in (n for n in names if n not in elsewhere):
        obj = getattr(module, n)
        if inspect.isclass(obj):
            lines += [f".. autoclass:: {n}", "   :members:", ""]
        elif callable(obj):
            lines += [f".. autofunction:: {n}", ""]
        else:
            lines += [f".. autodata:: {n}", "   :no-value:", ""]
    return "\n".join(lines)


def _home(name: str, obj) -> str | None:
    """The first other module of the reference whose ``__all__`` has ``obj`` under ``name``."""
    import importlib

    for other in API_MODULES[1:]:
        module = importlib.import_module(other)
        if getattr(module, name, None) is obj and name in public_names(module):
            return other
    return None


def _put(target: Path, text: str) -> None:
    target.parent.mkdir(parents=True, exist_ok=True)
    if not target.is_file() or target.read_text(encoding="utf-8") != text:  # unchanged: not read again
        target.write_text(text, encoding="utf-8")


def demo_output() -> str:
    """``fmdistance demo``'s report, with the temporary folder it ran in written as ``demo``."""
    from fmdistance.analysis import demo

    with tempfile.TemporaryDirectory() as d:
        text = demo(Path(d) / "demo").report()
        return text.replace(str(Path(d)) + "/", "") + "\n"


def _write(app) -> None:
    src = Path(app.srcdir)
    _put(src / "_generated" / "feature_sets.md", feature_set_table())
    _put(src / "_generated" / "demo.txt", demo_output())
    for name in API_MODULES:
        _put(src / "api" / "generated" / f"{name}.rst", module_page(name))


def setup(app):
    app.connect("builder-inited", _write)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
