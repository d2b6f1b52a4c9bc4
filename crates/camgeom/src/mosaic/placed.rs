//! One image placed on the canvas: where each canvas pixel samples it, which canvas pixels it
//! may reach, and its feather weight at a canvas pixel, all computed per pixel from the image's
//! own geometry (no pass over the whole canvas), so that any tile of the canvas can be made
//! alone.

use super::area::Area;
use super::feather::distance_to_outside;
use super::surface::SurfaceMap;
use crate::image::{Image, ImageView, Pixel};
use crate::warp::{remap, warp_perspective, Border, Interpolation, RemapMaps, WarpOptions};
use crate::Result;
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

/// How canvas pixels map into the image.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Projection {
    /// A plane: `canvas_from_image` (x_canvas ~ H x_image). The footprint is the convex
    /// quadrilateral of the image's corners; `edges[k] . (u, v, 1)` is the signed distance, in
    /// canvas pixels, from canvas point (u, v) to its edge k (positive inside).
    Planar { canvas_from_image: Matrix3<f64>, edges: [[f64; 3]; 4] },
    /// A cylinder or sphere seen by a rotating camera (see [`SurfaceMap`]).
    Surface(SurfaceMap),
}

/// Canvas points `(x0 + step * a, y0 + step * b)` for `a < width`, `b < height`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Grid {
    pub x0: i64,
    pub y0: i64,
    pub step: usize,
    pub width: usize,
    pub height: usize,
}

impl Grid {
    /// Every pixel of `area` (step 1).
    pub fn of(area: &Area) -> Grid {
        Grid { x0: area.x0, y0: area.y0, step: 1, width: area.width(), height: area.height() }
    }
}

/// An image sampled on a grid of canvas points.
pub(crate) struct Samples<T> {
    /// The image's samples (all its channels) at the points; see [`Placed::sample`] for the
    /// points it does not cover.
    pub values: Image<T>,
    /// Whether the image covers the point (the warp's validity, and alpha >= half its range
    /// where alpha is read).
    pub mask: Vec<bool>,
    /// Feather weight: the distance, in canvas pixels, from the point to the edge of the
    /// footprint, plus 1/2; 0 where the point is not covered.
    pub weight: Vec<f32>,
}

/// One image on the canvas.
#[derive(Debug, Clone)]
pub(crate) struct Placed {
    pub proj: Projection,
    /// Source size in pixels.
    pub width: usize,
    pub height: usize,
    /// Whether the last channel is alpha and restricts the footprint.
    pub alpha: bool,
    /// Canvas pixels the footprint may reach (half-open, clipped to the canvas; for a canvas
    /// that wraps around, possibly beyond it on either side: see [`Placed::reaches`]).
    pub bbox: Area,
    /// Canvas width when the canvas wraps around (a full turn), else 0.
    pub wrap: i64,
    /// With alpha: the source's own feather distances (source pixels to the nearest pixel
    /// outside its alpha footprint, the image border counted as outside), and canvas pixels per
    /// source pixel at the image centre, which scales them.
    pub alpha_distance: Option<(Image<f32>, f64)>,
}

/// Largest weight given to a point (far inside any footprint): keeps f32 sums exact enough.
const WEIGHT_CAP: f32 = 1e7;

impl Placed {
    /// An image mapped to the canvas by `canvas_from_image`, with footprint corners `corners`
    /// (canvas coordinates, from [`super::canvas::footprint_corners`]) and canvas pixel box
    /// `bbox`.
    pub fn planar(canvas_from_image: Matrix3<f64>, corners: &[[f64; 2]; 4], bbox: Area, width: usize, height: usize) -> Placed {
        let area2: f64 = (0..4)
            .map(|k| {
                let (a, b) = (corners[k], corners[(k + 1) % 4]);
                a[0] * b[1] - a[1] * b[0]
            })
            .sum();
        let orient = if area2 >= 0.0 { 1.0 } else { -1.0 };
        let mut edges = [[0.0; 3]; 4];
        for (k, e) in edges.iter_mut().enumerate() {
            let (a, b) = (corners[k], corners[(k + 1) % 4]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len = dx.hypot(dy);
            // Left of the edge a -> b is inside for a counter-clockwise (in x right, y down:
            // positive area) polygon; the sign flips with the orientation.
            let (nx, ny) = if len > 0.0 { (-dy / len * orient, dx / len * orient) } else { (0.0, 0.0) };
            *e = [nx, ny, -(nx * a[0] + ny * a[1])];
        }
        Placed { proj: Projection::Planar { canvas_from_image, edges }, width, height, alpha: false, bbox, wrap: 0, alpha_distance: None }
    }

    /// An image seen through `map` (cylinder or sphere) whose footprint's columns are `u`
    /// (canvas pixels, continuous; beyond the canvas on a wrapping one) and rows `v`; `wrap`:
    /// the canvas width if it wraps around, else 0.
    pub fn surface(map: SurfaceMap, u: (f64, f64), v: (f64, f64), canvas: &Area, wrap: i64, width: usize, height: usize) -> Placed {
        // A pixel of margin: the footprint's box comes from samples of its border.
        let mut bbox = Area::new(u.0.floor() as i64 - 1, v.0.floor() as i64 - 1, u.1.ceil() as i64 + 2, v.1.ceil() as i64 + 2);
        bbox.y0 = bbox.y0.max(0);
        bbox.y1 = bbox.y1.min(canvas.y1);
        if wrap == 0 {
            bbox = bbox.intersect(canvas);
        }
        Placed { proj: Projection::Surface(map), width, height, alpha: false, bbox, wrap, alpha_distance: None }
    }

    /// Read the last channel of `img` as alpha: the footprint is restricted to alpha >= `half`,
    /// and feather weights fall to zero at its edges too.
    pub fn with_alpha<T: Pixel>(mut self, img: &ImageView<T>, half: f32) -> Placed {
        let (w, h, c) = (img.width(), img.height(), img.channels());
        let mut mask = Vec::with_capacity(w * h);
        for y in 0..h {
            mask.extend(img.row(y).chunks_exact(c).map(|p| p[c - 1].to_f32() >= half));
        }
        let d = distance_to_outside(&mask, w, h);
        let scale = self.scale_at_centre();
        self.alpha = true;
        self.alpha_distance = Some((Image::from_vec(d, w, h, 1).expect("sizes of a valid image"), scale));
        self
    }

    /// [`Placed::with_alpha`] if `img`'s last channel is alpha (2 or 4 channels with
    /// `use_alpha`) and it has not been read yet; `full_range` is the sample type's range.
    pub fn apply_alpha<T: Pixel>(&mut self, img: &ImageView<T>, use_alpha: bool, full_range: f32) {
        if self.alpha || !use_alpha || !matches!(img.channels(), 2 | 4) {
            return;
        }
        // Without alpha read yet the clone holds no distance image: it is cheap.
        *self = self.clone().with_alpha(img, 0.5 * full_range);
    }

    /// Canvas pixels per source pixel at the image centre (square root of the area ratio).
    fn scale_at_centre(&self) -> f64 {
        match &self.proj {
            Projection::Planar { canvas_from_image: m, .. } => {
                let c = Vector3::new((self.width as f64 - 1.0) / 2.0, (self.height as f64 - 1.0) / 2.0, 1.0);
                let w = (m * c).z;
                (m.determinant().abs() / (w * w * w).abs()).sqrt()
            }
            Projection::Surface(s) => s.scale,
        }
    }

    /// Whether the footprint may reach any pixel of `area` (canvas pixels).
    pub fn reaches(&self, area: &Area) -> bool {
        if self.wrap == 0 {
            return !self.bbox.intersect(area).is_empty();
        }
        self.wrapped_parts(area).iter().any(|a| !a.is_empty())
    }

    /// The part of `area` the footprint may reach: its bounding box `bbox` clipped to `area`
    /// (on a wrapped canvas, the hull of the parts reached by `bbox` shifted a turn either way).
    pub fn reach_in(&self, area: &Area) -> Area {
        if self.wrap == 0 {
            return self.bbox.intersect(area);
        }
        self.wrapped_parts(area).iter().fold(Area::EMPTY, |h, a| h.hull(a))
    }

    fn wrapped_parts(&self, area: &Area) -> [Area; 3] {
        let shift = |k: i64| Area { x0: self.bbox.x0 + k * self.wrap, x1: self.bbox.x1 + k * self.wrap, ..self.bbox };
        [shift(-1).intersect(area), shift(0).intersect(area), shift(1).intersect(area)]
    }

    /// Sample the image at the points of `grid` with `interpolation`. Points the image does not
    /// cover get, with [`Border::Transparent`], zero; with [`Border::Replicate`], its edge
    /// pixels continued outwards (zero where the point has no source at all, beyond the
    /// horizon). `weights`: compute [`Samples::weight`] (else it is empty).
    pub fn sample<T: Pixel>(
        &self,
        img: &ImageView<T>,
        grid: &Grid,
        border: Border,
        interpolation: Interpolation,
        weights: bool,
    ) -> Result<Samples<T>> {
        // All threads: a tile as large as the canvas still uses them (with tiles already in
        // parallel, the warp's rows are simply more tasks in the same pool).
        let opts = WarpOptions { interpolation, border, threads: 0, ..WarpOptions::default() };
        let n = grid.width * grid.height;
        let s = grid.step as f64;
        let (warped, source_points) = match &self.proj {
            Projection::Planar { canvas_from_image, .. } => {
                let grid_from_canvas =
                    Matrix3::new(1.0 / s, 0.0, -(grid.x0 as f64) / s, 0.0, 1.0 / s, -(grid.y0 as f64) / s, 0.0, 0.0, 1.0);
                (warp_perspective(img, &(grid_from_canvas * canvas_from_image), grid.width, grid.height, &opts)?, None)
            }
            Projection::Surface(map) => {
                let (xs, ys) = map.source_points(grid);
                let maps = RemapMaps::new(&xs, &ys, grid.width, grid.height)?;
                let warped = remap(img, &maps, &opts)?;
                (warped, Some((xs, ys)))
            }
        };
        let mut mask = warped.mask;
        let values = warped.image;
        if self.alpha {
            let half = 0.5 * full_range::<T>();
            let c = values.channels();
            for (m, px) in mask.iter_mut().zip(values.data().chunks_exact(c)) {
                *m &= px[c - 1].to_f32() >= half;
            }
        }
        let weight = if weights {
            let mut w = vec![0f32; n];
            match (&self.proj, &source_points) {
                (Projection::Planar { edges, .. }, _) => planar_weights(edges, grid, &mut w),
                (Projection::Surface(map), Some((xs, ys))) => source_weights(xs, ys, self.width, self.height, map.scale, &mut w),
                _ => unreachable!("surface projections always have source points"),
            }
            if let Some((d, scale)) = &self.alpha_distance {
                let sampled = match (&self.proj, &source_points) {
                    (Projection::Planar { canvas_from_image, .. }, _) => {
                        let g = Matrix3::new(1.0 / s, 0.0, -(grid.x0 as f64) / s, 0.0, 1.0 / s, -(grid.y0 as f64) / s, 0.0, 0.0, 1.0);
                        warp_perspective(&d.view(), &(g * canvas_from_image), grid.width, grid.height, &opts)?.image
                    }
                    (_, Some((xs, ys))) => remap(&d.view(), &RemapMaps::new(xs, ys, grid.width, grid.height)?, &opts)?.image,
                    _ => unreachable!("surface projections always have source points"),
                };
                let sc = *scale as f32;
                for (wv, dv) in w.iter_mut().zip(sampled.data()) {
                    *wv = wv.min((dv * sc).max(1e-3));
                }
            }
            for (wv, &m) in w.iter_mut().zip(&mask) {
                if !m {
                    *wv = 0.0;
                }
            }
            w
        } else {
            Vec::new()
        };
        Ok(Samples { values, mask, weight })
    }
}

/// The full range of a sample type: 1 for floats, the maximum for integers.
pub(crate) fn full_range<T: Pixel>() -> f32 {
    if T::MAX.is_finite() {
        T::MAX
    } else {
        1.0
    }
}

/// Feather weights of a planar footprint at the grid's points: the distance to the nearest edge
/// line plus 1/2 (for a footprint aligned with the pixel grid, the Euclidean distance to the
/// nearest pixel outside it), floored at a small positive value (a covered point on the edge
/// keeps some weight); callers zero the uncovered points. Four multiply-adds per point.
fn planar_weights(edges: &[[f64; 3]; 4], grid: &Grid, out: &mut [f32]) {
    let s = grid.step as i64;
    out.par_chunks_mut(grid.width).enumerate().for_each(|(b, row)| {
        let v = (grid.y0 + s * b as i64) as f64;
        let base: [f64; 4] = std::array::from_fn(|k| edges[k][1] * v + edges[k][2]);
        for (a, o) in row.iter_mut().enumerate() {
            // From the canvas column itself (exact in f64), not by steps along the row: a
            // point's weight has the same bits whichever tile or grid it is computed in.
            let u = (grid.x0 + s * a as i64) as f64;
            let d =
                (edges[0][0] * u + base[0]).min(edges[1][0] * u + base[1]).min(edges[2][0] * u + base[2]).min(edges[3][0] * u + base[3]);
            *o = ((d + 0.5) as f32).clamp(1e-3, WEIGHT_CAP);
        }
    });
}

/// Feather weights from source points: the distance, in source pixels, from each point to the
/// image's border, times `scale` canvas pixels per source pixel, plus 1/2.
fn source_weights(xs: &[f64], ys: &[f64], width: usize, height: usize, scale: f64, out: &mut [f32]) {
    let (w, h) = (width as f64 - 0.5, height as f64 - 0.5);
    for ((o, &x), &y) in out.iter_mut().zip(xs).zip(ys) {
        let d = (x + 0.5).min(w - x).min(y + 0.5).min(h - y);
        *o = if d.is_finite() { ((d * scale + 0.5) as f32).clamp(1e-3, WEIGHT_CAP) } else { 0.0 };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn translation(tx: f64, ty: f64) -> Matrix3<f64> {
        Matrix3::new(1.0, 0.0, tx, 0.0, 1.0, ty, 0.0, 0.0, 1.0)
    }

    fn placed(h: Matrix3<f64>, w: usize, hh: usize) -> Placed {
        let corners = super::super::canvas::footprint_corners(&h, w, hh, -0.5, 0).unwrap();
        Placed::planar(h, &corners, Area::new(-100, -100, 200, 200), w, hh)
    }

    #[test]
    fn planar_weights_of_an_aligned_rectangle_are_the_distance_to_the_outside() {
        let p = placed(translation(3.0, 2.0), 7, 5);
        let img = Image::<u8>::new(7, 5, 1).unwrap();
        let grid = Grid::of(&Area::new(0, 0, 12, 9));
        let s = p.sample(&img.view(), &grid, Border::Transparent, Interpolation::Bilinear, true).unwrap();
        let mask: Vec<bool> = (0..12 * 9).map(|i| (3..10).contains(&(i % 12)) && (2..7).contains(&(i / 12))).collect();
        assert_eq!(s.mask, mask);
        let edt = distance_to_outside(&mask, 12, 9);
        for (a, b) in s.weight.iter().zip(&edt) {
            // Both are integers here, up to the f64 -> f32 rounding of the edge lines.
            assert!((a - b).abs() < 1e-5, "{a} vs {b}");
        }
    }

    #[test]
    fn both_orientations_give_positive_weights_inside() {
        // A mirror flips the corners' order.
        let mirror = Matrix3::new(-1.0, 0.0, 20.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        for h in [translation(0.0, 0.0), mirror] {
            let p = placed(h, 10, 10);
            let img = Image::<u8>::new(10, 10, 1).unwrap();
            let grid = Grid::of(&Area::new(0, 0, 25, 12));
            let s = p.sample(&img.view(), &grid, Border::Transparent, Interpolation::Bilinear, true).unwrap();
            for (m, w) in s.mask.iter().zip(&s.weight) {
                assert_eq!(*m, *w > 0.0);
            }
            assert!(s.weight.contains(&5.0));
        }
    }

    #[test]
    fn a_strided_grid_samples_the_canvas_points_it_names() {
        let img = Image::from_vec((0..20 * 10).map(|i| (i % 20) as u8 * 10).collect(), 20, 10, 1).unwrap();
        let p = placed(translation(0.0, 0.0), 20, 10);
        let grid = Grid { x0: 1, y0: 0, step: 3, width: 6, height: 3 };
        let s = p.sample(&img.view(), &grid, Border::Transparent, Interpolation::Bilinear, true).unwrap();
        assert_eq!(&s.values.data()[..6], &[10, 40, 70, 100, 130, 160]);
        // Point (16, 0): 3.5 from the right edge x = 19.5, 0.5 from the top.
        assert_eq!(s.weight[5], 1.0);
    }
}
