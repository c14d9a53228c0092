"""The generated contents x styles x subjects library (issue 10's benchmark data)."""

from __future__ import annotations

import fmdistance
import numpy as np
import pytest
from fmdistance.datasets.styled import CONTENTS, STYLES, make_styled_motion, make_styled_takes, write_styled_library


def test_reproducible_and_varied():
    a = make_styled_motion("walk", "tired", 1, seed=3)
    b = make_styled_motion("walk", "tired", 1, seed=3)
    np.testing.assert_array_equal(a.channels, b.channels)
    lengths = {make_styled_motion("walk", s, k).n_frames for s in STYLES for k in range(2)}
    assert len(lengths) > 5  # takes of varied lengths
    with pytest.raises(ValueError, match="content must be one of"):
        make_styled_motion("swim", "tired", 0)


def test_turns_have_the_sign_of_their_name():
    for k in range(3):
        left = fmdistance.profile(make_styled_motion("turn-left", "neutral", k)).heading.yaw_rate
        right = fmdistance.profile(make_styled_motion("turn-right", "neutral", k)).heading.yaw_rate
        assert left > 8 and right < -8


def test_styles_change_the_energy_more_than_turning_does():
    e = {}
    for c in ("turn-left", "turn-right"):
        for s in ("tired", "energetic"):
            e[c, s] = np.log1p(fmdistance.profile(make_styled_motion(c, s, 0)).total_energy())
    by_turn = abs(e["turn-left", "tired"] - e["turn-right", "tired"])
    assert by_turn < abs(e["turn-left", "tired"] - e["turn-left", "energetic"])


def test_written_library_indexes_with_its_columns(tmp_path):
    takes = make_styled_takes(contents=CONTENTS[:2], styles=("neutral", "proud"), subjects=2)
    labels = write_styled_library(tmp_path / "takes", takes)
    lib = tmp_path / "lib.fmd"
    fmdistance.index_library([tmp_path / "takes"], lib, labels=labels, label_column="content")
    t = fmdistance.open_library(lib).table()
    assert len(t) == 8 and set(t.labels) == set(CONTENTS[:2])
    assert set(t.meta["style"]) == {"neutral", "proud"} and set(t.meta["subject"]) == {"s0", "s1"}
