//! The exact homography of 4 correspondences, by projective bases.
//!
//! Four points a_1..a_4 in general position (no three collinear) are the images of the projective
//! basis e_1, e_2, e_3, (1, 1, 1) under `B_a = [a_1 a_2 a_3] diag(lambda)`, where
//! `[a_1 a_2 a_3] lambda = a_4`. The homography is `B_dst B_src^-1`: two 3x3 solves instead of
//! the 8x9 null space of the DLT, exact to rounding (~1e-13 px at image scale after Hartley
//! normalisation), and cheap enough for the RANSAC hot loop. By Cramer's rule,
//! `lambda_k = det(triple with a_k replaced by a_4) / det(a_1, a_2, a_3)`, so the four triple
//! determinants both test collinearity and give the basis.
//!
//! Orientation: `H a_i` equals `(lambda_dst_i / lambda_src_i) b_i` (and `b_4` exactly). When all
//! those factors are positive the 4 points lie on the same side of the line mapped to infinity,
//! as for any plane seen by two real cameras (the oriented constraint); RANSAC rejects samples
//! violating it.

use super::normalize::Similarity;
use nalgebra::Matrix3;

/// Twice the signed area of the triangle (a, b, c): det of the homogeneous points.
#[inline]
fn det(a: &[f64; 2], b: &[f64; 2], c: &[f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// Why 4 correspondences give no homography.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Refusal {
    /// Three of the source (or destination) points are collinear (or coincide).
    Collinear { in_dst: bool },
    /// The orientation constraint fails (only checked when asked for).
    Orientation,
}

/// Triple determinants (d0 of a1 a2 a3, then each with a_k replaced by a_4), normalised points.
fn triples(p: &[[f64; 2]; 4]) -> [f64; 4] {
    [det(&p[0], &p[1], &p[2]), det(&p[3], &p[1], &p[2]), det(&p[0], &p[3], &p[2]), det(&p[0], &p[1], &p[3])]
}

/// `dst_from_src` of 4 correspondences in pixels (scale arbitrary, orientation such that
/// `H src_4 = +dst_4` up to a positive factor). `min_det` is the smallest accepted |det| of a
/// triple of Hartley-normalised points (twice a triangle's area, where the mean distance of the
/// points to their centroid is sqrt(2)).
pub(crate) fn four_point(src: &[[f64; 2]; 4], dst: &[[f64; 2]; 4], min_det: f64, oriented: bool) -> Result<Matrix3<f64>, Refusal> {
    let ts = Similarity::fit(src.iter()).ok_or(Refusal::Collinear { in_dst: false })?;
    let td = Similarity::fit(dst.iter()).ok_or(Refusal::Collinear { in_dst: true })?;
    let a = src.map(|p| ts.apply(&p));
    let b = dst.map(|p| td.apply(&p));
    let ds = triples(&a);
    let dd = triples(&b);
    // Negated comparisons so that NaN counts as degenerate.
    if !ds.iter().all(|d| d.abs() >= min_det) {
        return Err(Refusal::Collinear { in_dst: false });
    }
    if !dd.iter().all(|d| d.abs() >= min_det) {
        return Err(Refusal::Collinear { in_dst: true });
    }
    // ratio_k = lambda_dst_k / lambda_src_k.
    let mut ratio = [0.0; 3];
    for k in 0..3 {
        ratio[k] = (dd[k + 1] / dd[0]) / (ds[k + 1] / ds[0]);
        if oriented && ratio[k] <= 0.0 {
            return Err(Refusal::Orientation);
        }
    }
    // Inverse of [a1 a2 a3] (columns (x, y, 1)): adjugate / det.
    let ms = Matrix3::new(a[0][0], a[1][0], a[2][0], a[0][1], a[1][1], a[2][1], 1.0, 1.0, 1.0);
    let ms_inv = ms.try_inverse().ok_or(Refusal::Collinear { in_dst: false })?;
    let md = Matrix3::new(
        b[0][0] * ratio[0],
        b[1][0] * ratio[1],
        b[2][0] * ratio[2],
        b[0][1] * ratio[0],
        b[1][1] * ratio[1],
        b[2][1] * ratio[2],
        ratio[0],
        ratio[1],
        ratio[2],
    );
    Ok(td.inverse_matrix() * (md * ms_inv) * ts.matrix())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(h: &Matrix3<f64>, p: &[f64; 2]) -> [f64; 2] {
        let w = h[(2, 0)] * p[0] + h[(2, 1)] * p[1] + h[(2, 2)];
        [(h[(0, 0)] * p[0] + h[(0, 1)] * p[1] + h[(0, 2)]) / w, (h[(1, 0)] * p[0] + h[(1, 1)] * p[1] + h[(1, 2)]) / w]
    }

    #[test]
    fn maps_the_four_points_exactly() {
        let src = [[10.0, 20.0], [630.0, 15.0], [600.0, 470.0], [25.0, 450.0]];
        let dst = [[102.5, 33.25], [512.0, 80.0], [700.75, 401.0], [-40.0, 390.5]];
        let h = four_point(&src, &dst, 1e-9, true).unwrap();
        for (s, d) in src.iter().zip(&dst) {
            let m = map(&h, s);
            // Coordinates ~700 px: rounding leaves ~1e-13 px; 1e-10 is the exactness claim with margin.
            assert!((m[0] - d[0]).abs() < 1e-10 && (m[1] - d[1]).abs() < 1e-10, "{m:?} vs {d:?}");
        }
    }

    #[test]
    fn refuses_collinear_triples_and_crossed_quadrilaterals() {
        let src = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [0.0, 5.0]];
        let dst = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        assert_eq!(four_point(&src, &dst, 1e-9, false), Err(Refusal::Collinear { in_dst: false }));
        assert_eq!(four_point(&dst, &src, 1e-9, false), Err(Refusal::Collinear { in_dst: true }));
        // Swapping two corners of a square: a valid projective map, but it folds the plane.
        let sq = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let crossed = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]];
        assert_eq!(four_point(&sq, &crossed, 1e-9, true), Err(Refusal::Orientation));
        assert!(four_point(&sq, &crossed, 1e-9, false).is_ok());
    }
}
