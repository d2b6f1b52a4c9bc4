//! Saddle-point response: an X-junction of a checkerboard is a saddle of the smoothed intensity,
//! where the Hessian determinant is negative. The response is sqrt(Ixy^2 - Ixx Iyy) where that is
//! positive (0 elsewhere), so it grows linearly with the local contrast rather than with its
//! square: boards under uneven lighting keep comparable responses. Straight edges (rank-one
//! Hessian) and blobs (positive determinant) give none.

use super::plane::Plane;
use rayon::prelude::*;

/// The response map of a smoothed image (borders of 1 pixel are 0).
pub(crate) fn saddle_response(smooth: &Plane) -> Plane {
    let (w, h) = (smooth.width, smooth.height);
    let mut out = vec![0f32; w * h];
    if w < 3 || h < 3 {
        return Plane { width: w, height: h, data: out };
    }
    out.par_chunks_mut(w).enumerate().skip(1).take(h - 2).for_each(|(y, row)| {
        for x in 1..w - 1 {
            let c = smooth.at(x, y);
            let ixx = smooth.at(x + 1, y) - 2.0 * c + smooth.at(x - 1, y);
            let iyy = smooth.at(x, y + 1) - 2.0 * c + smooth.at(x, y - 1);
            let ixy = 0.25
                * (smooth.at(x + 1, y + 1) - smooth.at(x + 1, y - 1) - smooth.at(x - 1, y + 1)
                    + smooth.at(x - 1, y - 1));
            let d = ixy * ixy - ixx * iyy;
            row[x] = if d > 0.0 { d.sqrt() } else { 0.0 };
        }
    });
    Plane { width: w, height: h, data: out }
}

/// Local maxima of `response` in a (2 radius + 1)^2 window above `threshold`, at least `margin`
/// pixels from the border, strongest first: (x, y, response).
pub(crate) fn local_maxima(response: &Plane, radius: usize, threshold: f32, margin: usize) -> Vec<(usize, usize, f32)> {
    let (w, h) = (response.width, response.height);
    if w <= 2 * margin || h <= 2 * margin {
        return Vec::new();
    }
    let mut peaks: Vec<(usize, usize, f32)> = (margin..h - margin)
        .into_par_iter()
        .flat_map_iter(|y| {
            let mut row_peaks = Vec::new();
            for x in margin..w - margin {
                let v = response.at(x, y);
                if v <= threshold {
                    continue;
                }
                let mut is_max = true;
                'window: for yy in y.saturating_sub(radius)..=(y + radius).min(h - 1) {
                    for xx in x.saturating_sub(radius)..=(x + radius).min(w - 1) {
                        let u = response.at(xx, yy);
                        // Ties go to the first pixel in raster order, so a plateau gives one peak.
                        if u > v || (u == v && (yy, xx) < (y, x)) {
                            is_max = false;
                            break 'window;
                        }
                    }
                }
                if is_max {
                    row_peaks.push((x, y, v));
                }
            }
            row_peaks
        })
        .collect();
    peaks.sort_by(|a, b| b.2.total_cmp(&a.2).then((a.1, a.0).cmp(&(b.1, b.0))));
    peaks
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quadrants(w: usize, h: usize, cx: usize, cy: usize) -> Plane {
        let data = (0..h)
            .flat_map(|y| (0..w).map(move |x| if (x < cx) == (y < cy) { 200.0 } else { 40.0 }))
            .collect();
        Plane { width: w, height: h, data }
    }

    #[test]
    fn the_strongest_peak_is_the_x_junction() {
        let img = quadrants(40, 30, 20, 15).gaussian(1.5);
        let r = saddle_response(&img);
        let peaks = local_maxima(&r, 3, 1.0, 3);
        let (x, y, _) = peaks[0];
        // The junction lies between pixels 19|20 and 14|15: the peak is one of the four around it.
        assert!((19..=20).contains(&x) && (14..=15).contains(&y), "{peaks:?}");
    }

    #[test]
    fn a_straight_edge_has_no_response() {
        let data = (0..30).flat_map(|_| (0..30).map(|x| if x < 15 { 200.0 } else { 40.0 })).collect();
        let img = Plane { width: 30, height: 30, data }.gaussian(1.5);
        let r = saddle_response(&img);
        assert!(r.data.iter().all(|&v| v < 1e-3));
    }
}
