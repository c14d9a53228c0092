"""Running sums of the energies every hop: the energy of any window from two rows (issue 11's core)."""

from __future__ import annotations

import dataclasses

import fmdistance
import numpy as np
import pytest
from fmdistance.datasets.synthetic import make_motion, write_demo_take


@pytest.mark.parametrize("hop", [1, 7, 30])
def test_window_means_equal_profiles_of_the_same_frames(hop):
    m = make_motion("kick", seed=5)
    p = fmdistance.profile(m, window_hop=hop, skip_frames=0)
    assert p.window_hop == hop
    rows = p.window_euler.shape[0]
    w = p.filter_frames  # velocity v comes from frames v .. v + w
    assert rows == (m.n_frames - w) // hop + 1
    rng = np.random.default_rng(hop)
    for _ in range(5):
        a, b = sorted(rng.choice(rows, 2, replace=False))
        # velocities a*hop .. b*hop use frames a*hop .. b*hop + w
        direct = fmdistance.profile(dataclasses.replace(m, channels=m.channels[a * hop : b * hop + w]), skip_frames=0)
        n = (b - a) * hop
        np.testing.assert_allclose((p.window_euler[b] - p.window_euler[a]) / n, direct.euler, rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(
            (p.window_quaternion[b] - p.window_quaternion[a]) / n, direct.quaternion, rtol=1e-7, atol=1e-9
        )
        np.testing.assert_allclose((p.window_root[b] - p.window_root[a]) / n, direct.root_energy, rtol=1e-7, atol=1e-9)


def test_whole_take_is_the_last_row_over_the_count(tmp_path):
    path = write_demo_take(tmp_path / "walk.bvh", "walk", seed=2)
    p = fmdistance.profile(path, window_hop=1, skip_frames=0)
    np.testing.assert_allclose(p.window_euler[-1] / (p.n_frames - p.filter_frames), p.euler, rtol=1e-9)
    q = fmdistance.profile(path, skip_frames=0)
    assert q.window_euler is None and q.window_hop == 0
    with pytest.raises(fmdistance.errors.FMDistanceError, match="window_hop"):
        fmdistance.profile(path, window_hop=-1)
