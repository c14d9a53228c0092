//! Leading bind-pose frames, by the rule of `fmdistance.bindpose` (its module documentation): a
//! pose the take leaves by one discontinuous step, far larger than every step near it, and never
//! comes back to. Works on what the profiler keeps of a take's head (rotation matrices and pose
//! changes of its first [`HEAD`](crate::profile::HEAD) frames, the histogram of every step).
use crate::profile::{POSE_BINS_PER_OCTAVE, POSE_MIN_OCTAVE};

/// The rule's constants (`fmdistance.bindpose`'s names).
#[derive(Clone, Copy, Debug)]
pub struct Rule {
    pub jump_ratio: f64,
    pub min_typical_steps: f64,
    pub glaring_typical_steps: f64,
    pub near_seconds: f64,
    pub near_min_steps: usize,
    pub come_back_share: f64,
    pub min_fps: f64,
}

/// What was found: frames to drop (0: none), the jump in typical steps, the jump over the largest
/// step near it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Found {
    pub frames: usize,
    pub gap: f64,
    pub threshold: f64,
}

const NONE: Found = Found { frames: 0, gap: 0.0, threshold: 0.0 };

/// A quantile of the pose change from the histogram (bin centres), as `pose_change_quantile`.
pub fn pose_change_quantile(hist: &[u64], zero: u64, q: f64) -> f64 {
    let total: u64 = zero + hist.iter().sum::<u64>();
    if total == 0 {
        return 0.0;
    }
    let want = q * total as f64;
    // numpy's searchsorted (left) of want in the running counts [zero, zero + hist[0], ...]
    let mut acc = zero;
    let mut i = 0usize;
    if (acc as f64) < want {
        i = 1;
        for &h in hist {
            acc += h;
            if (acc as f64) >= want {
                break;
            }
            i += 1;
        }
    }
    if i == 0 {
        0.0
    } else {
        2f64.powf(((i - 1) as f64 + 0.5) / POSE_BINS_PER_OCTAVE as f64 - POSE_MIN_OCTAVE as f64)
    }
}

/// The chord distance of two poses (joints x 9 rotation matrices): the sum over joints of
/// 2 sin(angle / 4) of R_a^T R_b.
fn chord(a: &[f64], b: &[f64]) -> f64 {
    let mut sum = 0.0;
    for (ra, rb) in a.chunks_exact(9).zip(b.chunks_exact(9)) {
        let tr: f64 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
        let cos = ((tr - 1.0) / 2.0).clamp(-1.0, 1.0);
        let half = ((1.0 + cos) / 2.0).sqrt();
        sum += 2.0 * (0.0f64).max((1.0 - half) / 2.0).sqrt();
    }
    sum
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        (s[n / 2 - 1] + s[n / 2]) / 2.0
    }
}

/// The bind pose of a take of `n` frames at `fps` (`fmdistance.bindpose.detect_bind_pose`):
/// `rotation` holds the first `head` frames' matrices (head x joints x 9), `steps` the pose change
/// of their steps, `hist` and `zero` the histogram of every step. At most half the take, and
/// never so much that fewer than `min_frames` remain, is dropped.
#[allow(clippy::too_many_arguments)]
pub fn detect(
    n: usize,
    rotation: &[f64],
    head: usize,
    joints: usize,
    steps: &[f64],
    hist: &[u64],
    zero: u64,
    fps: f64,
    min_frames: usize,
    rule: &Rule,
) -> Found {
    let typical = pose_change_quantile(hist, zero, 0.5);
    if fps < rule.min_fps || joints == 0 || head < 2 || !typical.is_finite() || rotation.len() < head * joints * 9 {
        return NONE;
    }
    let limit = (head as i64 - 1).min(n as i64 / 2).min(n as i64 - min_frames as i64).min(steps.len() as i64);
    let near = rule.near_min_steps.max((rule.near_seconds * fps - 1e-9).ceil().max(0.0) as usize);
    let floor = rule.min_typical_steps * typical;
    let pose = |i: usize| &rotation[i * joints * 9..(i + 1) * joints * 9];
    for t in (0..limit.max(0) as usize).rev() {
        let jump = steps[t];
        let after = &steps[(t + 1).min(steps.len())..(t + 1 + near).min(steps.len())];
        if jump <= 0.0 || jump < floor || after.is_empty() {
            continue;
        }
        let before = if t > 0 { steps[..t].iter().copied().fold(steps[0], f64::max) } else { 0.0 };
        let glaring = typical > 0.0 && jump >= rule.glaring_typical_steps * typical;
        let after_level = if glaring { median(after) } else { after.iter().copied().fold(after[0], f64::max) };
        let around = if after_level > before { after_level } else { before };
        if jump < rule.jump_ratio * around {
            continue;
        }
        let mut gap = f64::INFINITY;
        for a in 0..=t {
            for b in t + 1..head {
                gap = gap.min(chord(pose(a), pose(b)));
            }
        }
        if gap >= rule.come_back_share * jump {
            let ratio = if around > 0.0 { jump / around } else { f64::INFINITY };
            let g = if typical > 0.0 { jump / typical } else { f64::INFINITY };
            return Found { frames: t + 1, gap: g, threshold: ratio };
        }
    }
    NONE
}

#[cfg(test)]
mod tests {
    use super::*;

    const RULE: Rule = Rule {
        jump_ratio: 4.0,
        min_typical_steps: 4.0,
        glaring_typical_steps: 15.0,
        near_seconds: 0.1,
        near_min_steps: 3,
        come_back_share: 0.5,
        min_fps: 10.0,
    };

    fn rot_x(a: f64) -> [f64; 9] {
        let (s, c) = a.sin_cos();
        [1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c]
    }

    /// One joint turning slowly about x, `bind` leading frames held at a far angle.
    fn take(bind: usize, head: usize) -> (Vec<f64>, Vec<f64>) {
        let angle = |i: usize| if i < bind { 2.0 } else { 0.01 * i as f64 };
        let rotation: Vec<f64> = (0..head).flat_map(|i| rot_x(angle(i))).collect();
        let steps = (0..head - 1).map(|i| chord(&rot_x(angle(i)), &rot_x(angle(i + 1)))).collect();
        (rotation, steps)
    }

    #[test]
    fn a_far_leading_pose_is_dropped_and_a_slow_start_kept() {
        let mut hist = vec![0u64; crate::profile::POSE_BINS];
        // typical step 0.005 (chord of 0.01 rad): its bin
        let bin = ((0.005f64.log2() + POSE_MIN_OCTAVE as f64) * POSE_BINS_PER_OCTAVE as f64) as usize;
        hist[bin] = 500;
        for bind in [1, 2, 3] {
            let (rot, steps) = take(bind, 32);
            let f = detect(500, &rot, 32, 1, &steps, &hist, 0, 120.0, 30, &RULE);
            assert_eq!(f.frames, bind);
            assert!(f.gap > 15.0 && f.threshold > 4.0);
        }
        let (rot, steps) = take(0, 32);
        assert_eq!(detect(500, &rot, 32, 1, &steps, &hist, 0, 120.0, 30, &RULE), NONE);
        let (rot, steps) = take(2, 32);
        assert_eq!(detect(500, &rot, 32, 1, &steps, &hist, 0, 5.0, 30, &RULE), NONE); // keyframes: no detection
    }

    #[test]
    fn quantile_of_an_empty_histogram_is_zero() {
        assert_eq!(pose_change_quantile(&[0, 0], 0, 0.5), 0.0);
        assert_eq!(pose_change_quantile(&[0, 0], 3, 0.5), 0.0);
        assert!(pose_change_quantile(&[0, 4], 1, 0.5) > 0.0);
    }
}
