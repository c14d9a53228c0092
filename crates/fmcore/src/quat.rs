//! Quaternions as [w, x, y, z] (Hamilton product).

pub type Quat = [f64; 4];

#[inline]
pub fn mul(a: Quat, b: Quat) -> Quat {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// q (x) (c + s e_axis): the product with a rotation about one coordinate axis.
#[inline(always)]
pub fn mul_axis(q: Quat, axis: u8, c: f64, s: f64) -> Quat {
    let [w, x, y, z] = q;
    match axis {
        0 => [w * c - x * s, x * c + w * s, y * c + z * s, z * c - y * s],
        1 => [w * c - y * s, x * c - z * s, y * c + w * s, z * c + x * s],
        _ => [w * c - z * s, x * c + y * s, y * c - x * s, z * c + w * s],
    }
}

#[inline]
pub fn conj(q: Quat) -> Quat {
    [q[0], -q[1], -q[2], -q[3]]
}

#[inline]
pub fn dot(a: Quat, b: Quat) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]
}

// Cephes sin/cos polynomials on [-pi/4, pi/4] (relative error below 2e-16)
const SINCOF: [f64; 6] = [
    1.589_623_015_765_465_7e-10,
    -2.505_074_776_285_780_7e-8,
    2.755_731_362_138_572_5e-6,
    -1.984_126_982_958_953_9e-4,
    8.333_333_333_322_118e-3,
    -1.666_666_666_666_663_1e-1,
];
const COSCOF: [f64; 6] = [
    -1.135_853_652_138_768_2e-11,
    2.087_570_084_197_473e-9,
    -2.755_731_417_929_673_9e-7,
    2.480_158_728_885_170_5e-5,
    -1.388_888_888_887_305_6e-3,
    4.166_666_666_666_659_3e-2,
];
// pi/2 split in two (fdlibm) for an accurate reduction of moderate arguments
const PIO2_HI: f64 = 1.570_796_326_734_125_6;
const PIO2_LO: f64 = 6.077_100_506_506_192e-11;

/// sin and cos together, faster than `f64::sin_cos`, within a few ulp for
/// |x| up to about 1e5 (angles here are at most a few turns); falls back to
/// the standard library beyond that.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if !(x.abs() < 1e5) {
        return x.sin_cos();
    }
    sin_cos_branchless(x)
}

/// `sin_cos` of four values without branches, so the compiler can vectorise it.
#[inline(always)]
pub fn sin_cos_v(x: [f64; 4]) -> ([f64; 4], [f64; 4]) {
    let mut so = [0.0; 4];
    let mut co = [0.0; 4];
    for l in 0..4 {
        let (s, c) = sin_cos_branchless(x[l]);
        so[l] = s;
        co[l] = c;
    }
    (so, co)
}

/// The body of [`sin_cos`] for |x| < 1e5, with the quadrant chosen by selects.
#[inline(always)]
fn sin_cos_branchless(x: f64) -> (f64, f64) {
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let k = (x * std::f64::consts::FRAC_2_PI + MAGIC) - MAGIC;
    let r = (x - k * PIO2_HI) - k * PIO2_LO;
    let z = r * r;
    let mut ps = SINCOF[0];
    let mut pc = COSCOF[0];
    for i in 1..6 {
        ps = ps * z + SINCOF[i];
        pc = pc * z + COSCOF[i];
    }
    let s = r + r * z * ps;
    let c = 1.0 - 0.5 * z + z * z * pc;
    // quadrant k mod 4 without floor (a libm call on baseline x86-64): q in -2..=2, then 0..=3
    let q = k - 4.0 * ((k * 0.25 + MAGIC) - MAGIC);
    let q = if q < 0.0 { q + 4.0 } else { q };
    let odd = q == 1.0 || q == 3.0;
    let (a, b) = if odd { (c, s) } else { (s, c) };
    let sa = if q >= 2.0 { -a } else { a };
    let cb = if q == 1.0 || q == 2.0 { -b } else { b };
    (sa, cb)
}

/// Rotation by `angle` radians about coordinate axis 0 (x), 1 (y) or 2 (z).
#[inline]
pub fn axis_angle(axis: u8, angle: f64) -> Quat {
    let (s, c) = sin_cos(0.5 * angle);
    let mut q = [c, 0.0, 0.0, 0.0];
    q[1 + axis as usize] = s;
    q
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_sin_cos_matches_std() {
        let mut worst: f64 = 0.0;
        for i in -200_000..=200_000 {
            let x = i as f64 * 1e-4 * 3.3;
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
        }
        assert!(worst < 1e-15, "{worst}");
    }

    #[test]
    fn sin_cos_v_matches_std() {
        for i in -50_000..=50_000 {
            let x0 = i as f64 * 1.7e-4 * 7.0;
            let x = [x0, -x0, x0 * 0.5, x0 + 1.0];
            let (s, c) = sin_cos_v(x);
            for l in 0..4 {
                let (s0, c0) = x[l].sin_cos();
                assert!((s[l] - s0).abs() < 1e-15 && (c[l] - c0).abs() < 1e-15, "{}", x[l]);
            }
        }
    }

    #[test]
    fn mul_axis_is_mul() {
        let q = [0.3, -0.5, 0.7, 0.1];
        for axis in 0..3u8 {
            let (s, c) = (0.4f64).sin_cos();
            let mut r = [c, 0.0, 0.0, 0.0];
            r[1 + axis as usize] = s;
            let a = mul(q, r);
            let b = mul_axis(q, axis, c, s);
            for t in 0..4 {
                assert!((a[t] - b[t]).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn product_of_axis_rotations() {
        // Rz(90) * Rx(90) rotates x to y; check via q v q*
        let q = mul(axis_angle(2, std::f64::consts::FRAC_PI_2), axis_angle(0, std::f64::consts::FRAC_PI_2));
        let v = mul(mul(q, [0.0, 1.0, 0.0, 0.0]), conj(q));
        assert!((v[2] - 1.0).abs() < 1e-12 && v[1].abs() < 1e-12 && v[3].abs() < 1e-12);
        assert!((dot(q, q) - 1.0).abs() < 1e-12);
    }
}
