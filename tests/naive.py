"""Slow, obviously correct NumPy versions of what the Rust core computes.

This file is the specification the fast path is checked against: each step is
written the plain way, one line per equation of the paper (section 3,
appendix A), with no attempt at speed.
"""

from __future__ import annotations

import numpy as np

WINDOW = 5
AXES = np.eye(3)
#: The seconds time base: a Gaussian of this width (s), cut at this many seconds each side.
SIGMA_SECONDS = 0.04
HALF_WIDTH_SECONDS = 0.16
#: The canonical grid: every r-th frame, r the largest power of two that keeps at least this rate.
GRID_MIN_FPS = 23.5


def grid_step(dt: float) -> int:
    """r: the largest power of two with (1 / dt) / r >= GRID_MIN_FPS (1 below 47 fps)."""
    r = 1
    while (1.0 / dt) / (2 * r) >= GRID_MIN_FPS * (1 - 1e-9):
        r *= 2
    return r


def derivative_taps(dt: float, time_base: str = "seconds") -> np.ndarray:
    """The velocity as weights on M + 1 frames, v_t = sum_j w_j x_(t+j).

    Paper: the 5-frame average, then the first difference: (x_(t+5) - x_t) / (5 dt).
    Seconds: the derivative of a Gaussian of SIGMA_SECONDS sampled on the canonical grid
    (period g = r dt, r = grid_step(dt)) on -h..h grid steps (h = ceil(HALF_WIDTH_SECONDS / g)),
    scaled so a ramp of slope 1 gives 1, its taps r frames apart (zeros between): the velocity of
    the take decimated to the grid, at each of its r phases.
    """
    if time_base == "paper":
        w = np.zeros(WINDOW + 1)
        w[0], w[-1] = -1.0 / (WINDOW * dt), 1.0 / (WINDOW * dt)
        return w
    r = grid_step(dt)
    h = max(int(np.ceil(HALF_WIDTH_SECONDS / (r * dt) - 1e-9)), 1)
    tau = np.arange(-h, h + 1) * (r * dt)
    w = tau * np.exp(-0.5 * (tau / SIGMA_SECONDS) ** 2)
    out = np.zeros(2 * h * r + 1)
    out[::r] = w / np.sum(w * tau)
    return out


def smoothing_kernel(dt: float, time_base: str = "seconds") -> np.ndarray:
    """The M smoothing weights whose first difference over dt gives :func:`derivative_taps`:
    a_i = -dt (w_0 + ... + w_i), i < M (for the paper's taps: five times 1/5)."""
    if time_base == "paper":
        return np.full(WINDOW, 1.0 / WINDOW)
    return -dt * np.cumsum(derivative_taps(dt, time_base))[:-1]


def smooth(x: np.ndarray, kernel: np.ndarray | None = None) -> np.ndarray:
    """The kernel over full windows only (N frames -> N-M+1); None: the paper's 5-frame average."""
    if kernel is None:
        return (x[0:-4] + x[1:-3] + x[2:-2] + x[3:-1] + x[4:]) / 5.0
    m = len(kernel)
    n = len(x) - m + 1
    if n <= 0:
        return x[:0]
    return sum(kernel[i] * x[i : i + n] for i in range(m))


def _kernel(dt: float, time_base: str) -> np.ndarray | None:
    return None if time_base == "paper" else smoothing_kernel(dt, time_base)


def euler_energy(x: np.ndarray, rotation: np.ndarray, scale: np.ndarray, dt: float, *, time_base: str = "seconds"):
    """Per-channel energy: scale, unwrap angles (360), smooth, differentiate, square, mean."""
    x = x * scale
    x[:, rotation] = np.unwrap(x[:, rotation], period=360.0, axis=0)
    v = np.diff(smooth(x, _kernel(dt, time_base)), axis=0) / dt
    return (v**2).mean(axis=0), x.mean(axis=0), v**2


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (..., 4) arrays [w, x, y, z]."""
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=-1,
    )


def conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def axis_quat(axis: int, angle_rad: np.ndarray) -> np.ndarray:
    q = np.zeros(angle_rad.shape + (4,))
    q[..., 0] = np.cos(angle_rad / 2)
    q[..., 1 + axis] = np.sin(angle_rad / 2)
    return q


def euler_to_quat(angles_deg: np.ndarray, axes: list[int]) -> np.ndarray:
    """R = R(axes[0]) R(axes[1]) ...: angles_deg[:, t] is the angle about axes[t]."""
    q = np.zeros((angles_deg.shape[0], 4))
    q[:, 0] = 1.0
    for t, a in enumerate(axes):
        q = qmul(q, axis_quat(a, np.radians(angles_deg[:, t])))
    return q


def continuous(q: np.ndarray) -> np.ndarray:
    """Flip signs so consecutive quaternions are in the same hemisphere."""
    q = q.copy()
    for i in range(1, len(q)):
        if np.dot(q[i], q[i - 1]) < 0:
            q[i] = -q[i]
    return q


def omega_least_squares(q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """Solve dq = 1/2 w (x) q for w = (wx, wy, wz) by least squares (4 equations, 3 unknowns)."""
    cols = [qmul(np.broadcast_to(np.r_[0.0, AXES[a]], q.shape), q) for a in range(3)]
    A = np.stack(cols, axis=-1) / 2.0  # (n, 4, 3)
    return np.einsum("nij,nj->ni", np.linalg.pinv(A), dq)


def omega_closed_form(q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """w = 2 vec(dq (x) q*), exact for unit q."""
    return 2.0 * qmul(dq, conj(q))[:, 1:]


def axis_angle_quat(rotvec: np.ndarray) -> np.ndarray:
    """Unit quaternions of rotation vectors (n, 3), one frame at a time: angle |r| about r / |r|."""
    out = np.zeros((len(rotvec), 4))
    for i, r in enumerate(np.asarray(rotvec, dtype=float)):
        angle = np.linalg.norm(r)
        if angle == 0.0:
            out[i] = [1.0, 0.0, 0.0, 0.0]
        else:
            out[i, 0] = np.cos(angle / 2)
            out[i, 1:] = np.sin(angle / 2) * r / angle
    return out


def quaternion_energy(x, rotation, scale, joints, dt, *, solver=omega_least_squares, quats=None, time_base="seconds"):
    """Per-channel quaternion energy; channels outside every joint keep their Euler energy.

    ``quats``: one (n, 4) array per joint (any length, any sign), the joint's rotation given
    directly (rotation-native input such as SMPL axis-angle) instead of composed from its
    Euler channels.
    """
    e_euler, _, curves = euler_energy(x, rotation, scale, dt, time_base=time_base)
    out = e_euler.copy()
    qcurves = curves.copy()
    for ji, axes_cols in enumerate(joints):
        axes = [a for a, _ in axes_cols]
        cols = [c for _, c in axes_cols]
        if quats is not None:
            q = np.asarray(quats[ji], dtype=float)
            q = continuous(q / np.linalg.norm(q, axis=1, keepdims=True))
        else:
            q = continuous(euler_to_quat(x[:, cols] * scale[cols], axes))
        s = smooth(q, _kernel(dt, time_base))
        s = s / np.linalg.norm(s, axis=1, keepdims=True)
        dq = np.diff(s, axis=0) / dt
        w = np.degrees(solver(s[:-1], dq))
        if time_base != "paper":
            # the exact rotation between consecutive smoothed frames: its angle / dt (not the chord)
            r = qmul(s[1:], conj(s[:-1]))
            v = np.linalg.norm(r[:, 1:], axis=1)
            angle = 2.0 * np.arctan2(v, r[:, 0])
            f = np.where(v > 1e-300, angle / np.where(v > 1e-300, 2.0 * v, 1.0), 1.0)
            w = w * f[:, None]
        for a, c in axes_cols:
            out[c] = (w[:, a] ** 2).mean()
            qcurves[:, c] = w[:, a] ** 2
    return out, qcurves


def profile(x, rotation, scale, joints, dt, *, quats=None, time_base="seconds"):
    """Everything the core returns: Euler and quaternion energies, mean pose, curves
    (``quats``: per-joint rotations given directly, see :func:`quaternion_energy`;
    ``time_base``: ``"seconds"`` or the paper's 5-frame filter, ``"paper"``)."""
    rotation = np.asarray(rotation, dtype=bool)
    scale = np.asarray(scale, dtype=float)
    e, mean, curves = euler_energy(np.array(x, dtype=float), rotation, scale, dt, time_base=time_base)
    q, qcurves = quaternion_energy(
        np.array(x, dtype=float), rotation, scale, joints, dt, quats=quats, time_base=time_base
    )
    return {"euler": e, "quaternion": q, "mean": mean, "curves_euler": curves, "curves_quaternion": qcurves}


def gap_energy(x: np.ndarray, dt: float, *, time_base: str = "seconds") -> np.ndarray:
    """Per-channel translation energy of a motion with NaN gaps: the mean squared velocity over
    the velocities whose M + 1 frames (two overlapping M-frame windows) are all present."""
    taps = derivative_taps(dt, time_base)  # the velocity straight from the frames: v_t = sum_j w_j x_(t+j)
    m = len(taps) - 1
    out = np.zeros(x.shape[1])
    for c in range(x.shape[1]):
        vs = []
        for t in range(len(x) - m):
            w = x[t : t + m + 1, c]
            if np.all(np.isfinite(w)):
                if time_base == "paper":
                    vs.append((w[1:6].mean() - w[0:5].mean()) / dt)
                else:
                    vs.append(taps @ w)
        out[c] = np.mean(np.square(vs)) if vs else 0.0
    return out


def read_bvh_data(path) -> np.ndarray:
    """Frame lines after 'Frame Time:' as a matrix, with numpy.loadtxt."""
    with open(path, encoding="utf-8") as f:
        lines = f.read().splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip().lower().startswith("frame time")) + 1
    rows = [line for line in lines[start:] if line.strip()]
    return np.loadtxt(rows, ndmin=2)


def read_amc_data(path, layout) -> np.ndarray:
    """AMC frames for a layout [(bone, n_values)], the plain Python way."""
    cols: dict[str, int] = {}
    k = 0
    for name, n in layout:
        cols[name] = k
        k += n
    frames: list[np.ndarray] = []
    cur = None
    with open(path, encoding="utf-8") as f:
        for line in f:
            t = line.split()
            if not t or t[0].startswith(("#", ":")):
                continue
            if t[0].isdigit():
                cur = np.zeros(k)
                frames.append(cur)
                continue
            vals = [float(v) for v in t[1:]]
            cur[cols[t[0]] : cols[t[0]] + len(vals)] = vals
    return np.array(frames).reshape(-1, k)


def heading_stats(channels, skeleton, chain, lateral, up, dt, *, time_base="seconds"):
    """The root's motion in the heading frame, the plain way (scipy rotations, numpy.unwrap).

    ``chain``: joint indices from the top node to the body root; ``lateral``: the body's
    lateral axis in the body root's frame; ``up``: 0, 1 or 2. Returns (8 velocity means,
    12 frame means) as the core sums them.
    """
    from scipy.spatial.transform import Rotation

    n = len(channels)
    R = np.tile(np.eye(3), (n, 1, 1))
    p = np.zeros((n, 3))
    for j in chain:
        joint = skeleton.joints[j]
        local = np.tile(np.asarray(joint.offset, dtype=float), (n, 1))
        by_axis = {}
        for c in joint.columns:
            ch = skeleton.channels[c]
            if ch.kind == "translation":
                local[:, "xyz".index(ch.axis)] += channels[:, c]
            else:
                by_axis[ch.axis] = c
        p = p + np.einsum("nij,nj->ni", R, local)
        order = [a for a in joint.rotation_order.lower() if a in by_axis]
        if order:
            ang = np.column_stack([channels[:, by_axis[a]] for a in order])
            if skeleton.angle_unit == "rad":
                ang = np.degrees(ang)
            R = R @ Rotation.from_euler("".join(order).upper(), ang, degrees=True).as_matrix()
    pa, qa = (up + 1) % 3, (up + 2) % 3
    lat = np.einsum("nij,j->ni", R, np.asarray(lateral, dtype=float) / np.linalg.norm(lateral))
    h = np.degrees(np.arctan2(-lat[:, pa], lat[:, qa]))

    def turn(v, angle_deg):
        a = np.radians(angle_deg)
        out = v.copy()
        out[:, pa] = v[:, pa] * np.cos(a) + v[:, qa] * np.sin(a)
        out[:, qa] = -v[:, pa] * np.sin(a) + v[:, qa] * np.cos(a)
        return out

    hu = np.unwrap(h, period=360.0)
    sp, sh = smooth(p, _kernel(dt, time_base)), smooth(hu, _kernel(dt, time_base))
    v = np.diff(sp, axis=0) / dt
    yaw = np.diff(sh) / dt
    t = turn(v, (sh[:-1] + sh[1:]) / 2)
    vel = np.concatenate([t.mean(0), (t**2).mean(0), [yaw.mean(), (yaw**2).mean()]])
    up_h, lat_h = turn(R[:, :, up], h), turn(lat, h)
    frame = np.concatenate([up_h.mean(0), lat_h.mean(0), (up_h**2).mean(0), (lat_h**2).mean(0)])
    return vel, frame


def in_body_heights(energies: np.ndarray, translation: np.ndarray, height: float | None, power: int = 2):
    """Per-channel energies (power 2) or means (power 1) with the translation channels in body heights."""
    out = np.array(energies, dtype=float)
    if height is not None:
        out[..., np.asarray(translation, dtype=bool)] /= height**power
    return out


def heading_in_body_heights(vel: np.ndarray, height: float | None) -> np.ndarray:
    """:func:`heading_stats`'s 8 velocity means with lengths in body heights (velocity / h, its square / h^2)."""
    if height is None:
        return vel
    out = np.array(vel, dtype=float)
    out[0:3] /= height
    out[3:6] /= height**2
    return out


def frame_facts(x: np.ndarray, rotation: np.ndarray, scale: np.ndarray, cap: int = 64) -> dict:
    """What the checks of keyframed files read of the frames: mean |change| per channel between
    consecutive frames (scaled, angles unwrapped with period 360, not smoothed), and the runs of
    frames equal to the frame before in every channel, counted by length (``cap`` and longer
    together)."""
    raw = np.asarray(x, dtype=np.float64)
    x = raw * scale
    x[:, rotation] = np.unwrap(x[:, rotation], period=360.0, axis=0)
    n = len(x)
    mean_step = np.abs(np.diff(x, axis=0)).mean(axis=0) if n > 1 else np.full(x.shape[1], np.nan)
    repeats = np.all(raw[1:] == raw[:-1], axis=1)  # frame i + 1 equals frame i in every channel
    runs = []
    for i in range(n):
        if i > 0 and repeats[i - 1]:
            runs[-1] += 1
        else:
            runs.append(1)
    counts = [0] * (cap + 1)
    for r in runs:
        counts[min(r, cap)] += 1
    return {
        "n_frames": n,
        "mean_step": mean_step,
        "hold_counts": counts,
        "hold_long_frames": sum(r for r in runs if r >= cap),
        "hold_longest": max(runs, default=0),
    }


# --------------------------------------------------------------------------- channel layouts, from the file text
# What profile() needs per channel (rotation?, scale to degrees) and per joint (axis, column) in
# composition order: naive.euler_to_quat(angles, axes) composes R = R(axes[0]) R(axes[1]) ...


def bvh_layout(path):
    """(rotation, scale, joints) of a BVH, from its CHANNELS lines: a joint's rotations compose in
    the order they are listed (``Zrotation Yrotation Xrotation`` is Rz Ry Rx); angles in degrees."""
    with open(path, encoding="utf-8-sig") as f:
        words = f.read().split()
    rotation, joints = [], []
    i = 0
    while words[i].upper() != "MOTION":
        if words[i].upper() == "CHANNELS":
            n = int(words[i + 1])
            names = words[i + 2 : i + 2 + n]
            axes = []
            for name in names:
                is_rot = name.lower().endswith("rotation")
                if is_rot:
                    axes.append(("xyz".index(name[0].lower()), len(rotation)))
                rotation.append(is_rot)
            if axes:
                joints.append(axes)
            i += 2 + n
        else:
            i += 1
    return rotation, [1.0] * len(rotation), joints


def asf_layout(path):
    """(layout, rotation, scale, joints) of an ASF: ``layout`` is [(bone, values per AMC line)], the
    root's ``order`` first, then each bone's ``dof`` in ``:bonedata`` order. ASF/AMC apply a bone's
    ``dof`` axes in the order listed (the root's in its ``axis`` order), so they compose reversed:
    ``dof rx ry rz`` is Rz Ry Rx. Angles are degrees or radians (``:units angle``)."""
    unit, section = "deg", ""
    root_order, root_axis, bones = [], "XYZ", []
    with open(path, encoding="utf-8-sig") as f:
        for line in f:
            t = line.split("#")[0].split()
            if not t:
                continue
            if t[0].startswith(":"):
                section = t[0].lower()
                if section not in (":units", ":root", ":bonedata"):
                    section = section if len(t) == 1 else ""
                continue
            key = t[0].lower()
            if section == ":units" and key == "angle":
                unit = t[1].lower()[:3]
            elif section == ":root" and key == "order":
                root_order = [x.lower() for x in t[1:]]
            elif section == ":root" and key == "axis":
                root_axis = t[1].upper()
            elif section == ":bonedata" and key == "name":
                bones.append([t[1], []])
            elif section == ":bonedata" and key == "dof":
                bones[-1][1] = [x.lower() for x in t[1:]]
    to_deg = 180.0 / np.pi if unit == "rad" else 1.0
    layout = [("root", len(root_order))] + [(name, len(dof)) for name, dof in bones]
    rotation, scale, joints = [], [], []

    def add(dofs, applied):
        cols = {}
        for d in dofs:
            cols[d] = len(rotation)
            rotation.append(d.startswith("r"))
            scale.append(to_deg if d.startswith("r") else 1.0)
        axes = [("xyz".index(a), cols["r" + a]) for a in applied if "r" + a in cols]
        if axes:
            joints.append(axes[::-1])

    add(root_order, root_axis.lower())
    for _, dof in bones:
        add(dof, [d[1] for d in dof if d.startswith("r")])
    return layout, rotation, scale, joints


# --------------------------------------------------------------------------- subsequence search (find), brute force
# Every start frame of every take, each window's energies from the profile above (profile() is the only
# definition of an energy used here), the 61-LOG-cons-nqua features written out, z-normalised over the
# library's windows, Euclidean distance to the query, then greedy non-overlap in order of (distance, take,
# start). Nothing here is shared with fmdistance.subsequence.


def bvh_frame_rate(path) -> float:
    """1 / ``Frame Time``, snapped to the whole rate it stands for when within a relative 1e-4 of one."""
    with open(path, encoding="utf-8-sig") as f:
        line = next(t for t in f if t.strip().lower().startswith("frame time"))
    fps = 1.0 / float(line.split(":")[1])
    return float(round(fps)) if abs(fps - round(fps)) <= 1e-4 * fps else fps


def energy_features_61(x: np.ndarray, rotation, scale, dt: float, up: int = 1, *, height: float | None = None,
                       time_base: str = "seconds") -> np.ndarray:  # fmt: skip
    """61-LOG-cons-nqua features of the frames ``x``: log(1 + E) of each rotation channel's Euler energy,
    then of the root's horizontal and vertical energy (its translation channels, x y z, up axis ``up``;
    in body heights when ``height``, the body's height in file units, is given)."""
    e = profile(x, rotation, scale, [], dt, time_base=time_base)["euler"]  # Euler energies only: no joints
    rot = np.asarray(rotation, dtype=bool)
    e = in_body_heights(e, ~rot, height)
    trans = e[~rot][:3]
    vertical = trans[up]
    horizontal = trans.sum() - vertical
    return np.log1p(np.concatenate([e[rot], [horizontal, vertical]]))


def filter_frames(dt: float, time_base: str = "seconds") -> int:
    """M: velocity ``v`` comes from frames ``v .. v + M`` (5 for the paper's filter)."""
    return len(derivative_taps(dt, time_base)) - 1


def z_scale(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Column means and population standard deviations; 1 for a column constant up to rounding."""
    mean = rows.mean(axis=0)
    std = np.sqrt(((rows - mean) ** 2).mean(axis=0))
    tiny = 10 * np.finfo(float).eps * np.maximum(np.abs(mean), 1.0)
    return mean, np.where(std > tiny, std, 1.0)


def subsequence_search(takes, query: np.ndarray, n: int, k: int, *, step: int = 1, exclude=None, normalise: bool = True,
                       time_base: str = "seconds") -> list[tuple[int, int, int, float]]:  # fmt: skip
    """The ``k`` best windows of ``n`` velocities (``n + M`` frames, M: :func:`filter_frames`) of ``takes``,
    one per event.

    ``takes``: (frames, rotation, scale, dt) or (frames, rotation, scale, dt, body height in file units)
    per take; windows start at every ``step``-th frame and a take with fewer than ``n`` velocities is one
    window, all of it. ``query``: its frames, with the same rotation, scale, dt (and height) as the takes.
    ``exclude``: (take, first velocity, velocity after the last) whose overlapping windows are left out.
    Two hits of one take start at least ``n`` frames apart (no overlap); the order is distance, then take,
    then start. ``time_base``: the profile's filter, ``"seconds"`` or ``"paper"``.

    Returns
    -------
    list of (take, start frame, velocities, distance)
    """

    def features(x, rotation, scale, dt, height=None):
        return energy_features_61(x, rotation, scale, dt, height=height, time_base=time_base)

    windows, feats = [], []
    for t, (x, rotation, scale, dt, *height) in enumerate(takes):
        m = filter_frames(dt, time_base)
        velocities = (len(x) - m) // step * step
        if velocities < 1:
            continue
        if velocities < n:
            starts, size = [0], velocities
        else:
            starts, size = range(0, velocities - n + 1, step), n
        for s in starts:
            windows.append((t, s, size))
            feats.append(features(x[s : s + size + m], rotation, scale, dt, *height))
    feats = np.array(feats)
    q = features(*query)
    mean, sd = z_scale(feats) if normalise else (0.0, 1.0)
    dist = [float(np.sqrt((((f - mean) / sd - (q - mean) / sd) ** 2).sum())) for f in feats]
    order = sorted(range(len(windows)), key=lambda i: (dist[i], windows[i][0], windows[i][1]))
    hits: list[tuple[int, int, int, float]] = []
    for i in order:
        t, s, size = windows[i]
        if exclude is not None and t == exclude[0] and s < exclude[2] and s + size > exclude[1]:
            continue
        if any(t == h[0] and abs(s - h[1]) < n for h in hits):
            continue
        hits.append((t, s, size, dist[i]))
        if len(hits) == k:
            break
    return hits


# ---------------------------------------------------------------- bind pose (fmdistance.bindpose)


def pose_change_quantile(hist: np.ndarray, zero: int, q: float, bins: int = 8, min_octave: int = 40) -> float:
    """A quantile of the frame-to-frame pose change from the core's histogram (bin centres)."""
    counts = np.concatenate([[zero], np.asarray(hist, dtype=np.int64)])
    total = int(counts.sum())
    if total == 0:
        return 0.0
    i = int(np.searchsorted(np.cumsum(counts), q * total))
    return 0.0 if i == 0 else float(2.0 ** ((i - 1 + 0.5) / bins - min_octave))


def pose_chords(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(A, B) pose distance between frames: the sum over joints of 2 sin(angle / 4) of R_a^T R_b."""
    tr = np.ascontiguousarray(a.transpose(1, 0, 2)) @ np.ascontiguousarray(b.transpose(1, 2, 0))  # (J, A, B)
    cos = np.clip((tr - 1.0) / 2.0, -1.0, 1.0)
    half = np.sqrt((1.0 + cos) / 2.0)  # cos(angle / 2)
    return (2.0 * np.sqrt(np.maximum(0.0, (1.0 - half) / 2.0))).sum(axis=0)


def detect_bind_pose(res: dict, fps: float, *, min_frames: int) -> tuple[int, float, float]:
    """(frames, gap, threshold) of :func:`fmdistance.bindpose.detect_bind_pose`, in NumPy, the rule's
    constants written out: jump ratio 4, 4 typical steps, 15 for a glaring jump, 0.1 s / 3 steps near
    it, come-back share 0.5, no detection below 10 fps."""
    n = int(res["n_frames"])
    rot = np.asarray(res["head_rotation"], dtype=float)
    typical = pose_change_quantile(res["pose_change_hist"], int(res["pose_change_zero"]), 0.5)
    if fps < 10.0 or rot.ndim != 3 or rot.shape[1] == 0 or len(rot) < 2 or not np.isfinite(typical):
        return 0, 0.0, 0.0
    steps = np.asarray(res["pose_change_head"], dtype=float)
    limit = min(len(rot) - 1, n // 2, n - min_frames, len(steps))
    near = max(3, int(np.ceil(0.1 * float(fps) - 1e-9)))
    for t in range(limit - 1, -1, -1):
        jump = steps[t]
        after = steps[t + 1 : t + 1 + near]
        if jump <= 0.0 or jump < 4.0 * typical or len(after) == 0:
            continue
        before = float(steps[:t].max()) if t else 0.0
        glaring = typical > 0 and jump >= 15.0 * typical
        around = max(before, float(np.median(after)) if glaring else float(after.max()))
        if jump < 4.0 * around:
            continue
        if float(pose_chords(rot[: t + 1], rot[t + 1 :]).min()) >= 0.5 * jump:
            return t + 1, jump / typical if typical > 0 else float("inf"), jump / around if around > 0 else float("inf")
    return 0, 0.0, 0.0
