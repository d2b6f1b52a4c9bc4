//! Image undistortion: the ideal camera an undistorted image is rendered with, and the per-pixel
//! maps that [`crate::warp::remap`] resamples the distorted image with (issues 4 and 5: the same
//! engine serves general remapping and undistortion).
//!
//! Conventions: pixel (0, 0) is the centre of the top-left pixel; a `w x h` image's pixel centres
//! span [0, w - 1] x [0, h - 1]. The undistorted image is the view of an ideal pinhole camera
//! (no distortion) with the same optical axis and new intrinsics K' (no skew, f'_x / f'_y equal
//! to the source's f_x / f_y so that the pixel aspect is not changed).

use crate::batch::LANES;
use crate::distortion::Distortion;
use crate::error::{Error, Result};
use crate::intrinsics::Intrinsics;
use rayon::prelude::*;

/// Which pixels an undistorted view keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Keep {
    /// Every source pixel centre lands inside the output (some output pixels have no source: they
    /// are invalid in the remap mask). OpenCV's getOptimalNewCameraMatrix with alpha = 1.
    All,
    /// Every output pixel centre has a source point inside the source's pixel-centre rectangle
    /// (the mask is all true): the largest rectangle of the output's shape inside the
    /// undistorted image border. OpenCV's alpha = 0 instead takes the rectangle between the
    /// innermost border samples and stretches it to the output with f'_x / f'_y free (0.97 for
    /// Bouguet's example lens: non-square pixels); here the pixel aspect is kept.
    Valid,
}

/// Samples per pixel along the source border: the undistorted border between two samples 1/4
/// pixel apart departs from their chord by less than 1e-4 pixel for any real lens (curvature
/// radius of the undistorted edges above ~10 pixels).
const BORDER_SAMPLES_PER_PIXEL: usize = 4;

/// Largest image side accepted (as the warp engine's).
const MAX_SIDE: usize = 1 << 20;

pub(crate) fn check_size(arg: &str, w: usize, h: usize) -> Result<()> {
    if !(2..=MAX_SIDE).contains(&w) || !(2..=MAX_SIDE).contains(&h) {
        return Err(Error::invalid(arg, format!("expected a width and height in 2..=2^20, got {w} x {h}")));
    }
    Ok(())
}

/// Pixel centres along the border of a `w x h` image, clockwise from (0, 0), closed (the first
/// point is not repeated).
pub(crate) fn border_pixels(w: usize, h: usize) -> Vec<[f64; 2]> {
    let (xm, ym) = ((w - 1) as f64, (h - 1) as f64);
    let (nx, ny) = ((w - 1) * BORDER_SAMPLES_PER_PIXEL, (h - 1) * BORDER_SAMPLES_PER_PIXEL);
    let step = 1.0 / BORDER_SAMPLES_PER_PIXEL as f64;
    let mut v = Vec::with_capacity(2 * (nx + ny));
    v.extend((0..nx).map(|i| [i as f64 * step, 0.0]));
    v.extend((0..ny).map(|i| [xm, i as f64 * step]));
    v.extend((0..nx).map(|i| [xm - i as f64 * step, ym]));
    v.extend((0..ny).map(|i| [0.0, ym - i as f64 * step]));
    v
}

/// The ideal intrinsics K' of a `out_width x out_height` undistorted view of a `width x height`
/// image taken through `intrinsics` and `distortion`, keeping all source pixels or only valid
/// output pixels (see [`Keep`]).
///
/// The source border (pixel centres, 4 samples per pixel) is undistorted by Newton's method into
/// ideal normalised coordinates (X/Z, Y/Z). With [`Keep::All`] K' maps the bounding box of that
/// curve into the output's pixel-centre rectangle [0, out_width - 1] x [0, out_height - 1], centred
/// along the axis with slack. With [`Keep::Valid`] K' maps the largest rectangle of the output's
/// shape (in ideal coordinates, f'_x / f'_y = f_x / f_y) inside the undistorted border onto the
/// output: the rectangle's size at a given centre is the exact L-infinity distance from the
/// centre to the border polygon, and the centre is chosen by a compass search started from
/// several points (bounding-box centre, border centroid, optical axis). Both hold to 1e-4 pixel
/// (the border is a polygon through the samples).
///
/// Errors: sizes outside 2..=2^20 (invalid argument); a border sample the lens model cannot
/// undistort (the model folds over inside the image, so the undistorted image is not defined),
/// or a region with no interior (degenerate geometry).
pub fn new_intrinsics_for_undistortion(
    intrinsics: &Intrinsics,
    distortion: &Distortion,
    width: usize,
    height: usize,
    keep: Keep,
    out_width: usize,
    out_height: usize,
) -> Result<Intrinsics> {
    check_size("image_size", width, height)?;
    check_size("size", out_width, out_height)?;
    let pixels = border_pixels(width, height);
    let normalized: Vec<[f64; 2]> = pixels.iter().map(|p| intrinsics.normalized_from_pixel(p[0], p[1])).collect();
    let (ideal, ok) = distortion.undistort_points(&normalized, "image_size")?;
    let failed = ok.iter().filter(|f| !**f).count();
    if failed > 0 {
        let first = pixels[ok.iter().position(|f| !*f).expect("counted")];
        return Err(Error::degenerate(format!(
            "{failed} of {} border samples of the {width}x{height} image have no undistorted position (first at pixel \
             ({}, {})): the lens model folds over inside the image, so there is no undistorted view of it",
            pixels.len(),
            first[0],
            first[1]
        )));
    }
    view_from_border((intrinsics.fx, intrinsics.fy), &pixels, &ideal, width, height, keep, out_width, out_height)
}

/// The ideal intrinsics of an `out_width x out_height` view from the source border's pixel
/// centres `pixels` ([`border_pixels`] of a `width x height` image) and their ideal normalised
/// points `ideal`, the view's f_x / f_y that of `focal` (see [`new_intrinsics_for_undistortion`]).
#[allow(clippy::too_many_arguments)]
pub(crate) fn view_from_border(
    focal: (f64, f64),
    pixels: &[[f64; 2]],
    ideal: &[[f64; 2]],
    width: usize,
    height: usize,
    keep: Keep,
    out_width: usize,
    out_height: usize,
) -> Result<Intrinsics> {
    // Scaled ideal coordinates in which the output is a square: x / W, y / H with W, H the ideal
    // extent of the output at the source's focal lengths. A square of half-size t centred at c
    // then gives f' = f / (2 t) and c'_x = (out_w - 1) / 2 (1 - c_x / t).
    let (sw, sh) = ((out_width - 1) as f64 / focal.0, (out_height - 1) as f64 / focal.1);
    let poly: Vec<[f64; 2]> = ideal.iter().map(|p| [p[0] / sw, p[1] / sh]).collect();
    let (centre, t) = match keep {
        Keep::All => bounding_square(&poly),
        Keep::Valid => {
            // search the centre on the samples 4 px apart and the corners (the chord error, below
            // 1e-2 px, only moves the optimum negligibly), then size the square on the dense
            // polygon so that it is inside the border to the dense polygon's accuracy
            let (xm, ym) = ((width - 1) as f64, (height - 1) as f64);
            let on_grid = |v: f64, end: f64| v % 4.0 == 0.0 || v == end;
            let coarse: Vec<[f64; 2]> =
                pixels.iter().zip(&poly).filter(|(p, _)| on_grid(p[0], xm) && on_grid(p[1], ym)).map(|(_, q)| *q).collect();
            let c = largest_inner_square(&coarse).0;
            (c, inner_half_size(&poly, c))
        }
    };
    if !t.is_finite() || t <= 1e-12 {
        return Err(Error::degenerate(format!(
            "the undistorted border of the {width}x{height} image encloses no area (half-size {t:e} in ideal coordinates)"
        )));
    }
    let (fx, fy) = (focal.0 / (2.0 * t), focal.1 / (2.0 * t));
    let cx = (out_width - 1) as f64 / 2.0 * (1.0 - centre[0] / t);
    let cy = (out_height - 1) as f64 / 2.0 * (1.0 - centre[1] / t);
    Intrinsics::new(fx, fy, cx, cy, 0.0)
}

/// The smallest axis-aligned square containing the points: (centre, half-size).
fn bounding_square(poly: &[[f64; 2]]) -> ([f64; 2], f64) {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in poly {
        for a in 0..2 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    (centre, ((hi[0] - lo[0]) / 2.0).max((hi[1] - lo[1]) / 2.0))
}

/// L-infinity distance from `c` to the segment [a, b]: max(|u|, |v|) along the segment is convex
/// and piecewise linear, so its minimum is at an end or where |u| = |v|.
fn linf_to_segment(c: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (ex, ey) = (a[0] - c[0], a[1] - c[1]);
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let f = |s: f64| (ex + s * dx).abs().max((ey + s * dy).abs());
    let mut best = f(0.0).min(f(1.0));
    for (num, den) in [(ey - ex, dx - dy), (-(ex + ey), dx + dy)] {
        if den != 0.0 {
            let s = num / den;
            if (0.0..=1.0).contains(&s) {
                best = best.min(f(s));
            }
        }
    }
    best
}

/// Is `c` inside the closed polygon (crossing number)?
fn inside(poly: &[[f64; 2]], c: [f64; 2]) -> bool {
    let mut odd = false;
    let mut j = poly.len() - 1;
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[j]);
        if (a[1] > c[1]) != (b[1] > c[1]) && c[0] < a[0] + (c[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1]) {
            odd = !odd;
        }
        j = i;
    }
    odd
}

/// Half-size of the largest axis-aligned square centred at `c` inside the polygon (0 outside):
/// the open square contains no border point and is connected, so it lies inside iff `c` does.
fn inner_half_size(poly: &[[f64; 2]], c: [f64; 2]) -> f64 {
    if !inside(poly, c) {
        return 0.0;
    }
    let n = poly.len();
    (0..n).map(|i| linf_to_segment(c, poly[i], poly[(i + 1) % n])).fold(f64::INFINITY, f64::min)
}

/// The largest axis-aligned square inside the polygon: (centre, half-size), by compass search
/// (8 directions, step halved on failure) from several starts.
fn largest_inner_square(poly: &[[f64; 2]]) -> ([f64; 2], f64) {
    let (bbox_centre, bbox_half) = bounding_square(poly);
    let n = poly.len() as f64;
    let centroid = poly.iter().fold([0.0; 2], |s, p| [s[0] + p[0] / n, s[1] + p[1] / n]);
    let mut best = ([0.0; 2], 0.0);
    for start in [bbox_centre, centroid, [0.0, 0.0]] {
        let mut c = start;
        let mut t = inner_half_size(poly, c);
        let mut step = bbox_half / 4.0;
        // down to 1e-9 of the image: far below a pixel, so the centre is converged
        while step > 1e-9 * bbox_half {
            let mut moved = false;
            for (dx, dy) in [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0), (1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                let q = [c[0] + dx * step, c[1] + dy * step];
                let tq = inner_half_size(poly, q);
                if tq > t {
                    (c, t, moved) = (q, tq, true);
                    break;
                }
            }
            if !moved {
                step *= 0.5;
            }
        }
        if t > best.1 {
            best = (c, t);
        }
    }
    best
}

/// Maps for undistorting an image: output pixel (x, y) of an ideal `out_width x out_height` view
/// with intrinsics `new_intrinsics` samples the distorted source at
/// `(map_x[y * out_width + x], map_y[y * out_width + x])`, in source pixels (pixel centres at
/// integer coordinates). Each output pixel centre is normalised with K'^-1, distorted with the
/// lens model (closed form for Brown-Conrady; Newton inversion of Eq. 4 for the chapter's radial
/// model) and mapped by the source K. An entry is NaN where the lens model has no answer: a
/// chapter-model inversion that does not converge, or a Brown-Conrady point beyond the model's
/// fold, whose distorted position undistorts back to another ideal point (the forward
/// polynomial wraps round there and would paint a ghost copy of the image). Feed the maps to
/// [`crate::warp::RemapMaps::new`] and [`crate::warp::remap`]. Rows are computed in parallel.
pub fn undistortion_map(
    intrinsics: &Intrinsics,
    distortion: &Distortion,
    new_intrinsics: &Intrinsics,
    out_width: usize,
    out_height: usize,
) -> Result<(Vec<f64>, Vec<f64>)> {
    if !(1..=MAX_SIDE).contains(&out_width) || !(1..=MAX_SIDE).contains(&out_height) {
        return Err(Error::invalid("size", format!("expected a width and height in 1..=2^20, got {out_width} x {out_height}")));
    }
    let n = out_width * out_height;
    // the ideal radius of the view's farthest corner bounds every pixel's
    let r_view =
        [(0.0, 0.0), ((out_width - 1) as f64, 0.0), (0.0, (out_height - 1) as f64), ((out_width - 1) as f64, (out_height - 1) as f64)]
            .iter()
            .map(|&(x, y)| {
                let p = new_intrinsics.normalized_from_pixel(x, y);
                p[0].hypot(p[1])
            })
            .fold(0.0, f64::max);
    let check_fold = match distortion {
        Distortion::BrownConrady(m) => !injective_on_disc(&m.opencv_coefficients(), r_view),
        _ => false,
    };
    let what = || format!("two {out_width} x {out_height} float64 maps");
    crate::memory::check("size", &what, crate::memory::bytes_of::<f64>(n).map(|b| 2 * b))?;
    let (mut map_x, mut map_y) = (crate::memory::try_filled("size", &what, n, 0.0)?, crate::memory::try_filled("size", &what, n, 0.0)?);
    map_x.par_chunks_mut(out_width).zip(map_y.par_chunks_mut(out_width)).enumerate().for_each(|(y, (mx, my))| {
        let mut ideal = [[0.0; 2]; LANES];
        let mut dist = [[0.0; 2]; LANES];
        let mut back = [None; LANES];
        for x0 in (0..out_width).step_by(LANES) {
            let k = LANES.min(out_width - x0);
            for i in 0..k {
                ideal[i] = new_intrinsics.normalized_from_pixel((x0 + i) as f64, y as f64);
                dist[i] = distortion.distorted_from_ideal(ideal[i]).unwrap_or([f64::NAN; 2]);
            }
            if check_fold {
                distortion.ideal_from_distorted_block(&dist[..k], &mut back[..k]);
                for i in 0..k {
                    let same = back[i].is_some_and(|b| {
                        // the Newton inversion is at rounding level (1e-15 for values ~1); a point
                        // beyond the fold comes back at a different radius, far above this
                        let tol = 1e-9 * (1.0 + ideal[i][0].abs().max(ideal[i][1].abs()));
                        (b[0] - ideal[i][0]).abs() <= tol && (b[1] - ideal[i][1]).abs() <= tol
                    });
                    if !same {
                        dist[i] = [f64::NAN; 2];
                    }
                }
            }
            for i in 0..k {
                let p = intrinsics.pixel_from_normalized(dist[i][0], dist[i][1]);
                mx[x0 + i] = p[0];
                my[x0 + i] = p[1];
            }
        }
    });
    Ok((map_x, map_y))
}

/// Samples of the radius in [`injective_on_disc`].
const DISC_SAMPLES: usize = 4096;

/// Is the Brown-Conrady model (coefficients in OpenCV's order) one-to-one on the disc of ideal
/// radius `r_max`? Its Jacobian is symmetric (the model is a gradient field), and a map whose
/// symmetric Jacobian is positive definite on a convex set is one-to-one there (Gale-Nikaido).
/// J = radial I + 2 radial' x x^T + T with T linear in (p1, p2) and ||T|| <= c r, so
/// lambda_min(J) >= min(radial, radial + 2 r^2 radial') - c r, checked at 4096 radii up to
/// 1.01 r_max with a 1e-3 margin (the bound varies smoothly with r). False means "not shown",
/// and the caller verifies every point instead.
fn injective_on_disc(c: &[f64], r_max: f64) -> bool {
    if c.len() > 8 {
        // prism or tilt terms: the criterion does not cover them
        return false;
    }
    let g = |i: usize| c.get(i).copied().unwrap_or(0.0);
    let (k1, k2, p1, p2, k3, k4, k5, k6) = (g(0), g(1), g(2), g(3), g(4), g(5), g(6), g(7));
    let (a, b) = (p1.abs(), p2.abs());
    let tangential = ((2.0 * a + 6.0 * b).powi(2) + 2.0 * (2.0 * a + 2.0 * b).powi(2) + (6.0 * a + 2.0 * b).powi(2)).sqrt();
    let r_end = 1.01 * r_max;
    (0..=DISC_SAMPLES).all(|i| {
        let r = r_end * i as f64 / DISC_SAMPLES as f64;
        let u = r * r;
        let num = 1.0 + u * (k1 + u * (k2 + u * k3));
        let dnum = k1 + u * (2.0 * k2 + 3.0 * k3 * u);
        let den = 1.0 + u * (k4 + u * (k5 + u * k6));
        let dden = k4 + u * (2.0 * k5 + 3.0 * k6 * u);
        if den.is_nan() || den <= 0.0 {
            return false;
        }
        let radial = num / den;
        let slope = (dnum * den - num * dden) / (den * den);
        radial.min(radial + 2.0 * u * slope) - tangential * r > 1e-3
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::distortion::{BrownConrady, ChapterRadial};

    fn k() -> Intrinsics {
        Intrinsics::new(657.46, 657.95, 303.14, 242.57, 0.0).unwrap()
    }

    fn barrel() -> Distortion {
        Distortion::BrownConrady(BrownConrady::from_opencv(&[-0.25403, 0.12143, -0.00021, 0.00002, 0.0]).unwrap())
    }

    fn pincushion() -> Distortion {
        Distortion::BrownConrady(BrownConrady::from_opencv(&[0.2, 0.05, 0.001, -0.001]).unwrap())
    }

    /// The source point of every output pixel, and whether it lies in [lo, w - 1 + (-lo)].
    fn all_inside(map_x: &[f64], map_y: &[f64], w: usize, h: usize, margin: f64) -> bool {
        map_x
            .iter()
            .zip(map_y)
            .all(|(x, y)| *x >= -margin && *x <= (w - 1) as f64 + margin && *y >= -margin && *y <= (h - 1) as f64 + margin)
    }

    #[test]
    fn valid_view_has_a_source_for_every_pixel_and_is_maximal() {
        let (w, h) = (640, 480);
        for d in [barrel(), pincushion()] {
            let nk = new_intrinsics_for_undistortion(&k(), &d, w, h, Keep::Valid, w, h).unwrap();
            let (mx, my) = undistortion_map(&k(), &d, &nk, w, h).unwrap();
            // 1e-3 px: the border polygon is within 1e-4 px of the curve, plus rounding
            assert!(all_inside(&mx, &my, w, h, 1e-3), "{d:?}");
            // 1 % larger in every direction, the view must reach outside the source
            let bigger =
                Intrinsics::new(nk.fx / 1.01, nk.fy / 1.01, (nk.cx - 319.5) / 1.01 + 319.5, (nk.cy - 239.5) / 1.01 + 239.5, 0.0).unwrap();
            let (bx, by) = undistortion_map(&k(), &d, &bigger, w, h).unwrap();
            assert!(!all_inside(&bx, &by, w, h, 0.0));
        }
    }

    #[test]
    fn valid_square_beats_every_centre_on_a_grid() {
        // brute force over centres: the search must find at least the grid's best
        let d = pincushion();
        let ideal: Vec<[f64; 2]> = border_pixels(64, 48)
            .iter()
            .map(|p| {
                let n = k().normalized_from_pixel(p[0] * 10.0, p[1] * 10.0);
                d.ideal_from_distorted(n).unwrap()
            })
            .collect();
        let (_, t) = largest_inner_square(&ideal);
        let mut grid_best: f64 = 0.0;
        for i in -20..=20 {
            for j in -20..=20 {
                grid_best = grid_best.max(inner_half_size(&ideal, [i as f64 * 0.02, j as f64 * 0.02]));
            }
        }
        assert!(t >= grid_best - 1e-12 && t > 0.0, "{t} < {grid_best}");
    }

    #[test]
    fn all_view_contains_every_source_pixel() {
        let (w, h) = (640, 480);
        for d in [barrel(), pincushion()] {
            let nk = new_intrinsics_for_undistortion(&k(), &d, w, h, Keep::All, 800, 600).unwrap();
            let border = border_pixels(w, h);
            let mut touches = [false; 4];
            for p in &border {
                let n = k().normalized_from_pixel(p[0], p[1]);
                let i = d.ideal_from_distorted(n).unwrap();
                let q = nk.pixel_from_normalized(i[0], i[1]);
                // 1e-9 px: rounding of pixel coordinates ~1e3
                assert!(q[0] >= -1e-9 && q[0] <= 799.0 + 1e-9 && q[1] >= -1e-9 && q[1] <= 599.0 + 1e-9);
                touches[0] |= q[0] < 1e-6;
                touches[1] |= q[0] > 799.0 - 1e-6;
                touches[2] |= q[1] < 1e-6;
                touches[3] |= q[1] > 599.0 - 1e-6;
            }
            // tight: the border reaches both sides along at least one axis
            assert!((touches[0] && touches[1]) || (touches[2] && touches[3]));
        }
    }

    #[test]
    fn no_distortion_valid_and_all_are_the_image_itself() {
        for keep in [Keep::All, Keep::Valid] {
            let nk = new_intrinsics_for_undistortion(&k(), &Distortion::None, 640, 480, keep, 640, 480).unwrap();
            // same size, no lens: K' is K (no skew); 1e-9 relative, the search's step floor
            assert!((nk.fx - k().fx).abs() < 1e-9 * k().fx && (nk.fy - k().fy).abs() < 1e-9 * k().fy, "{nk:?}");
            assert!((nk.cx - k().cx).abs() < 1e-6 && (nk.cy - k().cy).abs() < 1e-6, "{nk:?}");
        }
    }

    #[test]
    fn map_inverts_the_lens_model() {
        let nk = Intrinsics::new(600.0, 600.0, 320.0, 240.0, 0.0).unwrap();
        let ch = Distortion::ChapterRadial(ChapterRadial::new(0.2, 0.02).unwrap());
        for d in [barrel(), ch] {
            let (mx, my) = undistortion_map(&k(), &d, &nk, 64, 48).unwrap();
            for y in (0..48).step_by(7) {
                for x in (0..64).step_by(5) {
                    let src = k().normalized_from_pixel(mx[y * 64 + x], my[y * 64 + x]);
                    let ideal = d.ideal_from_distorted(src).unwrap();
                    let want = nk.normalized_from_pixel(x as f64, y as f64);
                    // Newton to rounding level on values ~1
                    assert!((ideal[0] - want[0]).abs() < 1e-12 && (ideal[1] - want[1]).abs() < 1e-12);
                }
            }
        }
    }

    #[test]
    fn beyond_the_fold_is_nan_not_a_ghost() {
        // r (1 - 0.3 r^2) folds at r ~ 1.05: a wide view reaches past it
        let d = Distortion::BrownConrady(BrownConrady::from_opencv(&[-0.3, 0.0, 0.0, 0.0]).unwrap());
        let kk = Intrinsics::new(100.0, 100.0, 50.0, 50.0, 0.0).unwrap();
        let (mx, _) = undistortion_map(&kk, &d, &kk, 101, 101).unwrap();
        assert!(mx[50 * 101 + 50].is_finite());
        assert!(mx[50 * 101 + 100].is_finite()); // r = 0.5
        let wide = Intrinsics::new(20.0, 20.0, 50.0, 50.0, 0.0).unwrap(); // r up to 2.5
        let (mx, _) = undistortion_map(&kk, &d, &wide, 101, 101).unwrap();
        assert!(mx[50 * 101 + 100].is_nan());
    }

    #[test]
    fn injectivity_criterion_agrees_with_the_fold() {
        // r (1 - 0.3 r^2): slope 1 - 0.9 r^2, zero at r = 1.054
        assert!(injective_on_disc(&[-0.3, 0.0, 0.0, 0.0], 1.0));
        assert!(!injective_on_disc(&[-0.3, 0.0, 0.0, 0.0], 1.1));
        // Bouguet's lens has no fold at all
        assert!(injective_on_disc(&[-0.25403, 0.12143, -0.00021, 0.00002, 0.0], 3.0));
        // and the maps agree with the checked ones where the check is skipped
        let (w, h) = (64, 48);
        let kk = Intrinsics::new(60.0, 60.0, 31.5, 23.5, 0.0).unwrap(); // corner radius ~0.66
        let d = Distortion::BrownConrady(BrownConrady::from_opencv(&[-0.3, 0.0, 0.001, 0.0]).unwrap());
        let (mx, my) = undistortion_map(&kk, &d, &kk, w, h).unwrap();
        for (i, (x, y)) in mx.iter().zip(&my).enumerate() {
            let n = kk.normalized_from_pixel((i % w) as f64, (i / w) as f64);
            let back = d.ideal_from_distorted(kk.normalized_from_pixel(*x, *y)).unwrap();
            // Newton at rounding level on values < 1
            assert!((back[0] - n[0]).abs() < 1e-12 && (back[1] - n[1]).abs() < 1e-12);
        }
    }

    #[test]
    fn folding_border_and_bad_sizes_are_refused() {
        let d = Distortion::BrownConrady(BrownConrady::from_opencv(&[-0.3, 0.0, 0.0, 0.0]).unwrap());
        let kk = Intrinsics::new(40.0, 40.0, 50.0, 50.0, 0.0).unwrap(); // border at r = 1.25 > fold
        assert!(matches!(new_intrinsics_for_undistortion(&kk, &d, 101, 101, Keep::All, 101, 101), Err(Error::Degenerate(_))));
        assert!(matches!(
            new_intrinsics_for_undistortion(&k(), &barrel(), 1, 480, Keep::All, 640, 480),
            Err(Error::InvalidArgument { .. })
        ));
        assert!(matches!(undistortion_map(&k(), &barrel(), &k(), 0, 480), Err(Error::InvalidArgument { .. })));
    }
}
