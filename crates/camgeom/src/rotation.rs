//! Rotations: matrices (orthonormal, det +1), the chapter's three angles (Eq. 16), the 12 Euler /
//! Tait-Bryan orders, rotation vectors (axis * angle, OpenCV's rvec) and unit quaternions in
//! (x, y, z, w) order (scipy, pycolmap). Angles are in radians. A matrix R acts on column vectors:
//! p' = R p.

use crate::error::{check_finite, Error, Result};
use nalgebra::Matrix3;

/// Tolerance of [`check_rotation`]: max |(R^T R - I)_ij| and |det R - 1| must not exceed it.
/// 1e-6 accepts matrices written with 7 significant digits (YAML/JSON files, printed output) and
/// refuses anything visibly non-rigid; use [`nearest_rotation`] to repair a noisier estimate.
pub const ROTATION_TOLERANCE: f64 = 1e-6;

/// Below this value of cos(middle angle) (Tait-Bryan) or sin(middle angle) (proper Euler) the
/// first and third axes are taken to coincide (gimbal lock) and one outer angle is set to 0. It
/// is ~100 eps: above the rounding noise of a matrix built at exact lock, and small enough that
/// forcing the angle to 0 changes the reproduced matrix by at most ~4e-14.
const GIMBAL_LOCK: f64 = 1e-14;

/// Refuse a matrix that is not a rotation: non-finite entries, R^T R != I or det R != +1 beyond
/// [`ROTATION_TOLERANCE`]. The error names `arg` and says how far off the matrix is.
pub fn check_rotation(arg: &str, r: &Matrix3<f64>) -> Result<()> {
    if let Some(v) = r.iter().find(|v| !v.is_finite()) {
        return Err(Error::invalid(arg, format!("expected a finite rotation matrix, found {v}")));
    }
    let off = (r.transpose() * r - Matrix3::identity()).amax();
    let det = r.determinant();
    if off > ROTATION_TOLERANCE || (det - 1.0).abs() > ROTATION_TOLERANCE {
        return Err(Error::invalid(
            arg,
            format!(
                "expected a rotation matrix (R^T R = I and det R = +1 within {ROTATION_TOLERANCE:e}), \
                 got max |R^T R - I| = {off:.3e} and det R = {det:.9}"
            ),
        ));
    }
    Ok(())
}

/// Standard right-handed rotation by `angle` about coordinate axis `axis` (0 = x, 1 = y, 2 = z).
fn axis_rotation(axis: usize, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    let (i, j) = ((axis + 1) % 3, (axis + 2) % 3);
    let mut m = Matrix3::identity();
    m[(i, i)] = c;
    m[(i, j)] = -s;
    m[(j, i)] = s;
    m[(j, j)] = c;
    m
}

/// The angle of a matrix that is (numerically) a rotation about `axis`.
fn axis_angle_of(axis: usize, m: &Matrix3<f64>) -> f64 {
    let (i, j) = ((axis + 1) % 3, (axis + 2) % 3);
    // Averaging the two copies of sin and cos in the matrix halves the rounding error.
    (m[(j, i)] - m[(i, j)]).atan2(m[(i, i)] + m[(j, j)])
}

// ---------------------------------------------------------------------------------------------
// The chapter's angles (section 3.2.3)
// ---------------------------------------------------------------------------------------------

/// The chapter's R = R_alpha R_beta R_gamma (Eq. 16): first gamma about Z_w, then beta about Y_w,
/// then alpha about X_w, with the chapter's exact matrices
/// R_gamma = [[c, -s, 0], [s, c, 0], [0, 0, 1]], R_beta = [[c, 0, -s], [0, 1, 0], [s, 0, c]],
/// R_alpha = [[1, 0, 0], [0, c, -s], [0, s, c]].
/// R_beta is the standard rotation about Y by -beta (the chapter's sign is kept). The matrix is
/// the product; the chapter's printed Eq. 17 has a misprint in r33 (cos(alpha) cos(gamma)): the
/// product gives r33 = cos(alpha) cos(beta), which is what is returned.
pub fn matrix_from_chapter_angles(alpha: f64, beta: f64, gamma: f64) -> Matrix3<f64> {
    let (sa, ca) = alpha.sin_cos();
    let (sb, cb) = beta.sin_cos();
    let (sg, cg) = gamma.sin_cos();
    // The product R_alpha R_beta R_gamma written out (the test checks it against the product).
    Matrix3::new(
        cb * cg,
        -cb * sg,
        -sb,
        ca * sg - sa * sb * cg,
        ca * cg + sa * sb * sg,
        -sa * cb,
        sa * sg + ca * sb * cg,
        sa * cg - ca * sb * sg,
        ca * cb,
    )
}

/// The chapter's angles (alpha, beta, gamma) of a rotation matrix (chapter Question 1), the
/// inverse of [`matrix_from_chapter_angles`]: beta = atan2(-r13, hypot(r11, r12)) in
/// [-pi/2, pi/2] (the chapter's asin(-r13), better conditioned near +-pi/2),
/// gamma = atan2(-r12, r11) in [-pi, pi], alpha in [-pi, pi] from R (R_beta R_gamma)^T, which equals
/// the chapter's atan2(-r23, r33) and keeps R exactly reproduced near gimbal lock.
///
/// Gimbal lock (cos beta = 0, below 1e-14): only alpha - gamma (beta = pi/2) or alpha + gamma
/// (beta = -pi/2) is determined; the answer returned has alpha = 0, gamma = atan2(r21, r22).
///
/// Angles round-trip to ~1e-16 / |cos beta|; the matrix always round-trips to ~1e-15 (to ~4e-14
/// within 1e-14 of gimbal lock, where alpha is forced to 0). `r` is not
/// checked: call [`check_rotation`] first for untrusted input.
pub fn chapter_angles_from_matrix(r: &Matrix3<f64>) -> [f64; 3] {
    let cos_beta = r[(0, 0)].hypot(r[(0, 1)]);
    let beta = (-r[(0, 2)]).atan2(cos_beta);
    if cos_beta <= GIMBAL_LOCK {
        // R = R_beta(+-pi/2) R_gamma exactly when alpha = 0: solve for gamma instead.
        let gamma = axis_angle_of(2, &(axis_rotation(1, -beta).transpose() * r));
        return [0.0, beta, gamma];
    }
    let gamma = (-r[(0, 1)]).atan2(r[(0, 0)]);
    let r_alpha = r * (axis_rotation(1, -beta) * axis_rotation(2, gamma)).transpose();
    [axis_angle_of(0, &r_alpha), beta, gamma]
}

// ---------------------------------------------------------------------------------------------
// The 12 Euler / Tait-Bryan orders
// ---------------------------------------------------------------------------------------------

/// An order of three elementary rotations, named as scipy names them: three letters from
/// "xyz" (lowercase: extrinsic, about the fixed axes) or "XYZ" (uppercase: intrinsic, about the
/// moving axes), no two consecutive axes equal. Angles (a, b, c) are given in the order of the
/// letters: extrinsic "xyz" is R = R_z(c) R_y(b) R_x(a); intrinsic "XYZ" is R = R_x(a) R_y(b) R_z(c),
/// with R_x, R_y, R_z the standard right-handed rotations. Six Tait-Bryan orders (three distinct
/// axes, e.g. "zyx") and six proper Euler orders (first = last, e.g. "ZXZ"), each in both forms.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EulerSequence {
    axes: [usize; 3],
    intrinsic: bool,
}

impl EulerSequence {
    /// Parse "xyz", "ZYX", "zxz"...; the error names `arg` and lists what is accepted.
    pub fn parse(arg: &str, seq: &str) -> Result<Self> {
        let bad = || {
            Error::invalid(
                arg,
                format!(
                    "expected three axis letters, all lowercase (extrinsic) or all uppercase \
                     (intrinsic), no two consecutive equal, e.g. \"xyz\", \"ZYX\", \"zxz\"; got {seq:?}"
                ),
            )
        };
        let chars: Vec<char> = seq.chars().collect();
        if chars.len() != 3 {
            return Err(bad());
        }
        let lower = chars.iter().all(|c| matches!(c, 'x' | 'y' | 'z'));
        let upper = chars.iter().all(|c| matches!(c, 'X' | 'Y' | 'Z'));
        if !lower && !upper {
            return Err(bad());
        }
        let axis = |c: char| match c.to_ascii_lowercase() {
            'x' => 0,
            'y' => 1,
            _ => 2,
        };
        let axes = [axis(chars[0]), axis(chars[1]), axis(chars[2])];
        if axes[0] == axes[1] || axes[1] == axes[2] {
            return Err(bad());
        }
        Ok(EulerSequence { axes, intrinsic: upper })
    }

    /// True for the uppercase (intrinsic, moving-axes) orders.
    pub fn is_intrinsic(&self) -> bool {
        self.intrinsic
    }

    /// The sequence's name, as [`EulerSequence::parse`] accepts it.
    pub fn name(&self) -> String {
        let letters = if self.intrinsic { ['X', 'Y', 'Z'] } else { ['x', 'y', 'z'] };
        self.axes.iter().map(|&a| letters[a]).collect()
    }
}

/// R from Euler angles (radians) in the order and form of `seq` (see [`EulerSequence`]).
pub fn matrix_from_euler(seq: EulerSequence, angles: &[f64; 3]) -> Matrix3<f64> {
    let [i, j, k] = seq.axes;
    let [a, b, c] = *angles;
    if seq.intrinsic {
        axis_rotation(i, a) * axis_rotation(j, b) * axis_rotation(k, c)
    } else {
        axis_rotation(k, c) * axis_rotation(j, b) * axis_rotation(i, a)
    }
}

/// Euler angles (a, b, c) of a rotation matrix in the order and form of `seq`, the inverse of
/// [`matrix_from_euler`]: a, c in [-pi, pi]; b in [-pi/2, pi/2] for Tait-Bryan orders and in
/// [0, pi] for proper Euler orders (scipy's ranges). At gimbal lock (cos b = 0, resp. sin b = 0,
/// below 1e-14) only the sum or difference of a and c is determined and c = 0 is returned (as
/// scipy does). The matrix always round-trips to ~1e-15 (~4e-14 within 1e-14 of the lock). `r` is not checked: call
/// [`check_rotation`] first for untrusted input.
pub fn euler_from_matrix(seq: EulerSequence, r: &Matrix3<f64>) -> [f64; 3] {
    if seq.intrinsic {
        intrinsic_angles(seq.axes, r, false)
    } else {
        // Extrinsic (i, j, k) with angles (a, b, c) is intrinsic (k, j, i) with (c, b, a).
        let [i, j, k] = seq.axes;
        let [c, b, a] = intrinsic_angles([k, j, i], r, true);
        [a, b, c]
    }
}

/// Angles (a, b, c) of R = R_i(a) R_j(b) R_k(c). The middle angle and one outer angle come from
/// row i of R; the other outer angle from the remaining factor, so R is reproduced even where the
/// angles are ill-conditioned. At gimbal lock the first (`zero_first`) or last angle is set to 0.
fn intrinsic_angles(axes: [usize; 3], r: &Matrix3<f64>, zero_first: bool) -> [f64; 3] {
    let [i, j, k] = axes;
    let proper = i == k;
    let l = 3 - i - j;
    // +1 for a cyclic (right-handed) axis triple.
    let parity = |a: usize, b: usize| if (a + 1) % 3 == b { 1.0 } else { -1.0 };
    let (b, c, locked) = if proper {
        let e = parity(i, j);
        let sin_b = r[(i, j)].hypot(r[(i, l)]);
        (sin_b.atan2(r[(i, i)]), r[(i, j)].atan2(e * r[(i, l)]), sin_b <= GIMBAL_LOCK)
    } else {
        let e = parity(i, j);
        let cos_b = r[(i, i)].hypot(r[(i, j)]);
        ((e * r[(i, k)]).atan2(cos_b), (-e * r[(i, j)]).atan2(r[(i, i)]), cos_b <= GIMBAL_LOCK)
    };
    if locked && zero_first {
        let rest = axis_rotation(j, b).transpose() * r;
        return [0.0, b, axis_angle_of(k, &rest)];
    }
    let c = if locked { 0.0 } else { c };
    let first = r * (axis_rotation(j, b) * axis_rotation(k, c)).transpose();
    [axis_angle_of(i, &first), b, c]
}

// ---------------------------------------------------------------------------------------------
// Rotation vectors and quaternions
// ---------------------------------------------------------------------------------------------

/// R from a rotation vector (axis times angle in radians), as cv2.Rodrigues. Exact for any
/// angle, including 0 (series expansion below 1e-4 rad) and multiples of pi.
pub fn matrix_from_rvec(rvec: &[f64; 3]) -> Matrix3<f64> {
    let [x, y, z] = *rvec;
    let t2 = x * x + y * y + z * z;
    let t = t2.sqrt();
    // R = I + a [v]x + b [v]x^2 with a = sin t / t, b = (1 - cos t) / t^2; the series keep full
    // precision where the closed forms cancel.
    let (a, b) = if t < 1e-4 {
        (1.0 - t2 / 6.0 + t2 * t2 / 120.0, 0.5 - t2 / 24.0 + t2 * t2 / 720.0)
    } else {
        // One sin_cos of t/2: sin t = 2 s c and 1 - cos t = 2 s^2.
        let (s, c) = (0.5 * t).sin_cos();
        let s_t = s / t;
        (2.0 * s_t * c, 2.0 * s_t * s_t)
    };
    Matrix3::new(
        1.0 - b * (y * y + z * z),
        -a * z + b * x * y,
        a * y + b * x * z,
        a * z + b * x * y,
        1.0 - b * (x * x + z * z),
        -a * x + b * y * z,
        -a * y + b * x * z,
        a * x + b * y * z,
        1.0 - b * (x * x + y * y),
    )
}

/// The rotation vector of a rotation matrix, angle in [0, pi]. Computed through the quaternion,
/// which stays exact near angle pi where the antisymmetric part of R vanishes. At exactly pi both
/// +axis and -axis are valid; the one with its first non-zero component positive is returned.
/// `r` is not checked: call [`check_rotation`] first for untrusted input.
pub fn rvec_from_matrix(r: &Matrix3<f64>) -> [f64; 3] {
    rvec_from_quat_xyzw(&quat_xyzw_from_matrix(r))
}

/// The rotation vector of a unit quaternion (x, y, z, w) with w >= 0 (angle in [0, pi]).
fn rvec_from_quat_xyzw(q: &[f64; 4]) -> [f64; 3] {
    let [x, y, z, w] = *q;
    let n = (x * x + y * y + z * z).sqrt();
    // rvec = v * 2 atan2(|v|, w) / |v|; the series avoids 0/0 at the identity.
    let k = if n < 1e-6 { 2.0 / w * (1.0 - n * n / (3.0 * w * w)) } else { 2.0 * n.atan2(w) / n };
    [x * k, y * k, z * k]
}

/// R from a quaternion (x, y, z, w); the quaternion is normalised first. A zero or non-finite
/// quaternion gives NaN: use [`matrix_from_quat_xyzw_checked`] for untrusted input.
pub fn matrix_from_quat_xyzw(q: &[f64; 4]) -> Matrix3<f64> {
    let n2 = q.iter().map(|v| v * v).sum::<f64>();
    let s = 2.0 / n2;
    let [x, y, z, w] = *q;
    Matrix3::new(
        1.0 - s * (y * y + z * z),
        s * (x * y - z * w),
        s * (x * z + y * w),
        s * (x * y + z * w),
        1.0 - s * (x * x + z * z),
        s * (y * z - x * w),
        s * (x * z - y * w),
        s * (y * z + x * w),
        1.0 - s * (x * x + y * y),
    )
}

/// [`matrix_from_quat_xyzw`] refusing a non-finite quaternion or one of norm below 1e-12 (whose
/// direction, hence rotation, is not determined).
pub fn matrix_from_quat_xyzw_checked(arg: &str, q: &[f64; 4]) -> Result<Matrix3<f64>> {
    for v in q {
        check_finite(arg, *v)?;
    }
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    if n < 1e-12 {
        return Err(Error::invalid(arg, format!("expected a non-zero quaternion (x, y, z, w), got norm {n:e}")));
    }
    Ok(matrix_from_quat_xyzw(&q.map(|v| v / n)))
}

/// The unit quaternion (x, y, z, w) of a rotation matrix, with the sign chosen so that w >= 0
/// and, when w = 0, the first non-zero of (x, y, z) is positive (scipy's canonical form).
/// Shepperd's method: built from the largest of 1 + trace and the diagonal, so it is accurate at
/// every angle. `r` is not checked: call [`check_rotation`] first for untrusted input.
pub fn quat_xyzw_from_matrix(r: &Matrix3<f64>) -> [f64; 4] {
    let m = |i: usize, j: usize| r[(i, j)];
    let tr = m(0, 0) + m(1, 1) + m(2, 2);
    let cand = [m(0, 0), m(1, 1), m(2, 2), tr];
    let best = (0..4).max_by(|&a, &b| cand[a].total_cmp(&cand[b])).unwrap_or(3);
    let mut q = if best == 3 {
        let s = 2.0 * (1.0 + tr).sqrt();
        [(m(2, 1) - m(1, 2)) / s, (m(0, 2) - m(2, 0)) / s, (m(1, 0) - m(0, 1)) / s, 0.25 * s]
    } else {
        let i = best;
        let (j, k) = ((i + 1) % 3, (i + 2) % 3);
        let s = 2.0 * (1.0 + m(i, i) - m(j, j) - m(k, k)).sqrt();
        let mut q = [0.0; 4];
        q[i] = 0.25 * s;
        q[j] = (m(j, i) + m(i, j)) / s;
        q[k] = (m(k, i) + m(i, k)) / s;
        q[3] = (m(k, j) - m(j, k)) / s;
        q
    };
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    let first_nonzero = q[..3].iter().copied().find(|v| *v != 0.0).unwrap_or(0.0);
    let flip = q[3] < 0.0 || (q[3] == 0.0 && first_nonzero < 0.0);
    let s = if flip { -1.0 / n } else { 1.0 / n };
    for v in &mut q {
        *v *= s;
    }
    q
}

// ---------------------------------------------------------------------------------------------
// Nearest rotation
// ---------------------------------------------------------------------------------------------

/// The rotation nearest to `m` in the Frobenius norm (orthogonal Procrustes): U diag(1, 1, d) V^T
/// from the SVD m = U S V^T, d = sign det(U V^T) so that det = +1. Refuses non-finite entries
/// and matrices of rank below 2, whose nearest rotation is not unique.
pub fn nearest_rotation(arg: &str, m: &Matrix3<f64>) -> Result<Matrix3<f64>> {
    if let Some(v) = m.iter().find(|v| !v.is_finite()) {
        return Err(Error::invalid(arg, format!("expected finite entries, found {v}")));
    }
    // The nearest rotation of c M is that of M for c > 0: scaling the largest entry to 1 keeps
    // the SVD's arithmetic in range for entries near the float limit (their squares overflow).
    let scale = m.amax();
    let m = if scale > 0.0 { m / scale } else { *m };
    let svd = crate::linalg::svd(m, true, true).ok_or_else(|| Error::invalid(arg, "expected a matrix whose SVD converges"))?;
    let (u, v_t) = (svd.u.expect("requested U"), svd.v_t.expect("requested V^T"));
    let mut s = svd.singular_values;
    s.as_mut_slice().sort_by(|a, b| b.total_cmp(a));
    if s[0] == 0.0 || s[1] <= 1e-12 * s[0] {
        return Err(Error::degenerate(format!(
            "{arg}: the nearest rotation of a matrix of rank < 2 is not unique (singular values {:.3e}, {:.3e}, {:.3e})",
            s[0], s[1], s[2]
        )));
    }
    // nalgebra does not sort the singular values: flip the column of the smallest one.
    let smallest = svd.singular_values.imin();
    let mut d = Matrix3::identity();
    d[(smallest, smallest)] = (u * v_t).determinant().signum();
    Ok(u * d * v_t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn wrap(a: f64) -> f64 {
        let w = (a + PI).rem_euclid(2.0 * PI) - PI;
        if w <= -PI + 1e-15 {
            w + 2.0 * PI
        } else {
            w
        }
    }

    fn angle_close(a: f64, b: f64, tol: f64) -> bool {
        let d = wrap(a - b).abs();
        d <= tol || (2.0 * PI - d) <= tol
    }

    fn mat_close(a: &Matrix3<f64>, b: &Matrix3<f64>, tol: f64) -> bool {
        (a - b).amax() <= tol
    }

    #[test]
    fn chapter_matrix_matches_the_product_formula() {
        let (a, b, g) = (0.3f64, -0.7f64, 2.1f64);
        let (ca, sa, cb, sb, cg, sg) = (a.cos(), a.sin(), b.cos(), b.sin(), g.cos(), g.sin());
        // Eq. 17 as the product of Eq. 16 gives it (r33 = cos(alpha) cos(beta), not the misprint).
        let expected = Matrix3::new(
            cb * cg,
            -cb * sg,
            -sb,
            ca * sg - sa * sb * cg,
            ca * cg + sa * sb * sg,
            -sa * cb,
            sa * sg + ca * sb * cg,
            sa * cg - ca * sb * sg,
            ca * cb,
        );
        let r = matrix_from_chapter_angles(a, b, g);
        // Both sides are a few flops of sin/cos: rounding only.
        assert!(mat_close(&r, &expected, 1e-15));
        let product = axis_rotation(0, a) * axis_rotation(1, -b) * axis_rotation(2, g);
        assert!(mat_close(&r, &product, 1e-15));
        check_rotation("R", &r).unwrap();
    }

    #[test]
    fn chapter_r_beta_is_the_standard_rotation_by_minus_beta() {
        let r = matrix_from_chapter_angles(0.0, 0.4, 0.0);
        assert!(mat_close(&r, &Matrix3::new(0.4f64.cos(), 0.0, -0.4f64.sin(), 0.0, 1.0, 0.0, 0.4f64.sin(), 0.0, 0.4f64.cos()), 0.0));
    }

    #[test]
    fn chapter_gimbal_lock_returns_alpha_zero() {
        for beta in [FRAC_PI_2, -FRAC_PI_2] {
            let r = matrix_from_chapter_angles(0.8, beta, -0.5);
            let [a, b, g] = chapter_angles_from_matrix(&r);
            assert_eq!(a, 0.0);
            // beta comes from atan2(-r13, ~6e-17): exact to rounding.
            assert!((b - beta).abs() < 1e-15);
            // Only alpha - gamma (beta = pi/2) or alpha + gamma is determined.
            let kept = if beta > 0.0 { -0.5 - 0.8 } else { -0.5 + 0.8 };
            assert!(angle_close(g, kept, 1e-14), "{g} vs {kept}");
            assert!(mat_close(&matrix_from_chapter_angles(a, b, g), &r, 1e-15));
        }
    }

    #[test]
    fn check_rotation_names_the_argument_and_the_defect() {
        let m = Matrix3::new(1.0, 0.01, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        let e = check_rotation("cam_R", &m).unwrap_err().to_string();
        assert!(e.starts_with("cam_R: "), "{e}");
        assert!(e.contains("1.000e-2"), "{e}");
        let reflection = Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 1.0, -1.0));
        let e = check_rotation("R", &reflection).unwrap_err().to_string();
        assert!(e.contains("det R = -1"), "{e}");
        let e = check_rotation("R", &Matrix3::from_element(f64::NAN)).unwrap_err().to_string();
        assert!(e.contains("finite"), "{e}");
        // A rotation written with 7 significant digits is accepted.
        let r = matrix_from_rvec(&[0.1, -0.2, 0.3]).map(|v| (v * 1e7).round() / 1e7);
        check_rotation("R", &r).unwrap();
    }

    #[test]
    fn rvec_near_pi_and_zero() {
        for rv in [[PI, 0.0, 0.0], [0.0, 0.0, -PI], [PI - 1e-9, 0.0, 0.0], [1e-12, -2e-12, 0.0], [0.0; 3]] {
            let r = matrix_from_rvec(&rv);
            check_rotation("R", &r).unwrap();
            let back = rvec_from_matrix(&r);
            let same = (0..3).all(|i| (back[i] - rv[i]).abs() < 1e-12);
            // At exactly pi, -axis is the same rotation; the canonical sign has a positive first entry.
            let opposite = (rv[0].powi(2) + rv[1].powi(2) + rv[2].powi(2)).sqrt() == PI && (0..3).all(|i| (back[i] + rv[i]).abs() < 1e-12);
            assert!(same || opposite, "{rv:?} -> {back:?}");
            assert!(mat_close(&matrix_from_rvec(&back), &r, 1e-15));
        }
        // Exact half turns (w = 0): the canonical axis has its first non-zero component positive.
        let half_z = Matrix3::from_diagonal(&nalgebra::Vector3::new(-1.0, -1.0, 1.0));
        assert_eq!(rvec_from_matrix(&half_z), [0.0, 0.0, PI]);
        let half_xy = Matrix3::new(0.0, -1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0);
        let [x, y, z] = rvec_from_matrix(&half_xy);
        assert!(x > 0.0 && (x + y).abs() < 1e-15 && z == 0.0, "{x} {y} {z}");
    }

    #[test]
    fn zero_quaternion_is_refused() {
        let e = matrix_from_quat_xyzw_checked("quat", &[0.0; 4]).unwrap_err().to_string();
        assert!(e.starts_with("quat: expected a non-zero quaternion"), "{e}");
        assert!(matrix_from_quat_xyzw_checked("quat", &[0.0, f64::NAN, 0.0, 1.0]).is_err());
        // Not normalised: the direction decides.
        let r = matrix_from_quat_xyzw_checked("quat", &[0.0, 0.0, 2.0, 2.0]).unwrap();
        assert!(mat_close(&r, &matrix_from_rvec(&[0.0, 0.0, FRAC_PI_2]), 1e-15));
    }

    #[test]
    fn nearest_rotation_repairs_noise_and_refuses_rank_one() {
        let r = matrix_from_rvec(&[0.3, 0.2, -1.0]);
        let noisy = r + Matrix3::new(1e-3, -2e-3, 0.0, 0.0, 1e-3, 3e-3, -1e-3, 0.0, 2e-3);
        let fixed = nearest_rotation("R", &noisy).unwrap();
        check_rotation("R", &fixed).unwrap();
        assert!(mat_close(&fixed, &r, 5e-3));
        // A reflection's nearest rotation flips the smallest singular direction.
        let refl = Matrix3::from_diagonal(&nalgebra::Vector3::new(3.0, 2.0, -1.0));
        let fixed = nearest_rotation("R", &refl).unwrap();
        assert!(mat_close(&fixed, &Matrix3::identity(), 1e-15));
        let rank1 = Matrix3::from_element(1.0);
        assert!(matches!(nearest_rotation("R", &rank1), Err(Error::Degenerate(_))));
    }

    const ORDERS: [&str; 12] = ["xyz", "xzy", "yxz", "yzx", "zxy", "zyx", "xyx", "xzx", "yxy", "yzy", "zxz", "zyz"];

    fn all_sequences() -> Vec<EulerSequence> {
        ORDERS
            .iter()
            .flat_map(|o| [EulerSequence::parse("seq", o).unwrap(), EulerSequence::parse("seq", &o.to_uppercase()).unwrap()])
            .collect()
    }

    #[test]
    fn euler_sequence_names() {
        assert_eq!(all_sequences().len(), 24);
        for s in all_sequences() {
            assert_eq!(EulerSequence::parse("seq", &s.name()).unwrap(), s);
        }
        for bad in ["xy", "xyzx", "xYz", "xxy", "xyy", "abc", ""] {
            let e = EulerSequence::parse("seq", bad).unwrap_err().to_string();
            assert!(e.starts_with("seq: expected three axis letters"), "{e}");
        }
    }

    #[test]
    fn extrinsic_is_reversed_intrinsic() {
        let ang = [0.3, -0.4, 1.2];
        let ext = matrix_from_euler(EulerSequence::parse("s", "xyz").unwrap(), &ang);
        let int = matrix_from_euler(EulerSequence::parse("s", "ZYX").unwrap(), &[ang[2], ang[1], ang[0]]);
        assert!(mat_close(&ext, &int, 1e-15));
        // The chapter's R is intrinsic XYZ with angles (alpha, -beta, gamma).
        let chap = matrix_from_chapter_angles(0.3, -0.4, 1.2);
        let xyz = matrix_from_euler(EulerSequence::parse("s", "XYZ").unwrap(), &[0.3, 0.4, 1.2]);
        assert!(mat_close(&chap, &xyz, 1e-15));
    }

    #[test]
    fn euler_gimbal_lock_sets_third_angle_to_zero() {
        for seq in all_sequences() {
            let proper = seq.axes[0] == seq.axes[2];
            for mid in if proper { [0.0, PI] } else { [FRAC_PI_2, -FRAC_PI_2] } {
                let r = matrix_from_euler(seq, &[0.7, mid, -0.4]);
                let ang = euler_from_matrix(seq, &r);
                assert_eq!(ang[2], 0.0, "{}", seq.name());
                assert!(mat_close(&matrix_from_euler(seq, &ang), &r, 1e-15), "{}", seq.name());
            }
        }
    }

    proptest! {
        #[test]
        fn euler_round_trip(s in 0usize..24, a in -PI..PI, u in 0.0..1.0f64, c in -PI..PI) {
            let seq = all_sequences()[s];
            let proper = seq.axes[0] == seq.axes[2];
            let b = if proper { u * PI } else { (u - 0.5) * PI };
            let r = matrix_from_euler(seq, &[a, b, c]);
            let ang = euler_from_matrix(seq, &r);
            prop_assert!(mat_close(&matrix_from_euler(seq, &ang), &r, 2e-15));
            // Away from gimbal lock the angles are unique in scipy's ranges.
            let lock_distance = if proper { b.sin() } else { b.cos() };
            if lock_distance >= 1e-6 {
                prop_assert!(angle_close(ang[0], a, 1e-9) && (ang[1] - b).abs() <= 1e-9 && angle_close(ang[2], c, 1e-9),
                    "{}: ({a}, {b}, {c}) -> {ang:?}", seq.name());
            }
        }

        #[test]
        fn chapter_angles_round_trip(a in -PI..PI, b in -FRAC_PI_2..FRAC_PI_2, g in -PI..PI) {
            let r = matrix_from_chapter_angles(a, b, g);
            let [a2, b2, g2] = chapter_angles_from_matrix(&r);
            // The matrix round-trips at rounding level everywhere, gimbal lock included.
            prop_assert!(mat_close(&matrix_from_chapter_angles(a2, b2, g2), &r, 2e-15));
            prop_assert!(b2.abs() <= FRAC_PI_2);
            // Angles are determined to ~1e-16 / cos(beta): 1e-9 holds for cos(beta) >= 1e-6.
            if b.cos() >= 1e-6 {
                prop_assert!(angle_close(a2, a, 1e-9) && (b2 - b).abs() <= 1e-9 && angle_close(g2, g, 1e-9),
                    "({a}, {b}, {g}) -> ({a2}, {b2}, {g2})");
            }
        }

        #[test]
        fn euler_near_lock_still_reproduces_r(s in 0usize..24, a in -PI..PI, k in 3.0..16.0f64, side in proptest::bool::ANY, c in -PI..PI) {
            let seq = all_sequences()[s];
            let proper = seq.axes[0] == seq.axes[2];
            let d = 10f64.powf(-k);
            let b = match (proper, side) {
                (true, false) => d,
                (true, true) => PI - d,
                (false, false) => -FRAC_PI_2 + d,
                (false, true) => FRAC_PI_2 - d,
            };
            let r = matrix_from_euler(seq, &[a, b, c]);
            let ang = euler_from_matrix(seq, &r);
            // Rounding, plus up to ~2 d where the lock rule forces the third angle to 0.
            let tol = if d <= GIMBAL_LOCK { 2e-15 + 4.0 * d } else { 2e-15 };
            prop_assert!(mat_close(&matrix_from_euler(seq, &ang), &r, tol), "{}: {ang:?}", seq.name());
        }

        #[test]
        fn chapter_angles_near_lock_still_reproduce_r(a in -PI..PI, k in 3.0..16.0f64, g in -PI..PI, up in proptest::bool::ANY) {
            let d = 10f64.powf(-k);
            let b = if up { FRAC_PI_2 - d } else { -FRAC_PI_2 + d };
            let r = matrix_from_chapter_angles(a, b, g);
            let [a2, b2, g2] = chapter_angles_from_matrix(&r);
            // Rounding, plus up to ~2 d where the lock rule forces alpha to 0.
            let tol = if d <= GIMBAL_LOCK { 2e-15 + 4.0 * d } else { 2e-15 };
            prop_assert!(mat_close(&matrix_from_chapter_angles(a2, b2, g2), &r, tol));
        }

        #[test]
        fn rvec_round_trip(x in -1.0..1.0f64, y in -1.0..1.0f64, z in -1.0..1.0f64, t in 0.0..PI) {
            let n = (x * x + y * y + z * z).sqrt();
            prop_assume!(n > 1e-3);
            let rv = [x / n * t, y / n * t, z / n * t];
            let r = matrix_from_rvec(&rv);
            prop_assert!(check_rotation("R", &r).is_ok());
            let back = rvec_from_matrix(&r);
            // Angle in [0, pi): the rvec is unique; near pi its conditioning is ~eps/(pi - t).
            let tol = 1e-12f64.max(1e-15 / (PI - t));
            if t < PI - 1e-6 {
                prop_assert!((0..3).all(|i| (back[i] - rv[i]).abs() <= tol), "{rv:?} -> {back:?}");
            }
            prop_assert!(mat_close(&matrix_from_rvec(&back), &r, 1e-14));
        }

        #[test]
        fn rvec_near_zero_and_pi(x in -1.0..1.0f64, y in -1.0..1.0f64, z in -1.0..1.0f64, k in 1.0..15.0f64, near_pi in proptest::bool::ANY) {
            let n = (x * x + y * y + z * z).sqrt();
            prop_assume!(n > 1e-3);
            let d = 10f64.powf(-k);
            let t = if near_pi { PI - d } else { d };
            let rv = [x / n * t, y / n * t, z / n * t];
            let r = matrix_from_rvec(&rv);
            prop_assert!(check_rotation("R", &r).is_ok());
            let back = rvec_from_matrix(&r);
            // Two conversions of unit-scale entries: a few eps.
            prop_assert!(mat_close(&matrix_from_rvec(&back), &r, 1e-14));
            let q = quat_xyzw_from_matrix(&r);
            prop_assert!(mat_close(&matrix_from_quat_xyzw(&q), &r, 1e-14));
            // Near 0 the rvec is exact to rounding relative to t; near pi to ~eps / (pi - t), and
            // the axis may legitimately flip once R no longer resolves pi - t (below ~1e-16).
            let err = (0..3).map(|i| (back[i] - rv[i]).abs()).fold(0.0, f64::max);
            if !near_pi {
                prop_assert!(err <= 1e-15 * t.max(1e-300) + 1e-300, "{rv:?} -> {back:?}");
            } else if d >= 1e-7 {
                prop_assert!(err <= 1e-15 / d, "{rv:?} -> {back:?}");
            }
        }

        #[test]
        fn quaternion_q_and_minus_q(x in -1.0..1.0f64, y in -1.0..1.0f64, z in -1.0..1.0f64, w in -1.0..1.0f64) {
            let q = [x, y, z, w];
            prop_assume!(q.iter().map(|v| v * v).sum::<f64>() > 1e-6);
            let r = matrix_from_quat_xyzw_checked("q", &q).unwrap();
            let r_neg = matrix_from_quat_xyzw_checked("q", &q.map(|v| -v)).unwrap();
            prop_assert!(mat_close(&r, &r_neg, 0.0));
            prop_assert!(check_rotation("R", &r).is_ok());
            let back = quat_xyzw_from_matrix(&r);
            prop_assert!(back[3] >= 0.0);
            let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
            let s = if w < 0.0 { -1.0 / n } else { 1.0 / n };
            // Shepperd's branch keeps the error at rounding level for every quaternion.
            prop_assert!((0..4).all(|i| (back[i] - q[i] * s).abs() <= 1e-14), "{q:?} -> {back:?}");
        }
    }
}
