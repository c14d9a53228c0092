//! The FMDistance energy profile in one streaming pass (section 3 and appendix A
//! of the paper). Memory is fixed: a ring of the last five frames per channel.
//!
//! Per channel: rotation channels are scaled to degrees and unwrapped with
//! period 360 (as `numpy.unwrap(period=360)`); a 5-frame moving average is taken
//! over full windows only (no padding: N frames give N-4 smoothed frames and
//! N-5 velocities, so at least 6 frames are needed); velocity is the first
//! difference over the frame period; energy is the mean of its square.
//!
//! Quaternion variant, per joint: the joint's Euler angles become a unit
//! quaternion using its rotation order, signs are kept continuous, the
//! quaternions get the same 5-frame average (renormalised), and the angular
//! velocity solves dq/dt = 1/2 w (x) q at each smoothed frame. For a unit q the
//! paper's least-squares solution equals w = 2 vec(dq (x) q*), used here. Its
//! components along the joint's own DOF axes, in degrees per second, give one
//! energy per rotation channel, so both variants have the same channel count.
//!
//! The same pass gathers the [`FrameFacts`] of the frames (changes per frame,
//! runs of repeated frames) for the checks of keyframed files.
use crate::frames::{FrameFacts, FrameStats};
use crate::quat;
use crate::FrameSink;

pub const WINDOW: usize = 5;
/// Fewest frames a profile needs: one velocity from two smoothed frames.
pub const MIN_FRAMES: u64 = (WINDOW + 1) as u64;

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

#[derive(Clone, Debug)]
pub struct ProfileSpec {
    pub channels: Vec<ChannelSpec>,
    pub joints: Vec<JointSpec>,
    /// Frame period in seconds.
    pub dt: f64,
    /// Keep per-frame energy curves (memory grows with frames only then).
    pub curves: bool,
}

impl ProfileSpec {
    pub fn validate(&self) -> Result<(), String> {
        let k = self.channels.len();
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(format!("frame period must be positive and finite, got {}", self.dt));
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

#[derive(Clone, Debug, Default)]
pub struct ProfileResult {
    /// Frames seen.
    pub n_frames: u64,
    /// Velocity samples each energy averages (n_frames - 5, or 0).
    pub n_velocities: u64,
    /// Mean energy per channel, Euler variant.
    pub euler: Vec<f64>,
    /// Mean energy per channel, quaternion variant.
    pub quat: Vec<f64>,
    /// Mean (unwrapped, scaled) value per channel.
    pub mean: Vec<f64>,
    /// Row-major (n_velocities x K) per-frame energies, if requested.
    pub curves_euler: Vec<f64>,
    pub curves_quat: Vec<f64>,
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
    ring: [[V; 4]; WINDOW],
    prev_s: [V; 4],
    e_block: [V; 3],
    scratch: [V; 3],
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
    frames: FrameStats,
    #[cfg(target_arch = "x86_64")]
    avx2: bool,
}

const DEG: f64 = std::f64::consts::PI / 180.0;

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
        let k = spec.channels.len();
        let mut plain = vec![true; k];
        for j in &spec.joints {
            for &(_, c) in &j.axes {
                plain[c] = false;
            }
        }
        let frames = FrameStats::new(&spec.channels.iter().map(|c| c.rotation).collect::<Vec<_>>());
        let mut chunks = Vec::new();
        for group in spec.joints.chunks(L) {
            let mut ch = Chunk {
                col: [[k; L]; 3],
                real: [[false; L]; 3],
                ax: [[[0.0; L]; 3]; 3],
                prev_raw: [[1.0; L], [0.0; L], [0.0; L], [0.0; L]],
                ring: [[[0.0; L]; 4]; WINDOW],
                prev_s: [[1.0; L], [0.0; L], [0.0; L], [0.0; L]],
                e_block: [[0.0; L]; 3],
                scratch: [[0.0; L]; 3],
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
        Ok(Profiler {
            k,
            n: 0,
            inv_dt: 1.0 / spec.dt,
            scale: spec.channels.iter().map(|c| c.scale).collect(),
            rot: spec.channels.iter().map(|c| if c.rotation { 1.0 } else { 0.0 }).collect(),
            x: vec![0.0; k + 1],
            prev_raw: vec![0.0; k],
            unwrap: vec![0.0; k],
            ring: vec![0.0; WINDOW * k],
            prev_s: vec![0.0; k],
            e_block: vec![0.0; k],
            e_acc: vec![Acc::default(); k],
            m_block: vec![0.0; k],
            m_acc: vec![Acc::default(); k],
            scratch_e: vec![0.0; k],
            chunks,
            q_acc: vec![Acc::default(); k],
            plain,
            curves_e: Vec::new(),
            curves_q: Vec::new(),
            frames,
            #[cfg(target_arch = "x86_64")]
            avx2: std::is_x86_feature_detected!("avx2"),
            spec,
        })
    }

    pub fn channels(&self) -> usize {
        self.k
    }

    #[inline(always)]
    fn euler_frame(&mut self, row: &[f64]) {
        let k = self.k;
        let i = self.n as usize;
        let row = &row[..k];
        let x = &mut self.x[..k];
        for ((xc, &r), &sc) in x.iter_mut().zip(row).zip(&self.scale[..k]) {
            *xc = r * sc;
        }
        self.frames.push(x);
        if i > 0 {
            // jumps of half a turn or more are rare: find them first, fix them one by one
            let mut jump = false;
            for ((&xc, &p), &r) in x.iter().zip(&self.prev_raw[..k]).zip(&self.rot[..k]) {
                jump |= (xc - p).abs() * r >= 180.0;
            }
            if jump {
                for c in 0..k {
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
        let slot = (i % WINDOW) * k;
        let ring_row = &mut self.ring[slot..slot + k];
        for (((rr, mb), &xc), &u) in ring_row.iter_mut().zip(&mut self.m_block[..k]).zip(x.iter()).zip(&self.unwrap[..k]) {
            let xu = xc + u;
            *rr = xu;
            *mb += xu;
        }
        if i + 1 < WINDOW {
            return;
        }
        // ring rows oldest to newest: the order the reference sums in
        let o: [usize; WINDOW] = std::array::from_fn(|d| ((i + 1 + d) % WINDOW) * k);
        let ring = &self.ring;
        let (r0, r1, r2, r3, r4) =
            (&ring[o[0]..o[0] + k], &ring[o[1]..o[1] + k], &ring[o[2]..o[2] + k], &ring[o[3]..o[3] + k], &ring[o[4]..o[4] + k]);
        let inv_dt = self.inv_dt;
        let prev_s = &mut self.prev_s[..k];
        if i >= WINDOW {
            let eb = &mut self.e_block[..k];
            let se = &mut self.scratch_e[..k];
            for c in 0..k {
                let s = ((((r0[c] + r1[c]) + r2[c]) + r3[c]) + r4[c]) / WINDOW as f64;
                let v = (s - prev_s[c]) * inv_dt;
                let e = v * v;
                eb[c] += e;
                se[c] = e;
                prev_s[c] = s;
            }
        } else {
            for c in 0..k {
                prev_s[c] = ((((r0[c] + r1[c]) + r2[c]) + r3[c]) + r4[c]) / WINDOW as f64;
            }
        }
    }

    #[inline(always)]
    fn quat_frame(&mut self) {
        let i = self.n as usize;
        let slot = i % WINDOW;
        let full = i + 1 >= WINDOW;
        let have_prev = i >= WINDOW;
        let inv_dt = self.inv_dt;
        let o: [usize; WINDOW] = std::array::from_fn(|d| (i + 1 + d) % WINDOW);
        let x = &self.x;
        for ch in self.chunks.iter_mut() {
            let axis_quat = |t: usize| -> [V; 4] {
                let ang = vmap(|l| HALF_DEG * x[ch.col[t][l]]);
                let (sn, cs) = quat::sin_cos_v(ang);
                [cs, vmap(|l| sn[l] * ch.ax[t][0][l]), vmap(|l| sn[l] * ch.ax[t][1][l]), vmap(|l| sn[l] * ch.ax[t][2][l])]
            };
            // R = R(axis 0) R(axis 1) R(axis 2); the first factor needs no product
            let mut q = axis_quat(0);
            q = qmul_v(&q, &axis_quat(1));
            q = qmul_v(&q, &axis_quat(2));
            if i > 0 {
                let p = &ch.prev_raw;
                let dot = vmap(|l| q[0][l] * p[0][l] + q[1][l] * p[1][l] + q[2][l] * p[2][l] + q[3][l] * p[3][l]);
                for comp in q.iter_mut() {
                    *comp = vmap(|l| if dot[l] < 0.0 { -comp[l] } else { comp[l] });
                }
            }
            ch.prev_raw = q;
            ch.ring[slot] = q;
            if !full {
                continue;
            }
            let r = &ch.ring;
            let (a, b, c, d, e) = (&r[o[0]], &r[o[1]], &r[o[2]], &r[o[3]], &r[o[4]]);
            // oldest to newest, as the reference sums
            let s: [V; 4] = std::array::from_fn(|t| vmap(|l| (((a[t][l] + b[t][l]) + c[t][l]) + d[t][l]) + e[t][l]));
            let norm = vmap(|l| (s[0][l] * s[0][l] + s[1][l] * s[1][l] + s[2][l] * s[2][l] + s[3][l] * s[3][l]).sqrt());
            let inv = vmap(|l| 1.0 / norm[l]);
            let s: [V; 4] = std::array::from_fn(|t| vmap(|l| s[t][l] * inv[l]));
            if have_prev {
                let p = ch.prev_s;
                let dq: [V; 4] = std::array::from_fn(|t| vmap(|l| (s[t][l] - p[t][l]) * inv_dt));
                let pc = [p[0], vmap(|l| -p[1][l]), vmap(|l| -p[2][l]), vmap(|l| -p[3][l])];
                let w = qmul_v(&dq, &pc);
                for t in 0..3 {
                    let ax = &ch.ax[t];
                    let e = vmap(|l| {
                        let wa = (w[1][l] * ax[0][l] + w[2][l] * ax[1][l] + w[3][l] * ax[2][l]) * TWO_OVER_DEG;
                        wa * wa
                    });
                    ch.e_block[t] = vmap(|l| ch.e_block[t][l] + e[l]);
                    ch.scratch[t] = e;
                }
            }
            ch.prev_s = s;
        }
    }

    #[inline(always)]
    fn frame_impl(&mut self, row: &[f64]) {
        debug_assert_eq!(row.len(), self.k);
        self.euler_frame(row);
        if !self.chunks.is_empty() {
            self.quat_frame();
        }
        if self.spec.curves && self.n >= WINDOW as u64 {
            self.push_curves();
        }
        self.n += 1;
        if self.n % BLOCK == 0 {
            self.flush();
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn frame_avx2(&mut self, row: &[f64]) {
        self.frame_impl(row)
    }

    fn push_curves(&mut self) {
        self.curves_e.extend_from_slice(&self.scratch_e);
        let start = self.curves_q.len();
        self.curves_q.extend_from_slice(&self.scratch_e);
        for ch in &self.chunks {
            for t in 0..3 {
                for l in 0..L {
                    if ch.real[t][l] {
                        self.curves_q[start + ch.col[t][l]] = ch.scratch[t][l];
                    }
                }
            }
        }
    }

    fn flush(&mut self) {
        for (acc, b) in self.m_acc.iter_mut().zip(self.m_block.iter_mut()) {
            acc.add(*b);
            *b = 0.0;
        }
        for (acc, b) in self.e_acc.iter_mut().zip(self.e_block.iter_mut()) {
            acc.add(*b);
            *b = 0.0;
        }
        for ch in self.chunks.iter_mut() {
            for t in 0..3 {
                for l in 0..L {
                    if ch.real[t][l] {
                        self.q_acc[ch.col[t][l]].add(ch.e_block[t][l]);
                    }
                    ch.e_block[t][l] = 0.0;
                }
            }
        }
    }

    pub fn finish(mut self) -> ProfileResult {
        self.flush();
        let k = self.k;
        let nv = self.n.saturating_sub(WINDOW as u64);
        let div = |a: &Acc| if nv > 0 { a.total() / nv as f64 } else { f64::NAN };
        let euler: Vec<f64> = self.e_acc.iter().map(div).collect();
        let quat: Vec<f64> = (0..k).map(|c| if self.plain[c] { euler[c] } else { div(&self.q_acc[c]) }).collect();
        let mean = self
            .m_acc
            .iter()
            .map(|a| if self.n > 0 { a.total() / self.n as f64 } else { f64::NAN })
            .collect();
        ProfileResult {
            n_frames: self.n,
            n_velocities: nv,
            euler,
            quat,
            mean,
            curves_euler: self.curves_e,
            curves_quat: self.curves_q,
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

/// Profiles a row-major (frames x K) array.
pub fn profile_rows(data: &[f64], spec: ProfileSpec) -> Result<ProfileResult, String> {
    let k = spec.channels.len();
    if k == 0 {
        return Err("no channels".into());
    }
    if data.len() % k != 0 {
        return Err(format!("array of {} values is not a whole number of {k}-channel frames", data.len()));
    }
    let mut p = Profiler::new(spec)?;
    for row in data.chunks_exact(k) {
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
        assert_eq!(r.curves_euler.len(), 15);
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

    #[test]
    fn profile_gathers_the_frame_facts() {
        let data: Vec<f64> = (0..40).map(|i| ((i / 4) * 7 % 23) as f64 * 20.0 - 200.0).collect();
        let r = profile_rows(&data, spec(1, vec![])).unwrap();
        let f = crate::frames::frame_facts(&data, &[true], &[1.0], 0).unwrap();
        assert_eq!(r.frames, f);
        assert_eq!(f.holds.counts[4], 10);
    }

    #[test]
    fn spec_errors() {
        assert!(profile_rows(&[1.0; 6], spec(1, vec![JointSpec { axes: vec![(3, 0)] }])).is_err());
        assert!(profile_rows(&[1.0; 6], spec(1, vec![JointSpec { axes: vec![(0, 1)] }])).is_err());
        assert!(profile_rows(&[1.0; 7], spec(2, vec![])).is_err());
    }
}
