"""The native batch path of indexing (``_core.profile_files``, ``library/_batch.py``) against the
per-file path it replaces for plain BVH and AMC files: equal entries (every column), hashes equal to
hashlib's, glitch columns equal, clear errors for bad files, Ctrl-C."""

from __future__ import annotations

import hashlib
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
import rigs
from conftest import cmu_files, needs_cmu
from fmdistance import _core
from fmdistance.datasets import synthetic
from fmdistance.glitch import find_glitches, glitch_spec
from fmdistance.io.writers import write_amc, write_bvh
from fmdistance.library import Library, _batch, _index, index_library
from glitchgen import inject, vigorous


def _index_both(tmp_path: Path, roots: list, **kw) -> tuple[Library, Library]:
    """The library of ``roots`` made file by file and in batches (same options)."""
    out = []
    for batch in (False, True):
        lib = tmp_path / f"{'batch' if batch else 'files'}.fmd"
        old = _index._BATCH
        _index._BATCH = batch
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                index_library(roots, lib, jobs=2, **kw)
        finally:
            _index._BATCH = old
        out.append(Library.open(lib))
    return out[0], out[1]


def _same(a: Library, b: Library) -> int:
    """Asserts two libraries hold equal entries, column by column (NaN equal to NaN); the entry count."""
    ra, rb = a.records(), b.records()
    assert [r["path"] for r in ra] == [r["path"] for r in rb]
    for x, y in zip(ra, rb, strict=True):
        assert x.keys() == y.keys(), (x["path"], set(x) ^ set(y))
        for k in x:
            u, v = x[k], y[k]
            if isinstance(u, np.ndarray) or isinstance(v, np.ndarray):
                same = np.array_equal(np.asarray(u), np.asarray(v), equal_nan=True)
            else:
                same = u == v or (isinstance(u, float) and isinstance(v, float) and np.isnan(u) and np.isnan(v))
            assert same, f"{x['path']}: column {k}: per file {u!r}, batch {v!r}"
    assert a.settings == b.settings
    assert sorted(a._skeletons) == sorted(b._skeletons)
    return len(ra)


@needs_cmu
def test_batch_equals_per_file_on_shared_files(tmp_path: Path) -> None:
    bvh = cmu_files("bvh/*/*.bvh")
    amc = cmu_files("asfamc/*/*.amc")
    # several subjects, an AMC folder without its ASF (35: the standard layout), long and short takes
    picked = bvh[::12] + amc[::12] + [p for p in amc if p.parent.name == "35"][:3]
    a, b = _index_both(tmp_path, picked)
    n = _same(a, b)
    assert n == len(set(picked))
    assert all(r["status"] == "ok" for r in b.records())
    assert any(r["glitch_frames"] > 0 for r in b.records())  # the comparison covers found glitches


def _generated(root: Path) -> list[Path]:
    """Takes of many rigs and both formats, with injected glitches, bind poses, odd channel orders."""
    files = []
    for sub in ("glitchy", "demo", "rigs"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    for name, rig in sorted(rigs.CONVENTIONS.items()):
        files.append(rigs.write_rig(root / "rigs" / f"{name}.bvh", rig, z_up=name in rigs.Z_UP, frames=300))
    crab, pos = rigs.crab()
    files.append(rigs.write_rig(root / "rigs" / "crab.bvh", crab, positions=pos, frames=200))
    dog, pos = rigs.quadruped()
    files.append(rigs.write_rig(root / "rigs" / "dog.bvh", dog, positions=pos, frames=200))
    for i, kind in enumerate(("run", "jump", "dance", "fight")):
        m, _ = inject(vigorous(kind, seed=i), n=4, seed=10 + i)
        files.append(write_bvh(root / "glitchy" / f"{kind}.bvh", m))
        files.append(write_amc(root / "glitchy" / f"{i + 1:02d}_{kind}.amc", m))
    for i, kind in enumerate(("walk", "run")):
        files.append(synthetic.write_demo_take(root / "demo" / f"{kind}.bvh", kind, seed=i))
        files.append(synthetic.write_demo_take(root / "demo" / f"07_{i + 1:02d}.amc", kind, seed=i))
    return files


def test_batch_equals_per_file_on_generated_rigs(tmp_path: Path) -> None:
    root = tmp_path / "takes"
    files = _generated(root)
    # the AMC files of glitchy/ have no ASF: the standard layout (as their skeleton is the synthetic one)
    a, b = _index_both(tmp_path, [root])
    assert _same(a, b) == len(files)
    rows = b.records()
    assert sum(r["status"] == "ok" for r in rows) >= len(files) - 1
    assert sum((r.get("glitch_frames") or 0) > 0 for r in rows) >= 4


@pytest.mark.parametrize("opts", [{"skip_frames": 3}, {"keep_leading_frames": True}, {"fps": 60.0},
                                  {"up_axis": "z"}, {"override_bvh_fps": True, "fps": 90.0}])  # fmt: skip
def test_batch_equals_per_file_with_options(tmp_path: Path, opts: dict) -> None:
    root = tmp_path / "takes"
    root.mkdir()
    m, _ = inject(vigorous("run", seed=3), n=3, seed=5)
    write_bvh(root / "a.bvh", m)
    write_amc(root / "01_01.amc", m)
    rigs.write_rig(root / "mixamo.bvh", rigs.MIXAMO, frames=150)
    a, b = _index_both(tmp_path, [root], **opts)
    assert _same(a, b) == 3


def test_bad_files_give_the_same_clear_errors(tmp_path: Path) -> None:
    root = tmp_path / "takes"
    root.mkdir()
    good = synthetic.write_demo_take(root / "good.bvh", "walk", seed=1)
    text = good.read_text().splitlines()
    (root / "garbage.bvh").write_text("this is not a motion file\n")
    (root / "truncated.bvh").write_text("\n".join(text[: len(text) // 2 + 3]) + "\n1.0 2.0\n")
    bad_number = [ln if i != len(text) - 3 else ln.replace(ln.split()[2], "1.2.3", 1) for i, ln in enumerate(text)]
    (root / "bad_number.bvh").write_text("\n".join(bad_number) + "\n")
    (root / "short.bvh").write_text("\n".join(text[: next(i for i, ln in enumerate(text) if "Frame Time" in ln) + 3]))
    (root / "empty.amc").write_text("")
    a, b = _index_both(tmp_path, [root])
    _same(a, b)
    failed = {Path(r["path"]).name: r for r in b.records() if r["status"] != "ok"}
    assert set(failed) == {"garbage.bvh", "truncated.bvh", "bad_number.bvh", "short.bvh", "empty.amc"}
    assert "HIERARCHY" in failed["garbage.bvh"]["error"] and failed["garbage.bvh"]["error"].startswith("line 1")
    assert failed["bad_number.bvh"]["error"].startswith(f"line {len(text) - 2}")
    assert "frame" in failed["short.bvh"]["error"]
    for r in failed.values():  # the content hash of a file that could be read, as for any entry
        assert r["sha256"] == hashlib.sha256(Path(r["path"]).read_bytes()).hexdigest()


def test_hash_equals_hashlib(tmp_path: Path) -> None:
    files = [synthetic.write_demo_take(tmp_path / f"t{i}.bvh", "walk", seed=i) for i in range(3)]
    big = tmp_path / "big.bvh"  # more than one read chunk
    big.write_bytes(files[0].read_bytes() + b"\n" * (3 << 20))
    (tmp_path / "bad.bvh").write_bytes(b"\x00\xff" * 1000)
    files += [big, tmp_path / "bad.bvh"]
    got = _core.profile_files([(str(p), "bvh", None, 0, -1) for p in files], threads=2)
    for p, d in zip(files, got, strict=True):
        assert d["sha256"] == hashlib.sha256(p.read_bytes()).hexdigest()
    assert "error" not in got[0] and "error" in got[-1]
    missing = _core.profile_files([(str(tmp_path / "gone.bvh"), "bvh", None, 0, -1)])
    assert missing[0]["sha256"] is None and isinstance(missing[0]["error"], FileNotFoundError)


def test_core_candidates_keep_every_glitch() -> None:
    """The tracks the core rules out hold no glitch: the exact rule on the rest finds what it finds on all."""
    n_found = 0
    for seed in range(6):
        m, _ = inject(vigorous(("run", "jump", "dance", "fight")[seed % 4], seed=seed), n=5, seed=seed)
        rows = np.ascontiguousarray(m.channels)
        skel = m.skeleton
        joints = [[(("xyz".index(a)), next(c for c in j.columns if skel.channels[c].kind == "rotation"
                    and skel.channels[c].axis == a)) for a in j.rotation_order.lower()]
                  for j in skel.joints if j.rotation_order]  # fmt: skip
        steps = _steps(rows, joints, np.pi / 180 if skel.angle_unit != "rad" else 1.0)
        for start in (0, 1, 7):
            (rot, trans, finite), = _core.glitch_candidates([(rows, steps, start, 0)], [glitch_spec(skel)], 0.1, 1.5)
            assert finite
            sub = type(m)(channels=rows[start:], skeleton=skel, fps=m.fps, fps_source=m.fps_source)
            full, cut = find_glitches(sub), find_glitches(sub, candidates=(rot, trans))
            assert full.rows == cut.rows and np.array_equal(full.strength, cut.strength)
            assert len(rot) < len(glitch_spec(skel)[0])  # most tracks ruled out
            n_found += full.n_events
    assert n_found >= 20


def _core_columns(m, tracks: str = "candidates") -> tuple[dict, dict]:
    """The glitch columns of ``_core.glitch_columns`` (the core's cheap pass, or every track) and of
    :func:`find_glitches` (NumPy) for one motion."""
    rows = np.ascontiguousarray(m.channels)
    skel = m.skeleton
    spec = glitch_spec(skel)
    joints = [[(("xyz".index(a)), next(c for c in j.columns if skel.channels[c].kind == "rotation"
                and skel.channels[c].axis == a)) for a in j.rotation_order.lower()]
              for j in skel.joints if j.rotation_order]  # fmt: skip
    if tracks == "all":
        rot, trans = list(range(len(spec[0]))), list(range(len(spec[2])))
    else:
        steps = _steps(rows, joints, np.pi / 180 if skel.angle_unit != "rad" else 1.0)
        (rot, trans, _), = _core.glitch_candidates([(rows, steps, 0, 0)], [spec], 0.1, 1.5)
    gap = max(1, int(np.floor(0.2 * m.fps + 0.5)))
    rule = (_batch._MIN_DISPLACEMENT, _batch._MIN_Z, _batch._MIN_RATIO, _batch._TOLERANCE)
    (got,) = _core.glitch_columns([(rows, 0, 0, rot, trans, gap)], [_batch._glitch_rig(skel, spec)], rule)
    want = find_glitches(m).columns()
    return dict(zip(("glitch_frames", "glitch_events", "glitch_score"), got, strict=True)), want


def _same_columns(got: dict, want: dict) -> None:
    assert got["glitch_frames"] == want["glitch_frames"] and got["glitch_events"] == want["glitch_events"]
    # the core sums as numpy does (equal bit for bit where numpy's sin and cos are the C library's); a
    # last bit may differ where numpy has its own (SIMD) sin and cos
    assert abs(got["glitch_score"] - want["glitch_score"]) <= 1e-12 * max(1.0, want["glitch_score"])


def test_core_glitch_rule_defaults_are_find_glitches_defaults() -> None:
    import inspect

    d = {k: v.default for k, v in inspect.signature(find_glitches).parameters.items()}
    assert (d["min_displacement"], d["min_z"], d["min_ratio"], d["max_gap"], d["tolerance"]) == (
        _batch._MIN_DISPLACEMENT, _batch._MIN_Z, _batch._MIN_RATIO, _batch._MAX_GAP, _batch._TOLERANCE)  # fmt: skip


@pytest.mark.parametrize("tracks", ["candidates", "all"])
def test_core_glitch_rule_equals_numpy_on_generated_takes(tracks: str) -> None:
    """``_core.glitch_columns`` gives the columns of :func:`find_glitches` on takes with injected glitches,
    heavy-tailed random ones and clean ones."""
    rng = np.random.default_rng(5)
    events = 0
    for seed in range(6):
        m, _ = inject(vigorous(("run", "jump", "dance", "fight")[seed % 4], seed=seed), n=5, seed=seed)
        got, want = _core_columns(m, tracks)
        _same_columns(got, want)
        events += want["glitch_events"]
        x = m.channels.copy()
        rot = np.array([c.kind == "rotation" for c in m.skeleton.channels])
        x[:, rot] += np.cumsum(rng.standard_t(1.5 + seed % 3, size=(len(x), int(rot.sum()))) * 0.3, axis=0)
        noisy = type(m)(channels=x, skeleton=m.skeleton, fps=m.fps, fps_source=m.fps_source)
        _same_columns(*_core_columns(noisy, tracks))
        clean = synthetic.make_motion(("walk", "run", "wave")[seed % 3], seed=seed)
        _same_columns(*_core_columns(clean, tracks))
    assert events >= 20


@needs_cmu
def test_core_glitch_rule_equals_numpy_on_cmu() -> None:
    from fmdistance.io import read

    events = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for path in cmu_files("bvh/*/*.bvh"):
            got, want = _core_columns(read(path), "all")
            assert got["glitch_frames"] == want["glitch_frames"], path.stem
            _same_columns(got, want)
            events += want["glitch_events"]
    assert events > 0


def _steps(rows: np.ndarray, joints, to_rad: float) -> np.ndarray:
    """The chord steps ``_core.profile_files`` computes while reading, in NumPy: (joints, frames - 1, 3)."""
    n = len(rows)
    q = np.zeros((n, len(joints), 4))
    for j, factors in enumerate(joints):
        qq = np.tile([1.0, 0, 0, 0], (n, 1))
        for axis, col in factors:
            h = np.zeros((n, 4))
            h[:, 0] = np.cos(rows[:, col] * to_rad / 2)
            h[:, 1 + axis] = np.sin(rows[:, col] * to_rad / 2)
            aw, ax, ay, az = qq.T
            bw, bx, by, bz = h.T
            qq = np.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                           aw * by - ax * bz + ay * bw + az * bx,
                           aw * bz + ax * by - ay * bx + az * bw], 1)  # fmt: skip
        q[:, j] = qq
    a, b = q[:-1], q[1:]
    dw = (a * b).sum(-1)
    sign = np.where(dw < 0, -2.0, 2.0)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    steps = np.stack([(aw * bx - ax * bw - ay * bz + az * by) * sign, (aw * by + ax * bz - ay * bw - az * bx) * sign,
                      (aw * bz - ax * by + ay * bx - az * bw) * sign], -1)  # fmt: skip
    return np.ascontiguousarray(steps.transpose(1, 0, 2))


def test_core_steps_match_numpy(tmp_path: Path) -> None:
    m, _ = inject(vigorous("dance", seed=4), n=3, seed=2)
    path = write_bvh(tmp_path / "d.bvh", m)
    (d,) = _core.profile_files([(str(path), "bvh", None, 0, -1)], keep_frames=True)
    frames = d["frames"]
    k = 0
    joints = []
    for j in d["header"]["joints"]:
        axes = [("xyz".index(c[0].lower()), k + i) for i, c in enumerate(j["channels"]) if "rotation" in c.lower()]
        if axes:
            joints.append(axes)
        k += len(j["channels"])
    np.testing.assert_allclose(d["steps"], _steps(frames, joints, np.pi / 180), rtol=0, atol=1e-12)


def test_cancel_flag_stops_the_batch(tmp_path: Path) -> None:
    files = [synthetic.write_demo_take(tmp_path / f"t{i}.bvh", "walk", seed=i) for i in range(4)]
    flag = _core.CancelFlag()
    flag.set()
    got = _core.profile_files([(str(p), "bvh", None, 0, -1) for p in files], threads=2, cancel=flag)
    assert all(isinstance(d["error"], InterruptedError) for d in got)


def test_ctrl_c_during_a_batch_run_leaves_no_library(tmp_path: Path) -> None:
    root = tmp_path / "takes"
    for i in range(40):  # more than one batch
        synthetic.write_demo_take(root / f"t{i:02d}.bvh", "walk", seed=i)
    out = tmp_path / "lib.fmd"
    seen = []

    def progress(ev) -> None:
        seen.append(ev)
        if len(seen) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        index_library([root], out, jobs=2, progress=progress)
    assert len(seen) == 3 and not out.exists()
    # and a run after it is complete
    rep = index_library([root], out, jobs=2)
    assert rep.indexed == 40 and len(Library.open(out).records()) == 40


def test_a_changed_file_still_goes_by_its_hash(tmp_path: Path) -> None:
    """Files whose stat changed but whose content may be the same are hashed first (per-file path)."""
    root = tmp_path / "takes"
    p = synthetic.write_demo_take(root / "a.bvh", "walk", seed=1)
    out = tmp_path / "lib.fmd"
    index_library([root], out, jobs=2)
    data = p.read_bytes()
    shutil.copy(p, tmp_path / "copy")
    p.write_bytes(data)  # new mtime, same content
    rep = index_library([root], out, jobs=2)
    assert rep.indexed == 0 and rep.unchanged == 1


def test_more_rigs_than_the_skeleton_cache_holds(tmp_path: Path, monkeypatch) -> None:
    """Every entry keeps its heading when the skeleton cache lets skeletons go within a run."""
    from fmdistance.io import bvh as bvh_io

    monkeypatch.setattr(bvh_io, "_CACHE_SIZE", 1)
    root = tmp_path / "takes"
    root.mkdir()
    for name, rig in sorted(rigs.CONVENTIONS.items()):
        for i in range(2):
            rigs.write_rig(root / f"{name}{i}.bvh", rig, z_up=name in rigs.Z_UP, frames=120, seed=i)
    a, b = _index_both(tmp_path, [root])
    assert _same(a, b) == 2 * len(rigs.CONVENTIONS)
    assert all(r["status"] == "ok" for r in b.records())
