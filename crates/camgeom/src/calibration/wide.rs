//! The starting point of a wide-angle calibration (fisheye and unified models), where Zhang's
//! homographies of the raw pixels do not hold: the pixels are lifted to rays by an equidistant
//! lens (theta = |pixel - c| / f) centred on the image, the normalised points tan(theta) of the
//! rays within 80 degrees of the axis fitted by one homography per view, and f chosen to minimise
//! the pixel residual of those homographies (a golden-section search over log f). The homographies
//! of the best f then give the poses (with K = I: they map the board to normalised coordinates).
//! A real fisheye is near equidistant, so the search lands close to its focal length, and the
//! Levenberg-Marquardt refinement of the full model starts inside its basin (cv2.fisheye.calibrate
//! starts from f = min(w, h) / pi with the centre and no such search, and fails on many real sets).

use crate::error::{Error, Result};
use crate::homography::dlt::dlt_svd;
use nalgebra::{Matrix3, Vector3};

/// Rays further from the axis than this are left out of the homography fits (their normalised
/// points run off to infinity).
const MAX_THETA: f64 = 80.0 * std::f64::consts::PI / 180.0;

/// (f, normalised homographies) of the equidistant start.
pub(super) fn equidistant_start(
    board: &[Vec<[f64; 2]>],
    pixels: &[&[[f64; 2]]],
    centre: [f64; 2],
    scale: f64,
) -> Result<(f64, Vec<Matrix3<f64>>)> {
    let fit = |f: f64| -> Option<(f64, Vec<Matrix3<f64>>)> {
        let mut sse = 0.0;
        let mut n = 0usize;
        let mut hs = Vec::with_capacity(board.len());
        for (w, p) in board.iter().zip(pixels) {
            let (mut src, mut dst) = (Vec::new(), Vec::new());
            for (q, px) in w.iter().zip(p.iter()) {
                let (dx, dy) = (px[0] - centre[0], px[1] - centre[1]);
                let r = dx.hypot(dy);
                let theta = r / f;
                if theta < MAX_THETA {
                    let s = if r > 0.0 { theta.tan() / r } else { 1.0 / f };
                    src.push(*q);
                    dst.push([dx * s, dy * s]);
                }
            }
            if src.len() < 4 {
                return None;
            }
            let h = dlt_svd(&src, &dst)?;
            // the residual in pixels: each board point through H, back through the lens
            for (q, px) in w.iter().zip(p.iter()) {
                let v = h * Vector3::new(q[0], q[1], 1.0);
                if !(v.z.abs() > 0.0) {
                    return None;
                }
                let (x, y) = (v.x / v.z, v.y / v.z);
                let rn = x.hypot(y);
                let k = if rn > 0.0 { f * rn.atan() / rn } else { f };
                let (ex, ey) = (centre[0] + k * x - px[0], centre[1] + k * y - px[1]);
                sse += ex * ex + ey * ey;
                n += 1;
            }
            hs.push(if h[(2, 2)] < 0.0 { -h } else { h });
        }
        Some((sse / n.max(1) as f64, hs))
    };
    // golden-section search on log f over [0.15, 6] x (half the image's larger side)
    let cost = |lf: f64| fit(lf.exp()).map_or(f64::INFINITY, |r| r.0);
    let (mut lo, mut hi) = ((0.15 * scale).ln(), (6.0 * scale).ln());
    // a coarse scan first: the residual need not be unimodal over so wide a range
    let samples: Vec<(f64, f64)> = (0..=24).map(|i| lo + (hi - lo) * i as f64 / 24.0).map(|l| (l, cost(l))).collect();
    let best = samples.iter().enumerate().min_by(|a, b| a.1 .1.total_cmp(&b.1 .1)).map(|(i, _)| i).expect("samples");
    if !samples[best].1.is_finite() {
        return Err(Error::degenerate("the board views do not determine a focal length (no equidistant lens fits them)"));
    }
    let step = (hi - lo) / 24.0;
    lo = samples[best].0 - step;
    hi = samples[best].0 + step;
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut b) = (hi - g * (hi - lo), lo + g * (hi - lo));
    let (mut fa, mut fb) = (cost(a), cost(b));
    for _ in 0..40 {
        if fa < fb {
            hi = b;
            b = a;
            fb = fa;
            a = hi - g * (hi - lo);
            fa = cost(a);
        } else {
            lo = a;
            a = b;
            fa = fb;
            b = lo + g * (hi - lo);
            fb = cost(b);
        }
    }
    let f = (0.5 * (lo + hi)).exp();
    let (_, hs) = fit(f).ok_or_else(|| Error::degenerate("the board views do not determine a focal length"))?;
    Ok((f, hs))
}
