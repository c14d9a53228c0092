"""Shared by the gallery's examples: a generated library made once per build, and the CMU files when present."""

from __future__ import annotations

import tempfile
from functools import lru_cache
from pathlib import Path

#: the shared CMU files beside the checkout (read-only; never copied into the repository)
CMU = Path(__file__).resolve().parents[3] / "shared" / "data" / "cmu"
WORK = Path(tempfile.mkdtemp(prefix="fmdistance-docs-gallery-"))


@lru_cache(maxsize=1)
def demo_library() -> Path:
    """A labelled library of generated walk, run, jump, kick, punch and wave takes (ASF/AMC)."""
    import fmdistance
    from fmdistance.datasets import synthetic

    lib = WORK / "demo.fmd"
    takes = synthetic.write_demo_library(WORK / "demo", per_class=6, formats=("amc",))
    fmdistance.index_library([WORK / "demo"], lib, labels={p.stem: k for p, k in takes}, fps=120, progress=False)
    return lib
