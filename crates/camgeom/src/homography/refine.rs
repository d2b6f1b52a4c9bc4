//! Geometric refinement of a homography: Levenberg-Marquardt on the symmetric transfer error
//!
//! `sum_i ||x'_i - proj(H x_i)||^2 + ||x_i - proj(H^-1 x'_i)||^2` (pixels^2),
//!
//! (Hartley and Zisserman, Eq. 4.7), with analytic Jacobians. The computation runs in
//! Hartley-normalised coordinates (residuals scaled back to pixels), where H is parametrised
//! minimally by fixing its largest-magnitude entry at the start to its value and varying the
//! other 8: no gauge freedom, and no entry that could be zero is singled out (H[2,2] of a pixel
//! homography may be 0). Each Jacobian row is then a Kronecker product (d residual / d(H p)) p^T
//! with one column dropped: a few dozen products per pair.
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
    /// The starting normalised H, row-major; entry `fixed` keeps its value.
    h0: [f64; 9],
    fixed: usize,
    /// (k, l) of the entry H_kl that parameter c varies.
    entries: [(usize, usize); 8],
}

fn entries(fixed: usize) -> [(usize, usize); 8] {
    let mut e = [(0, 0); 8];
    for (c, v) in e.iter_mut().enumerate() {
        let i = c + (c >= fixed) as usize;
        *v = (i / 3, i % 3);
    }
    e
}

impl SymmetricTransfer<'_> {
    fn len(&self) -> usize {
        self.idx.map_or(self.src.len(), |i| i.len())
    }
    fn pair(&self, k: usize) -> (&[f64; 2], &[f64; 2]) {
        let i = self.idx.map_or(k, |idx| idx[k]);
        (&self.src[i], &self.dst[i])
    }
    /// Parameter c is entry `c` of H (row-major) below `fixed`, entry `c + 1` from it on.
    #[inline]
    fn entry(&self, c: usize) -> usize {
        c + (c >= self.fixed) as usize
    }
    fn matrix(&self, params: &[f64]) -> Matrix3<f64> {
        let mut h = self.h0;
        for (c, p) in params.iter().enumerate() {
            h[self.entry(c)] = *p;
        }
        Matrix3::from_row_slice(&h)
    }
    fn start(&self) -> [f64; 8] {
        let mut p = [0.0; 8];
        for (c, v) in p.iter_mut().enumerate() {
            *v = self.h0[self.entry(c)];
        }
        p
    }
}

/// The two Jacobian rows of one side's residual at rows `row`, `row + 1` of the column-major
/// Jacobian (m rows): `d r / d H_kl = a[:, k] p_l`, where `a` = d r / d(M p) times what multiplies
/// `dH p` (forward: M = H, p = x; backward: `a` includes the -G of d(H^-1) = -G dH G, p = G y).
#[inline]
fn jac_rows(st: &SymmetricTransfer<'_>, a: &SMatrix<f64, 2, 3>, p: &[f64; 3], jac: &mut [f64], row: usize, m: usize) {
    for (c, &(k, l)) in st.entries.iter().enumerate() {
        jac[c * m + row] = a[(0, k)] * p[l];
        jac[c * m + row + 1] = a[(1, k)] * p[l];
    }
}

impl LeastSquares for SymmetricTransfer<'_> {
    fn num_params(&self) -> usize {
        8
    }
    fn num_residuals(&self) -> usize {
        4 * self.len()
    }
    fn evaluate(&self, params: &[f64], res: &mut [f64], mut jac: Option<&mut [f64]>) -> bool {
        let h = self.matrix(params);
        let Some(g) = h.try_inverse() else { return false };
        // Residuals in pixels: normalised residuals divided by each image's normalising scale.
        let (sd, ss) = (1.0 / self.td.scale, 1.0 / self.ts.scale);
        let m = 4 * self.len();
        for k in 0..self.len() {
            let (p, q) = self.pair(k);
            let x = self.ts.apply(p);
            let y = self.td.apply(q);
            let x3 = [x[0], x[1], 1.0];
            let u = h * nalgebra::Vector3::new(x[0], x[1], 1.0);
            let v = g * nalgebra::Vector3::new(y[0], y[1], 1.0);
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
                jac_rows(self, &du, &x3, j, 4 * k, m);
                // d(H^-1 y) = -G dH (G y) = -G dH v.
                jac_rows(self, &(dv * g), &[v.x, v.y, v.z], j, 4 * k + 2, m);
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
    let fixed = (0..9).max_by(|&a, &b| h0[a].abs().total_cmp(&h0[b].abs())).unwrap_or(8);
    let problem = SymmetricTransfer { src, dst, idx, ts, td, h0, fixed, entries: entries(fixed) };
    let mut params = problem.start();
    let report = levenberg_marquardt(&problem, &mut params, options).ok()?;
    let refined = td.inverse_matrix() * problem.matrix(&params) * ts.matrix();
    refined.iter().all(|v| v.is_finite()).then_some((refined, report))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn analytic_jacobian_matches_finite_differences() {
        let src = [[10.0, 20.0], [600.0, 30.0], [580.0, 450.0], [40.0, 470.0], [300.0, 250.0]];
        let dst = [[15.0, 22.0], [590.0, 60.0], [560.0, 430.0], [60.0, 500.0], [310.0, 245.0]];
        let ts = Similarity::fit(src.iter()).unwrap();
        let td = Similarity::fit(dst.iter()).unwrap();
        let h0 = [1.0, 0.05, 0.1, -0.02, 1.1, 0.05, 0.01, 0.02, 1.0];
        let p = SymmetricTransfer { src: &src, dst: &dst, idx: None, ts, td, h0, fixed: 4, entries: entries(4) };
        let mut x = p.start();
        x.iter_mut().zip([0.01, -0.02, 0.005, 0.0, 0.01, 0.003, -0.004, 0.002]).for_each(|(v, d)| *v += d);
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
                assert!((fd - j[c * m + i]).abs() < 1e-4 * (1.0 + fd.abs()), "r{i} p{c}: {fd} vs {}", j[c * m + i]);
            }
        }
    }
}
