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
use crate::image::{ImageView, Pixel};
use crate::intrinsics::Intrinsics;
use crate::simd::Isa;
use crate::warp::{WarpOptions, Warped};
use rayon::prelude::*;
use std::mem::MaybeUninit;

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

/// Segments per source edge of the coarse border the valid view's centre is searched on: the
/// chord error (a fraction of a pixel) moves the best centre only negligibly, and the view's size
/// is then set exactly on the output's own border.
const COARSE_SEGMENTS: usize = 16;

/// Largest image side accepted (as the warp engine's).
const MAX_SIDE: usize = 1 << 20;

pub(crate) fn check_size(arg: &str, w: usize, h: usize) -> Result<()> {
    if !(2..=MAX_SIDE).contains(&w) || !(2..=MAX_SIDE).contains(&h) {
        return Err(Error::invalid(arg, format!("expected a width and height in 2..=2^20, got {w} x {h}")));
    }
    Ok(())
}

/// Points along the border of a `w x h` image's pixel-centre rectangle, clockwise from (0, 0),
/// closed (the first point is not repeated): `nx` evenly spaced along each horizontal edge and
/// `ny` along each vertical one, the corners included.
fn border_samples(w: usize, h: usize, nx: usize, ny: usize) -> Vec<[f64; 2]> {
    let (xm, ym) = ((w - 1) as f64, (h - 1) as f64);
    let (sx, sy) = (xm / nx as f64, ym / ny as f64);
    let mut v = Vec::with_capacity(2 * (nx + ny));
    v.extend((0..nx).map(|i| [i as f64 * sx, 0.0]));
    v.extend((0..ny).map(|i| [xm, i as f64 * sy]));
    v.extend((0..nx).map(|i| [xm - i as f64 * sx, ym]));
    v.extend((0..ny).map(|i| [0.0, ym - i as f64 * sy]));
    v
}

/// Pixel centres along the border of a `w x h` image, [`BORDER_SAMPLES_PER_PIXEL`] a pixel.
pub(crate) fn border_pixels(w: usize, h: usize) -> Vec<[f64; 2]> {
    border_samples(w, h, (w - 1) * BORDER_SAMPLES_PER_PIXEL, (h - 1) * BORDER_SAMPLES_PER_PIXEL)
}

/// The ideal intrinsics K' of a `out_width x out_height` undistorted view of a `width x height`
/// image taken through `intrinsics` and `distortion`, keeping all source pixels or only valid
/// output pixels (see [`Keep`]).
///
/// With [`Keep::All`] the source border (pixel centres, 4 samples per pixel) is undistorted by
/// Newton's method into ideal normalised coordinates (X/Z, Y/Z), and K' maps the bounding box of
/// that curve into the output's pixel-centre rectangle [0, out_width - 1] x [0, out_height - 1],
/// centred along the axis with slack (to 1e-4 pixel: the border is a polygon through the samples).
/// With [`Keep::Valid`] K' is the largest view of the output's shape (f'_x / f'_y = f_x / f_y)
/// inside the undistorted border: its centre is the centre of the largest square (in ideal
/// coordinates scaled to the output's shape) inside a coarse undistorted border (16 segments an
/// edge), by a compass search from the bounding-box centre and the optical axis; its size is then
/// the largest for which every pixel centre on the output's border maps (through the lens, as the
/// maps do) into the source's pixel-centre rectangle, to 1e-7 pixel. The output's border inside
/// the source makes every output pixel's source point inside it (the undistorted image of the
/// view's rectangle is bounded by that of its border).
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
    let ideal_of = |pixels: &[[f64; 2]]| -> Result<Vec<[f64; 2]>> {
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
        Ok(ideal)
    };
    // the fold check is decided once for every candidate view: all lie within 1.1 times the
    // undistorted border's radius (the size search stays within 5% of the coarse estimate)
    let fold = std::cell::Cell::new(None);
    let source_of = |nk: &Intrinsics, r_border: f64, px: &[[f64; 2]], out: &mut [[f64; 2]]| {
        let check_fold = fold.get().unwrap_or_else(|| needs_fold_check(distortion, 1.1 * r_border));
        fold.set(Some(check_fold));
        UndistortCoords { k: *intrinsics, d: *distortion, nk: *nk, check_fold, isa: Isa::best() }.points(px, out);
    };
    view_from_border((intrinsics.fx, intrinsics.fy), width, height, keep, out_width, out_height, &ideal_of, &source_of)
}

/// How a view search maps its candidates: source border pixels to ideal normalised points
/// (an error where the lens has none), and a candidate view's pixels (with the undistorted
/// border's largest ideal radius) to source pixels, NaN where the lens has none (as the maps).
pub(crate) type IdealOf<'a> = dyn Fn(&[[f64; 2]]) -> Result<Vec<[f64; 2]>> + 'a;
pub(crate) type SourceOf<'a> = dyn Fn(&Intrinsics, f64, &[[f64; 2]], &mut [[f64; 2]]) + 'a;

/// The ideal intrinsics of an `out_width x out_height` view of a `width x height` image whose
/// border pixels map to ideal normalised points by `ideal_of`, the view's f_x / f_y that of
/// `focal`, its pixels mapping back to the source by `source_of` (see
/// [`new_intrinsics_for_undistortion`]).
#[allow(clippy::too_many_arguments)]
pub(crate) fn view_from_border(
    focal: (f64, f64),
    width: usize,
    height: usize,
    keep: Keep,
    out_width: usize,
    out_height: usize,
    ideal_of: &IdealOf<'_>,
    source_of: &SourceOf<'_>,
) -> Result<Intrinsics> {
    // Scaled ideal coordinates in which the output is a square: x / W, y / H with W, H the ideal
    // extent of the output at the source's focal lengths. A square of half-size t centred at c
    // then gives f' = f / (2 t) and c'_x = (out_w - 1) / 2 (1 - c_x / t).
    let (sw, sh) = ((out_width - 1) as f64 / focal.0, (out_height - 1) as f64 / focal.1);
    let degenerate = |t: f64| {
        Error::degenerate(format!(
            "the undistorted border of the {width}x{height} image encloses no area (half-size {t:e} in ideal coordinates)"
        ))
    };
    let view = |c: [f64; 2], t: f64| {
        let (fx, fy) = (focal.0 / (2.0 * t), focal.1 / (2.0 * t));
        let cx = (out_width - 1) as f64 / 2.0 * (1.0 - c[0] / t);
        let cy = (out_height - 1) as f64 / 2.0 * (1.0 - c[1] / t);
        Intrinsics::new(fx, fy, cx, cy, 0.0)
    };
    match keep {
        Keep::All => {
            let ideal = ideal_of(&border_pixels(width, height))?;
            let poly: Vec<[f64; 2]> = ideal.iter().map(|p| [p[0] / sw, p[1] / sh]).collect();
            let (c, t) = bounding_square(&poly);
            if !t.is_finite() || t <= 1e-12 {
                return Err(degenerate(t));
            }
            view(c, t)
        }
        Keep::Valid => {
            let (nx, ny) = (COARSE_SEGMENTS.min(width - 1), COARSE_SEGMENTS.min(height - 1));
            let ideal = ideal_of(&border_samples(width, height, nx, ny))?;
            let r_border = ideal.iter().map(|p| p[0].hypot(p[1])).fold(0.0, f64::max);
            let poly: Vec<[f64; 2]> = ideal.iter().map(|p| [p[0] / sw, p[1] / sh]).collect();
            let (c, t0) = largest_inner_square(&poly);
            if !t0.is_finite() || t0 <= 1e-12 {
                return Err(degenerate(t0));
            }
            // the output's border pixel centres, every `stride`-th (the corners always)
            let (ow, oh) = (out_width, out_height);
            let ring = |stride: usize| -> Vec<[f64; 2]> {
                let (nx, ny) = ((ow - 1).div_ceil(stride), (oh - 1).div_ceil(stride));
                border_samples(ow, oh, nx, ny)
                    .into_iter()
                    .map(|p| {
                        [
                            if p[0] == (ow - 1) as f64 { p[0] } else { p[0].round() },
                            if p[1] == (oh - 1) as f64 { p[1] } else { p[1].round() },
                        ]
                    })
                    .collect()
            };
            let (xm, ym) = ((width - 1) as f64, (height - 1) as f64);
            let mut src = Vec::new();
            // how far inside the source rectangle each pixel of the view of half-size t stays
            // (negative: out; no source point: -inf)
            let mut margins = |t: f64, px: &[[f64; 2]]| -> Result<Vec<f64>> {
                let nk = view(c, t)?;
                src.resize(px.len(), [0.0; 2]);
                source_of(&nk, r_border, px, &mut src);
                Ok(src
                    .iter()
                    .map(|q| {
                        let v = q[0].min(xm - q[0]).min(q[1]).min(ym - q[1]);
                        if v.is_nan() {
                            f64::NEG_INFINITY
                        } else {
                            v
                        }
                    })
                    .collect())
            };
            let lowest = |m: &[f64]| m.iter().fold(f64::INFINITY, |a, v| a.min(*v));
            // sized on every 8th border pixel first
            let coarse = ring(8);
            let t = largest_feasible(Some(t0), t0, |t| Ok(lowest(&margins(t, &coarse)?)))?.ok_or_else(|| degenerate(t0))?;
            // then on the border pixels that can bind, checked on all of them
            let full = ring(1);
            let m = margins(t, &full)?;
            let floor = lowest(&m) + NEAR_PX;
            let mut near: Vec<[f64; 2]> = full.iter().zip(&m).filter(|(_, v)| **v <= floor).map(|(p, _)| *p).collect();
            let mut t = t;
            loop {
                t = largest_feasible(Some(t), t0, |t| Ok(lowest(&margins(t, &near)?)))?.ok_or_else(|| degenerate(t0))?;
                // a pixel outside at this size was not among the candidates: add it, size again
                let m = margins(t, &full)?;
                let out: Vec<[f64; 2]> = full.iter().zip(&m).filter(|(_, v)| **v < 0.0).map(|(p, _)| *p).collect();
                if out.is_empty() {
                    return view(c, t);
                }
                near.extend(out);
            }
        }
    }
}

/// Border pixels whose margin at the coarse size is within this (source pixels) of the lowest
/// are the candidates to bind at the final size: from the coarse size (its samples 8 pixels
/// apart on a smooth curve) to the final one the border moves by a fraction of a pixel. Every
/// border pixel is verified at the final size, and any outside joins the candidates.
const NEAR_PX: f64 = 2.0;

/// Tolerance of the valid view's size: its border is at most this far (source pixels) inside
/// the source rectangle where it touches it.
const VALID_TOLERANCE_PX: f64 = 1e-7;

/// The largest t near `start` (within 5% of `t0`) where `margin(t) >= 0`, the margin
/// decreasing in t: a bracket, then regula falsi (Illinois) to [`VALID_TOLERANCE_PX`], bisection
/// where the margin is infinite (no source point). `None` when no size is feasible.
fn largest_feasible(start: Option<f64>, t0: f64, mut margin: impl FnMut(f64) -> Result<f64>) -> Result<Option<f64>> {
    let Some(start) = start else { return Ok(None) };
    let (lo_lim, hi_lim) = (0.95 * t0, 1.05 * t0);
    let m0 = margin(start)?;
    let (mut lo, mut hi, mut mlo, mut whi);
    let mut step = 1e-3 * t0;
    if m0 >= 0.0 {
        (lo, mlo) = (start, m0);
        loop {
            let t = (lo + step).min(hi_lim);
            let m = margin(t)?;
            if m < 0.0 {
                (hi, whi) = (t, m);
                break;
            }
            (lo, mlo) = (t, m);
            if t >= hi_lim {
                return Ok(Some(lo));
            }
            step *= 4.0;
        }
    } else {
        (hi, whi) = (start, m0);
        loop {
            let t = (hi - step).max(lo_lim);
            let m = margin(t)?;
            if m >= 0.0 {
                (lo, mlo) = (t, m);
                break;
            }
            (hi, whi) = (t, m);
            if t <= lo_lim {
                return Ok(None);
            }
            step *= 4.0;
        }
    }
    // Illinois: the interpolation weights of an end kept twice are halved (the true margins
    // decide when to stop)
    let mut wlo = mlo;
    let mut side = 0i32;
    for _ in 0..60 {
        if mlo <= VALID_TOLERANCE_PX || hi - lo <= 1e-15 * hi {
            break;
        }
        let t = if wlo.is_finite() && whi.is_finite() { (lo * whi - hi * wlo) / (whi - wlo) } else { 0.5 * (lo + hi) };
        let t = if t > lo && t < hi { t } else { 0.5 * (lo + hi) };
        let m = margin(t)?;
        if m >= 0.0 {
            (lo, mlo, wlo) = (t, m, m);
            if side == 1 {
                whi *= 0.5;
            }
            side = 1;
        } else {
            (hi, whi) = (t, m);
            if side == -1 {
                wlo *= 0.5;
            }
            side = -1;
        }
    }
    Ok(Some(lo))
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

/// Lanes of [`Edges::inner_half_size`]'s loop (AVX2's four doubles).
const EDGE_LANES: usize = 4;

/// A closed polygon as its edges (poly[i], poly[i + 1]) in coordinate arrays, for a loop over
/// the edges that vectorises: padded to a multiple of [`EDGE_LANES`] with zero-length edges at
/// poly[0], which cross nothing and are no nearer than the edges ending there.
struct Edges {
    ax: Vec<f64>,
    ay: Vec<f64>,
    bx: Vec<f64>,
    by: Vec<f64>,
}

impl Edges {
    fn new(poly: &[[f64; 2]]) -> Self {
        let n = poly.len();
        let padded = n.div_ceil(EDGE_LANES) * EDGE_LANES;
        let a = |i: usize| if i < n { poly[i] } else { poly[0] };
        let b = |i: usize| if i < n { poly[(i + 1) % n] } else { poly[0] };
        Edges {
            ax: (0..padded).map(|i| a(i)[0]).collect(),
            ay: (0..padded).map(|i| a(i)[1]).collect(),
            bx: (0..padded).map(|i| b(i)[0]).collect(),
            by: (0..padded).map(|i| b(i)[1]).collect(),
        }
    }

    /// Half-size of the largest axis-aligned square centred at `c` inside the polygon (0
    /// outside): the open square contains no border point and is connected, so it lies inside
    /// iff `c` does. Branch-free over the edges, in [`EDGE_LANES`] running minima and parities
    /// (the minimum and the parity do not depend on the order): whether `c` is inside by the
    /// crossing number, and the L-infinity distance from `c` to each edge [a, b] (max(|u|, |v|)
    /// along the edge is convex and piecewise linear, so its minimum is at an end or where
    /// |u| = |v|). The polygon's points are finite, so no NaN meets the comparisons that stand in
    /// for `min`.
    #[inline(always)]
    fn inner_half_size(&self, c: [f64; 2]) -> f64 {
        let mut best = [f64::INFINITY; EDGE_LANES];
        let mut odd = [false; EDGE_LANES];
        let edges = self.ax.chunks_exact(EDGE_LANES).zip(self.ay.chunks_exact(EDGE_LANES));
        for ((ax, ay), (bx, by)) in edges.zip(self.bx.chunks_exact(EDGE_LANES).zip(self.by.chunks_exact(EDGE_LANES))) {
            for l in 0..EDGE_LANES {
                let (ax, ay, bx, by) = (ax[l], ay[l], bx[l], by[l]);
                // the crossing of the edge taken from b to a (a horizontal edge divides by zero,
                // and is not counted)
                let crosses = ((by > c[1]) != (ay > c[1])) & (c[0] < bx + (c[1] - by) * (ax - bx) / (ay - by));
                odd[l] ^= crosses;
                let (ex, ey) = (ax - c[0], ay - c[1]);
                let (dx, dy) = (bx - ax, by - ay);
                let f = |s: f64| {
                    let (u, v) = ((ex + s * dx).abs(), (ey + s * dy).abs());
                    if u > v {
                        u
                    } else {
                        v
                    }
                };
                let (f0, f1) = (f(0.0), f(1.0));
                let mut d = if f1 < f0 { f1 } else { f0 };
                // where |u| = |v| (a parallel edge divides by zero: infinite or NaN, not in [0, 1])
                for s in [(ey - ex) / (dx - dy), (-(ex + ey)) / (dx + dy)] {
                    let v = f(s);
                    d = if (0.0..=1.0).contains(&s) & (v < d) { v } else { d };
                }
                best[l] = if d < best[l] { d } else { best[l] };
            }
        }
        let best = best.iter().fold(f64::INFINITY, |m, v| m.min(*v));
        if odd.iter().fold(false, |p, o| p ^ o) {
            best
        } else {
            0.0
        }
    }
}

/// Half-size of the largest axis-aligned square centred at `c` inside the polygon (0 outside).
#[cfg(test)]
fn inner_half_size(poly: &[[f64; 2]], c: [f64; 2]) -> f64 {
    Edges::new(poly).inner_half_size(c)
}

/// The largest axis-aligned square inside the polygon: (centre, half-size), by compass search
/// (8 directions, step halved on failure) from several starts; with the AVX2 build of the edge
/// loop where the CPU has it (no fused operations: the same bits either way).
fn largest_inner_square(poly: &[[f64; 2]]) -> ([f64; 2], f64) {
    let edges = Edges::new(poly);
    #[cfg(target_arch = "x86_64")]
    if Isa::best() == Isa::Avx2 {
        // SAFETY: Isa::best is Avx2 only when the CPU has AVX2 and FMA.
        return unsafe { largest_inner_square_avx2(poly, &edges) };
    }
    largest_inner_square_body(poly, &edges)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn largest_inner_square_avx2(poly: &[[f64; 2]], edges: &Edges) -> ([f64; 2], f64) {
    largest_inner_square_body(poly, edges)
}

#[inline(always)]
fn largest_inner_square_body(poly: &[[f64; 2]], edges: &Edges) -> ([f64; 2], f64) {
    let (bbox_centre, bbox_half) = bounding_square(poly);
    let n = poly.len() as f64;
    let centroid = poly.iter().fold([0.0; 2], |s, p| [s[0] + p[0] / n, s[1] + p[1] / n]);
    let mut best = ([0.0; 2], 0.0);
    for start in [bbox_centre, centroid, [0.0, 0.0]] {
        let mut c = start;
        let mut t = edges.inner_half_size(c);
        let mut step = bbox_half / 4.0;
        // down to 1e-9 of the image: far below a pixel, so the centre is converged
        while step > 1e-9 * bbox_half {
            let mut moved = false;
            for (dx, dy) in [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0), (1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                let q = [c[0] + dx * step, c[1] + dy * step];
                let tq = edges.inner_half_size(q);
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

/// Where the output pixels of an undistorted view sample the source: each pixel centre through
/// the view's K'^-1, the lens model (closed form for Brown-Conrady; Newton inversion of Eq. 4 for
/// the chapter's radial model) and the source K; NaN where the lens has no answer (a chapter-model
/// inversion that does not converge, or a Brown-Conrady point beyond the model's fold, whose
/// distorted position undistorts back to another ideal point: the forward polynomial wraps round
/// there and would paint a ghost copy of the image). The one definition of the maps, the fused
/// undistortion and the valid view's test.
#[derive(Debug, Clone, Copy)]
pub(crate) struct UndistortCoords {
    k: Intrinsics,
    d: Distortion,
    nk: Intrinsics,
    /// Whether each point is verified by inverting it (the model is not shown one-to-one).
    check_fold: bool,
    isa: Isa,
}

impl UndistortCoords {
    /// For an `out_width x out_height` view: the fold check is skipped where the model is shown
    /// one-to-one on the disc through the view's farthest corner (which bounds every pixel's
    /// ideal radius).
    fn new(k: &Intrinsics, d: &Distortion, nk: &Intrinsics, out_width: usize, out_height: usize) -> Self {
        let (xm, ym) = ((out_width - 1) as f64, (out_height - 1) as f64);
        let r_view = [(0.0, 0.0), (xm, 0.0), (0.0, ym), (xm, ym)]
            .iter()
            .map(|&(x, y)| {
                let p = nk.normalized_from_pixel(x, y);
                p[0].hypot(p[1])
            })
            .fold(0.0, f64::max);
        UndistortCoords { k: *k, d: *d, nk: *nk, check_fold: needs_fold_check(d, r_view), isa: Isa::best() }
    }

    /// Source points of the output pixels `px` into `out` (same length).
    fn points(&self, px: &[[f64; 2]], out: &mut [[f64; 2]]) {
        let (mut xs, mut ys) = ([0.0; SOA_RUN], [0.0; SOA_RUN]);
        for (pb, ob) in px.chunks(SOA_RUN).zip(out.chunks_mut(SOA_RUN)) {
            let n = pb.len();
            for (i, p) in pb.iter().enumerate() {
                (xs[i], ys[i]) = (p[0], p[1]);
            }
            self.soa(&mut xs[..n], &mut ys[..n]);
            for (i, o) in ob.iter_mut().enumerate() {
                *o = [xs[i], ys[i]];
            }
        }
    }

    /// Source points of pixels (x0 + i, y), i < xs.len(), as two coordinate runs (the same
    /// bits as [`Self::points`] of those pixels).
    #[inline]
    fn row(&self, y: usize, x0: usize, xs: &mut [f64], ys: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if self.isa == Isa::Avx2 {
            // SAFETY: `isa` is Avx2 only when the CPU has AVX2 and FMA (Isa::best).
            unsafe { self.row_avx2(y, x0, xs, ys) };
            return;
        }
        self.row_body(y, x0, xs, ys);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn row_avx2(&self, y: usize, x0: usize, xs: &mut [f64], ys: &mut [f64]) {
        self.row_body(y, x0, xs, ys);
    }

    /// Map entries of pixels (x0 + i, y), i < mx.len(), written once as `T`: [`Self::row`]
    /// in runs of [`SOA_RUN`] pixels, converted where they are still in L1.
    #[inline]
    fn row_into<T: MapValue>(&self, y: usize, x0: usize, mx: &mut [MaybeUninit<T>], my: &mut [MaybeUninit<T>]) {
        #[cfg(target_arch = "x86_64")]
        if self.isa == Isa::Avx2 {
            // SAFETY: `isa` is Avx2 only when the CPU has AVX2 and FMA (Isa::best).
            unsafe { self.row_into_avx2(y, x0, mx, my) };
            return;
        }
        self.row_into_body(y, x0, mx, my);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn row_into_avx2<T: MapValue>(&self, y: usize, x0: usize, mx: &mut [MaybeUninit<T>], my: &mut [MaybeUninit<T>]) {
        self.row_into_body(y, x0, mx, my);
    }

    #[inline(always)]
    fn row_into_body<T: MapValue>(&self, y: usize, x0: usize, mx: &mut [MaybeUninit<T>], my: &mut [MaybeUninit<T>]) {
        let (mut xs, mut ys) = ([0.0; SOA_RUN], [0.0; SOA_RUN]);
        for (j, (ox, oy)) in mx.chunks_mut(SOA_RUN).zip(my.chunks_mut(SOA_RUN)).enumerate() {
            let k = ox.len();
            self.row_body(y, x0 + j * SOA_RUN, &mut xs[..k], &mut ys[..k]);
            for ((o, p), (q, v)) in ox.iter_mut().zip(oy.iter_mut()).zip(xs.iter().zip(&ys)) {
                o.write(T::from_f64(*q));
                p.write(T::from_f64(*v));
            }
        }
    }

    /// A row's pixels normalised with y's division done once (the operations of
    /// [`Intrinsics::normalized_from_pixel`], so the same bits), then as [`Self::soa_body`].
    #[inline(always)]
    fn row_body(&self, y: usize, x0: usize, xs: &mut [f64], ys: &mut [f64]) {
        let nk = &self.nk;
        let yn = (y as f64 - nk.cy) / nk.fy;
        for (j, (bx, by)) in xs.chunks_mut(SOA_RUN).zip(ys.chunks_mut(SOA_RUN)).enumerate() {
            let first = x0 + j * SOA_RUN;
            for (i, (x, v)) in bx.iter_mut().zip(by.iter_mut()).enumerate() {
                (*x, *v) = (((first + i) as f64 - nk.cx - nk.skew * yn) / nk.fx, yn);
            }
            self.lens_to_source(bx, by);
        }
    }

    /// Output pixels (xs[i], ys[i]) replaced by their source points, with the AVX2 build of the
    /// loop where the CPU has it (no fused operations: the same bits either way).
    #[inline]
    fn soa(&self, xs: &mut [f64], ys: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if self.isa == Isa::Avx2 {
            // SAFETY: `isa` is Avx2 only when the CPU has AVX2 and FMA (Isa::best).
            unsafe { self.soa_avx2(xs, ys) };
            return;
        }
        self.soa_body(xs, ys);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn soa_avx2(&self, xs: &mut [f64], ys: &mut [f64]) {
        self.soa_body(xs, ys);
    }

    #[inline(always)]
    fn soa_body(&self, xs: &mut [f64], ys: &mut [f64]) {
        for (bx, by) in xs.chunks_mut(SOA_RUN).zip(ys.chunks_mut(SOA_RUN)) {
            for (x, y) in bx.iter_mut().zip(by.iter_mut()) {
                let p = self.nk.normalized_from_pixel(*x, *y);
                (*x, *y) = (p[0], p[1]);
            }
            self.lens_to_source(bx, by);
        }
    }

    /// Ideal normalised points (at most [`SOA_RUN`]) replaced by their source pixels: the lens,
    /// the fold check where needed, the source K.
    #[inline(always)]
    fn lens_to_source(&self, bx: &mut [f64], by: &mut [f64]) {
        if self.check_fold {
            let n = bx.len();
            let (mut ix, mut iy) = ([0.0; SOA_RUN], [0.0; SOA_RUN]);
            ix[..n].copy_from_slice(bx);
            iy[..n].copy_from_slice(by);
            self.distort(bx, by);
            let mut dist = [[0.0; 2]; LANES];
            let mut back = [None; LANES];
            for j in (0..n).step_by(LANES) {
                let m = LANES.min(n - j);
                for i in 0..m {
                    dist[i] = [bx[j + i], by[j + i]];
                }
                self.d.ideal_from_distorted_block(&dist[..m], &mut back[..m]);
                for i in 0..m {
                    let ideal = [ix[j + i], iy[j + i]];
                    let same = back[i].is_some_and(|b| {
                        // the Newton inversion is at rounding level (1e-15 for values ~1); a
                        // point beyond the fold comes back at a different radius, far above this
                        let tol = 1e-9 * (1.0 + ideal[0].abs().max(ideal[1].abs()));
                        (b[0] - ideal[0]).abs() <= tol && (b[1] - ideal[1]).abs() <= tol
                    });
                    if !same {
                        (bx[j + i], by[j + i]) = (f64::NAN, f64::NAN);
                    }
                }
            }
        } else {
            self.distort(bx, by);
        }
        let k = &self.k;
        for (x, y) in bx.iter_mut().zip(by.iter_mut()) {
            let q = k.pixel_from_normalized(*x, *y);
            (*x, *y) = (q[0], q[1]);
        }
    }

    /// Ideal normalised points replaced by distorted ones, NaN where the lens has none.
    #[inline(always)]
    fn distort(&self, bx: &mut [f64], by: &mut [f64]) {
        match &self.d {
            Distortion::BrownConrady(m) => m.distort_in_place(bx, by),
            d => {
                for (x, y) in bx.iter_mut().zip(by.iter_mut()) {
                    let q = d.distorted_from_ideal([*x, *y]).unwrap_or([f64::NAN; 2]);
                    (*x, *y) = (q[0], q[1]);
                }
            }
        }
    }
}

/// Points handled at once by [`UndistortCoords`]' loop (in L1).
const SOA_RUN: usize = 256;

/// Whether a Brown-Conrady lens must have its points verified by inversion on the disc of ideal
/// radius `r` (not shown one-to-one there); the other models never fold inside their domain.
fn needs_fold_check(d: &Distortion, r: f64) -> bool {
    match d {
        Distortion::BrownConrady(m) => !injective_on_disc(&m.opencv_coefficients(), r),
        _ => false,
    }
}

/// A coordinate type maps are stored in: float64, or float32 (OpenCV's CV_32FC1 maps, half the
/// memory; rounding to 2^-24 relative, 6e-5 pixel at 1000 pixels).
pub trait MapValue: Copy + Send + Sync {
    fn from_f64(v: f64) -> Self;
}

impl MapValue for f64 {
    #[inline(always)]
    fn from_f64(v: f64) -> Self {
        v
    }
}

impl MapValue for f32 {
    #[inline(always)]
    fn from_f64(v: f64) -> Self {
        v as f32
    }
}

/// Columns of a row computed at once when building maps (their points stay in L1).
const MAP_RUN: usize = 256;

/// A function writing map entries of `T` for pixels (x0 + i, y), i < the slices' length.
pub(crate) trait MapRow<T>: Fn(usize, usize, &mut [MaybeUninit<T>], &mut [MaybeUninit<T>]) + Sync {}
impl<T, F: Fn(usize, usize, &mut [MaybeUninit<T>], &mut [MaybeUninit<T>]) + Sync> MapRow<T> for F {}

/// A row function computing float64 points (x0 + i, y) into two runs, as a [`MapRow`]: runs of
/// [`MAP_RUN`] columns, converted where they are still in L1.
pub(crate) fn converted<T: MapValue>(row: impl Fn(usize, usize, &mut [f64], &mut [f64]) + Sync) -> impl MapRow<T> {
    move |y, x0, mx: &mut [MaybeUninit<T>], my: &mut [MaybeUninit<T>]| {
        let (mut xs, mut ys) = ([0.0; MAP_RUN], [0.0; MAP_RUN]);
        for (j, (ox, oy)) in mx.chunks_mut(MAP_RUN).zip(my.chunks_mut(MAP_RUN)).enumerate() {
            let k = ox.len();
            row(y, x0 + j * MAP_RUN, &mut xs[..k], &mut ys[..k]);
            for ((o, p), (q, v)) in ox.iter_mut().zip(oy.iter_mut()).zip(xs.iter().zip(&ys)) {
                o.write(T::from_f64(*q));
                p.write(T::from_f64(*v));
            }
        }
    }
}

/// Two `width x height` maps filled by `row`, rows in parallel, written once (no zeroing pass
/// over the maps first).
pub(crate) fn build_maps<T: MapValue>(width: usize, height: usize, row: impl MapRow<T>) -> Result<(Vec<T>, Vec<T>)> {
    check_map_size(width, height)?;
    let n = width * height;
    let what = || format!("two {width} x {height} maps of {}-byte values", std::mem::size_of::<T>());
    crate::memory::check("size", &what, crate::memory::bytes_of::<T>(n).map(|b| 2 * b))?;
    let (mut map_x, mut map_y): (Vec<T>, Vec<T>) = (crate::memory::try_vec("size", &what, n)?, crate::memory::try_vec("size", &what, n)?);
    fill_maps(width, &row, &mut map_x.spare_capacity_mut()[..n], &mut map_y.spare_capacity_mut()[..n]);
    // SAFETY: every one of the n entries of both maps was written by `fill_maps`, and the
    // capacity is at least n.
    unsafe {
        map_x.set_len(n);
        map_y.set_len(n);
    }
    Ok((map_x, map_y))
}

/// [`build_maps`] into caller-provided maps of `width * height` entries each (for callers that
/// own the memory, e.g. arrays handed to Python), which need not be initialised: every entry is
/// written once.
pub(crate) fn build_maps_into<T: MapValue>(
    width: usize,
    height: usize,
    row: impl MapRow<T>,
    map_x: &mut [MaybeUninit<T>],
    map_y: &mut [MaybeUninit<T>],
) -> Result<()> {
    check_map_size(width, height)?;
    for (name, m) in [("map_x", map_x.len()), ("map_y", map_y.len())] {
        if m != width * height {
            return Err(Error::invalid(name, format!("expected {} entries ({width} x {height}), got {m}", width * height)));
        }
    }
    fill_maps(width, &row, map_x, map_y);
    Ok(())
}

fn check_map_size(width: usize, height: usize) -> Result<()> {
    if !(1..=MAX_SIDE).contains(&width) || !(1..=MAX_SIDE).contains(&height) {
        return Err(Error::invalid("size", format!("expected a width and height in 1..=2^20, got {width} x {height}")));
    }
    Ok(())
}

/// Every entry of both maps written, rows in parallel.
fn fill_maps<T: MapValue>(width: usize, row: &impl MapRow<T>, sx: &mut [MaybeUninit<T>], sy: &mut [MaybeUninit<T>]) {
    sx.par_chunks_mut(width).zip(sy.par_chunks_mut(width)).enumerate().for_each(|(y, (mx, my))| row(y, 0, mx, my));
}

/// Maps for undistorting an image: output pixel (x, y) of an ideal `out_width x out_height` view
/// with intrinsics `new_intrinsics` samples the distorted source at
/// `(map_x[y * out_width + x], map_y[y * out_width + x])`, in source pixels (pixel centres at
/// integer coordinates), stored as `T` (f64, or f32 with its rounding). Each output pixel centre
/// is normalised with K'^-1, distorted with the lens model (closed form for Brown-Conrady; Newton
/// inversion of Eq. 4 for the chapter's radial model) and mapped by the source K. An entry is NaN
/// where the lens model has no answer: a chapter-model inversion that does not converge, or a
/// Brown-Conrady point beyond the model's fold, whose distorted position undistorts back to
/// another ideal point (the forward polynomial wraps round there and would paint a ghost copy of
/// the image). Feed the maps to [`crate::warp::RemapMaps::new`] and [`crate::warp::remap`], or
/// undistort directly with [`undistort_image`]. Rows are computed in parallel.
pub fn undistortion_maps_as<T: MapValue>(
    intrinsics: &Intrinsics,
    distortion: &Distortion,
    new_intrinsics: &Intrinsics,
    out_width: usize,
    out_height: usize,
) -> Result<(Vec<T>, Vec<T>)> {
    if !(1..=MAX_SIDE).contains(&out_width) || !(1..=MAX_SIDE).contains(&out_height) {
        return Err(Error::invalid("size", format!("expected a width and height in 1..=2^20, got {out_width} x {out_height}")));
    }
    let coords = UndistortCoords::new(intrinsics, distortion, new_intrinsics, out_width, out_height);
    build_maps(out_width, out_height, |y, x0, mx: &mut [MaybeUninit<T>], my: &mut [MaybeUninit<T>]| coords.row_into(y, x0, mx, my))
}

/// [`undistortion_maps_as`] into caller-provided maps of `out_width * out_height` entries each
/// (uninitialised memory is fine: every entry is written once, nothing is read).
pub fn undistortion_maps_into<T: MapValue>(
    intrinsics: &Intrinsics,
    distortion: &Distortion,
    new_intrinsics: &Intrinsics,
    out_width: usize,
    out_height: usize,
    map_x: &mut [MaybeUninit<T>],
    map_y: &mut [MaybeUninit<T>],
) -> Result<()> {
    check_map_size(out_width, out_height)?;
    let coords = UndistortCoords::new(intrinsics, distortion, new_intrinsics, out_width, out_height);
    build_maps_into(
        out_width,
        out_height,
        |y, x0, mx: &mut [MaybeUninit<T>], my: &mut [MaybeUninit<T>]| coords.row_into(y, x0, mx, my),
        map_x,
        map_y,
    )
}

/// [`undistortion_maps_as`] in float64.
pub fn undistortion_map(
    intrinsics: &Intrinsics,
    distortion: &Distortion,
    new_intrinsics: &Intrinsics,
    out_width: usize,
    out_height: usize,
) -> Result<(Vec<f64>, Vec<f64>)> {
    undistortion_maps_as(intrinsics, distortion, new_intrinsics, out_width, out_height)
}

/// The undistorted `out_width x out_height` view (intrinsics `new_intrinsics`) of `src`, taken
/// through `intrinsics` and `distortion`: [`crate::warp::remap`] of the maps of
/// [`undistortion_map`], with each chunk's source points computed where they are sampled (the
/// maps are never stored). Pixels, borders and the mask as for [`crate::warp::remap`].
pub fn undistort_image<T: Pixel>(
    src: &ImageView<T>,
    intrinsics: &Intrinsics,
    distortion: &Distortion,
    new_intrinsics: &Intrinsics,
    out_width: usize,
    out_height: usize,
    opts: &WarpOptions,
) -> Result<Warped<T>> {
    if !(1..=MAX_SIDE).contains(&out_width) || !(1..=MAX_SIDE).contains(&out_height) {
        return Err(Error::invalid("size", format!("expected a width and height in 1..=2^20, got {out_width} x {out_height}")));
    }
    let coords = UndistortCoords::new(intrinsics, distortion, new_intrinsics, out_width, out_height);
    crate::warp::remap_with(src, |y, x0, xs, ys| coords.row(y, x0, xs, ys), out_width, out_height, opts)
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

    /// Every pixel centre on the border of a `w x h` view and its corners.
    fn view_border(w: usize, h: usize) -> Vec<[f64; 2]> {
        border_samples(w, h, w - 1, h - 1)
    }

    #[test]
    fn valid_view_border_and_corners_map_inside_the_source_exactly() {
        let (w, h) = (640, 480);
        let tangential = Distortion::BrownConrady(BrownConrady::from_opencv(&[-0.3, 0.08, 0.002, -0.001, 0.0]).unwrap());
        for d in [barrel(), pincushion(), tangential, Distortion::ChapterRadial(ChapterRadial::new(0.2, 0.02).unwrap())] {
            for (ow, oh) in [(w, h), (500, 500), (800, 300)] {
                let nk = new_intrinsics_for_undistortion(&k(), &d, w, h, Keep::Valid, ow, oh).unwrap();
                let coords = UndistortCoords::new(&k(), &d, &nk, ow, oh);
                let px = view_border(ow, oh);
                let mut src = vec![[0.0; 2]; px.len()];
                coords.points(&px, &mut src);
                let m = src.iter().map(|q| q[0].min(639.0 - q[0]).min(q[1]).min(479.0 - q[1])).fold(f64::INFINITY, f64::min);
                // inside with no tolerance (the size is chosen on these very points), and touching
                // the source's border to the search's tolerance
                assert!((0.0..=VALID_TOLERANCE_PX).contains(&m), "{d:?} {ow}x{oh}: margin {m}");
                // a view 1e-5 larger about the same centre (3e-3 px at the border) reaches out
                let s = 1.0 + 1e-5;
                let (hx, hy) = ((ow - 1) as f64 / 2.0, (oh - 1) as f64 / 2.0);
                let big = Intrinsics::new(nk.fx / s, nk.fy / s, (nk.cx - hx) / s + hx, (nk.cy - hy) / s + hy, 0.0).unwrap();
                UndistortCoords::new(&k(), &d, &big, ow, oh).points(&px, &mut src);
                assert!(src.iter().any(|q| !(q[0] >= 0.0 && q[0] <= 639.0 && q[1] >= 0.0 && q[1] <= 479.0)), "{d:?} {ow}x{oh}");
            }
        }
    }

    #[test]
    fn float32_maps_are_the_float64_maps_rounded() {
        let nk = Intrinsics::new(500.0, 500.0, 330.0, 250.0, 0.0).unwrap();
        let fold = Distortion::BrownConrady(BrownConrady::from_opencv(&[-0.3, 0.0, 0.001, 0.0]).unwrap());
        for d in [barrel(), fold, Distortion::ChapterRadial(ChapterRadial::new(0.2, 0.02).unwrap())] {
            let (ax, ay) = undistortion_map(&k(), &d, &nk, 700, 530).unwrap();
            let (bx, by) = undistortion_maps_as::<f32>(&k(), &d, &nk, 700, 530).unwrap();
            for (a, b) in ax.iter().chain(&ay).zip(bx.iter().chain(&by)) {
                // round to nearest: within half a float32 ulp, 2^-24 relative; NaN where NaN
                assert!((a.is_nan() && b.is_nan()) || (*b as f64 - a).abs() <= a.abs() * 2f64.powi(-24), "{a} {b}");
            }
        }
    }

    #[test]
    fn every_instruction_set_gives_the_same_map_bits() {
        let nk = Intrinsics::new(500.0, 500.0, 330.0, 250.0, 0.0).unwrap();
        let fold = Distortion::BrownConrady(BrownConrady::from_opencv(&[-0.3, 0.0, 0.001, 0.0]).unwrap());
        let rational = Distortion::BrownConrady(BrownConrady::from_opencv(&[-0.2, 0.05, 0.001, -0.002, 0.01, 0.1, -0.02, 0.003]).unwrap());
        for d in [barrel(), fold, rational] {
            let base = UndistortCoords { isa: Isa::Baseline, ..UndistortCoords::new(&k(), &d, &nk, 700, 530) };
            for isa in Isa::available() {
                let c = UndistortCoords { isa, ..base };
                for y in [0, 17, 529] {
                    let (mut ax, mut ay, mut bx, mut by) = (vec![0.0; 700], vec![0.0; 700], vec![0.0; 700], vec![0.0; 700]);
                    base.row(y, 0, &mut ax, &mut ay);
                    c.row(y, 0, &mut bx, &mut by);
                    assert!(ax.iter().chain(&ay).zip(bx.iter().chain(&by)).all(|(a, b)| a.to_bits() == b.to_bits()), "{isa:?}");
                    // the rows' shortcut (y normalised once) is the points' map, bit for bit
                    let px: Vec<[f64; 2]> = (0..700).map(|x| [x as f64, y as f64]).collect();
                    let mut pts = vec![[0.0; 2]; 700];
                    c.points(&px, &mut pts);
                    assert!(pts
                        .iter()
                        .zip(ax.iter().zip(&ay))
                        .all(|(p, (x, v))| p[0].to_bits() == x.to_bits() && p[1].to_bits() == v.to_bits()));
                }
            }
        }
    }

    #[test]
    fn fused_undistortion_is_the_remap_of_the_maps() {
        use crate::image::Image;
        use crate::warp::{remap, Border, Interpolation, RemapMaps};
        let (w, h) = (640, 480);
        let src = Image::from_vec((0..w * h * 3).map(|i| ((i * 37) % 251) as u8).collect(), w, h, 3).unwrap();
        let nk = Intrinsics::new(420.0, 420.0, 340.0, 250.0, 0.0).unwrap();
        let fold = Distortion::BrownConrady(BrownConrady::from_opencv(&[-0.3, 0.0, 0.001, 0.0]).unwrap());
        for d in [barrel(), fold, Distortion::ChapterRadial(ChapterRadial::new(0.2, 0.02).unwrap())] {
            for interpolation in [Interpolation::Bilinear, Interpolation::Bicubic] {
                let opts = WarpOptions { interpolation, border: Border::Constant, border_value: [7.0; 4], threads: 0 };
                let (mx, my) = undistortion_map(&k(), &d, &nk, 700, 500).unwrap();
                let want = remap(&src.view(), &RemapMaps::new(&mx, &my, 700, 500).unwrap(), &opts).unwrap();
                let got = undistort_image(&src.view(), &k(), &d, &nk, 700, 500, &opts).unwrap();
                // the same source points sampled by the same kernels: identical
                assert!(got.image.data() == want.image.data() && got.mask == want.mask, "{d:?}");
            }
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
