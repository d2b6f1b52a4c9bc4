//! Sub-pixel corner position by gradient orthogonality (Foerstner; the method of Bouguet's
//! `cornerfinder` and OpenCV's `cornerSubPix`): at the true corner q, every image gradient g(p)
//! in a window around it is orthogonal to p - q (on an edge through q the gradient is normal to
//! the edge; inside a square it vanishes). q minimises the weighted sum of squared distances
//! from q to the edge lines through each pixel (normal g / |g|, weight |g| times a Gaussian in the
//! distance to q): a 2x2 linear solve, iterated because the window moves with q.

use super::tiles::GradientField;

/// Refines (x, y) with a window of (2 half + 1)^2 pixels, Gaussian-weighted exp(-(d / half)^2)
/// (sigma = half / sqrt 2, the mask of Bouguet's cornerfinder)
/// so that the window's ends, nearer the neighbouring corners, count less. `None` if the
/// window leaves the image, the structure tensor is degenerate (no two edge directions), or the
/// point runs away by more than `half`.
pub(crate) fn refine(grad: &impl GradientField, x: f64, y: f64, half: usize) -> Option<[f64; 2]> {
    let h = half as f64;
    let sigma = h.max(1.0) / std::f64::consts::SQRT_2;
    if !(x.is_finite() && y.is_finite() && grad.inside(x, y, h + 1.0)) {
        return None;
    }
    // Every window the iteration can use lies within 2 half + 1 pixels of the start (the point
    // may move by `half`): each pixel's terms are computed once, into a patch.
    let reach = 2 * half as i64 + 1;
    let (x0, y0) = ((x.round() as i64 - reach).max(0), (y.round() as i64 - reach).max(0));
    let x1 = (x.round() as i64 + reach).min(grad.width() as i64 - 1);
    let y1 = (y.round() as i64 + reach).min(grad.height() as i64 - 1);
    let pw = (x1 - x0 + 1) as usize;
    let mut patch = Vec::with_capacity(pw * (y1 - y0 + 1) as usize);
    for py in y0..=y1 {
        for px in x0..=x1 {
            let (gx, gy) = grad.at(px as usize, py as usize);
            let (gx, gy) = (gx as f64, gy as f64);
            // Each edge pixel counts with its gradient magnitude, not its square: the
            // |g|-weighted centroid of a sampled edge profile is the edge, the g^2-weighted one is
            // pulled towards the nearest pixel (0.02-0.05 px on sharp edges).
            let mag = (gx * gx + gy * gy).sqrt();
            let (gxx, gxy, gyy) = if mag < 1e-6 { (0.0, 0.0, 0.0) } else { (gx * gx / mag, gx * gy / mag, gy * gy / mag) };
            let (px, py) = (px as f64, py as f64);
            patch.push([gxx, gxy, gyy, gxx * px + gxy * py, gxy * px + gyy * py]);
        }
    }
    let (mut qx, mut qy) = (x, y);
    for _ in 0..30 {
        if !grad.inside(qx, qy, h + 1.0) {
            return None;
        }
        // Gradients at pixel centres (interpolating them would bias the weighted centroid of a
        // sharp edge's gradient profile towards the pixel grid), weighted by distance to q.
        let (cx, cy) = (qx.round() as i64, qy.round() as i64);
        let mut sums = [0.0; 5];
        // The Gaussian weight is separable: one exp per row and per column, not per pixel.
        let gauss = |d: f64| (-(d * d) / (2.0 * sigma * sigma)).exp();
        let wxs: Vec<f64> = (cx - half as i64..=cx + half as i64).map(|px| gauss(px as f64 - qx)).collect();
        for py in cy - half as i64..=cy + half as i64 {
            let wy = gauss(py as f64 - qy);
            let start = (py - y0) as usize * pw + (cx - half as i64 - x0) as usize;
            for (terms, wx) in patch[start..start + wxs.len()].iter().zip(&wxs) {
                let w = wx * wy;
                for (s, t) in sums.iter_mut().zip(terms) {
                    *s += w * t;
                }
            }
        }
        let [a, b, c, bx, by] = sums;
        let det = a * c - b * b;
        // Both eigenvalues of the structure tensor must be sizeable: two edge directions.
        let trace = a + c;
        if det.is_nan() || det <= 1e-3 * trace * trace {
            return None;
        }
        let nx = (c * bx - b * by) / det;
        let ny = (a * by - b * bx) / det;
        let step = ((nx - qx).powi(2) + (ny - qy).powi(2)).sqrt();
        qx = nx;
        qy = ny;
        if ((qx - x).powi(2) + (qy - y).powi(2)).sqrt() > h {
            return None;
        }
        if step < 1e-3 {
            break;
        }
    }
    Some([qx, qy])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::checkerboard::plane::Plane;
    use crate::checkerboard::tiles::Gradients;

    #[test]
    fn recovers_an_off_grid_corner_to_a_hundredth_of_a_pixel() {
        // An anti-aliased quadrant corner at (20.37, 18.81), supersampled 16 x 16 per pixel.
        let (cx, cy) = (20.37, 18.81);
        let (w, h) = (41, 41);
        let mut data = vec![0f32; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0;
                for sy in 0..16 {
                    for sx in 0..16 {
                        let px = x as f64 - 0.5 + (sx as f64 + 0.5) / 16.0;
                        let py = y as f64 - 0.5 + (sy as f64 + 0.5) / 16.0;
                        acc += if (px < cx) == (py < cy) { 220.0 } else { 20.0 };
                    }
                }
                data[y * w + x] = acc / 256.0;
            }
        }
        let img = Plane { width: w, height: h, data }.gaussian(1.0);
        let (gx, gy) = img.gradients();
        let q = refine(&Gradients { gx, gy }, 21.0, 18.0, 5).expect("converges");
        // Pixel sampling of the blurred corner leaves about 0.01 px (a numpy model of the same
        // estimator gives 0.0098, 0.0020).
        assert!((q[0] - cx).abs() < 0.015 && (q[1] - cy).abs() < 0.015, "{q:?}");
    }
}
