"""The Python example of the README (and its copy in the guide's Getting started page) runs as written,
on the generated library it makes, and gives what its comments say; every command line of the README
and the guide names real options."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
GUIDE = sorted((ROOT / "docs" / "guide").glob("*.md"))
GETTING_STARTED = ROOT / "docs" / "guide" / "getting-started.md"


def python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_the_guide_holds_the_readme_example():
    assert python_blocks(README.read_text(encoding="utf-8")) == python_blocks(GETTING_STARTED.read_text("utf-8"))


def test_the_readme_stays_short():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 160
    assert "bash scripts/docs" in text and "fmdistance demo" in text and "NSF EIA-0196217" in text


@pytest.mark.parametrize("page", [README, GETTING_STARTED], ids=["README", "getting-started"])
def test_readme_python_example_runs_on_a_generated_library(tmp_path, monkeypatch, page):
    blocks = python_blocks(page.read_text(encoding="utf-8"))
    assert len(blocks) == 1, f"{page.name} has one Python example; this test runs it"
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    exec(compile(blocks[0], str(page), "exec"), ns)  # noqa: S102 - the page's own code

    assert ns["report"].indexed == 36 and list(ns["report"].warnings) == ["files without a label"]
    assert len(ns["report"].warnings["files without a label"]) == 3
    table = ns["table"]
    assert repr(table).startswith("ProfileTable(36 entries, 33 labelled in 6 classes (3 unlabelled)")
    assert ns["m"].n_channels == 62 and ns["p"].euler.shape == (62,)
    hits = ns["hits"]
    assert isinstance(hits, pd.DataFrame) and hits["name"].iloc[0] == "02_01" and hits["distance"].iloc[0] == 0
    assert (hits["label"].iloc[:3] == "run").all()
    assert ns["bvh"].skeleton.signature != table.meta["skeleton"].iloc[0]  # another rig, compared by joints
    assert (ns["cross"]["label"].iloc[:3] == "walk").all()
    assert ns["loo"].n == 33
    assert ns["labelled"].n_labelled == len(ns["labelled"]) == 33
    assert ns["scores"].shape == (3,) and np.all(ns["scores"] > 0.8)
    assert ns["grid"].best_params_["fmdistance__feature_set"] in ("31-LOG-cons-qua-norm", "3-LOG-est-nqua-norm")
    assert ns["guesses"].tolist() == [label for _, label in ns["takes"][-3:]]  # the unlabelled takes are waves


@pytest.mark.parametrize("pages", [[README], GUIDE], ids=["README", "guide"])
def test_readme_commands_name_real_options(pages):
    """Every ``fmdistance COMMAND --option`` the README and the guide's pages show is an option of that
    command."""
    from fmdistance.cli import build_parser

    parser = build_parser()
    commands = next(a for a in parser._actions if a.dest == "command").choices
    text = "\n".join(p.read_text(encoding="utf-8") for p in pages)
    seen = 0
    for line in re.findall(r"^fmdistance (.+)$", text, flags=re.M):
        words = line.split("#")[0].split()
        cmd = commands[words[0]]
        if words[0] == "datasets" and len(words) > 1:  # bare `datasets` lists what it can fetch
            cmd = next(a for a in cmd._actions if a.dest == "dataset").choices[words[1]]
        known = {o for a in cmd._actions for o in a.option_strings}
        for w in words:
            if w.startswith("-"):
                assert w.split("=")[0] in known, (line, w)
                seen += 1
    assert seen >= (10 if pages == [README] else 40)
