//! Zhang's closed-form start ("A flexible new technique for camera calibration", 2000): one
//! homography per view of a planar board (Z = 0), the image of the absolute conic B = K^-T K^-1
//! from the two constraints each homography gives, K from B, then each pose from K^-1 H.
//!
//! The per-view homography is the homography module's least-squares fit; it only seeds the
//! Levenberg-Marquardt refinement.

use crate::error::{Error, Result};
use nalgebra::{DMatrix, Matrix3, Vector3};

/// The unit right singular vector of the smallest singular value of `a` (rows >= columns).
/// `None` when `a` is not finite.
pub(crate) fn null_vector(a: &DMatrix<f64>) -> Option<Vec<f64>> {
    null_space(a).map(|(v, _)| v)
}

/// [`null_vector`] and the ratio of the second-smallest to the largest singular value: near zero,
/// the null space has more than one dimension and the vector is not determined by `a`.
pub(crate) fn null_space(a: &DMatrix<f64>) -> Option<(Vec<f64>, f64)> {
    // A zero row changes nothing but gives the SVD a full set of right singular vectors.
    let a = if a.nrows() < a.ncols() { a.clone().resize_vertically(a.ncols(), 0.0) } else { a.clone() };
    let svd = crate::linalg::svd(a, false, true)?;
    let vt = svd.v_t.expect("computed");
    let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
    order.sort_by(|&i, &j| svd.singular_values[i].total_cmp(&svd.singular_values[j]));
    let s = &svd.singular_values;
    let gap = if order.len() > 1 { s[order[1]] / s[order[order.len() - 1]] } else { 1.0 };
    Some((vt.row(order[0]).iter().copied().collect(), gap))
}

/// image_from_plane homography from plane points (X, Y) to pixels: [`crate::homography::fit_homography`]
/// (normalised DLT refined on the symmetric transfer error), its Degenerate error naming the view.
pub fn view_homography(view: usize, plane: &[[f64; 2]], pixels: &[[f64; 2]]) -> Result<Matrix3<f64>> {
    crate::homography::fit_homography(plane, pixels).map(|f| f.dst_from_src).map_err(|e| match e {
        Error::Degenerate(m) => Error::degenerate(format!("view {view}: the points are collinear or do not determine a homography ({m})")),
        other => other,
    })
}

/// Options of the closed form (the same constraints the refinement keeps).
#[derive(Clone, Copy, Debug)]
pub struct ClosedFormOptions {
    pub fix_skew: bool,
    pub fix_aspect_ratio: bool,
    /// Principal point held at this pixel, if any.
    pub principal_point: Option<[f64; 2]>,
}

/// K from the image_from_plane homographies of >= 1 views. With fewer views than the free
/// unknowns need (3 with skew, 2 without) or an inconsistent B, the principal point is held at
/// `centre` and only the focal lengths are solved (as OpenCV's and Bouguet's initialisations).
pub fn intrinsics_from_homographies(hs: &[Matrix3<f64>], opts: ClosedFormOptions, centre: [f64; 2], scale: f64) -> Result<Matrix3<f64>> {
    let full = ClosedFormOptions { principal_point: opts.principal_point, ..opts };
    if let Some(k) = solve_b(hs, full, centre, scale) {
        return Ok(k);
    }
    if opts.principal_point.is_none() {
        let centred = ClosedFormOptions { principal_point: Some(centre), fix_skew: true, ..opts };
        if let Some(k) = solve_b(hs, centred, centre, scale) {
            return Ok(k);
        }
    }
    Err(Error::degenerate("the board views do not determine the focal lengths (all boards parallel to the image plane, or too few views)"))
}

/// Zhang's linear solve for B in pixel coordinates moved to `origin` and divided by `scale`
/// (conditioning), with the constraints of `opts` imposed exactly by dropping or merging unknowns.
fn solve_b(hs: &[Matrix3<f64>], opts: ClosedFormOptions, centre: [f64; 2], scale: f64) -> Option<Matrix3<f64>> {
    let origin = opts.principal_point.unwrap_or(centre);
    let n = Matrix3::new(1.0 / scale, 0.0, -origin[0] / scale, 0.0, 1.0 / scale, -origin[1] / scale, 0.0, 0.0, 1.0);
    // b = (B11, B12, B22, B13, B23, B33); each free unknown is a direction in b.
    let mut dirs: Vec<[f64; 6]> = Vec::new();
    if opts.fix_aspect_ratio && opts.fix_skew {
        dirs.push([1.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
    } else {
        dirs.push([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        dirs.push([0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
    }
    if !opts.fix_skew {
        dirs.push([0.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
    }
    if opts.principal_point.is_none() {
        dirs.push([0.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
        dirs.push([0.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
    }
    dirs.push([0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    if 2 * hs.len() + 1 < dirs.len() {
        return None;
    }
    let vij = |h: &Matrix3<f64>, i: usize, j: usize| -> [f64; 6] {
        let (a, b) = (h.column(i), h.column(j));
        [a[0] * b[0], a[0] * b[1] + a[1] * b[0], a[1] * b[1], a[2] * b[0] + a[0] * b[2], a[2] * b[1] + a[1] * b[2], a[2] * b[2]]
    };
    let mut a = DMatrix::zeros(2 * hs.len(), dirs.len());
    for (k, h) in hs.iter().enumerate() {
        let mut hn = n * h;
        hn /= hn.norm();
        let v12 = vij(&hn, 0, 1);
        let (v11, v22) = (vij(&hn, 0, 0), vij(&hn, 1, 1));
        for (c, d) in dirs.iter().enumerate() {
            a[(2 * k, c)] = (0..6).map(|i| v12[i] * d[i]).sum::<f64>();
            a[(2 * k + 1, c)] = (0..6).map(|i| (v11[i] - v22[i]) * d[i]).sum::<f64>();
        }
    }
    let c = null_vector(&a)?;
    let mut b = [0.0; 6];
    for (ci, d) in c.iter().zip(&dirs) {
        for i in 0..6 {
            b[i] += ci * d[i];
        }
    }
    // B is positive definite up to sign.
    if b[0] < 0.0 {
        b.iter_mut().for_each(|v| *v = -*v);
    }
    let [b11, b12, b22, b13, b23, b33] = b;
    let den = b11 * b22 - b12 * b12;
    if !(b11 > 0.0 && den > 0.0) {
        return None;
    }
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    let alpha2 = lambda / b11;
    let beta2 = lambda * b11 / den;
    if !(alpha2 > 0.0 && beta2 > 0.0) {
        return None;
    }
    let (alpha, beta) = (alpha2.sqrt(), beta2.sqrt());
    let gamma = -b12 * alpha2 * beta / lambda;
    let u0 = gamma * v0 / beta - b13 * alpha2 / lambda;
    let kn = Matrix3::new(alpha, gamma, u0, 0.0, beta, v0, 0.0, 0.0, 1.0);
    let k = n.try_inverse()? * kn;
    k.iter().all(|v| v.is_finite()).then_some(k)
}

/// cam_from_plane (R, t) from K and an image_from_plane homography: [r1 r2 t] = K^-1 H / lambda,
/// r3 = r1 x r2, R the nearest rotation, and the sign chosen so the board is in front (t_z > 0).
pub fn pose_from_homography(k: &Matrix3<f64>, h: &Matrix3<f64>) -> Result<(Matrix3<f64>, Vector3<f64>)> {
    let kinv = k.try_inverse().ok_or_else(|| Error::degenerate("singular camera matrix"))?;
    let m = kinv * h;
    let scale = 2.0 / (m.column(0).norm() + m.column(1).norm());
    let sign = if m[(2, 2)] < 0.0 { -1.0 } else { 1.0 };
    let (r1, r2, t) = (m.column(0) * scale * sign, m.column(1) * scale * sign, m.column(2) * scale * sign);
    let r = Matrix3::from_columns(&[r1.into_owned(), r2.into_owned(), r1.cross(&r2)]);
    Ok((crate::rotation::nearest_rotation("rotation from homography", &r)?, t.into_owned()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::matrix_from_rvec;

    fn board() -> Vec<[f64; 2]> {
        (0..7).flat_map(|i| (0..6).map(move |j| [i as f64 * 30.0, j as f64 * 30.0])).collect()
    }

    fn view(k: &Matrix3<f64>, rvec: [f64; 3], t: Vector3<f64>) -> (Matrix3<f64>, Vec<[f64; 2]>) {
        let r = matrix_from_rvec(&rvec);
        let h = k * Matrix3::from_columns(&[r.column(0).into_owned(), r.column(1).into_owned(), t]);
        let px = board()
            .iter()
            .map(|p| {
                let q = h * Vector3::new(p[0], p[1], 1.0);
                [q.x / q.z, q.y / q.z]
            })
            .collect();
        (h, px)
    }

    #[test]
    fn exact_homographies_give_exact_k_and_poses() {
        let k = Matrix3::new(800.0, 0.0, 330.0, 0.0, 790.0, 235.0, 0.0, 0.0, 1.0);
        let poses = [
            ([0.3, -0.2, 0.1], Vector3::new(-90.0, -60.0, 600.0)),
            ([-0.4, 0.1, -0.2], Vector3::new(-60.0, -80.0, 700.0)),
            ([0.1, 0.5, 0.3], Vector3::new(-100.0, -70.0, 650.0)),
        ];
        let mut hs = Vec::new();
        for (rv, t) in poses {
            let (_, px) = view(&k, rv, t);
            hs.push(view_homography(0, &board(), &px).unwrap());
        }
        let opts = ClosedFormOptions { fix_skew: true, fix_aspect_ratio: false, principal_point: None };
        let ke = intrinsics_from_homographies(&hs, opts, [319.5, 239.5], 320.0).unwrap();
        // Exact data: the only error is rounding through two SVD-based solves.
        assert!((ke - k).abs().max() < 1e-6, "{ke}");
        let (r, t) = pose_from_homography(&ke, &hs[1]).unwrap();
        assert!((r - matrix_from_rvec(&poses[1].0)).abs().max() < 1e-9);
        assert!((t - poses[1].1).abs().max() < 1e-6);
    }

    #[test]
    fn collinear_board_is_degenerate() {
        let plane: Vec<[f64; 2]> = (0..6).map(|i| [i as f64, 2.0 * i as f64]).collect();
        let px: Vec<[f64; 2]> = (0..6).map(|i| [10.0 + i as f64, 3.0 * i as f64]).collect();
        assert!(matches!(view_homography(0, &plane, &px), Err(Error::Degenerate(m)) if m.contains("collinear")));
    }
}
