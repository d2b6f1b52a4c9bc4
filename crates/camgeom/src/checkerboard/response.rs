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
        for (x, out) in row.iter_mut().enumerate().take(w - 1).skip(1) {
            let c = smooth.at(x, y);
            let ixx = smooth.at(x + 1, y) - 2.0 * c + smooth.at(x - 1, y);
            let iyy = smooth.at(x, y + 1) - 2.0 * c + smooth.at(x, y - 1);
            let ixy = 0.25 * (smooth.at(x + 1, y + 1) - smooth.at(x + 1, y - 1) - smooth.at(x - 1, y + 1) + smooth.at(x - 1, y - 1));
            let d = ixy * ixy - ixx * iyy;
            *out = if d > 0.0 { d.sqrt() } else { 0.0 };
        }
    });
    Plane { width: w, height: h, data: out }
}

/// Local maxima of `response` in a (2 radius + 1)^2 window above `threshold`, at least `margin`
/// pixels from the border, strongest first: (x, y, response).
pub(crate) fn local_maxima(response: &Plane, radius: usize, threshold: f32, margin: usize) -> Vec<(usize, usize, f32)> {
    let (w, h) = (response.width, response.height);
    if w <= 2 * margin || h <= 2 * margin || margin == 0 {
        return Vec::new();
    }
    let mut peaks: Vec<(usize, usize, f32)> = (margin..h - margin)
        .into_par_iter()
        .flat_map_iter(|y| {
            let (up, row, down) =
                (&response.data[(y - 1) * w..y * w], &response.data[y * w..(y + 1) * w], &response.data[(y + 1) * w..(y + 2) * w]);
            let mut row_peaks = Vec::new();
            for x in margin..w - margin {
                let v = row[x];
                // Most pixels fail the threshold or one of their eight neighbours; the whole
                // window is looked at only for the few that pass both.
                if v <= threshold
                    || v < row[x - 1]
                    || v < row[x + 1]
                    || v < up[x - 1]
                    || v < up[x]
                    || v < up[x + 1]
                    || v < down[x - 1]
                    || v < down[x]
                    || v < down[x + 1]
                    || !window_maximum(response, x, y, radius)
                {
                    continue;
                }
                row_peaks.push((x, y, v));
            }
            row_peaks
        })
        .collect();
    peaks.sort_by(|a, b| b.2.total_cmp(&a.2).then((a.1, a.0).cmp(&(b.1, b.0))));
    peaks
}

/// Sub-pixel offset of the peak at (x, y), not on the border: the vertex of the parabola
/// through it and its two neighbours, in each direction (within half a pixel).
pub(crate) fn peak_offset(response: &Plane, x: usize, y: usize) -> [f64; 2] {
    let vertex = |a: f32, b: f32, c: f32| {
        let curvature = a - 2.0 * b + c;
        if curvature < 0.0 {
            (0.5 * (a - c) / curvature).clamp(-0.5, 0.5) as f64
        } else {
            0.0
        }
    };
    let v = response.at(x, y);
    [vertex(response.at(x - 1, y), v, response.at(x + 1, y)), vertex(response.at(x, y - 1), v, response.at(x, y + 1))]
}

/// No pixel of the window is above (x, y), and ties go to the first pixel in raster order, so a
/// plateau gives one peak.
fn window_maximum(response: &Plane, x: usize, y: usize, radius: usize) -> bool {
    let (w, h) = (response.width, response.height);
    let v = response.at(x, y);
    for yy in y.saturating_sub(radius)..=(y + radius).min(h - 1) {
        for xx in x.saturating_sub(radius)..=(x + radius).min(w - 1) {
            let u = response.at(xx, yy);
            if u > v || (u == v && (yy, xx) < (y, x)) {
                return false;
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quadrants(w: usize, h: usize, cx: usize, cy: usize) -> Plane {
        let data = (0..h).flat_map(|y| (0..w).map(move |x| if (x < cx) == (y < cy) { 200.0 } else { 40.0 })).collect();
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
