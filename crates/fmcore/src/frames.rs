//! Facts about the frames themselves, for the checks of keyframed files
//! (`fmdistance.checks`): the mean absolute change of each channel from one
//! frame to the next (scaled; rotation channels unwrapped with period 360, as
//! `numpy.unwrap`; not smoothed), and the runs of frames that repeat the frame
//! before exactly, in every channel. Memory is fixed: one previous row.
//!
//! The profile gathers them in its own pass ([`crate::profile::Profiler`]);
//! [`frame_facts`] gathers them alone, for frames already in memory.

/// Runs of repeated frames this long or longer share the last bucket of [`Holds::counts`].
pub const HOLD_CAP: usize = 64;

/// Runs of exactly repeated frames: a run is a frame and the frames after it
/// that equal it in every channel (frames without repeats are N runs of 1).
#[derive(Clone, Debug, PartialEq)]
pub struct Holds {
    /// `counts[r]`: runs of exactly `r` frames (`r < HOLD_CAP`); `counts[HOLD_CAP]`: longer runs.
    pub counts: Vec<u64>,
    /// Frames in the runs of `HOLD_CAP` frames or more.
    pub long_frames: u64,
    /// Frames in the longest run.
    pub longest: u64,
}

impl Default for Holds {
    fn default() -> Self {
        Holds { counts: vec![0; HOLD_CAP + 1], long_frames: 0, longest: 0 }
    }
}

impl Holds {
    fn close(&mut self, run: u64) {
        if run == 0 {
            return;
        }
        if run >= HOLD_CAP as u64 {
            self.counts[HOLD_CAP] += 1;
            self.long_frames += run;
        } else {
            self.counts[run as usize] += 1;
        }
        self.longest = self.longest.max(run);
    }
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameFacts {
    pub n_frames: u64,
    /// Mean |change| per channel from one frame to the next (NaN with fewer than two frames).
    pub mean_step: Vec<f64>,
    pub holds: Holds,
}

/// Gathers [`FrameFacts`] one (scaled) row at a time.
#[derive(Clone, Debug)]
pub struct FrameStats {
    n: u64,
    /// 1.0 for rotation channels, 0.0 otherwise.
    rot: Vec<f64>,
    prev: Vec<f64>,
    step: Vec<f64>,
    run: u64,
    holds: Holds,
}

/// numpy's float modulo: the sign follows the divisor.
#[inline]
pub(crate) fn py_mod(a: f64, b: f64) -> f64 {
    let m = a % b;
    if m != 0.0 && ((m < 0.0) != (b < 0.0)) {
        m + b
    } else {
        m
    }
}

/// A difference of angles as `numpy.unwrap(period=360)` corrects it (|d| >= 180 only).
#[inline]
pub(crate) fn wrap_difference(d: f64) -> f64 {
    let mut m = py_mod(d + 180.0, 360.0) - 180.0;
    if m == -180.0 && d > 0.0 {
        m = 180.0;
    }
    m
}

impl FrameStats {
    pub fn new(rotation: &[bool]) -> Self {
        let k = rotation.len();
        FrameStats {
            n: 0,
            rot: rotation.iter().map(|&r| if r { 1.0 } else { 0.0 }).collect(),
            prev: vec![0.0; k],
            step: vec![0.0; k],
            run: 0,
            holds: Holds::default(),
        }
    }

    /// One frame, its angles already scaled to degrees.
    #[inline(always)]
    pub fn push(&mut self, x: &[f64]) {
        let k = self.prev.len();
        let x = &x[..k];
        if self.n > 0 {
            let mut same = true;
            let mut jump = false;
            for (((st, &xc), &p), &r) in self.step.iter_mut().zip(x).zip(&self.prev).zip(&self.rot) {
                same &= xc == p;
                let a = (xc - p).abs();
                jump |= a * r >= 180.0;
                *st += a;
            }
            if jump {
                // half a turn or more between frames: rare, corrected one by one
                for c in 0..k {
                    let d = x[c] - self.prev[c];
                    if self.rot[c] != 0.0 && d.abs() >= 180.0 {
                        self.step[c] += wrap_difference(d).abs() - d.abs();
                    }
                }
            }
            if same {
                self.run += 1;
            } else {
                self.holds.close(self.run);
                self.run = 1;
            }
        } else {
            self.run = 1;
        }
        self.prev.copy_from_slice(x);
        self.n += 1;
    }

    pub fn finish(mut self) -> FrameFacts {
        self.holds.close(self.run);
        let steps = self.n.saturating_sub(1);
        let mean_step = self.step.iter().map(|s| if steps > 0 { s / steps as f64 } else { f64::NAN }).collect();
        FrameFacts { n_frames: self.n, mean_step, holds: self.holds }
    }
}

/// The facts of a row-major (frames x K) array, each value times its channel's `scale`,
/// after dropping `skip` frames.
pub fn frame_facts(data: &[f64], rotation: &[bool], scale: &[f64], skip: usize) -> Result<FrameFacts, String> {
    let k = rotation.len();
    if scale.len() != k {
        return Err("rotation and scale must have one entry per channel".into());
    }
    if k == 0 {
        return Err("no channels".into());
    }
    if data.len() % k != 0 {
        return Err(format!("array of {} values is not a whole number of {k}-channel frames", data.len()));
    }
    let mut stats = FrameStats::new(rotation);
    let mut x = vec![0.0; k];
    for row in data.chunks_exact(k).skip(skip) {
        for ((xc, &r), &s) in x.iter_mut().zip(row).zip(scale) {
            *xc = r * s;
        }
        stats.push(&x);
    }
    Ok(stats.finish())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn repeated_frames_are_counted_in_runs() {
        // values held 3, 1, 4 frames, then 70 frames of one value (a run past the cap)
        let mut data = vec![1.0, 1.0, 1.0, 2.0, 5.0, 5.0, 5.0, 5.0];
        data.extend(std::iter::repeat(7.0).take(70));
        let f = frame_facts(&data, &[true], &[1.0], 0).unwrap();
        let mut want = vec![0u64; HOLD_CAP + 1];
        want[1] = 1;
        want[3] = 1;
        want[4] = 1;
        want[HOLD_CAP] = 1;
        assert_eq!(f.holds, Holds { counts: want, long_frames: 70, longest: 70 });
        // |changes| 1 + 3 + 2 over 77 steps
        assert!((f.mean_step[0] - 6.0 / 77.0).abs() < 1e-12);
        // skipping the first 3 frames leaves runs of 1, 4 and 70
        let g = frame_facts(&data, &[true], &[1.0], 3).unwrap();
        assert_eq!((g.n_frames, g.holds.counts[3], g.holds.counts[4]), (75, 0, 1));
    }

    #[test]
    fn a_frame_repeats_only_if_every_channel_does() {
        let data = [1.0, 2.0, 1.0, 2.0, 1.0, 3.0, 1.0, 3.0];
        let f = frame_facts(&data, &[true, false], &[1.0, 1.0], 0).unwrap();
        assert_eq!((f.holds.counts[2], f.holds.longest), (2, 2));
        assert_eq!(f.mean_step, vec![0.0, 1.0 / 3.0]);
    }

    #[test]
    fn steps_of_angles_are_unwrapped_and_scaled() {
        // 170, 175, 180, -175, ...: +5 degrees a frame across the seam; in radians as well
        let deg: Vec<f64> = (0..12).map(|i| { let a = 170.0 + 5.0 * i as f64; if a > 180.0 { a - 360.0 } else { a } }).collect();
        let f = frame_facts(&deg, &[true], &[1.0], 0).unwrap();
        assert!((f.mean_step[0] - 5.0).abs() < 1e-9, "{}", f.mean_step[0]);
        let rad: Vec<f64> = deg.iter().map(|d| d.to_radians()).collect();
        let g = frame_facts(&rad, &[true], &[180.0 / std::f64::consts::PI], 0).unwrap();
        assert!((g.mean_step[0] - 5.0).abs() < 1e-9, "{}", g.mean_step[0]);
        // a translation is not unwrapped
        let t = frame_facts(&[0.0, 300.0, 0.0], &[false], &[1.0], 0).unwrap();
        assert_eq!(t.mean_step, vec![300.0]);
        let one = frame_facts(&[3.0], &[true], &[1.0], 0).unwrap();
        assert!(one.mean_step[0].is_nan());
        assert_eq!(one.holds.longest, 1);
    }

    #[test]
    fn bad_shapes_are_errors() {
        assert!(frame_facts(&[1.0; 3], &[true, true], &[1.0, 1.0], 0).is_err());
        assert!(frame_facts(&[1.0; 2], &[true], &[1.0, 1.0], 0).is_err());
        assert!(frame_facts(&[], &[], &[], 0).is_err());
    }
}
