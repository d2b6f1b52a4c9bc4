//! The rotation model: a camera turning about its centre, so that image j sees image i's pixels
//! through `K_j R_j R_i^T K_i^-1` (`R_k = cam_from_world`, world = the reference camera's frame),
//! with `K_k = [[f, 0, cx_k], [0, f, cy_k], [0, 0, 1]]`: one focal length f, principal points at
//! the image centres ((w - 1) / 2, (h - 1) / 2), square pixels, no distortion.
//!
//! The focal length is first estimated from the pairwise homographies (with the right f,
//! `K^-1 H K` is a rotation times a scale: the f whose `M^T M` is nearest a multiple of the
//! identity), the rotations chained along the spanning tree, then all refined together by the
//! bundle adjustment (points are directions, updated in their tangent plane; rotations by a
//! small rotation on the left).

use super::bundle::{self, BundleOptions, Model, Track};
use super::{rms, track_residuals, Refined};
use crate::rotation::matrix_from_rvec;
use crate::{Error, Result};
use nalgebra::{Matrix3, Vector3};

/// The principal point of a `width` x `height` image: its centre.
fn centre((w, h): (usize, usize)) -> [f64; 2] {
    [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0]
}

fn k_matrix(f: f64, c: [f64; 2]) -> Matrix3<f64> {
    Matrix3::new(f, 0.0, c[0], 0.0, f, c[1], 0.0, 0.0, 1.0)
}

/// How far `diag(1/f, 1/f, 1) H diag(f, f, 1)` (H with the principal points removed) is from a
/// scaled rotation: `||M^T M / (tr / 3) - I||_F^2`.
fn rotation_misfit(h: &Matrix3<f64>, f: f64) -> f64 {
    let k = Matrix3::new(f, 0.0, 0.0, 0.0, f, 0.0, 0.0, 0.0, 1.0);
    let ki = Matrix3::new(1.0 / f, 0.0, 0.0, 0.0, 1.0 / f, 0.0, 0.0, 0.0, 1.0);
    let m = ki * h * k;
    let mtm = m.transpose() * m;
    let t = mtm.trace() / 3.0;
    if t.is_nan() || t <= 0.0 {
        return f64::INFINITY;
    }
    (mtm / t - Matrix3::identity()).norm_squared()
}

/// The focal length (pixels) of a camera turning about its centre, from the homography
/// `j_from_i` between two of its images of sizes `size_i`, `size_j` (principal points at the
/// centres): the f in `[diag / 20, 20 diag]` (diag: image i's diagonal) that makes
/// `K^-1 H K` nearest a scaled rotation. `None` when the homography does not determine it (a
/// rotation about the optical axis alone, no rotation, or no f fits: not a rotation).
pub fn focal_from_homography(j_from_i: &Matrix3<f64>, size_i: (usize, usize), size_j: (usize, usize)) -> Option<f64> {
    let (ci, cj) = (centre(size_i), centre(size_j));
    let ti = Matrix3::new(1.0, 0.0, ci[0], 0.0, 1.0, ci[1], 0.0, 0.0, 1.0);
    let tj_inv = Matrix3::new(1.0, 0.0, -cj[0], 0.0, 1.0, -cj[1], 0.0, 0.0, 1.0);
    let h = tj_inv * j_from_i * ti;
    let h = h / h.norm();
    let diag = (size_i.0 as f64).hypot(size_i.1 as f64);
    let (lo, hi) = ((diag / 20.0).ln(), (diag * 20.0).ln());
    // A coarse scan, then golden-section search around the best sample.
    let n = 240;
    let samples: Vec<(f64, f64)> =
        (0..=n).map(|k| lo + (hi - lo) * k as f64 / n as f64).map(|l| (l, rotation_misfit(&h, l.exp()))).collect();
    let (kbest, _) = samples.iter().enumerate().min_by(|a, b| a.1 .1.total_cmp(&b.1 .1))?;
    let (mut a, mut b) = (samples[kbest.saturating_sub(1)].0, samples[(kbest + 1).min(n)].0);
    let g = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..80 {
        let (x1, x2) = (b - g * (b - a), a + g * (b - a));
        if rotation_misfit(&h, x1.exp()) < rotation_misfit(&h, x2.exp()) {
            b = x2;
        } else {
            a = x1;
        }
    }
    let lbest = 0.5 * (a + b);
    let best = rotation_misfit(&h, lbest.exp());
    // Determined: a clear minimum (the ends of the range fit much worse) that fits well.
    let ends = samples[0].1.min(samples[n].1);
    let clear = best < 1e-2 && ends > 10.0 * best + 1e-6;
    if !clear || kbest == 0 || kbest == n {
        return None;
    }
    Some(lbest.exp())
}

/// Rotations `cam_from_world` and the focal length; directions as points.
#[derive(Debug, Clone)]
pub(crate) struct Rotations {
    pub r: Vec<Matrix3<f64>>,
    pub f: f64,
    pub centres: Vec<[f64; 2]>,
}

/// A world direction (unit vector).
pub(crate) type Direction = Vector3<f64>;

/// An orthonormal basis of the plane tangent to unit vector `d` (a fixed function of d, so that
/// the Jacobian and the update agree).
fn tangent(d: &Direction) -> (Vector3<f64>, Vector3<f64>) {
    let a = if d.x.abs() < 0.6 { Vector3::x() } else { Vector3::y() };
    let t1 = a.cross(d).normalize();
    (t1, d.cross(&t1))
}

impl Model for Rotations {
    type Point = Direction;
    const CAM: usize = 3;
    const GLOBAL: usize = 1;

    fn project(&self, k: usize, d: &Direction, jc: &mut [f64], jp: &mut [f64; 4], jg: &mut [f64]) -> Option<[f64; 2]> {
        let q = self.r[k] * d;
        if q.z <= 1e-9 {
            return None;
        }
        let f = self.f;
        let iz = 1.0 / q.z;
        let (u, v) = (q.x * iz, q.y * iz);
        let dp = |dq: Vector3<f64>| [f * iz * (dq.x - u * dq.z), f * iz * (dq.y - v * dq.z)];
        // Left perturbation: exp(w) R d ~ q + w x q, so d q / d w = -[q]x.
        for (c, e) in [Vector3::x(), Vector3::y(), Vector3::z()].iter().enumerate() {
            let [a, b] = dp(e.cross(&q));
            jc[c] = a;
            jc[3 + c] = b;
        }
        let (t1, t2) = tangent(d);
        for (c, t) in [t1, t2].iter().enumerate() {
            let [a, b] = dp(self.r[k] * t);
            jp[c] = a;
            jp[2 + c] = b;
        }
        jg[0] = u;
        jg[1] = v;
        let c = self.centres[k];
        Some([f * u + c[0], f * v + c[1]])
    }

    fn step(&mut self, dc: &[f64], dg: &[f64]) {
        for (k, r) in self.r.iter_mut().enumerate() {
            let w = [dc[3 * k], dc[3 * k + 1], dc[3 * k + 2]];
            if w != [0.0; 3] {
                *r = matrix_from_rvec(&w) * *r;
            }
        }
        self.f += dg[0];
    }

    fn step_point(&self, d: &Direction, s: [f64; 2]) -> Direction {
        let (t1, t2) = tangent(d);
        (d + t1 * s[0] + t2 * s[1]).normalize()
    }
}

/// The rotation nearest `m` (SVD), with a positive determinant.
fn nearest(m: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let m = if m.determinant() < 0.0 { -m } else { *m };
    crate::rotation::nearest_rotation("rotation", &m).ok()
}

/// Refine rotations and the focal length from the pairs' homographies chained in `initial`
/// (`ref_from_image`, pixels), the verified pairs' own homographies `(i, j, j_from_i)` and the
/// tracks.
pub(crate) fn refine(
    sizes: &[(usize, usize)],
    initial: &[Option<Matrix3<f64>>],
    pairs: &[(usize, usize, Matrix3<f64>)],
    tracks: &[Track],
    free: &[bool],
    reference: usize,
    opts: &BundleOptions,
) -> Result<Refined> {
    let n = sizes.len();
    let centres: Vec<[f64; 2]> = sizes.iter().map(|&s| centre(s)).collect();
    // The focal length: the median of what the verified pairs' own homographies say (chained
    // ones carry the chain's errors).
    let mut focals: Vec<f64> = pairs.iter().filter_map(|&(i, j, h)| focal_from_homography(&h, sizes[i], sizes[j])).collect();
    focals.sort_by(f64::total_cmp);
    let f = match focals.len() {
        0 => {
            return Err(Error::degenerate(
                "rotation model: no verified pair's homography determines the focal length (rotations about the optical axis only, or not a rotating camera)",
            ))
        }
        m => focals[m / 2],
    };
    // Rotations: R_ref = I; ref_from_k = K R_k^T K^-1, so R_k^T ~ K^-1 H K.
    let mut r = vec![Matrix3::identity(); n];
    for k in 0..n {
        if let (Some(h), true) = (initial[k], k != reference) {
            let m = k_matrix(f, centres[reference]).try_inverse().expect("invertible") * h * k_matrix(f, centres[k]);
            r[k] = nearest(&m)
                .ok_or_else(|| Error::degenerate(format!("rotation model: image {k}'s homography is not near a rotation")))?
                .transpose();
        }
    }
    let mut model = Rotations { r, f, centres };
    let ray = |m: &Rotations, k: usize, x: [f64; 2]| -> Direction {
        let c = m.centres[k];
        m.r[k].transpose() * Vector3::new((x[0] - c[0]) / m.f, (x[1] - c[1]) / m.f, 1.0).normalize()
    };
    let mut points: Vec<Direction> =
        tracks.iter().map(|t| t.obs.iter().map(|&(k, x)| ray(&model, k, x)).sum::<Vector3<f64>>().normalize()).collect();
    let initial_rms = rms(&track_residuals(&model, &points, tracks), tracks);
    let report = bundle::adjust(&mut model, &mut points, tracks, free, opts)?;
    if !(model.f.is_finite() && model.f > 0.0) {
        return Err(Error::NotConverged("rotation model: the focal length left the positive numbers".into()));
    }
    let residuals = track_residuals(&model, &points, tracks);
    let kr = k_matrix(model.f, model.centres[reference]);
    let rr = model.r[reference];
    let ref_from_image = (0..n)
        .map(|k| {
            initial[k].map(|_| {
                crate::homography::normalized(
                    &(kr * rr * model.r[k].transpose() * k_matrix(model.f, model.centres[k]).try_inverse().expect("invertible")),
                )
            })
        })
        .collect();
    Ok(Refined {
        ref_from_image,
        rotations: (0..n).map(|k| initial[k].map(|_| model.r[k])).collect(),
        focal: Some(model.f),
        rms: rms(&residuals, tracks),
        residuals,
        initial_rms,
        iterations: report.iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_focal_length_of_a_rotation_homography_is_recovered() {
        let (f, size) = (700.0, (640, 480));
        let k = k_matrix(f, centre(size));
        for rv in [[0.02, 0.3, 0.01], [0.25, -0.1, 0.05], [-0.1, 0.0, 0.4]] {
            let h = k * matrix_from_rvec(&rv) * k.try_inverse().unwrap();
            let got = focal_from_homography(&h, size, size).unwrap();
            assert!((got - f).abs() < 1e-6 * f, "{rv:?}: {got}");
        }
        // A rotation about the optical axis alone says nothing about f.
        let h = k * matrix_from_rvec(&[0.0, 0.0, 0.3]) * k.try_inverse().unwrap();
        assert_eq!(focal_from_homography(&h, size, size), None);
        // Nor does an affine map that no rotation explains.
        let a = Matrix3::new(2.0, 0.3, 10.0, 0.1, 0.5, -4.0, 0.0, 0.0, 1.0);
        assert_eq!(focal_from_homography(&a, size, size), None);
    }

    #[test]
    fn jacobians_match_finite_differences() {
        let m =
            Rotations { r: vec![Matrix3::identity(), matrix_from_rvec(&[0.1, 0.4, -0.05])], f: 650.0, centres: vec![[319.5, 239.5]; 2] };
        let d = Vector3::new(0.3, -0.1, 1.0).normalize();
        let (mut jc, mut jp, mut jg) = ([0.0; 6], [0.0; 4], [0.0; 2]);
        let y = m.project(1, &d, &mut jc, &mut jp, &mut jg).unwrap();
        let e = 1e-7;
        let proj = |m: &Rotations, d: &Direction| m.project(1, d, &mut [0.0; 6], &mut [0.0; 4], &mut [0.0; 2]).unwrap();
        for c in 0..3 {
            let mut dc = vec![0.0; 6];
            dc[3 + c] = e;
            let mut m2 = m.clone();
            m2.step(&dc, &[0.0]);
            let y2 = proj(&m2, &d);
            for r in 0..2 {
                // Forward differences of pixels ~ f: 1e-7 relative curvature terms.
                assert!(((y2[r] - y[r]) / e - jc[3 * r + c]).abs() < 1e-3 * (1.0 + jc[3 * r + c].abs()));
            }
        }
        for c in 0..2 {
            let mut s = [0.0; 2];
            s[c] = e;
            let y2 = proj(&m, &m.step_point(&d, s));
            for r in 0..2 {
                assert!(((y2[r] - y[r]) / e - jp[2 * r + c]).abs() < 1e-3 * (1.0 + jp[2 * r + c].abs()));
            }
        }
        let mut m2 = m.clone();
        m2.step(&[0.0; 6], &[e]);
        let y2 = proj(&m2, &d);
        for r in 0..2 {
            assert!(((y2[r] - y[r]) / e - jg[r]).abs() < 1e-6);
        }
    }
}
