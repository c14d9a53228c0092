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
use crate::quat::{self, Quat};
use crate::FrameSink;

pub const WINDOW: usize = 5;
/// Frames summed plainly before a compensated add into the mean.
const MEAN_BLOCK: usize = 64;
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
}

/// Per-joint state of the quaternion variant, kept together for locality.
struct JointState {
    len: usize,
    axes: [u8; 3],
    cols: [usize; 3],
    scale: [f64; 3],
    prev_raw: Quat,
    prev_s: Quat,
    ring: [Quat; WINDOW],
}

pub struct Profiler {
    joints: Vec<JointState>,
    /// (column, scale) of every joint axis, in joint order.
    rot_cols: Vec<(usize, f64)>,
    half: Vec<f64>,
    sins: Vec<f64>,
    coss: Vec<f64>,
    spec: ProfileSpec,
    k: usize,
    n: u64,
    prev_raw: Vec<f64>,
    unwrap: Vec<f64>,
    ring: Vec<f64>,
    prev_s: Vec<f64>,
    e_acc: Vec<Acc>,
    m_acc: Vec<Acc>,
    m_block: Vec<f64>,
    q_acc: Vec<Acc>,
    /// Channels whose quaternion energy is their Euler energy (not in any joint).
    plain: Vec<bool>,
    scratch_e: Vec<f64>,
    scratch_q: Vec<f64>,
    curves_e: Vec<f64>,
    curves_q: Vec<f64>,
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
        let rot_cols: Vec<(usize, f64)> =
            spec.joints.iter().flat_map(|j| j.axes.iter().map(|&(_, c)| (c, spec.channels[c].scale))).collect();
        let nr = rot_cols.len();
        Ok(Profiler {
            rot_cols,
            half: vec![0.0; nr],
            sins: vec![0.0; nr],
            coss: vec![0.0; nr],
            k,
            n: 0,
            prev_raw: vec![0.0; k],
            unwrap: vec![0.0; k],
            ring: vec![0.0; WINDOW * k],
            prev_s: vec![0.0; k],
            e_acc: vec![Acc::default(); k],
            m_acc: vec![Acc::default(); k],
            m_block: vec![0.0; k],
            joints: spec
                .joints
                .iter()
                .map(|j| {
                    let mut st = JointState {
                        len: j.axes.len(),
                        axes: [0; 3],
                        cols: [0; 3],
                        scale: [1.0; 3],
                        prev_raw: [1.0, 0.0, 0.0, 0.0],
                        prev_s: [1.0, 0.0, 0.0, 0.0],
                        ring: [[0.0; 4]; WINDOW],
                    };
                    for (t, &(a, c)) in j.axes.iter().enumerate() {
                        st.axes[t] = a;
                        st.cols[t] = c;
                        st.scale[t] = spec.channels[c].scale;
                    }
                    st
                })
                .collect(),
            q_acc: vec![Acc::default(); k],
            plain,
            scratch_e: vec![0.0; k],
            scratch_q: vec![0.0; k],
            curves_e: Vec::new(),
            curves_q: Vec::new(),
            spec,
        })
    }

    pub fn channels(&self) -> usize {
        self.k
    }

    fn euler_frame(&mut self, row: &[f64]) {
        let k = self.k;
        let i = self.n as usize;
        let slot = (i % WINDOW) * k;
        let inv_dt = 1.0 / self.spec.dt;
        let first = i == 0;
        for c in 0..k {
            let spec = &self.spec.channels[c];
            let raw = row[c] * spec.scale;
            let mut x = raw;
            if spec.rotation {
                if !first {
                    let dd = raw - self.prev_raw[c];
                    if dd.abs() >= 180.0 {
                        let mut ddmod = py_mod(dd + 180.0, 360.0) - 180.0;
                        if ddmod == -180.0 && dd > 0.0 {
                            ddmod = 180.0;
                        }
                        self.unwrap[c] += ddmod - dd;
                    }
                }
                self.prev_raw[c] = raw;
                x = raw + self.unwrap[c];
            }
            self.m_block[c] += x;
            self.ring[slot + c] = x;
        }
        if (i + 1) % MEAN_BLOCK == 0 {
            self.flush_mean();
        }
        if i + 1 < WINDOW {
            return;
        }
        // ring rows oldest to newest: the order the reference sums in
        let o: [usize; WINDOW] = std::array::from_fn(|d| ((i + 1 + d) % WINDOW) * k);
        let (r0, r1, r2, r3, r4) = (&self.ring[o[0]..o[0] + k], &self.ring[o[1]..o[1] + k], &self.ring[o[2]..o[2] + k], &self.ring[o[3]..o[3] + k], &self.ring[o[4]..o[4] + k]);
        let have_prev = i >= WINDOW;
        for c in 0..k {
            let s = ((((r0[c] + r1[c]) + r2[c]) + r3[c]) + r4[c]) / WINDOW as f64;
            if have_prev {
                let v = (s - self.prev_s[c]) * inv_dt;
                let e = v * v;
                self.e_acc[c].add(e);
                self.scratch_e[c] = e;
            }
            self.prev_s[c] = s;
        }
    }

    fn flush_mean(&mut self) {
        for (acc, b) in self.m_acc.iter_mut().zip(self.m_block.iter_mut()) {
            acc.add(*b);
            *b = 0.0;
        }
    }

    fn quat_frame(&mut self, row: &[f64]) {
        let i = self.n as usize;
        let slot = i % WINDOW;
        let inv_dt = 1.0 / self.spec.dt;
        let full = i + 1 >= WINDOW;
        let have_prev = i >= WINDOW;
        let o: [usize; WINDOW] = std::array::from_fn(|d| (i + 1 + d) % WINDOW);
        // all half-angles of the frame first, then their sines and cosines in one loop
        for (h, &(col, sc)) in self.half.iter_mut().zip(self.rot_cols.iter()) {
            *h = 0.5 * DEG * row[col] * sc;
        }
        quat::sin_cos_many(&self.half, &mut self.sins, &mut self.coss);
        let mut m = 0;
        for js in self.joints.iter_mut() {
            let mut q: Quat = [1.0, 0.0, 0.0, 0.0];
            for t in 0..js.len {
                q = quat::mul_axis(q, js.axes[t], self.coss[m], self.sins[m]);
                m += 1;
            }
            if i > 0 && quat::dot(q, js.prev_raw) < 0.0 {
                q = [-q[0], -q[1], -q[2], -q[3]];
            }
            js.prev_raw = q;
            js.ring[slot] = q;
            if !full {
                continue;
            }
            let r = &js.ring;
            let (a, b, c, d, e) = (r[o[0]], r[o[1]], r[o[2]], r[o[3]], r[o[4]]);
            // oldest to newest, as the reference sums
            let s: Quat = std::array::from_fn(|t| (((a[t] + b[t]) + c[t]) + d[t]) + e[t]);
            let inv = 1.0 / quat::dot(s, s).sqrt();
            let s = [s[0] * inv, s[1] * inv, s[2] * inv, s[3] * inv];
            if have_prev {
                let p = js.prev_s;
                let dq = [(s[0] - p[0]) * inv_dt, (s[1] - p[1]) * inv_dt, (s[2] - p[2]) * inv_dt, (s[3] - p[3]) * inv_dt];
                let w = quat::mul(dq, quat::conj(p));
                for t in 0..js.len {
                    let wa = 2.0 * w[1 + js.axes[t] as usize] / DEG;
                    let e = wa * wa;
                    let col = js.cols[t];
                    self.q_acc[col].add(e);
                    self.scratch_q[col] = e;
                }
            }
            js.prev_s = s;
        }
    }

    pub fn finish(mut self) -> ProfileResult {
        self.flush_mean();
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
        }
    }
}

impl FrameSink for Profiler {
    fn frame(&mut self, row: &[f64]) {
        debug_assert_eq!(row.len(), self.k);
        self.euler_frame(row);
        if !self.spec.joints.is_empty() {
            self.quat_frame(row);
        }
        if self.spec.curves && self.n >= WINDOW as u64 {
            self.curves_e.extend_from_slice(&self.scratch_e);
            for c in 0..self.k {
                let q = if self.plain[c] { self.scratch_e[c] } else { self.scratch_q[c] };
                self.curves_q.push(q);
            }
        }
        self.n += 1;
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
    fn spec_errors() {
        assert!(profile_rows(&[1.0; 6], spec(1, vec![JointSpec { axes: vec![(3, 0)] }])).is_err());
        assert!(profile_rows(&[1.0; 6], spec(1, vec![JointSpec { axes: vec![(0, 1)] }])).is_err());
        assert!(profile_rows(&[1.0; 7], spec(2, vec![])).is_err());
    }
}
