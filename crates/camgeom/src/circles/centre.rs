//! Sub-pixel blob centres: the centroid of a soft threshold of the blob's contrast against a
//! local background plane, over an elliptical window around the blob.
//!
//! An ellipse blurred by any centrally symmetric kernel (defocus, a Gaussian) is an image
//! symmetric about the ellipse's centre, and so is any pointwise function of it: the centroid of
//! the soft threshold is the ellipse's centre exactly, whatever the defocus. The threshold
//! ramps from a quarter to three quarters of the contrast, so pixels of plain background or
//! plain blob (where the noise is) weigh 0 or 1 and only the edge band carries noise. The
//! background is a plane fitted to a ring just outside the window, and the contrast is measured
//! against it at each pixel, so uneven light does not pull the centre. Under perspective the
//! blob is not an ellipse's image exactly and the result is close to its area centroid, which is
//! not the projection of the circle's centre: see [`super::detect`].

use super::blobs::Region;

/// The refined centre of the blob first seen as `region`, in `data` (w x h). `room` is the
/// distance, in units of the blob's own outline (1 = on its edge, measured with its second
/// moments), to the nearest other blob's centre: the window and the background ring stay
/// within half of it. `None` if the window leaves the image, the image's border cuts more than a
/// quarter of the ring, or the blob has no contrast.
pub(crate) fn refine(data: &[u8], w: usize, h: usize, region: &Region, room: f64, dark: bool) -> Option<[f64; 2]> {
    let [a, b, c] = region.moments;
    let det = a * c - b * b;
    if det <= 0.0 {
        return None;
    }
    // Inverse moments, scaled so that rho = 1 on the outline of the ellipse of these moments
    // (an ellipse of moments S is the set d^T S^-1 d <= 4).
    let inv = [c / det / 4.0, -b / det / 4.0, a / det / 4.0];
    let (lo, hi) = region.eigen();
    let (minor, major) = (2.0 * lo.sqrt(), 2.0 * hi.sqrt());
    // The outer edge of the background ring: half way to the nearest blob, and no further than
    // needed (a blurred edge spreads by a few pixels).
    let outer = (0.5 * room).min(1.0 + 8.0 / minor).max(1.0 + 1.5 / minor);
    // The window is 3/4 of the way to it: a blurred edge has fallen off to the background there.
    let window = 1.0 + 0.75 * (outer - 1.0);
    let reach = (outer * major).ceil() as i64 + 1;
    let mut centre = region.centre;
    for _ in 0..3 {
        let (cx, cy) = (centre[0], centre[1]);
        // The window's pixels must all be in the image (a centroid of part of it is pulled
        // inwards); the ring may be cut by the border, as long as most of it is left to hold
        // the background plane on both sides of the blob.
        let (ex, ey) = (2.0 * window * a.sqrt(), 2.0 * window * c.sqrt());
        if cx - ex < 0.0 || cy - ey < 0.0 || cx + ex > (w - 1) as f64 || cy + ey > (h - 1) as f64 {
            return None;
        }
        let (x0, y0) = (cx.round() as i64 - reach, cy.round() as i64 - reach);
        let (x1, y1) = (cx.round() as i64 + reach, cy.round() as i64 + reach);
        let (x0c, y0c, x1c, y1c) = (x0.max(0), y0.max(0), x1.min(w as i64 - 1), y1.min(h as i64 - 1));
        let rho = |x: f64, y: f64| {
            let (dx, dy) = (x - cx, y - cy);
            (inv[0] * dx * dx + 2.0 * inv[1] * dx * dy + inv[2] * dy * dy).sqrt()
        };
        // The background plane v = p0 + p1 dx + p2 dy by least squares on the ring, then again
        // without the pixels far from it (a neighbour's tail, a mark on the board).
        let mut ring: Vec<(f64, f64, f64)> = Vec::new();
        let mut ring_cut = 0usize;
        let mut core = (0.0, 0.0);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let r = rho(x as f64, y as f64);
                let inside = (x0c..=x1c).contains(&x) && (y0c..=y1c).contains(&y);
                if r > window && r <= outer {
                    if inside {
                        ring.push((x as f64 - cx, y as f64 - cy, data[y as usize * w + x as usize] as f64));
                    } else {
                        ring_cut += 1;
                    }
                } else if r <= 0.5 {
                    core = (core.0 + data[y as usize * w + x as usize] as f64, core.1 + 1.0);
                }
            }
        }
        if ring.len() < 8 || ring.len() < 3 * ring_cut || core.1 < 1.0 {
            return None;
        }
        let plane = fit_plane(&ring, f64::INFINITY)?;
        let mut res: Vec<f64> = ring.iter().map(|&(dx, dy, v)| (v - plane[0] - plane[1] * dx - plane[2] * dy).abs()).collect();
        res.sort_by(f64::total_cmp);
        let mad = res[res.len() / 2];
        let plane = fit_plane(&ring, 3.0 * mad.max(1.0)).unwrap_or(plane);
        let sign = if dark { -1.0 } else { 1.0 };
        let contrast = sign * (core.0 / core.1 - plane[0]);
        // Less than 5 grey levels between the blob and its surroundings: nothing to measure.
        if contrast < 5.0 {
            return None;
        }
        let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
        for y in y0c..=y1c {
            for x in x0c..=x1c {
                let (fx, fy) = (x as f64, y as f64);
                if rho(fx, fy) > window {
                    continue;
                }
                let (dx, dy) = (fx - cx, fy - cy);
                let level = sign * (data[y as usize * w + x as usize] as f64 - plane[0] - plane[1] * dx - plane[2] * dy) / contrast;
                let wgt = (2.0 * (level - 0.25)).clamp(0.0, 1.0);
                sw += wgt;
                sx += wgt * dx;
                sy += wgt * dy;
            }
        }
        if sw <= 0.0 {
            return None;
        }
        let next = [cx + sx / sw, cy + sy / sw];
        let moved = (next[0] - cx).hypot(next[1] - cy);
        // A centre that leaves its own blob was pulled by something else.
        if moved > 0.5 * minor {
            return None;
        }
        centre = next;
        if moved < 1e-3 {
            break;
        }
    }
    Some(centre)
}

/// Least-squares plane v = p0 + p1 dx + p2 dy through the samples whose residual to the plane
/// `p0 + ...` (if `cut` is finite, of the previous fit) is below `cut`; plain fit when infinite.
fn fit_plane(samples: &[(f64, f64, f64)], cut: f64) -> Option<[f64; 3]> {
    let first = if cut.is_finite() { fit_plane(samples, f64::INFINITY)? } else { [0.0; 3] };
    let mut m = [[0.0f64; 4]; 3];
    for &(dx, dy, v) in samples {
        if cut.is_finite() && (v - first[0] - first[1] * dx - first[2] * dy).abs() > cut {
            continue;
        }
        let row = [1.0, dx, dy];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] += row[i] * row[j];
            }
            m[i][3] += row[i] * v;
        }
    }
    // Gaussian elimination with partial pivoting on the 3 x 3 normal equations.
    for col in 0..3 {
        let piv = (col..3).max_by(|&a, &b| m[a][col].abs().total_cmp(&m[b][col].abs()))?;
        if m[piv][col].abs() < 1e-9 {
            return None;
        }
        m.swap(col, piv);
        for r in 0..3 {
            if r != col {
                let f = m[r][col] / m[col][col];
                for k in col..4 {
                    m[r][k] -= f * m[col][k];
                }
            }
        }
    }
    Some([m[0][3] / m[0][0], m[1][3] / m[1][1], m[2][3] / m[2][2]])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A dark disc of radius `r` at `c` on a background that brightens to the right, antialiased
    /// by 4 x 4 supersampling.
    fn disc(w: usize, h: usize, c: [f64; 2], r: f64) -> Vec<u8> {
        let mut out = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut inside = 0;
                for k in 0..16 {
                    let (sx, sy) = (x as f64 - 0.375 + 0.25 * (k % 4) as f64, y as f64 - 0.375 + 0.25 * (k / 4) as f64);
                    inside += ((sx - c[0]).hypot(sy - c[1]) <= r) as i32;
                }
                let background = 180.0 + 0.5 * x as f64;
                out[y * w + x] = (background - (background - 40.0) * inside as f64 / 16.0).round() as u8;
            }
        }
        out
    }

    fn region(c: [f64; 2], r: f64) -> Region {
        // A disc's second moments are r^2 / 4 on each axis; start the refinement off the centre.
        Region { area: std::f64::consts::PI * r * r, centre: [c[0] + 0.4, c[1] - 0.3], moments: [r * r / 4.0, 0.0, r * r / 4.0] }
    }

    #[test]
    fn a_disc_whose_ring_the_border_cuts_is_measured_and_one_the_border_cuts_is_refused() {
        let (w, h, r) = (80, 60, 12.0);
        // The window (1.5 radii here) is inside, part of the background ring (to 1.67 radii) is
        // not: the plane comes from the rest of the ring. The same disc 30 pixels further in (the
        // same sampling of its edge) is the reference.
        let c = [18.7, 30.2];
        let got = refine(&disc(w, h, c, r), w, h, &region(c, r), f64::INFINITY, true).expect("measured");
        let far = [c[0] + 30.0, c[1]];
        let want = refine(&disc(w, h, far, r), w, h, &region(far, r), f64::INFINITY, true).expect("measured");
        // The background's rounding to integers is all that differs between the two planes.
        assert!((got[0] + 30.0 - want[0]).hypot(got[1] - want[1]) < 0.01, "{got:?} vs {want:?}");
        assert!((want[0] - far[0]).hypot(want[1] - far[1]) < 0.1, "{want:?}");
        // The border cuts the window: a centroid of part of it would be pulled inwards.
        let c = [15.0, 30.2];
        assert!(refine(&disc(w, h, c, r), w, h, &region(c, r), f64::INFINITY, true).is_none());
    }
}
