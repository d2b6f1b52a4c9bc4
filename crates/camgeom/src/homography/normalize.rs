//! Hartley's isotropic normalisation: a similarity taking a point set to centroid 0 and mean
//! distance sqrt(2) from it, which keeps the DLT's linear systems well conditioned.

use nalgebra::Matrix3;

/// `x_n = scale * (x - centre)`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Similarity {
    pub scale: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Similarity {
    /// The normalising similarity of `points`; `None` if they all coincide.
    pub fn fit<'a>(points: impl Iterator<Item = &'a [f64; 2]> + Clone) -> Option<Self> {
        let (mut n, mut sx, mut sy) = (0usize, 0.0, 0.0);
        for p in points.clone() {
            n += 1;
            sx += p[0];
            sy += p[1];
        }
        if n == 0 {
            return None;
        }
        let (cx, cy) = (sx / n as f64, sy / n as f64);
        // sqrt rather than hypot: coordinates are far from overflow, and hypot is ~10x slower.
        let mean_dist = points.map(|p| ((p[0] - cx).powi(2) + (p[1] - cy).powi(2)).sqrt()).sum::<f64>() / n as f64;
        (mean_dist > 0.0 && mean_dist.is_finite()).then(|| Similarity { scale: std::f64::consts::SQRT_2 / mean_dist, cx, cy })
    }

    #[inline]
    pub fn apply(&self, p: &[f64; 2]) -> [f64; 2] {
        [self.scale * (p[0] - self.cx), self.scale * (p[1] - self.cy)]
    }

    pub fn matrix(&self) -> Matrix3<f64> {
        let s = self.scale;
        Matrix3::new(s, 0.0, -s * self.cx, 0.0, s, -s * self.cy, 0.0, 0.0, 1.0)
    }

    pub fn inverse_matrix(&self) -> Matrix3<f64> {
        let r = 1.0 / self.scale;
        Matrix3::new(r, 0.0, self.cx, 0.0, r, self.cy, 0.0, 0.0, 1.0)
    }
}
