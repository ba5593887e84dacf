//! Plain `[f64; 3]` vector and row-major 3×3 matrix arithmetic: the little that kinematics,
//! ray casting and projection need, without a linear-algebra dependency. Every function is
//! `#[inline]`: they are a few flops each, called per point and per triangle from other
//! crates, where a call costs more than the arithmetic.

/// A point or direction, metres where it is a point.
pub type Vec3 = [f64; 3];

/// A row-major 3×3 matrix; `m[r][c]`.
pub type Mat3 = [[f64; 3]; 3];

#[inline]
pub fn add(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[inline]
pub fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
pub fn scale(a: Vec3, s: f64) -> Vec3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// `origin + t·direction`: the point at parameter `t` along a ray.
#[inline]
pub fn along(origin: Vec3, direction: Vec3, t: f64) -> Vec3 {
    add(origin, scale(direction, t))
}

#[inline]
pub fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
pub fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
pub fn norm(a: Vec3) -> f64 {
    dot(a, a).sqrt()
}

#[inline]
pub fn distance(a: Vec3, b: Vec3) -> f64 {
    norm(sub(a, b))
}

/// `a / |a|`; `None` for a zero or non-finite vector, which has no direction.
#[inline]
pub fn normalize(a: Vec3) -> Option<Vec3> {
    let n = norm(a);
    (n.is_finite() && n > 0.0).then(|| scale(a, 1.0 / n))
}

/// M·v.
#[inline]
pub fn mat_vec(m: &Mat3, v: Vec3) -> Vec3 {
    m.map(|row| dot(row, v))
}

/// Mᵀ·v (the inverse for a rotation matrix).
#[inline]
pub fn mat_t_vec(m: &Mat3, v: Vec3) -> Vec3 {
    [
        m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
        m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
        m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2],
    ]
}

/// A·B.
#[inline]
pub fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let column = |c: usize| [b[0][c], b[1][c], b[2][c]];
    a.map(|row| {
        [
            dot(row, column(0)),
            dot(row, column(1)),
            dot(row, column(2)),
        ]
    })
}

/// Column `c` of M (for a rotation rig←local: where local axis `c` points in the rig).
#[inline]
pub fn column(m: &Mat3, c: usize) -> Vec3 {
    [m[0][c], m[1][c], m[2][c]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cross_follows_the_right_hand_rule() {
        assert_eq!(cross([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]), [0.0, 0.0, 1.0]);
        assert_eq!(
            dot(cross([1.0, 2.0, 3.0], [-2.0, 0.5, 4.0]), [1.0, 2.0, 3.0]),
            0.0
        );
    }

    #[test]
    fn transpose_product_inverts_a_rotation() {
        let (s, c) = 0.3f64.sin_cos();
        let r = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
        let v = [0.4, -1.2, 2.0];
        let back = mat_t_vec(&r, mat_vec(&r, v));
        assert!(distance(back, v) < 1e-15);
        let rr = mat_mul(&r, &r);
        let (s2, c2) = 0.6f64.sin_cos();
        assert!((rr[0][0] - c2).abs() < 1e-15 && (rr[1][0] - s2).abs() < 1e-15);
        assert_eq!(column(&r, 1), [-s, c, 0.0]);
    }

    #[test]
    fn zero_vector_has_no_direction() {
        assert_eq!(normalize([0.0; 3]), None);
        assert_eq!(normalize([f64::NAN, 0.0, 1.0]), None);
        assert_eq!(normalize([0.0, 0.0, -2.0]), Some([0.0, 0.0, -1.0]));
    }
}
