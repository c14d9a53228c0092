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

#[inline]
pub fn conj(q: Quat) -> Quat {
    [q[0], -q[1], -q[2], -q[3]]
}

#[inline]
pub fn dot(a: Quat, b: Quat) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]
}

/// Rotation by `angle` radians about coordinate axis 0 (x), 1 (y) or 2 (z).
#[inline]
pub fn axis_angle(axis: u8, angle: f64) -> Quat {
    let (s, c) = (0.5 * angle).sin_cos();
    let mut q = [c, 0.0, 0.0, 0.0];
    q[1 + axis as usize] = s;
    q
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn product_of_axis_rotations() {
        // Rz(90) * Rx(90) rotates x to y; check via q v q*
        let q = mul(axis_angle(2, std::f64::consts::FRAC_PI_2), axis_angle(0, std::f64::consts::FRAC_PI_2));
        let v = mul(mul(q, [0.0, 1.0, 0.0, 0.0]), conj(q));
        assert!((v[2] - 1.0).abs() < 1e-12 && v[1].abs() < 1e-12 && v[3].abs() < 1e-12);
        assert!((dot(q, q) - 1.0).abs() < 1e-12);
    }
}
