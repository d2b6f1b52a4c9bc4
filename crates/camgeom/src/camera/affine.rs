//! The affine camera (the chapter's Eq. 26): pixel = A P_w + b, M_af = [[A, b], [0, 0, 0, 1]],
//! 8 independent entries. Weak-perspective and orthographic cameras are special affine cameras.

use super::kind::CameraKind;
use crate::error::{check_finite_points, Error, Result};
use nalgebra::{Matrix2x3, Matrix3, Matrix3x4, Vector2, Vector3};

/// pixel (u, v) = A P_w + b, for world points P_w; A is 2x3 (pixels per world unit), b in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AffineCamera {
    pub a: Matrix2x3<f64>,
    pub b: Vector2<f64>,
}

impl AffineCamera {
    /// From A (2x3) and b (2), finite.
    pub fn new(a: Matrix2x3<f64>, b: Vector2<f64>) -> Result<Self> {
        if a.iter().chain(b.iter()).any(|v| !v.is_finite()) {
            return Err(Error::invalid("matrix", "expected finite entries"));
        }
        Ok(AffineCamera { a, b })
    }

    /// From a 3x4 matrix whose last row is (0, 0, 0, w), w != 0 (any scale): A and b are the first
    /// two rows divided by w.
    pub fn from_matrix(m: &Matrix3x4<f64>) -> Result<Self> {
        if m.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid("matrix", "expected finite entries"));
        }
        let w = m[(2, 3)];
        let last = [m[(2, 0)], m[(2, 1)], m[(2, 2)]];
        // The zeros of an affine matrix are exact by construction; 1e-12 relative only forgives
        // rounding in a matrix computed as a product.
        let tol = 1e-12 * m.norm();
        if w == 0.0 || last.iter().any(|v| v.abs() > tol) {
            return Err(Error::invalid("matrix", format!("expected an affine camera, last row (0, 0, 0, w != 0), got {:?}, {w}", last)));
        }
        let a = m.fixed_view::<2, 3>(0, 0) / w;
        let b = m.fixed_view::<2, 1>(0, 3) / w;
        AffineCamera::new(a.into_owned(), b.into_owned())
    }
}

impl CameraKind for AffineCamera {
    fn kind(&self) -> &'static str {
        "affine"
    }

    fn project_point(&self, p: &[f64; 3]) -> Option<[f64; 2]> {
        let q = self.a * Vector3::new(p[0], p[1], p[2]) + self.b;
        Some([q.x, q.y])
    }

    fn matrix3x4(&self) -> Option<Matrix3x4<f64>> {
        let mut m = Matrix3x4::zeros();
        m.fixed_view_mut::<2, 3>(0, 0).copy_from(&self.a);
        m.fixed_view_mut::<2, 1>(0, 3).copy_from(&self.b);
        m[(2, 3)] = 1.0;
        Some(m)
    }

    fn parameters(&self) -> Vec<(&'static str, f64)> {
        let a = &self.a;
        vec![
            ("a11", a[(0, 0)]),
            ("a12", a[(0, 1)]),
            ("a13", a[(0, 2)]),
            ("b1", self.b.x),
            ("a21", a[(1, 0)]),
            ("a22", a[(1, 1)]),
            ("a23", a[(1, 2)]),
            ("b2", self.b.y),
        ]
    }
}

/// Checks shared by the affine and weak-perspective estimators: equal counts, >= 4 pairs, finite,
/// world points not coplanar. Returns the centroids and the centred world points' 3x3 scatter.
pub(crate) fn check_pairs(what: &str, points_world: &[[f64; 3]], pixels: &[[f64; 2]]) -> Result<(Vector3<f64>, Vector2<f64>)> {
    if points_world.len() != pixels.len() {
        return Err(Error::invalid("pixels", format!("expected one pixel per world point ({}), got {}", points_world.len(), pixels.len())));
    }
    if points_world.len() < 4 {
        return Err(Error::not_enough(what, 4, points_world.len()));
    }
    check_finite_points("points_world", points_world)?;
    check_finite_points("pixels", pixels)?;
    let n = points_world.len() as f64;
    let cw = points_world.iter().fold(Vector3::zeros(), |s, p| s + Vector3::from(*p)) / n;
    let cp = pixels.iter().fold(Vector2::zeros(), |s, p| s + Vector2::from(*p)) / n;
    let mut scatter = Matrix3::zeros();
    for p in points_world {
        let d = Vector3::from(*p) - cw;
        scatter += d * d.transpose();
    }
    let sv = scatter.symmetric_eigenvalues();
    let (lo, hi) = (sv.min(), sv.max());
    // Eigenvalues of the scatter are squared spreads: 1e-20 relative is a relative thickness of
    // 1e-10, beyond which the out-of-plane column of A is noise.
    if !(lo > 1e-20 * hi) {
        return Err(Error::degenerate(format!(
            "{what}: the world points are coplanar (or collinear); an affine camera needs points \
             spanning 3D (scatter eigenvalues {lo:.3e} .. {hi:.3e})"
        )));
    }
    Ok((cw, cp))
}

/// The least-squares affine camera from >= 4 world-pixel pairs (world points not coplanar):
/// minimises the sum of squared pixel residuals |A P_i + b - p_i|^2, which is the
/// maximum-likelihood affine camera under isotropic Gaussian pixel noise (Hartley & Zisserman,
/// Algorithm 7.2). Exact on exact data.
pub fn estimate_affine_camera(points_world: &[[f64; 3]], pixels: &[[f64; 2]]) -> Result<AffineCamera> {
    let (cw, cp) = check_pairs("estimate_affine_camera", points_world, pixels)?;
    // Centring removes b; A solves the normal equations of the centred problem, by SVD of the
    // centred data for stability.
    let n = points_world.len();
    let x = nalgebra::DMatrix::from_fn(n, 3, |i, j| points_world[i][j] - cw[j]);
    let y = nalgebra::DMatrix::from_fn(n, 2, |i, j| pixels[i][j] - cp[j]);
    let svd = crate::linalg::svd(x, true, true).ok_or_else(|| Error::degenerate("estimate_affine_camera: the centred points overflow"))?;
    let at = svd.solve(&y, 0.0).map_err(|e| Error::degenerate(format!("estimate_affine_camera: {e}")))?;
    let a = Matrix2x3::from_fn(|i, j| at[(j, i)]);
    let b = cp - a * cw;
    AffineCamera::new(a, b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn truth() -> AffineCamera {
        AffineCamera::new(Matrix2x3::new(120.0, 5.0, -30.0, -4.0, 118.0, 20.0), Vector2::new(320.0, 240.0)).unwrap()
    }

    fn cloud(rng: &mut ChaCha8Rng, n: usize) -> Vec<[f64; 3]> {
        (0..n).map(|_| [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)]).collect()
    }

    #[test]
    fn exact_data_gives_the_camera() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let pts = cloud(&mut rng, 4);
        let (px, _) = truth().project(&pts).unwrap();
        let est = estimate_affine_camera(&pts, &px).unwrap();
        // 1e-10: a 4x3 solve with entries ~1e2 and condition ~10, in float64.
        assert!((est.a - truth().a).abs().max() < 1e-10);
        assert!((est.b - truth().b).abs().max() < 1e-10);
    }

    #[test]
    fn coplanar_and_too_few_are_typed_errors() {
        let flat = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0], [2.0, 1.0, 0.0]];
        let (px, _) = truth().project(&flat).unwrap();
        assert!(matches!(estimate_affine_camera(&flat, &px), Err(Error::Degenerate(_))));
        assert!(matches!(estimate_affine_camera(&flat[..3], &px[..3]), Err(Error::NotEnoughPoints { needed: 4, got: 3, .. })));
        assert!(matches!(estimate_affine_camera(&flat, &px[..4]), Err(Error::InvalidArgument { .. })));
    }

    #[test]
    fn affine_matrix_round_trip_and_refusal() {
        let m = truth().matrix3x4().unwrap() * -3.0;
        assert!((AffineCamera::from_matrix(&m).unwrap().a - truth().a).abs().max() < 1e-12);
        let mut p = m;
        p[(2, 0)] = 0.1;
        assert!(AffineCamera::from_matrix(&p).is_err());
    }
}
