//! The FMDistance energy profile in one streaming pass (section 3 and appendix A
//! of the paper). Memory is fixed: a ring of the last M frames per channel.
//!
//! Per channel: rotation channels are scaled to degrees and unwrapped with
//! period 360 (as `numpy.unwrap(period=360)`); an M-frame smoothing kernel is
//! applied over full windows only (no padding: N frames give N-M+1 smoothed
//! frames and N-M velocities); velocity is the first difference over the frame
//! period; energy is the mean of its square.
//!
//! The kernel is the [`Filter`]: the paper's 5-frame moving average at the file's
//! rate ([`Filter::Paper`], M = 5), or one defined in seconds ([`Filter::Seconds`]):
//! the velocity is then the motion convolved with the derivative of a Gaussian of
//! width `sigma` seconds (truncated at `half_width` seconds), sampled on the canonical
//! grid ([`grid_step`]: every r-th frame, r a power of two, the coarsest grid of at least
//! [`GRID_MIN_FPS`]) and applied at the file's rate with its taps r frames apart. Its mean
//! energy is then the mean over the r phases of the energy of the take decimated to the grid:
//! a take at 120 fps and its copy at 30 or 60 fps (every 4th / 2nd frame kept) see the same
//! aliasing of what lies above the grid's Nyquist rate (jitter, one-frame glitches), and a
//! band-limited motion gives the same energies at any rate. The smoothing kernel is the
//! running sum of the derivative taps (see [`smoothing_kernel`]): its first difference over
//! one frame is exactly them.
//!
//! Quaternion variant, per joint: the joint's Euler angles become a unit
//! quaternion using its rotation order, signs are kept continuous, the
//! quaternions get the same kernel (renormalised), and the angular
//! velocity solves dq/dt = 1/2 w (x) q at each smoothed frame. For a unit q the
//! paper's least-squares solution equals w = 2 vec(dq (x) q*), used here (with
//! [`Filter::Seconds`], scaled from the chord to the exact angle of the rotation between
//! the two smoothed frames, so that it does not depend on the frame period). Its
//! components along the joint's own DOF axes, in degrees per second, give one
//! energy per rotation channel, so both variants have the same channel count.
//!
//! Rotation-native sources (SMPL axis-angle) give each joint's rotation directly:
//! with [`ProfileSpec::quat_input`] every row carries, after its K channels, one
//! quaternion per joint, which replaces the one composed from the Euler channels
//! (the Euler channels still give the Euler energies and the mean pose).
//!
//! The same pass gathers the [`FrameFacts`] of the frames (changes per frame,
//! runs of repeated frames) for the checks of keyframed files.
use crate::frames::{FrameFacts, FrameStats};
use crate::quat;
use crate::FrameSink;

/// The paper's filter window in frames.
pub const WINDOW: usize = 5;
/// Fewest frames a profile with the paper's filter needs: one velocity from two smoothed frames.
pub const MIN_FRAMES: u64 = (WINDOW + 1) as u64;
/// [`Filter::Seconds`] by default: the Gaussian's width and where it is cut (4 sigma), in seconds.
/// A cutoff (-3 dB of the smoothing near 3.3 Hz, almost nothing above 10 Hz) that 30 fps resolves
/// with a kernel of 11 frames and 24 fps with one of 9: the sampled kernels of every rate then have
/// the same response within 0.1% of energy up to 5 Hz.
pub const SIGMA_SECONDS: f64 = 0.04;
pub const HALF_WIDTH_SECONDS: f64 = 0.16;
/// The canonical grid of [`Filter::Seconds`]: the coarsest one, every r-th frame with r a power of
/// two, whose rate is at least this (120, 60, 30 fps: 30; 100, 50, 25: 25; 48, 24: 24).
pub const GRID_MIN_FPS: f64 = 23.5;

/// r of the canonical grid at frame period `dt`: the largest power of two with (1 / dt) / r at
/// least [`GRID_MIN_FPS`] (1 below 47 fps).
pub fn grid_step(dt: f64) -> usize {
    let fps = 1.0 / dt;
    let mut r = 1usize;
    while r < (1 << 20) && fps / (2 * r) as f64 >= GRID_MIN_FPS * (1.0 - 1e-9) {
        r *= 2;
    }
    r
}

/// How the profile smooths and differentiates (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Filter {
    /// The paper's 5-frame moving average at the file's rate, then the first difference.
    Paper,
    /// The derivative of a Gaussian of `sigma` seconds, cut at `half_width` seconds each side.
    Seconds { sigma: f64, half_width: f64 },
}

impl Filter {
    /// The default seconds filter.
    pub fn seconds() -> Self {
        Filter::Seconds { sigma: SIGMA_SECONDS, half_width: HALF_WIDTH_SECONDS }
    }
}

/// The smoothing kernel of a filter at frame period `dt`, oldest frame first (M weights that
/// sum to 1). Paper: five times 1/5. Seconds: on the grid of period g = r dt (r = [`grid_step`]),
/// with h = ceil(half_width / g) and the derivative taps w_j = tau_j exp(-tau_j^2 / 2 sigma^2),
/// tau_j = j g, j = -h..h, scaled so a ramp of slope 1 gives velocity 1 (sum w_j tau_j = 1), placed
/// r frames apart (d_(r (j + h)) = w_j, 0 between), the kernel is a_i = -dt (d_0 + ... + d_i) for
/// i = 0 .. 2 h r - 1: the first difference of two smoothed frames over dt is sum_j w_j x_(t+r(j+h)).
pub fn smoothing_kernel(filter: Filter, dt: f64) -> Vec<f64> {
    match filter {
        Filter::Paper => vec![1.0 / WINDOW as f64; WINDOW],
        Filter::Seconds { sigma, half_width } => {
            let r = grid_step(dt);
            let g = r as f64 * dt;
            let h = ((half_width / g - 1e-9).ceil() as i64).max(1);
            let taps: Vec<f64> = (-h..=h)
                .map(|j| {
                    let tau = j as f64 * g;
                    tau * (-0.5 * (tau / sigma).powi(2)).exp()
                })
                .collect();
            let norm: f64 = taps.iter().zip(-h..=h).map(|(w, j)| w * (j as f64 * g)).sum();
            let mut acc = 0.0;
            (0..2 * h as usize * r)
                .map(|i| {
                    if i % r == 0 {
                        acc += taps[i / r] / norm;
                    }
                    -dt * acc
                })
                .collect()
        }
    }
}

#[derive(Clone, Debug)]
pub struct ChannelSpec {
    /// Unwrapped with period 360 after scaling (rotation channels).
    pub rotation: bool,
    /// Multiplier applied to the raw value (for example 180/pi for radians).
    pub scale: f64,
}

/// One joint for the quaternion variant: (axis 0/1/2, channel column) in
/// composition order, R = R(axes[0]) R(axes[1]) R(axes[2]).
#[derive(Clone, Debug)]
pub struct JointSpec {
    pub axes: Vec<(u8, usize)>,
}

/// One joint of the chain from the top node to the body's root (see [`crate::rig`]).
#[derive(Clone, Debug, Default)]
pub struct ChainJoint {
    pub offset: [f64; 3],
    /// Translation column per axis x, y, z (`None`: that axis of the offset alone).
    pub trans: [Option<usize>; 3],
    /// Rotation (axis, column) in composition order, as in [`JointSpec`].
    pub rot: Vec<(u8, usize)>,
}

#[derive(Clone, Debug)]
pub struct ProfileSpec {
    pub channels: Vec<ChannelSpec>,
    pub joints: Vec<JointSpec>,
    /// Frame period in seconds.
    pub dt: f64,
    /// Keep per-frame energy curves (memory grows with frames only then).
    pub curves: bool,
    /// Chain from the top node down to the body's root, composed each frame into the
    /// body's world position (three extra channels after the K real ones). Empty: none.
    pub root: Vec<ChainJoint>,
    /// Rows carry, after the K channels, one quaternion (w, x, y, z) per joint in
    /// `joints` order: the joint's rotation for the quaternion variant, the mean
    /// rotation and the pose change (normalised here; the Euler channels are not used
    /// for them). Rows are then K + 4 J values wide.
    pub quat_input: bool,
    /// Every `hop` velocities, keep the running sums of the energies (0: none), so the
    /// mean energy of any window of whole hops is a difference of two rows.
    pub hop: usize,
    /// The body's heading and the root's motion in it (needs a root chain). None: not kept.
    pub heading: Option<HeadingSpec>,
    /// How to smooth and differentiate.
    pub filter: Filter,
}

/// How to read the body's heading from the body root's world orientation.
#[derive(Clone, Debug)]
pub struct HeadingSpec {
    /// The body's lateral (right-to-left hip) axis in the body root's own frame.
    pub lateral: [f64; 3],
    /// The world's up axis, 0, 1 or 2.
    pub up: u8,
}

/// Per-velocity root statistics in the heading frame: velocity (3), its square (3), yaw
/// rate (deg/s) and its square.
pub const VEL_STATS: usize = 8;
/// Per-frame statistics: the body's up and lateral axes in the heading frame (3 + 3) and
/// their squares (3 + 3).
pub const FRAME_STATS: usize = 12;
/// Extra channels after the K real ones: the root's world x, y, z and the heading (degrees).
pub const EXTRA: usize = 4;

/// Sums of a few per-sample values, the first HEAD samples kept apart (like the energies).
#[derive(Clone, Default)]
struct SumStats {
    w: usize,
    head: Vec<f64>,
    block: Vec<f64>,
    acc: Vec<Acc>,
}

impl SumStats {
    fn new(w: usize) -> Self {
        SumStats { w, head: vec![0.0; HEAD * w], block: vec![0.0; w], acc: vec![Acc::default(); w] }
    }
    #[inline]
    fn push(&mut self, index: usize, v: &[f64]) {
        if index < HEAD {
            self.head[index * self.w..(index + 1) * self.w].copy_from_slice(v);
        } else {
            for (b, x) in self.block.iter_mut().zip(v) {
                *b += x;
            }
        }
    }
    fn flush(&mut self) {
        for (a, b) in self.acc.iter_mut().zip(self.block.iter_mut()) {
            a.add(*b);
            *b = 0.0;
        }
    }
    fn tail(&self) -> Vec<f64> {
        self.acc.iter().map(|a| a.total()).collect()
    }
}

impl ProfileSpec {
    /// Values per input row: K, or K + 4 J with [`ProfileSpec::quat_input`].
    pub fn row_width(&self) -> usize {
        self.channels.len() + if self.quat_input { 4 * self.joints.len() } else { 0 }
    }

    pub fn validate(&self) -> Result<(), String> {
        let k = self.channels.len();
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(format!("frame period must be positive and finite, got {}", self.dt));
        }
        if let Filter::Seconds { sigma, half_width } = self.filter {
            let ok = |v: f64| v.is_finite() && v > 0.0;
            if !(ok(sigma) && ok(half_width)) {
                return Err(format!("filter width and cut must be positive seconds, got {sigma} and {half_width}"));
            }
            if half_width / self.dt > 100_000.0 {
                return Err(format!("a filter of {half_width} s at a frame period of {} s is too long", self.dt));
            }
        }
        if self.quat_input && self.joints.is_empty() {
            return Err("quaternion input needs at least one joint".into());
        }
        let mut used = vec![false; k];
        for j in &self.joints {
            if j.axes.is_empty() || j.axes.len() > 3 {
                return Err("a joint needs 1 to 3 rotation axes".into());
            }
            for &(a, c) in &j.axes {
                if a > 2 || c >= k {
                    return Err(format!("bad joint axis {a} or column {c} (of {k})"));
                }
                if used[c] {
                    return Err(format!("column {c} belongs to two joints"));
                }
                used[c] = true;
            }
        }
        for cj in &self.root {
            if cj.rot.len() > 3 || cj.offset.iter().any(|v| !v.is_finite()) {
                return Err("a root chain joint needs 0 to 3 rotations and a finite offset".into());
            }
            for &(a, c) in &cj.rot {
                if a > 2 || c >= k || !self.channels[c].rotation {
                    return Err(format!("bad root chain rotation axis {a} or column {c} (of {k})"));
                }
            }
            for c in cj.trans.iter().flatten() {
                if *c >= k || self.channels[*c].rotation {
                    return Err(format!("bad root chain translation column {c} (of {k})"));
                }
            }
        }
        if let Some(h) = &self.heading {
            let norm = h.lateral.iter().map(|v| v * v).sum::<f64>().sqrt();
            if h.up > 2 || !(norm.is_finite() && norm > 0.0) || self.root.is_empty() {
                return Err("the heading needs a root chain, an up axis 0-2 and a non-zero lateral axis".into());
            }
        }
        for (i, c) in self.channels.iter().enumerate() {
            if !(c.scale.is_finite()) {
                return Err(format!("channel {i} has a non-finite scale"));
            }
        }
        Ok(())
    }
}

/// Neumaier compensated sum.
#[derive(Clone, Copy, Default)]
struct Acc {
    s: f64,
    c: f64,
}

impl Acc {
    #[inline]
    fn add(&mut self, x: f64) {
        let t = self.s + x;
        if self.s.abs() >= x.abs() {
            self.c += (self.s - t) + x;
        } else {
            self.c += (x - t) + self.s;
        }
        self.s = t;
    }
    fn total(self) -> f64 {
        self.s + self.c
    }
}

/// Leading frames kept apart from the running sums, so that a caller can drop any
/// number of them (a bind pose) after the pass without a second read.
pub const HEAD: usize = 32;
/// Bins per octave of the histogram of frame-to-frame pose changes.
pub const POSE_BINS_PER_OCTAVE: usize = 8;
/// The histogram's first bin starts at 2^-POSE_MIN_OCTAVE.
pub const POSE_MIN_OCTAVE: i32 = 40;
pub const POSE_BINS: usize = 64 * POSE_BINS_PER_OCTAVE;

#[derive(Clone, Debug, Default)]
pub struct ProfileResult {
    /// Frames seen.
    pub n_frames: u64,
    /// Velocity samples each energy averages (n_frames - M, or 0).
    pub n_velocities: u64,
    /// M, the frames of the smoothing window ([`smoothing_kernel`]).
    pub window: usize,
    /// Mean energy per channel, Euler variant.
    pub euler: Vec<f64>,
    /// Mean energy per channel, quaternion variant.
    pub quat: Vec<f64>,
    /// Mean (unwrapped, scaled) value per channel.
    pub mean: Vec<f64>,
    /// Energy and mean of the body's world position (x, y, z) from the root chain, and of
    /// the heading (degrees; the energy is the mean squared yaw rate).
    pub root_energy: Vec<f64>,
    pub root_mean: Vec<f64>,
    /// Mean rotation matrix per joint (row-major 3x3, joints in spec order): a mean
    /// pose without wrap-around.
    pub mean_rotation: Vec<f64>,
    /// Row-major (n_velocities x (K + 3)) per-frame energies, if requested; the last
    /// three columns are the root's world position.
    pub curves_euler: Vec<f64>,
    pub curves_quat: Vec<f64>,
    /// Sums over velocities HEAD.. (Euler, quaternion; K + 3 columns), over frames
    /// HEAD.. (unwrapped values; rotation matrices).
    pub tail_euler: Vec<f64>,
    pub tail_quat: Vec<f64>,
    pub tail_mean: Vec<f64>,
    pub tail_rotation: Vec<f64>,
    /// Per-velocity energies of the first min(HEAD, n_velocities) velocities (rows of K + 3).
    pub head_euler: Vec<f64>,
    pub head_quat: Vec<f64>,
    /// Unwrapped values and unwrap offsets of the first min(HEAD, n_frames) frames.
    pub head_values: Vec<f64>,
    pub head_unwrap: Vec<f64>,
    /// Rotation matrices of the first min(HEAD, n_frames) frames (rows of joints x 9).
    pub head_rotation: Vec<f64>,
    /// Pose change of the first min(HEAD, n_frames - 1) frame-to-frame steps: the sum over
    /// joints of the chord |q(i+1) - q(i)| = 2 sin(angle / 4) of each joint's rotation.
    pub pose_change_head: Vec<f64>,
    /// Histogram of every step's pose change ([`POSE_BINS`] log-spaced bins) and the
    /// count of steps with no change at all.
    pub pose_change_hist: Vec<u64>,
    pub pose_change_zero: u64,
    /// Row r: the sums of the Euler and quaternion energies (K + 3 columns) over velocities
    /// 0 .. r * hop, for r = 0 ..= n_velocities / hop (with `hop` > 0).
    pub window_euler: Vec<f64>,
    pub window_quat: Vec<f64>,
    /// Heading statistics ([`VEL_STATS`] per velocity, [`FRAME_STATS`] per frame): sums over
    /// velocities / frames HEAD.., and the first HEAD rows apart. Empty without a heading.
    pub tail_vel_stats: Vec<f64>,
    pub head_vel_stats: Vec<f64>,
    pub tail_frame_stats: Vec<f64>,
    pub head_frame_stats: Vec<f64>,
    /// The frames' changes and runs of repeats (after the scaling, before smoothing).
    pub frames: FrameFacts,
}

/// Frames summed plainly before a compensated add into the totals.
const BLOCK: u64 = 64;
/// Joints processed side by side (structure of arrays, so the compiler can vectorise).
const L: usize = 4;
type V = [f64; L];
const HALF_DEG: f64 = 0.5 * DEG;
const TWO_OVER_DEG: f64 = 2.0 / DEG;

/// Up to `L` joints of the quaternion variant. A joint with fewer than 3 axes,
/// and a lane with no joint, read the zero column `k`: an identity rotation.
#[derive(Clone)]
struct Chunk {
    col: [[usize; L]; 3],
    /// Whether lane l, slot t is a real axis (its energy is kept).
    real: [[bool; L]; 3],
    /// Unit vector of slot t's axis: ax[t][d][l].
    ax: [[V; 3]; 3],
    prev_raw: [V; 4],
    ring: Vec<[V; 4]>,
    prev_s: [V; 4],
    e_block: [V; 3],
    scratch: [V; 3],
    /// Sum of the rotation matrices (row-major) of frames HEAD.. in this block.
    r_block: [V; 9],
}

#[inline(always)]
fn vmap(f: impl Fn(usize) -> f64) -> V {
    std::array::from_fn(f)
}

#[inline(always)]
fn qmul_v(a: &[V; 4], b: &[V; 4]) -> [V; 4] {
    [
        vmap(|l| a[0][l] * b[0][l] - a[1][l] * b[1][l] - a[2][l] * b[2][l] - a[3][l] * b[3][l]),
        vmap(|l| a[0][l] * b[1][l] + a[1][l] * b[0][l] + a[2][l] * b[3][l] - a[3][l] * b[2][l]),
        vmap(|l| a[0][l] * b[2][l] - a[1][l] * b[3][l] + a[2][l] * b[0][l] + a[3][l] * b[1][l]),
        vmap(|l| a[0][l] * b[3][l] + a[1][l] * b[2][l] - a[2][l] * b[1][l] + a[3][l] * b[0][l]),
    ]
}

pub struct Profiler {
    spec: ProfileSpec,
    k: usize,
    /// Values per input row (see [`ProfileSpec::row_width`]).
    width: usize,
    /// Channels in the Euler pipeline: the K real ones and the root's world x, y, z.
    kk: usize,
    n_joints: usize,
    n: u64,
    inv_dt: f64,
    scale: Vec<f64>,
    /// 1.0 for rotation channels, 0.0 otherwise.
    rot: Vec<f64>,
    /// Scaled current row, with a trailing 0 (the zero column).
    x: Vec<f64>,
    prev_raw: Vec<f64>,
    unwrap: Vec<f64>,
    ring: Vec<f64>,
    /// Smoothed values of the current frame.
    cur_s: Vec<f64>,
    /// Smoothing weights, oldest frame first ([`smoothing_kernel`]); M = their count.
    kernel: Vec<f64>,
    /// All weights equal (the paper's filter): summed, then divided by M.
    uniform: bool,
    m: usize,
    prev_s: Vec<f64>,
    e_block: Vec<f64>,
    e_acc: Vec<Acc>,
    m_block: Vec<f64>,
    m_acc: Vec<Acc>,
    scratch_e: Vec<f64>,
    chunks: Vec<Chunk>,
    q_acc: Vec<Acc>,
    /// Channels whose quaternion energy is their Euler energy (not in any joint).
    plain: Vec<bool>,
    curves_e: Vec<f64>,
    curves_q: Vec<f64>,
    r_acc: Vec<Acc>,
    head_e: Vec<f64>,
    head_q: Vec<f64>,
    head_x: Vec<f64>,
    head_u: Vec<f64>,
    head_r: Vec<f64>,
    pose_head: Vec<f64>,
    pose_hist: Vec<u64>,
    pose_zero: u64,
    /// Pose change of the current step (summed over the chunks).
    pose_step: f64,
    head_sum_e: Vec<f64>,
    head_sum_q: Vec<f64>,
    win_e: Vec<f64>,
    win_q: Vec<f64>,
    vel_stats: SumStats,
    frame_stats: SumStats,
    /// The body root's world rotation this frame (row-major), with a heading spec.
    r_world: [f64; 9],
    frames: FrameStats,
    /// With [`Profiler::keep_steps`]: each joint's rotation step from frame to frame, the chord
    /// vector of `q_t* q_(t+1)` of the quaternions this pass composes anyway (the glitch detector's
    /// rule 1, track by track).
    steps: Option<Vec<Vec<[f64; 3]>>>,
    #[cfg(target_arch = "x86_64")]
    avx2: bool,
}

const DEG: f64 = std::f64::consts::PI / 180.0;

/// The two ground axes (p, q) for an up axis, in right-handed order (up, p, q cyclic).
#[inline]
fn ground_axes(up: u8) -> (usize, usize) {
    let u = up as usize;
    ((u + 1) % 3, (u + 2) % 3)
}

/// `v` turned by minus the heading (sin, cos) about the up axis.
#[inline]
fn unturn(v: [f64; 3], pa: usize, qa: usize, sn: f64, cs: f64) -> [f64; 3] {
    let mut t = v;
    t[pa] = v[pa] * cs + v[qa] * sn;
    t[qa] = -v[pa] * sn + v[qa] * cs;
    t
}

#[inline]
fn py_mod(a: f64, b: f64) -> f64 {
    // numpy's float modulo: the sign follows the divisor
    let m = a % b;
    if m != 0.0 && ((m < 0.0) != (b < 0.0)) {
        m + b
    } else {
        m
    }
}

impl Profiler {
    pub fn new(spec: ProfileSpec) -> Result<Self, String> {
        spec.validate()?;
        let kernel = smoothing_kernel(spec.filter, spec.dt);
        let m = kernel.len();
        let uniform = spec.filter == Filter::Paper;
        let k = spec.channels.len();
        let kk = k + EXTRA;
        let nj = spec.joints.len();
        let mut plain = vec![true; kk];
        for j in &spec.joints {
            for &(_, c) in &j.axes {
                plain[c] = false;
            }
        }
        let frames = FrameStats::new(&spec.channels.iter().map(|c| c.rotation).collect::<Vec<_>>());
        let mut chunks = Vec::new();
        for group in spec.joints.chunks(L) {
            let mut ch = Chunk {
                col: [[kk; L]; 3],
                real: [[false; L]; 3],
                ax: [[[0.0; L]; 3]; 3],
                prev_raw: [[1.0; L], [0.0; L], [0.0; L], [0.0; L]],
                ring: vec![[[0.0; L]; 4]; m],
                prev_s: [[1.0; L], [0.0; L], [0.0; L], [0.0; L]],
                e_block: [[0.0; L]; 3],
                scratch: [[0.0; L]; 3],
                r_block: [[0.0; L]; 9],
            };
            for t in 0..3 {
                for l in 0..L {
                    ch.ax[t][0][l] = 1.0; // padded slots: any axis, angle 0
                }
            }
            for (l, j) in group.iter().enumerate() {
                for (t, &(a, c)) in j.axes.iter().enumerate() {
                    ch.col[t][l] = c;
                    ch.real[t][l] = true;
                    for d in 0..3 {
                        ch.ax[t][d][l] = if d == a as usize { 1.0 } else { 0.0 };
                    }
                }
            }
            chunks.push(ch);
        }
        let mut scale: Vec<f64> = spec.channels.iter().map(|c| c.scale).collect();
        scale.extend([1.0; EXTRA]);
        let mut rot: Vec<f64> = spec.channels.iter().map(|c| if c.rotation { 1.0 } else { 0.0 }).collect();
        // the heading is an angle: unwrapped like a rotation channel
        rot.extend([0.0, 0.0, 0.0, 1.0]);
        Ok(Profiler {
            k,
            width: spec.row_width(),
            kk,
            n_joints: nj,
            n: 0,
            inv_dt: 1.0 / spec.dt,
            scale,
            rot,
            x: vec![0.0; kk + 1],
            prev_raw: vec![0.0; kk],
            unwrap: vec![0.0; kk],
            ring: vec![0.0; m * kk],
            cur_s: vec![0.0; kk],
            kernel,
            uniform,
            m,
            prev_s: vec![0.0; kk],
            e_block: vec![0.0; kk],
            e_acc: vec![Acc::default(); kk],
            m_block: vec![0.0; kk],
            m_acc: vec![Acc::default(); kk],
            scratch_e: vec![0.0; kk],
            chunks,
            q_acc: vec![Acc::default(); kk],
            plain,
            curves_e: Vec::new(),
            curves_q: Vec::new(),
            r_acc: vec![Acc::default(); nj * 9],
            head_e: vec![0.0; HEAD * kk],
            head_q: vec![0.0; HEAD * kk],
            head_x: vec![0.0; HEAD * kk],
            head_u: vec![0.0; HEAD * kk],
            head_r: vec![0.0; HEAD * nj * 9],
            pose_head: vec![0.0; HEAD],
            pose_hist: vec![0; POSE_BINS],
            pose_zero: 0,
            pose_step: 0.0,
            head_sum_e: vec![0.0; kk],
            head_sum_q: vec![0.0; kk],
            // row 0: nothing summed yet
            win_e: if spec.hop > 0 { vec![0.0; kk] } else { Vec::new() },
            win_q: if spec.hop > 0 { vec![0.0; kk] } else { Vec::new() },
            vel_stats: SumStats::new(if spec.heading.is_some() { VEL_STATS } else { 0 }),
            frame_stats: SumStats::new(if spec.heading.is_some() { FRAME_STATS } else { 0 }),
            r_world: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            frames,
            steps: None,
            #[cfg(target_arch = "x86_64")]
            avx2: std::is_x86_feature_detected!("avx2"),
            spec,
        })
    }

    /// Keeps each joint's rotation steps from now on (room for `reserve` per joint); see
    /// [`Profiler::take_steps`].
    pub fn keep_steps(&mut self, reserve: usize) {
        self.steps = Some((0..self.n_joints).map(|_| Vec::with_capacity(reserve)).collect());
    }

    /// The steps kept since [`Profiler::keep_steps`]: per joint of the spec, one per frame after the
    /// first, `2 sign(a.b) vec(conj(a) b)` of consecutive rotations a, b (the identity for a joint
    /// without axes).
    pub fn take_steps(&mut self) -> Option<Vec<Vec<[f64; 3]>>> {
        self.steps.take()
    }

    pub fn channels(&self) -> usize {
        self.k
    }

    /// Frames seen so far.
    pub fn frames(&self) -> u64 {
        self.n
    }

    /// Frames of the smoothing window (M): velocity `j` comes from frames `j ..= j + M`.
    pub fn window(&self) -> usize {
        self.m
    }

    /// Values per input row: the channels, and a quaternion per joint with `quat_input`.
    pub fn row_width(&self) -> usize {
        self.width
    }

    /// The body's world position from the root chain, into x[k..k+3].
    #[inline(always)]
    fn root_position(&mut self) {
        let k = self.k;
        let mut p = [0.0f64; 3];
        // rotation so far, row-major
        let mut r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0f64];
        let x = &self.x;
        let last = self.spec.root.len().saturating_sub(1);
        for (ci, cj) in self.spec.root.iter().enumerate() {
            let mut local = cj.offset;
            for (d, t) in cj.trans.iter().enumerate() {
                if let Some(c) = t {
                    local[d] += x[*c];
                }
            }
            for (d, pd) in p.iter_mut().enumerate() {
                *pd += r[3 * d] * local[0] + r[3 * d + 1] * local[1] + r[3 * d + 2] * local[2];
            }
            if ci == last && self.spec.heading.is_none() {
                break; // the body root's own rotation does not move it
            }
            for &(a, c) in &cj.rot {
                let (sn, cs) = (x[c] * DEG).sin_cos();
                // r = r * R(axis a)
                let (i1, i2) = match a {
                    0 => (1, 2),
                    1 => (2, 0),
                    _ => (0, 1),
                };
                for row in 0..3 {
                    let u = r[3 * row + i1];
                    let v = r[3 * row + i2];
                    r[3 * row + i1] = u * cs + v * sn;
                    r[3 * row + i2] = v * cs - u * sn;
                }
            }
        }
        self.x[k..k + 3].copy_from_slice(&p);
        if let Some(h) = &self.spec.heading {
            self.r_world = r;
            let l = h.lateral;
            let lat: [f64; 3] = std::array::from_fn(|d| r[3 * d] * l[0] + r[3 * d + 1] * l[1] + r[3 * d + 2] * l[2]);
            let (pa, qa) = ground_axes(h.up);
            // heading h turns the frame's +q axis onto the lateral axis on the ground
            let head = (-lat[pa]).atan2(lat[qa]) / DEG;
            self.x[k + 3] = if head.is_finite() { head } else { 0.0 };
        }
    }

    /// The body's up and lateral axes in the heading frame (raw heading of this frame).
    fn frame_heading_stats(&mut self, i: usize) {
        let Some(h) = &self.spec.heading else { return };
        let r = &self.r_world;
        let (pa, qa) = ground_axes(h.up);
        let (sn, cs) = (self.x[self.k + 3] * DEG).sin_cos();
        let l = h.lateral;
        let inv = 1.0 / l.iter().map(|v| v * v).sum::<f64>().sqrt();
        let lat: [f64; 3] = std::array::from_fn(|d| (r[3 * d] * l[0] + r[3 * d + 1] * l[1] + r[3 * d + 2] * l[2]) * inv);
        let u = h.up as usize;
        let up: [f64; 3] = std::array::from_fn(|d| r[3 * d + u]);
        let mut out = [0.0; FRAME_STATS];
        for (b, v) in [up, lat].iter().enumerate() {
            let t = unturn(*v, pa, qa, sn, cs);
            for d in 0..3 {
                out[3 * b + d] = t[d];
                out[6 + 3 * b + d] = t[d] * t[d];
            }
        }
        self.frame_stats.push(i, &out);
    }

    #[inline(always)]
    fn euler_frame(&mut self, row: &[f64]) {
        let k = self.k;
        let kk = self.kk;
        let i = self.n as usize;
        let row = &row[..k];
        {
            let x = &mut self.x[..k];
            for ((xc, &r), &sc) in x.iter_mut().zip(row).zip(&self.scale[..k]) {
                *xc = r * sc;
            }
        }
        if !self.spec.root.is_empty() {
            self.root_position();
        }
        self.frames.push(&self.x[..k]);
        let x = &mut self.x[..kk];
        if i > 0 {
            // jumps of half a turn or more are rare: find them first, fix them one by one
            let mut jump = false;
            for ((&xc, &p), &r) in x.iter().zip(&self.prev_raw[..kk]).zip(&self.rot[..kk]) {
                jump |= (xc - p).abs() * r >= 180.0;
            }
            if jump {
                for c in 0..kk {
                    let dd = x[c] - self.prev_raw[c];
                    if self.rot[c] != 0.0 && dd.abs() >= 180.0 {
                        let mut ddmod = py_mod(dd + 180.0, 360.0) - 180.0;
                        if ddmod == -180.0 && dd > 0.0 {
                            ddmod = 180.0;
                        }
                        self.unwrap[c] += ddmod - dd;
                    }
                }
            }
        }
        self.prev_raw.copy_from_slice(x);
        let m = self.m;
        let slot = (i % m) * kk;
        let ring_row = &mut self.ring[slot..slot + kk];
        if i < HEAD {
            let hx = &mut self.head_x[i * kk..(i + 1) * kk];
            for (((rr, h), &xc), &u) in ring_row.iter_mut().zip(hx).zip(x.iter()).zip(&self.unwrap[..kk]) {
                let xu = xc + u;
                *rr = xu;
                *h = xu;
            }
            self.head_u[i * kk..(i + 1) * kk].copy_from_slice(&self.unwrap[..kk]);
        } else {
            for (((rr, mb), &xc), &u) in
                ring_row.iter_mut().zip(&mut self.m_block[..kk]).zip(x.iter()).zip(&self.unwrap[..kk])
            {
                let xu = xc + u;
                *rr = xu;
                *mb += xu;
            }
        }
        if i + 1 < m {
            return;
        }
        // ring rows oldest to newest: the order the reference sums in
        {
            let cs = &mut self.cur_s[..kk];
            cs.fill(0.0);
            for d in 0..m {
                let o = ((i + 1 + d) % m) * kk;
                let r = &self.ring[o..o + kk];
                if self.uniform {
                    for (a, &v) in cs.iter_mut().zip(r) {
                        *a += v;
                    }
                } else {
                    let w = self.kernel[d];
                    for (a, &v) in cs.iter_mut().zip(r) {
                        *a += w * v;
                    }
                }
            }
            if self.uniform {
                let div = m as f64;
                for a in cs.iter_mut() {
                    *a /= div;
                }
            }
        }
        let cur = &self.cur_s;
        let inv_dt = self.inv_dt;
        if i >= m && self.spec.heading.is_some() {
            let k = self.k;
            let v: [f64; 4] = std::array::from_fn(|d| (cur[k + d] - self.prev_s[k + d]) * inv_dt);
            let mid = 0.5 * (cur[k + 3] + self.prev_s[k + 3]);
            let h = self.spec.heading.as_ref().map(|h| h.up).unwrap_or(1);
            let (pa, qa) = ground_axes(h);
            let (sn, cs) = (mid * DEG).sin_cos();
            let t = unturn([v[0], v[1], v[2]], pa, qa, sn, cs);
            let row = [t[0], t[1], t[2], t[0] * t[0], t[1] * t[1], t[2] * t[2], v[3], v[3] * v[3]];
            self.vel_stats.push(i - m, &row);
        }
        let prev_s = &mut self.prev_s[..kk];
        if i >= m {
            let se = &mut self.scratch_e[..kk];
            if i >= m + HEAD {
                let eb = &mut self.e_block[..kk];
                for c in 0..kk {
                    let s = cur[c];
                    let v = (s - prev_s[c]) * inv_dt;
                    let e = v * v;
                    eb[c] += e;
                    se[c] = e;
                    prev_s[c] = s;
                }
            } else {
                for c in 0..kk {
                    let s = cur[c];
                    let v = (s - prev_s[c]) * inv_dt;
                    se[c] = v * v;
                    prev_s[c] = s;
                }
            }
        } else {
            prev_s.copy_from_slice(&cur[..kk]);
        }
    }

    /// The quaternion pass of one frame. `QIN`: each joint's rotation is read from the
    /// row (after the K channels, normalised) instead of composed from its Euler channels.
    #[inline(always)]
    fn quat_frame<const QIN: bool>(&mut self, row: &[f64]) {
        let i = self.n as usize;
        let m = self.m;
        let slot = i % m;
        let full = i + 1 >= m;
        let have_prev = i >= m;
        let accumulate = i >= m + HEAD;
        let (kernel, uniform) = (&self.kernel, self.uniform);
        let inv_dt = self.inv_dt;
        let x = &self.x;
        let nj = self.n_joints;
        let mut step = 0.0;
        for (ci, ch) in self.chunks.iter_mut().enumerate() {
            let axis_quat = |t: usize| -> [V; 4] {
                let ang = vmap(|l| HALF_DEG * x[ch.col[t][l]]);
                let (sn, cs) = quat::sin_cos_v(ang);
                [cs, vmap(|l| sn[l] * ch.ax[t][0][l]), vmap(|l| sn[l] * ch.ax[t][1][l]), vmap(|l| sn[l] * ch.ax[t][2][l])]
            };
            let mut q = if QIN {
                // lane l is joint ci * L + l; a lane with no joint is the identity
                let base = self.k + 4 * ci * L;
                let real = ch.real[0];
                let get = |t: usize| vmap(|l| if real[l] { row[base + 4 * l + t] } else if t == 0 { 1.0 } else { 0.0 });
                let raw = [get(0), get(1), get(2), get(3)];
                let inv = vmap(|l| {
                    1.0 / (raw[0][l] * raw[0][l] + raw[1][l] * raw[1][l] + raw[2][l] * raw[2][l] + raw[3][l] * raw[3][l]).sqrt()
                });
                std::array::from_fn(|t| vmap(|l| raw[t][l] * inv[l]))
            } else {
                // R = R(axis 0) R(axis 1) R(axis 2); the first factor needs no product
                let q = axis_quat(0);
                let q = qmul_v(&q, &axis_quat(1));
                qmul_v(&q, &axis_quat(2))
            };
            // rotation matrix of the raw (unsmoothed) rotation, for the mean pose
            let [w, qx, qy, qz] = q;
            let rm: [V; 9] = [
                vmap(|l| 1.0 - 2.0 * (qy[l] * qy[l] + qz[l] * qz[l])),
                vmap(|l| 2.0 * (qx[l] * qy[l] - w[l] * qz[l])),
                vmap(|l| 2.0 * (qx[l] * qz[l] + w[l] * qy[l])),
                vmap(|l| 2.0 * (qx[l] * qy[l] + w[l] * qz[l])),
                vmap(|l| 1.0 - 2.0 * (qx[l] * qx[l] + qz[l] * qz[l])),
                vmap(|l| 2.0 * (qy[l] * qz[l] - w[l] * qx[l])),
                vmap(|l| 2.0 * (qx[l] * qz[l] - w[l] * qy[l])),
                vmap(|l| 2.0 * (qy[l] * qz[l] + w[l] * qx[l])),
                vmap(|l| 1.0 - 2.0 * (qx[l] * qx[l] + qy[l] * qy[l])),
            ];
            if i < HEAD {
                for l in 0..L {
                    if ch.real[0][l] {
                        let base = (i * nj + ci * L + l) * 9;
                        for (m, r) in rm.iter().enumerate() {
                            self.head_r[base + m] = r[l];
                        }
                    }
                }
            } else {
                for (b, r) in ch.r_block.iter_mut().zip(&rm) {
                    *b = vmap(|l| b[l] + r[l]);
                }
            }
            if i > 0 {
                let p = &ch.prev_raw;
                if let Some(st) = self.steps.as_mut() {
                    // the chord vector is the same for either sign of p: p is the previous frame's
                    // quaternion in the hemisphere of the one before, q this frame's as composed
                    for l in 0..L.min(nj - ci * L) {
                        let (aw, ax, ay, az) = (p[0][l], p[1][l], p[2][l], p[3][l]);
                        let (bw, bx, by, bz) = (q[0][l], q[1][l], q[2][l], q[3][l]);
                        let dw = aw * bw + ax * bx + ay * by + az * bz;
                        let sign = if dw < 0.0 { -2.0 } else { 2.0 };
                        st[ci * L + l].push([
                            (aw * bx - ax * bw - ay * bz + az * by) * sign,
                            (aw * by + ax * bz - ay * bw - az * bx) * sign,
                            (aw * bz - ax * by + ay * bx - az * bw) * sign,
                        ]);
                    }
                }
                let dot = vmap(|l| q[0][l] * p[0][l] + q[1][l] * p[1][l] + q[2][l] * p[2][l] + q[3][l] * p[3][l]);
                // chord between the unit quaternions: padded lanes (identity) add 0
                let chord = vmap(|l| (2.0 - 2.0 * dot[l].abs()).max(0.0).sqrt());
                step += ((chord[0] + chord[1]) + chord[2]) + chord[3];
                for comp in q.iter_mut() {
                    *comp = vmap(|l| if dot[l] < 0.0 { -comp[l] } else { comp[l] });
                }
            }
            ch.prev_raw = q;
            ch.ring[slot] = q;
            if !full {
                continue;
            }
            // oldest to newest, as the reference sums (the paper's average needs no division:
            // the sum is normalised)
            let mut s: [V; 4] = [[0.0; L]; 4];
            for dd in 0..m {
                let r = &ch.ring[(i + 1 + dd) % m];
                let w = if uniform { 1.0 } else { kernel[dd] };
                for t in 0..4 {
                    s[t] = vmap(|l| if uniform { s[t][l] + r[t][l] } else { s[t][l] + w * r[t][l] });
                }
            }
            let norm = vmap(|l| (s[0][l] * s[0][l] + s[1][l] * s[1][l] + s[2][l] * s[2][l] + s[3][l] * s[3][l]).sqrt());
            let inv = vmap(|l| 1.0 / norm[l]);
            let s: [V; 4] = std::array::from_fn(|t| vmap(|l| s[t][l] * inv[l]));
            if have_prev {
                let p = ch.prev_s;
                let dq: [V; 4] = std::array::from_fn(|t| vmap(|l| (s[t][l] - p[t][l]) * inv_dt));
                let pc = [p[0], vmap(|l| -p[1][l]), vmap(|l| -p[2][l]), vmap(|l| -p[3][l])];
                let mut w = qmul_v(&dq, &pc);
                if !uniform {
                    // the seconds filter: the exact rotation between the smoothed frames, angle / dt
                    // (2 vec(r) is the chord 2 sin(angle / 2), which shrinks with the frame period)
                    let dt = self.spec.dt;
                    let f = vmap(|l| {
                        let v = (w[1][l] * w[1][l] + w[2][l] * w[2][l] + w[3][l] * w[3][l]).sqrt() * dt;
                        let c = 1.0 + w[0][l] * dt;
                        if v > 1e-300 { v.atan2(c) / v } else { 1.0 }
                    });
                    for comp in w.iter_mut().skip(1) {
                        *comp = vmap(|l| comp[l] * f[l]);
                    }
                }
                for t in 0..3 {
                    let ax = &ch.ax[t];
                    let e = vmap(|l| {
                        let wa = (w[1][l] * ax[0][l] + w[2][l] * ax[1][l] + w[3][l] * ax[2][l]) * TWO_OVER_DEG;
                        wa * wa
                    });
                    if accumulate {
                        ch.e_block[t] = vmap(|l| ch.e_block[t][l] + e[l]);
                    }
                    ch.scratch[t] = e;
                }
            }
            ch.prev_s = s;
        }
        self.pose_step = step;
    }

    #[inline(always)]
    fn frame_impl(&mut self, row: &[f64]) {
        debug_assert_eq!(row.len(), self.width);
        self.pose_step = 0.0;
        self.euler_frame(row);
        if self.spec.heading.is_some() {
            self.frame_heading_stats(self.n as usize);
        }
        if !self.chunks.is_empty() {
            if self.spec.quat_input {
                self.quat_frame::<true>(row);
            } else {
                self.quat_frame::<false>(row);
            }
        }
        let m = self.m as u64;
        if self.n >= m {
            if self.spec.curves {
                self.push_curves();
            }
            let j = (self.n - m) as usize;
            if j < HEAD {
                self.push_head(j);
            }
            if self.spec.hop > 0 && (j + 1) % self.spec.hop == 0 {
                self.push_window();
            }
        }
        if self.n > 0 {
            let t = (self.n - 1) as usize;
            if t < HEAD {
                self.pose_head[t] = self.pose_step;
            }
            self.hist_add(self.pose_step);
        }
        self.n += 1;
        if self.n % BLOCK == 0 {
            self.flush();
        }
    }

    #[inline]
    fn hist_add(&mut self, v: f64) {
        if v > 0.0 {
            let b = ((v.log2() + POSE_MIN_OCTAVE as f64) * POSE_BINS_PER_OCTAVE as f64).floor();
            let b = if b.is_finite() { b.clamp(0.0, (POSE_BINS - 1) as f64) as usize } else { POSE_BINS - 1 };
            self.pose_hist[b] += 1;
        } else {
            self.pose_zero += 1;
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn frame_avx2(&mut self, row: &[f64]) {
        self.frame_impl(row)
    }

    /// Copies the quaternion energies of the chunks over `out` (one row of K + 3).
    fn quat_row(chunks: &[Chunk], out: &mut [f64]) {
        for ch in chunks {
            for t in 0..3 {
                for l in 0..L {
                    if ch.real[t][l] {
                        out[ch.col[t][l]] = ch.scratch[t][l];
                    }
                }
            }
        }
    }

    fn push_curves(&mut self) {
        self.curves_e.extend_from_slice(&self.scratch_e);
        let start = self.curves_q.len();
        self.curves_q.extend_from_slice(&self.scratch_e);
        Self::quat_row(&self.chunks, &mut self.curves_q[start..]);
    }

    fn push_head(&mut self, j: usize) {
        let kk = self.kk;
        self.head_e[j * kk..(j + 1) * kk].copy_from_slice(&self.scratch_e);
        let row = &mut self.head_q[j * kk..(j + 1) * kk];
        row.copy_from_slice(&self.scratch_e);
        Self::quat_row(&self.chunks, row);
        for c in 0..kk {
            self.head_sum_e[c] += self.head_e[j * kk + c];
            self.head_sum_q[c] += self.head_q[j * kk + c];
        }
    }

    /// The running sums of the energies so far: head, flushed blocks, the open block.
    fn push_window(&mut self) {
        let kk = self.kk;
        for c in 0..kk {
            let e = self.head_sum_e[c] + self.e_acc[c].total() + self.e_block[c];
            self.win_e.push(e);
            self.win_q.push(if self.plain[c] { e } else { self.head_sum_q[c] + self.q_acc[c].total() });
        }
        let start = self.win_q.len() - kk;
        for ch in &self.chunks {
            for t in 0..3 {
                for l in 0..L {
                    if ch.real[t][l] {
                        self.win_q[start + ch.col[t][l]] += ch.e_block[t][l];
                    }
                }
            }
        }
    }

    fn flush(&mut self) {
        self.vel_stats.flush();
        self.frame_stats.flush();
        for (acc, b) in self.m_acc.iter_mut().zip(self.m_block.iter_mut()) {
            acc.add(*b);
            *b = 0.0;
        }
        for (acc, b) in self.e_acc.iter_mut().zip(self.e_block.iter_mut()) {
            acc.add(*b);
            *b = 0.0;
        }
        let nj = self.n_joints;
        for (ci, ch) in self.chunks.iter_mut().enumerate() {
            for t in 0..3 {
                for l in 0..L {
                    if ch.real[t][l] {
                        self.q_acc[ch.col[t][l]].add(ch.e_block[t][l]);
                    }
                    ch.e_block[t][l] = 0.0;
                }
            }
            for l in 0..L {
                let j = ci * L + l;
                if j < nj {
                    for m in 0..9 {
                        self.r_acc[j * 9 + m].add(ch.r_block[m][l]);
                    }
                }
            }
            ch.r_block = [[0.0; L]; 9];
        }
    }

    pub fn finish(mut self) -> ProfileResult {
        self.flush();
        let (k, kk, nj) = (self.k, self.kk, self.n_joints);
        let n = self.n as usize;
        let nv = self.n.saturating_sub(self.m as u64);
        let hv = (nv as usize).min(HEAD);
        let hf = n.min(HEAD);
        let tail = |accs: &[Acc]| -> Vec<f64> { accs.iter().map(|a| a.total()).collect() };
        let tail_euler = tail(&self.e_acc);
        let tail_quat: Vec<f64> = (0..kk).map(|c| if self.plain[c] { tail_euler[c] } else { self.q_acc[c].total() }).collect();
        let tail_mean = tail(&self.m_acc);
        let tail_rotation = tail(&self.r_acc);
        // the whole take: tail plus every head row, in order
        let total = |tail: &[f64], head: &[f64], rows: usize, width: usize, div: usize| -> Vec<f64> {
            (0..width)
                .map(|c| {
                    if div == 0 {
                        return f64::NAN;
                    }
                    let mut a = Acc::default();
                    for r in 0..rows {
                        a.add(head[r * width + c]);
                    }
                    a.add(tail[c]);
                    a.total() / div as f64
                })
                .collect()
        };
        let head_euler = self.head_e[..hv * kk].to_vec();
        let head_quat = self.head_q[..hv * kk].to_vec();
        let euler_all = total(&tail_euler, &head_euler, hv, kk, nv as usize);
        let quat_all = total(&tail_quat, &head_quat, hv, kk, nv as usize);
        let head_values = self.head_x[..hf * kk].to_vec();
        let mean_all = total(&tail_mean, &head_values, hf, kk, n);
        let head_rotation = self.head_r[..hf * nj * 9].to_vec();
        let mean_rotation = total(&tail_rotation, &head_rotation, hf, nj * 9, n);
        let steps = n.saturating_sub(1).min(HEAD);
        ProfileResult {
            n_frames: self.n,
            n_velocities: nv,
            window: self.m,
            euler: euler_all[..k].to_vec(),
            quat: quat_all[..k].to_vec(),
            mean: mean_all[..k].to_vec(),
            root_energy: euler_all[k..].to_vec(),
            root_mean: mean_all[k..].to_vec(),
            tail_vel_stats: self.vel_stats.tail(),
            head_vel_stats: self.vel_stats.head[..hv * self.vel_stats.w].to_vec(),
            tail_frame_stats: self.frame_stats.tail(),
            head_frame_stats: self.frame_stats.head[..hf * self.frame_stats.w].to_vec(),
            mean_rotation,
            curves_euler: self.curves_e,
            curves_quat: self.curves_q,
            tail_euler,
            tail_quat,
            tail_mean,
            tail_rotation,
            head_euler,
            head_quat,
            head_values,
            head_unwrap: self.head_u[..hf * kk].to_vec(),
            head_rotation,
            pose_change_head: self.pose_head[..steps].to_vec(),
            pose_change_hist: self.pose_hist,
            pose_change_zero: self.pose_zero,
            window_euler: self.win_e,
            window_quat: self.win_q,
            frames: self.frames.finish(),
        }
    }
}

impl FrameSink for Profiler {
    fn frame(&mut self, row: &[f64]) {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: the CPU was checked for AVX2 in `new`.
            unsafe { self.frame_avx2(row) };
            return;
        }
        self.frame_impl(row)
    }
}

/// Profiles a row-major (frames x width) array: K channels per row, and with
/// [`ProfileSpec::quat_input`] a quaternion per joint after them.
pub fn profile_rows(data: &[f64], spec: ProfileSpec) -> Result<ProfileResult, String> {
    let k = spec.channels.len();
    let width = spec.row_width();
    if k == 0 {
        return Err("no channels".into());
    }
    if data.len() % width != 0 {
        return Err(format!("array of {} values is not a whole number of {width}-value frames", data.len()));
    }
    let mut p = Profiler::new(spec)?;
    for row in data.chunks_exact(width) {
        p.frame(row);
    }
    Ok(p.finish())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(k: usize, joints: Vec<JointSpec>) -> ProfileSpec {
        ProfileSpec {
            channels: (0..k).map(|_| ChannelSpec { rotation: true, scale: 1.0 }).collect(),
            joints,
            dt: 0.5,
            curves: true,
            root: Vec::new(),
            quat_input: false,
            hop: 0,
            heading: None,
            filter: Filter::Paper,
        }
    }

    #[test]
    fn constant_channel_has_zero_energy() {
        let data = vec![42.0; 10];
        let r = profile_rows(&data, spec(1, vec![])).unwrap();
        assert_eq!(r.euler, vec![0.0]);
        assert_eq!(r.mean, vec![42.0]);
        assert_eq!(r.n_velocities, 5);
    }

    #[test]
    fn linear_ramp_energy_is_slope_squared() {
        // x = 3 t per frame, dt = 0.5: v = 6 per second, energy 36
        let data: Vec<f64> = (0..20).map(|i| 3.0 * i as f64).collect();
        let r = profile_rows(&data, spec(1, vec![])).unwrap();
        assert!((r.euler[0] - 36.0).abs() < 1e-9);
        assert_eq!(r.curves_euler.len(), 15 * (1 + EXTRA));
    }

    #[test]
    fn wraparound_is_unwrapped() {
        // 170, 175, 180, -175, ... : steady +5 deg per frame across the seam
        let data: Vec<f64> = (0..12).map(|i| { let a = 170.0 + 5.0 * i as f64; if a > 180.0 { a - 360.0 } else { a } }).collect();
        let r = profile_rows(&data, spec(1, vec![])).unwrap();
        assert!((r.euler[0] - 100.0).abs() < 1e-9, "{}", r.euler[0]);
    }

    #[test]
    fn single_axis_quaternion_matches_euler() {
        let data: Vec<f64> = (0..30).map(|i| 4.0 * i as f64).collect();
        let r = profile_rows(&data, spec(1, vec![JointSpec { axes: vec![(0, 0)] }])).unwrap();
        assert!((r.euler[0] - 64.0).abs() < 1e-9);
        // the finite difference of unit quaternions gives 2 sin(d/2) for a step d
        let d = 4.0 * DEG;
        let expect = (2.0 * (0.5 * d).sin() / DEG / 0.5).powi(2);
        assert!((r.quat[0] - expect).abs() < 1e-9 * expect, "{} {}", r.quat[0], expect);
        assert!((r.quat[0] / 64.0 - 1.0).abs() < 1e-3);
    }

    #[test]
    fn too_few_frames_give_nan() {
        let r = profile_rows(&[1.0, 2.0, 3.0, 4.0, 5.0], spec(1, vec![])).unwrap();
        assert!(r.euler[0].is_nan());
        assert_eq!(r.n_velocities, 0);
    }

    /// Frames of `nj` three-axis joints (ZYX, YXZ, ... composition orders) with a smooth
    /// motion, and the same rotations as quaternions after the Euler channels.
    fn euler_and_quat_rows(nj: usize, frames: usize) -> (Vec<f64>, Vec<f64>, Vec<JointSpec>) {
        let orders: [[u8; 3]; 4] = [[2, 1, 0], [1, 0, 2], [0, 1, 2], [2, 0, 1]];
        let joints: Vec<JointSpec> = (0..nj)
            .map(|j| JointSpec { axes: (0..3).map(|t| (orders[j % 4][t], 3 * j + t)).collect() })
            .collect();
        let mut plain = Vec::new();
        let mut with_q = Vec::new();
        for f in 0..frames {
            let mut row = Vec::new();
            for j in 0..nj {
                for t in 0..3 {
                    let x = f as f64 * 0.05 + j as f64;
                    row.push(170.0 * (x * (1.0 + t as f64 * 0.3)).sin() + 5.0 * t as f64);
                }
            }
            let mut quats = Vec::new();
            for (j, js) in joints.iter().enumerate() {
                let mut q = [1.0, 0.0, 0.0, 0.0];
                for &(a, c) in &js.axes {
                    q = quat::mul(q, quat::axis_angle(a, row[c] * DEG));
                }
                // any sign and any length: the core normalises and keeps signs continuous
                let s = if (f + j) % 3 == 0 { -2.5 } else { 0.75 };
                quats.extend(q.iter().map(|v| v * s));
            }
            plain.extend_from_slice(&row);
            with_q.extend_from_slice(&row);
            with_q.extend_from_slice(&quats);
        }
        (plain, with_q, joints)
    }

    #[test]
    fn quaternion_input_matches_composed_euler() {
        for nj in [1, 3, 4, 6] {
            let (plain, with_q, joints) = euler_and_quat_rows(nj, 200);
            let a = profile_rows(&plain, spec(3 * nj, joints.clone())).unwrap();
            let mut sq = spec(3 * nj, joints);
            sq.quat_input = true;
            let b = profile_rows(&with_q, sq).unwrap();
            // the Euler pass reads only the K channels: bit for bit the same
            assert_eq!(a.euler, b.euler);
            assert_eq!(a.mean, b.mean);
            assert_eq!(a.curves_euler, b.curves_euler);
            for (x, y) in a.quat.iter().zip(&b.quat) {
                assert!((x - y).abs() <= 1e-9 * x.abs().max(1.0), "{x} {y}");
            }
            for (x, y) in a.mean_rotation.iter().zip(&b.mean_rotation) {
                assert!((x - y).abs() < 1e-12, "{x} {y}");
            }
            for (x, y) in a.pose_change_head.iter().zip(&b.pose_change_head) {
                assert!((x - y).abs() < 1e-12, "{x} {y}");
            }
        }
    }

    #[test]
    fn quaternion_input_spec_errors() {
        let mut s = spec(3, vec![]);
        s.quat_input = true;
        assert!(profile_rows(&[0.0; 42], s).is_err());
        let mut s = spec(3, vec![JointSpec { axes: vec![(0, 0), (1, 1), (2, 2)] }]);
        s.quat_input = true;
        assert_eq!(s.row_width(), 7);
        // 6 frames of 3 values is not a whole number of 7-value rows
        assert!(profile_rows(&[0.0; 18], s).is_err());
    }

    #[test]
    fn head_and_tail_add_up_to_the_whole_take() {
        let n = HEAD + 40;
        let data: Vec<f64> = (0..n).map(|i| (i as f64 * 0.3).sin() * 50.0).collect();
        let r = profile_rows(&data, spec(1, vec![JointSpec { axes: vec![(2, 0)] }])).unwrap();
        let nv = (n - WINDOW) as f64;
        let head: f64 = r.head_euler.chunks_exact(1 + EXTRA).map(|row| row[0]).sum();
        assert_eq!(r.head_euler.len(), HEAD * (1 + EXTRA));
        assert!(((r.tail_euler[0] + head) / nv - r.euler[0]).abs() < 1e-12 * r.euler[0]);
        let head_q: f64 = r.head_quat.chunks_exact(1 + EXTRA).map(|row| row[0]).sum();
        assert!(((r.tail_quat[0] + head_q) / nv - r.quat[0]).abs() < 1e-12 * r.quat[0]);
        let hx: f64 = r.head_values.chunks_exact(1 + EXTRA).map(|row| row[0]).sum();
        assert!(((r.tail_mean[0] + hx) / n as f64 - r.mean[0]).abs() < 1e-12);
        // one rotation about z: the mean matrix is the mean of [[c, -s, 0], [s, c, 0], [0, 0, 1]]
        let c: f64 = data.iter().map(|a| (a * DEG).cos()).sum::<f64>() / n as f64;
        let sn: f64 = data.iter().map(|a| (a * DEG).sin()).sum::<f64>() / n as f64;
        let m = &r.mean_rotation;
        for (got, want) in m.iter().zip([c, -sn, 0.0, sn, c, 0.0, 0.0, 0.0, 1.0]) {
            assert!((got - want).abs() < 1e-12, "{m:?}");
        }
        assert_eq!(r.pose_change_head.len(), HEAD);
        assert_eq!(r.pose_change_hist.iter().sum::<u64>() + r.pose_change_zero, n as u64 - 1);
    }

    #[test]
    fn root_chain_composes_a_static_top_node_and_a_moving_child() {
        // channels: top tx ty tz rz (static, rotated 90 degrees about z), child tx ty tz
        let n = 30;
        let mut data = Vec::new();
        for i in 0..n {
            let t = i as f64;
            data.extend_from_slice(&[5.0, 0.0, 0.0, 90.0, 2.0 * t, 0.0, 1.0]);
        }
        let channels = (0..7).map(|c| ChannelSpec { rotation: c == 3, scale: 1.0 }).collect();
        let root = vec![
            ChainJoint { offset: [0.0; 3], trans: [Some(0), Some(1), Some(2)], rot: vec![(2, 3)] },
            ChainJoint { offset: [0.0, 0.0, 3.0], trans: [Some(4), Some(5), Some(6)], rot: vec![] },
        ];
        let s = ProfileSpec { channels, joints: vec![JointSpec { axes: vec![(2, 3)] }], dt: 0.5, curves: false, root, hop: 0, heading: None, quat_input: false, filter: Filter::Paper };
        let r = profile_rows(&data, s).unwrap();
        // the child moves 2 per frame along its x, which the top's 90-degree turn maps onto world y
        assert!(r.root_energy[0].abs() < 1e-12, "{:?}", r.root_energy);
        assert!((r.root_energy[1] - 16.0).abs() < 1e-9, "{:?}", r.root_energy);
        assert!(r.root_energy[2].abs() < 1e-12);
        assert!((r.root_mean[2] - 4.0).abs() < 1e-12);
    }

    #[test]
    fn window_sums_are_prefix_sums_of_the_curves() {
        let n = 300;
        let data: Vec<f64> = (0..n).map(|i| (i as f64 * 0.05).sin() * 80.0 + (i as f64 * 0.31).cos() * 5.0).collect();
        let mut sp = spec(1, vec![JointSpec { axes: vec![(0, 0)] }]);
        sp.hop = 7;
        let r = profile_rows(&data, sp).unwrap();
        let kk = 1 + EXTRA;
        let rows = r.window_euler.len() / kk;
        assert_eq!(rows, (n - WINDOW) / 7 + 1);
        for row in 0..rows {
            let upto = row * 7;
            let e: f64 = r.curves_euler.chunks_exact(kk).take(upto).map(|c| c[0]).sum();
            let q: f64 = r.curves_quat.chunks_exact(kk).take(upto).map(|c| c[0]).sum();
            assert!((r.window_euler[row * kk] - e).abs() <= 1e-9 * e.max(1.0), "{row}");
            assert!((r.window_quat[row * kk] - q).abs() <= 1e-9 * q.max(1.0), "{row}");
        }
    }

    #[test]
    fn profile_gathers_the_frame_facts() {
        let data: Vec<f64> = (0..40).map(|i| ((i / 4) * 7 % 23) as f64 * 20.0 - 200.0).collect();
        let r = profile_rows(&data, spec(1, vec![])).unwrap();
        let f = crate::frames::frame_facts(&data, &[true], &[1.0], 0).unwrap();
        assert_eq!(r.frames, f);
        assert_eq!(f.holds.counts[4], 10);
    }

    #[test]
    fn seconds_kernel_sums_to_one_and_differentiates_a_ramp() {
        for fps in [24.0, 25.0, 30.0, 60.0, 100.0, 120.0, 240.0] {
            let k = smoothing_kernel(Filter::seconds(), 1.0 / fps);
            let step = grid_step(1.0 / fps);
            assert_eq!(step, if fps < 47.0 { 1 } else if fps < 94.0 { 2 } else if fps < 188.0 { 4 } else { 8 });
            let h = (HALF_WIDTH_SECONDS * fps / step as f64 - 1e-9).ceil() as usize;
            assert_eq!(k.len(), 2 * h * step);
            assert!((k.iter().sum::<f64>() - 1.0).abs() < 1e-12, "{fps}");
            // symmetric: a smoothed frame sits at the window's centre
            for i in 0..k.len() {
                assert!((k[i] - k[k.len() - 1 - i]).abs() < 1e-12);
            }
            let mut sp = spec(1, vec![]);
            sp.dt = 1.0 / fps;
            sp.filter = Filter::seconds();
            let data: Vec<f64> = (0..(3 * fps as usize)).map(|i| 2.0 * i as f64 / fps).collect();
            let r = profile_rows(&data, sp).unwrap();
            assert!((r.euler[0] - 4.0).abs() < 1e-9, "{fps}: {}", r.euler[0]);
            assert_eq!(r.window, 2 * h * step);
        }
    }

    #[test]
    fn seconds_filter_gives_one_energy_at_any_rate() {
        // 1.5 Hz and 3 Hz sinusoids, sampled at 120 and 30 fps over the same 4 s
        let energy = |fps: f64| {
            let n = (4.0 * fps) as usize + 1;
            let data: Vec<f64> = (0..n)
                .map(|i| {
                    let t = i as f64 / fps;
                    40.0 * (2.0 * std::f64::consts::PI * 1.5 * t).sin() + 10.0 * (2.0 * std::f64::consts::PI * 3.0 * t + 1.0).sin()
                })
                .collect();
            let mut sp = spec(1, vec![JointSpec { axes: vec![(0, 0)] }]);
            sp.dt = 1.0 / fps;
            sp.filter = Filter::seconds();
            profile_rows(&data, sp).unwrap()
        };
        let (a, b) = (energy(120.0), energy(30.0));
        for (x, y) in [(a.euler[0], b.euler[0]), (a.quat[0], b.quat[0])] {
            assert!((x.ln() - y.ln()).abs() < 0.01, "{x} {y}");
        }
        // the paper's filter is defined in frames: not so
        let paper = |fps: f64| {
            let n = (4.0 * fps) as usize + 1;
            let data: Vec<f64> = (0..n).map(|i| 40.0 * (2.0 * std::f64::consts::PI * 1.5 * i as f64 / fps).sin()).collect();
            let mut sp = spec(1, vec![]);
            sp.dt = 1.0 / fps;
            profile_rows(&data, sp).unwrap().euler[0]
        };
        assert!((paper(120.0).ln() - paper(30.0).ln()).abs() > 0.1);
    }

    #[test]
    fn seconds_energy_is_the_mean_over_the_phases_of_the_grid() {
        // jitter far above the grid's Nyquist rate: at 120 fps each of the four 30 fps copies
        // (every 4th frame from frame p) aliases it; the 120 fps take's velocities are theirs
        let n = 4 * 150 + 1;
        let mut seed = 7u64;
        let data: Vec<f64> = (0..n)
            .map(|i| {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let noise = (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                20.0 * (i as f64 * 0.05).sin() + 3.0 * noise
            })
            .collect();
        let run = |x: Vec<f64>, fps: f64| {
            let mut sp = spec(1, vec![]);
            sp.dt = 1.0 / fps;
            sp.filter = Filter::seconds();
            profile_rows(&x, sp).unwrap()
        };
        let full = run(data.clone(), 120.0);
        let mut total = 0.0;
        let mut count = 0u64;
        for p in 0..4 {
            let r = run(data.iter().skip(p).step_by(4).copied().collect(), 30.0);
            total += r.euler[0] * r.n_velocities as f64;
            count += r.n_velocities;
        }
        assert_eq!(count, full.n_velocities);
        let want = total / count as f64;
        assert!((full.euler[0] - want).abs() < 1e-9 * want, "{} {want}", full.euler[0]);
    }

    #[test]
    fn spec_errors() {
        assert!(profile_rows(&[1.0; 6], spec(1, vec![JointSpec { axes: vec![(3, 0)] }])).is_err());
        assert!(profile_rows(&[1.0; 6], spec(1, vec![JointSpec { axes: vec![(0, 1)] }])).is_err());
        assert!(profile_rows(&[1.0; 7], spec(2, vec![])).is_err());
    }
}
