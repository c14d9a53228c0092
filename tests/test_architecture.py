"""The house rules that a test can check: the format registry is complete and is what ``read`` uses."""

from __future__ import annotations

import importlib

import pytest
from fmdistance import io
from fmdistance.datasets import synthetic
from fmdistance.errors import UnsupportedFormatError
from fmdistance.io import _formats
from fmdistance.io.writers import write_bvh


def test_every_registered_format_names_a_reader_and_is_sniffed() -> None:
    assert set(_formats._SNIFF_ORDER) == set(_formats.names()) == set(io.FORMATS)
    for f in _formats.FORMATS:
        module, _, fn = f.reader.partition(":")
        reader = getattr(importlib.import_module(module, "fmdistance.io"), fn)
        assert callable(reader) and getattr(io, fn) is reader  # the readers' public functions, re-exported
        assert all(e.startswith(".") and e == e.lower() for e in f.extensions)
        assert all(_formats.by_extension(e) is f for e in f.extensions)
    assert [f.name for f in _formats.FORMATS if f.skeleton_file] == ["amc"]


@pytest.mark.parametrize("name", ["BVH", "bvh"])
def test_read_goes_through_the_registry(tmp_path, name) -> None:
    m = synthetic.make_motion("walk", seed=1, seconds=1.0)
    path = tmp_path / "walk.take"  # an extension the registry does not know: the format is given
    write_bvh(path, m)
    got = io.read(path, format=name)
    assert got.format == "bvh" and got.n_frames == m.n_frames and got.n_channels == m.n_channels
    with pytest.raises(UnsupportedFormatError, match="unknown format 'nope'"):
        io.read(path, format="nope")


def test_no_module_imports_names_from_the_package_root() -> None:
    """The import contracts read ``from .. import _core`` as an import of the root (the compiled core is not
    a Python file), so they ignore imports of the root: this keeps those to the core and submodules."""
    import ast
    from pathlib import Path

    import fmdistance

    top = Path(fmdistance.__file__).parent
    bad = []
    for path in top.rglob("*.py"):
        rel = path.relative_to(top)
        depth = len(rel.parts) - 1  # the dots of a relative import that reach the root
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.ImportFrom) or node.module not in (None, "fmdistance"):
                continue
            if node.module is None and node.level != depth + 1:
                continue
            for a in node.names:
                if a.name != "_core" and not (top / a.name).with_suffix(".py").exists() and not (top / a.name).is_dir():
                    bad.append(f"{rel}:{node.lineno} imports {a.name} from the package root")
    assert bad == []


def test_every_function_level_import_says_why_it_is_late() -> None:
    """Imports go at the top of the module, but for those that defer a heavy or optional library (or one a
    command seldom needs): each of those says why, in a ``# lazy: ...`` comment on its line or the line above
    (one comment above a run of imports, line after line, covers the run)."""
    import ast
    from pathlib import Path

    import fmdistance

    top = Path(fmdistance.__file__).parent
    bad = []
    for path in sorted(top.rglob("*.py")):
        lines = path.read_text(encoding="utf-8").splitlines()
        late: dict[int, ast.Import | ast.ImportFrom] = {}
        for fn in ast.walk(ast.parse("\n".join(lines))):
            if isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
                late |= {n.lineno: n for n in ast.walk(fn) if isinstance(n, ast.Import | ast.ImportFrom)}
        covered: set[int] = set()  # end lines of the imports that say why
        for line, node in sorted(late.items()):
            here, above = lines[line - 1], lines[line - 2] if line > 1 else ""
            if "# lazy:" in here or above.strip().startswith("# lazy:") or line - 1 in covered:
                covered.add(node.end_lineno or line)
            else:
                bad.append(f"{path.relative_to(top)}:{line}: {here.strip()}")
    assert bad == []
