"""The README's Python example runs as written, on the generated library it makes, and gives what its
comments say."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd

README = Path(__file__).resolve().parents[1] / "README.md"


def python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_readme_python_example_runs_on_a_generated_library(tmp_path, monkeypatch):
    blocks = python_blocks(README.read_text(encoding="utf-8"))
    assert len(blocks) == 1, "the README has one Python example; this test runs it"
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    exec(compile(blocks[0], str(README), "exec"), ns)  # noqa: S102 - the README's own code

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


def test_readme_commands_name_real_options():
    """Every ``fmdistance COMMAND --option`` the README shows is an option of that command."""
    from fmdistance.cli import build_parser

    parser = build_parser()
    commands = next(a for a in parser._actions if a.dest == "command").choices
    text = README.read_text(encoding="utf-8")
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
    assert seen > 20
