//! The planar model of [`super::bundle`]: every image sees one plane, the reference image's,
//! through its homography `image_from_ref`; the points are points of that plane.
//!
//! For conditioning, every image's pixels are normalised (the centre at 0, half the larger side
//! at unit distance) and the homographies held between normalised frames; residuals stay in
//! pixels. A homography's update multiplies it on the right by `I + D`, with D a 3 x 3 matrix
//! whose entry D[2][2] is 0: 8 parameters, a chart of the homographies around the current one
//! with the scale left out.

use super::bundle::Model;
use nalgebra::{Matrix3, Vector3};

/// A normalisation of pixel coordinates: `x' = (x - centre) / scale`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Norm {
    pub centre: [f64; 2],
    pub scale: f64,
}

impl Norm {
    /// For a `width` x `height` image.
    pub fn of(width: usize, height: usize) -> Norm {
        Norm { centre: [(width as f64 - 1.0) / 2.0, (height as f64 - 1.0) / 2.0], scale: width.max(height) as f64 / 2.0 }
    }

    /// `normalised_from_pixel` as a matrix.
    pub fn matrix(&self) -> Matrix3<f64> {
        let s = 1.0 / self.scale;
        Matrix3::new(s, 0.0, -self.centre[0] * s, 0.0, s, -self.centre[1] * s, 0.0, 0.0, 1.0)
    }

    /// `pixel_from_normalised`.
    pub fn inverse(&self) -> Matrix3<f64> {
        let s = self.scale;
        Matrix3::new(s, 0.0, self.centre[0], 0.0, s, self.centre[1], 0.0, 0.0, 1.0)
    }
}

/// Homographies `image_from_ref` between normalised frames, and each image's normalisation.
#[derive(Debug, Clone)]
pub(crate) struct Planar {
    pub g: Vec<Matrix3<f64>>,
    pub norms: Vec<Norm>,
}

/// The entries of D the 8 parameters set, in order.
const ENTRIES: [(usize, usize); 8] = [(0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (1, 2), (2, 0), (2, 1)];

impl Planar {
    /// From pixel homographies `ref_from_image[k]` and the normalisations (the reference's is
    /// `norms[reference]`).
    pub fn new(ref_from_image: &[Matrix3<f64>], norms: Vec<Norm>, reference: usize) -> Option<Planar> {
        let nr = norms[reference].inverse();
        let g = ref_from_image
            .iter()
            .zip(&norms)
            .map(|(h, nk)| {
                let gk = nk.matrix() * h.try_inverse()? * nr;
                Some(gk / gk.norm())
            })
            .collect::<Option<Vec<_>>>()?;
        Some(Planar { g, norms })
    }

    /// The pixel homographies `ref_from_image` (normalised to H[2][2] = 1 where possible).
    pub fn ref_from_image(&self, reference: usize) -> Vec<Option<Matrix3<f64>>> {
        let nr = self.norms[reference].inverse();
        self.g
            .iter()
            .zip(&self.norms)
            .map(|(gk, nk)| Some(crate::homography::normalized(&(nr * gk.try_inverse()? * nk.matrix()))))
            .collect()
    }
}

/// A point of the reference plane, normalised coordinates.
pub(crate) type PlanePoint = [f64; 2];

impl Model for Planar {
    type Point = PlanePoint;
    const CAM: usize = 8;
    const GLOBAL: usize = 0;

    fn project(&self, k: usize, point: &PlanePoint, jc: &mut [f64], jp: &mut [f64; 4], _jg: &mut [f64]) -> Option<[f64; 2]> {
        let g = &self.g[k];
        let x = Vector3::new(point[0], point[1], 1.0);
        let q = g * x;
        if q.z.abs() < 1e-12 * q.norm() {
            return None;
        }
        let iw = 1.0 / q.z;
        let (u, v) = (q.x * iw, q.y * iw);
        let s = self.norms[k].scale;
        // d pixel / d q (with the normalisation's scale).
        let d = |dq: Vector3<f64>| [s * iw * (dq.x - u * dq.z), s * iw * (dq.y - v * dq.z)];
        for (t, &(r, c)) in ENTRIES.iter().enumerate() {
            // d q / d D[r][c] = x[c] * G[:, r].
            let dq = g.column(r) * x[c];
            let [a, b] = d(dq);
            jc[t] = a;
            jc[8 + t] = b;
        }
        for c in 0..2 {
            let [a, b] = d(g.column(c).into());
            jp[c] = a;
            jp[2 + c] = b;
        }
        let n = &self.norms[k];
        Some([s * u + n.centre[0], s * v + n.centre[1]])
    }

    fn step(&mut self, dc: &[f64], _dg: &[f64]) {
        for (k, g) in self.g.iter_mut().enumerate() {
            let mut d = Matrix3::identity();
            for (t, &(r, c)) in ENTRIES.iter().enumerate() {
                d[(r, c)] += dc[k * 8 + t];
            }
            let h = *g * d;
            *g = h / h.norm();
        }
    }

    fn step_point(&self, p: &PlanePoint, d: [f64; 2]) -> PlanePoint {
        [p[0] + d[0], p[1] + d[1]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobians_match_finite_differences() {
        let norms = vec![Norm::of(640, 480), Norm::of(800, 600)];
        let h1 = Matrix3::new(0.9, 0.05, 120.0, -0.04, 1.02, 30.0, 1e-4, -2e-4, 1.0);
        let m = Planar::new(&[Matrix3::identity(), h1], norms, 0).unwrap();
        let p = [0.3, -0.2];
        let (mut jc, mut jp, mut jg) = ([0.0; 16], [0.0; 4], [0.0; 0]);
        let y = m.project(1, &p, &mut jc, &mut jp, &mut jg).unwrap();
        let e = 1e-7;
        for t in 0..8 {
            let mut dc = vec![0.0; 16];
            dc[8 + t] = e;
            let mut m2 = m.clone();
            m2.step(&dc, &[]);
            let y2 = m2.project(1, &p, &mut [0.0; 16], &mut [0.0; 4], &mut []).unwrap();
            for r in 0..2 {
                let fd = (y2[r] - y[r]) / e;
                // Forward differences of pixel-sized values: ~1e-7 * curvature, and the norm
                // rescaling is a pure scale (invisible after the projection).
                assert!((fd - jc[r * 8 + t]).abs() < 1e-4 * (1.0 + fd.abs()), "cam {t} row {r}: {fd} vs {}", jc[r * 8 + t]);
            }
        }
        for c in 0..2 {
            let mut p2 = p;
            p2[c] += e;
            let y2 = m.project(1, &p2, &mut [0.0; 16], &mut [0.0; 4], &mut []).unwrap();
            for r in 0..2 {
                let fd = (y2[r] - y[r]) / e;
                assert!((fd - jp[r * 2 + c]).abs() < 1e-4 * (1.0 + fd.abs()));
            }
        }
        // And back: the pixel homographies are the ones given.
        let back = m.ref_from_image(0);
        assert!((back[1].unwrap() - h1).norm() < 1e-9 * h1.norm());
    }
}
