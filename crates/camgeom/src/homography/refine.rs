//! Geometric refinement of a homography: Levenberg-Marquardt on the symmetric transfer error
//!
//! `sum_i ||x'_i - proj(H x_i)||^2 + ||x_i - proj(H^-1 x'_i)||^2` (pixels^2),
//!
//! (Hartley and Zisserman, Eq. 4.7), with analytic Jacobians. H is parametrised minimally around
//! the starting matrix H0 (unit Frobenius norm): `H = H0 + sum_k delta_k B_k`, where B_1..B_8 are an
//! orthonormal basis of the matrices orthogonal to H0 (from a Householder reflection), so the 8
//! parameters have no gauge freedom and no entry of H is singled out (H[2,2] may be zero).
//! The computation runs in Hartley-normalised coordinates; residuals are scaled back to pixels.
//!
//! Why this error: it needs only the 8 homography parameters (the gold-standard reprojection error
//! adds 2 unknowns per point and a sparse solver), treats both images alike (unlike the one-sided
//! transfer error), and on data with noise in one image it reaches the same accuracy as the
//! one-sided maximum-likelihood fit within a few percent (tests/test_homography_robust.py).

use super::normalize::Similarity;
use crate::optim::{levenberg_marquardt, LeastSquares, LmOptions, LmReport};
use nalgebra::{Matrix3, SMatrix};

struct SymmetricTransfer<'a> {
    src: &'a [[f64; 2]],
    dst: &'a [[f64; 2]],
    idx: Option<&'a [usize]>,
    ts: Similarity,
    td: Similarity,
    h0: [f64; 9],
    basis: [[f64; 9]; 8],
}

/// The 8 unit vectors orthogonal to unit `h` (and to each other): the columns other than `j` of
/// the Householder reflection taking `h` to a multiple of e_j, with j the largest entry of h.
fn complement_basis(h: &[f64; 9]) -> [[f64; 9]; 8] {
    let j = (0..9).max_by(|&a, &b| h[a].abs().total_cmp(&h[b].abs())).unwrap_or(0);
    let mut u = *h;
    u[j] += h[j].signum();
    let uu: f64 = u.iter().map(|v| v * v).sum();
    let mut basis = [[0.0; 9]; 8];
    let mut c = 0;
    for col in (0..9).filter(|&k| k != j) {
        for r in 0..9 {
            let e = if r == col { 1.0 } else { 0.0 };
            basis[c][r] = e - 2.0 * u[r] * u[col] / uu;
        }
        c += 1;
    }
    basis
}

impl SymmetricTransfer<'_> {
    fn len(&self) -> usize {
        self.idx.map_or(self.src.len(), |i| i.len())
    }
    fn pair(&self, k: usize) -> (&[f64; 2], &[f64; 2]) {
        let i = self.idx.map_or(k, |idx| idx[k]);
        (&self.src[i], &self.dst[i])
    }
    fn matrix(&self, delta: &[f64]) -> Matrix3<f64> {
        let mut h = self.h0;
        for (d, b) in delta.iter().zip(&self.basis) {
            for r in 0..9 {
                h[r] += d * b[r];
            }
        }
        Matrix3::from_row_slice(&h)
    }
}

/// Residual `proj(M p) - target` of one side and its Jacobian w.r.t. delta, given
/// `a = d proj / d(M p)` premultiplying `dM` (forward: dM = dH, a = dproj; backward: dM = -G dH G).
#[inline]
fn jac_rows(a: &SMatrix<f64, 2, 3>, v: &[f64; 3], basis: &[[f64; 9]; 8], out: &mut [f64]) {
    for (c, b) in basis.iter().enumerate() {
        // (B_c v)_k for k = 0..2.
        let bv = [
            b[0] * v[0] + b[1] * v[1] + b[2] * v[2],
            b[3] * v[0] + b[4] * v[1] + b[5] * v[2],
            b[6] * v[0] + b[7] * v[1] + b[8] * v[2],
        ];
        out[c] = a[(0, 0)] * bv[0] + a[(0, 1)] * bv[1] + a[(0, 2)] * bv[2];
        out[8 + c] = a[(1, 0)] * bv[0] + a[(1, 1)] * bv[1] + a[(1, 2)] * bv[2];
    }
}

impl LeastSquares for SymmetricTransfer<'_> {
    fn num_params(&self) -> usize {
        8
    }
    fn num_residuals(&self) -> usize {
        4 * self.len()
    }
    fn evaluate(&self, delta: &[f64], res: &mut [f64], mut jac: Option<&mut [f64]>) -> bool {
        let h = self.matrix(delta);
        let Some(g) = h.try_inverse() else { return false };
        // Residuals in pixels: normalised residuals divided by each image's normalising scale.
        let (sd, ss) = (1.0 / self.td.scale, 1.0 / self.ts.scale);
        for k in 0..self.len() {
            let (p, q) = self.pair(k);
            let x = self.ts.apply(p);
            let y = self.td.apply(q);
            let x3 = [x[0], x[1], 1.0];
            let y3 = [y[0], y[1], 1.0];
            let u = h * nalgebra::Vector3::from(x3);
            let v = g * nalgebra::Vector3::from(y3);
            if u.z == 0.0 || v.z == 0.0 {
                return false;
            }
            let (pu, pv) = ([u.x / u.z, u.y / u.z], [v.x / v.z, v.y / v.z]);
            res[4 * k] = sd * (pu[0] - y[0]);
            res[4 * k + 1] = sd * (pu[1] - y[1]);
            res[4 * k + 2] = ss * (pv[0] - x[0]);
            res[4 * k + 3] = ss * (pv[1] - x[1]);
            if let Some(j) = jac.as_deref_mut() {
                let du = SMatrix::<f64, 2, 3>::new(1.0, 0.0, -pu[0], 0.0, 1.0, -pu[1]) * (sd / u.z);
                let dv = SMatrix::<f64, 2, 3>::new(1.0, 0.0, -pv[0], 0.0, 1.0, -pv[1]) * (-ss / v.z);
                let rows = &mut j[32 * k..32 * k + 32];
                jac_rows(&du, &x3, &self.basis, &mut rows[..16]);
                // d(H^-1 y) = -G dH (G y) = -G dH v.
                jac_rows(&(dv * g), &[v.x, v.y, v.z], &self.basis, &mut rows[16..]);
            }
        }
        true
    }
}

/// Refine `dst_from_src` (any scale) on the correspondences `idx` of `src`/`dst` (all of them when
/// `None`). Returns the refined matrix (scale arbitrary) and the solver's report, or `None` when
/// the start is unusable (singular, a point mapped to infinity) or the normalisation fails.
pub(crate) fn refine(
    h: &Matrix3<f64>,
    src: &[[f64; 2]],
    dst: &[[f64; 2]],
    idx: Option<&[usize]>,
    options: &LmOptions,
) -> Option<(Matrix3<f64>, LmReport)> {
    let (ts, td) = match idx {
        Some(idx) => (Similarity::fit(idx.iter().map(|&i| &src[i]))?, Similarity::fit(idx.iter().map(|&i| &dst[i]))?),
        None => (Similarity::fit(src.iter())?, Similarity::fit(dst.iter())?),
    };
    let hn = td.matrix() * h * ts.inverse_matrix();
    let norm = hn.norm();
    if !(norm > 0.0 && norm.is_finite()) {
        return None;
    }
    let hn = hn / norm;
    let mut h0 = [0.0; 9];
    for r in 0..3 {
        for c in 0..3 {
            h0[3 * r + c] = hn[(r, c)];
        }
    }
    let problem = SymmetricTransfer { src, dst, idx, ts, td, h0, basis: complement_basis(&h0) };
    let mut delta = [0.0; 8];
    let report = levenberg_marquardt(&problem, &mut delta, options).ok()?;
    let refined = td.inverse_matrix() * problem.matrix(&delta) * ts.matrix();
    refined.iter().all(|v| v.is_finite()).then_some((refined, report))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basis_is_orthonormal_and_orthogonal_to_h() {
        let mut h = [0.3, -0.1, 5.0, 0.2, 0.9, -2.0, 1e-3, 2e-4, 1.0];
        let n = h.iter().map(|v| v * v).sum::<f64>().sqrt();
        h.iter_mut().for_each(|v| *v /= n);
        let b = complement_basis(&h);
        let dot = |a: &[f64; 9], c: &[f64; 9]| a.iter().zip(c).map(|(x, y)| x * y).sum::<f64>();
        for i in 0..8 {
            // Householder columns are orthonormal to rounding.
            assert!(dot(&b[i], &h).abs() < 1e-14);
            for j in 0..8 {
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((dot(&b[i], &b[j]) - want).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn analytic_jacobian_matches_finite_differences() {
        let src = [[10.0, 20.0], [600.0, 30.0], [580.0, 450.0], [40.0, 470.0], [300.0, 250.0]];
        let dst = [[15.0, 22.0], [590.0, 60.0], [560.0, 430.0], [60.0, 500.0], [310.0, 245.0]];
        let ts = Similarity::fit(src.iter()).unwrap();
        let td = Similarity::fit(dst.iter()).unwrap();
        let mut h0 = [1.0, 0.05, 0.1, -0.02, 1.1, 0.05, 0.01, 0.02, 1.0];
        let n = h0.iter().map(|v| v * v).sum::<f64>().sqrt();
        h0.iter_mut().for_each(|v| *v /= n);
        let p = SymmetricTransfer { src: &src, dst: &dst, idx: None, ts, td, h0, basis: complement_basis(&h0) };
        let x = [0.01, -0.02, 0.005, 0.0, 0.01, 0.003, -0.004, 0.002];
        let m = p.num_residuals();
        let mut r = vec![0.0; m];
        let mut j = vec![0.0; m * 8];
        assert!(p.evaluate(&x, &mut r, Some(&mut j)));
        for c in 0..8 {
            let eps = 1e-6;
            let (mut xp, mut xm) = (x, x);
            xp[c] += eps;
            xm[c] -= eps;
            let (mut rp, mut rm) = (vec![0.0; m], vec![0.0; m]);
            p.evaluate(&xp, &mut rp, None);
            p.evaluate(&xm, &mut rm, None);
            for i in 0..m {
                let fd = (rp[i] - rm[i]) / (2.0 * eps);
                // Central differences: truncation ~eps^2 * third derivative (~1e3 px here), far
                // below 1e-4 of Jacobian entries of order 1e3.
                assert!((fd - j[i * 8 + c]).abs() < 1e-4 * (1.0 + fd.abs()), "r{i} p{c}: {fd} vs {}", j[i * 8 + c]);
            }
        }
    }
}
