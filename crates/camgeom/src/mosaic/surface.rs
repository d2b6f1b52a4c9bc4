//! Canvases on a cylinder or a sphere around a rotating camera.
//!
//! Frames: the world frame is the reference camera's (X right, Y down, Z forward); image i sees
//! the direction `d` (world) at pixel `proj(K_i R_i d)`, `R_i = cam_from_world` of image i.
//! Canvas pixel (u, v) is the direction at longitude `theta = (u + u0) / f` (radians, positive
//! towards +X, 0 on the reference's optical axis) and
//! - cylinder: height `h = (v + v0) / f` on the unit cylinder about Y: `d = (sin theta, h, cos theta)`;
//! - sphere: latitude `phi = (v + v0) / f` (positive downwards): `d = (sin theta cos phi, sin phi,
//!   cos theta cos phi)`,
//!
//! with `f` the canvas's pixels per radian (by default the images' focal length, so that the
//! canvas keeps their resolution at the reference's centre).

use super::placed::Grid;
use nalgebra::{Matrix3, Vector3};

/// The surface a mosaic is projected onto.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Surface {
    /// The reference image's plane (a homography per image).
    Plane,
    /// A cylinder about the vertical (Y) axis through the camera centre.
    Cylinder,
    /// A sphere about the camera centre (longitude and latitude).
    Sphere,
}

/// How canvas pixels of a cylindrical or spherical canvas map into one image.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceMap {
    /// [`Surface::Cylinder`] or [`Surface::Sphere`].
    pub surface: Surface,
    /// Canvas pixels per radian of longitude (and of latitude, or per unit of height).
    pub pixels_per_radian: f64,
    /// Canvas pixel (u, v) is surface coordinate ((u + u0) / f, (v + v0) / f).
    pub u0: f64,
    pub v0: f64,
    /// `K_i R_i`: image pixel = proj(image_from_world * d) (K's last row must be (0, 0, 1), so
    /// that the third coordinate is the depth of the direction in the camera).
    pub image_from_world: Matrix3<f64>,
    /// Canvas pixels per source pixel at the image centre (feather weights are source-pixel
    /// distances times this).
    pub scale: f64,
}

impl SurfaceMap {
    /// The world direction of canvas point (u, v).
    pub fn direction(&self, u: f64, v: f64) -> Vector3<f64> {
        let (theta, t) = ((u + self.u0) / self.pixels_per_radian, (v + self.v0) / self.pixels_per_radian);
        match self.surface {
            Surface::Sphere => Vector3::new(theta.sin() * t.cos(), t.sin(), theta.cos() * t.cos()),
            _ => Vector3::new(theta.sin(), t, theta.cos()),
        }
    }

    /// Source points (pixels) of the grid's canvas points, row-major; NaN where the direction
    /// is behind the camera (no source point). Longitudes repeat every turn, so a canvas that
    /// wraps around needs nothing special.
    pub(crate) fn source_points(&self, grid: &Grid) -> (Vec<f64>, Vec<f64>) {
        let n = grid.width * grid.height;
        let (mut xs, mut ys) = (Vec::with_capacity(n), Vec::with_capacity(n));
        let f = self.pixels_per_radian;
        let s = grid.step as f64;
        let cols: Vec<(f64, f64)> = (0..grid.width).map(|a| ((grid.x0 as f64 + s * a as f64 + self.u0) / f).sin_cos()).collect();
        let m = &self.image_from_world;
        for b in 0..grid.height {
            let t = (grid.y0 as f64 + s * b as f64 + self.v0) / f;
            // d = (sin theta * c, y, cos theta * c): c = cos phi, y = sin phi on the sphere,
            // c = 1, y = h on the cylinder.
            let (y, c) = match self.surface {
                Surface::Sphere => t.sin_cos(),
                _ => (t, 1.0),
            };
            // M d = sin theta * c * M0 + y * M1 + cos theta * c * M2 (M's columns).
            let p1 = Vector3::new(m[(0, 1)], m[(1, 1)], m[(2, 1)]) * y;
            let (c0, c2) = (m.column(0) * c, m.column(2) * c);
            for &(st, ct) in &cols {
                let p = c0 * st + p1 + c2 * ct;
                if p.z > 0.0 {
                    let inv = 1.0 / p.z;
                    xs.push(p.x * inv);
                    ys.push(p.y * inv);
                } else {
                    xs.push(f64::NAN);
                    ys.push(f64::NAN);
                }
            }
        }
        (xs, ys)
    }
}

/// Where a cylindrical or spherical canvas lies on its surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceCanvas {
    /// [`Surface::Cylinder`] or [`Surface::Sphere`].
    pub surface: Surface,
    /// Canvas pixels per radian (see the module documentation).
    pub pixels_per_radian: f64,
    /// Canvas pixel (u, v) is surface coordinate ((u + u0) / f, (v + v0) / f).
    pub u0: f64,
    pub v0: f64,
    pub width: usize,
    pub height: usize,
    /// Whether the canvas is a full turn: then its width is exactly 2 pi f pixels and column 0
    /// follows column `width - 1`.
    pub wraps: bool,
}

/// The surface coordinates of one image's footprint: longitudes `theta` (radians, an interval
/// of at most one turn, in the image's own unwrapping around its centre's longitude; a full
/// turn when it holds a pole) and heights or latitudes `t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SurfaceFootprint {
    pub theta: (f64, f64),
    pub t: (f64, f64),
}

/// Surface coordinates of a world direction.
fn coords(surface: Surface, d: &Vector3<f64>) -> (f64, f64) {
    let r = d.x.hypot(d.z);
    let theta = d.x.atan2(d.z);
    match surface {
        Surface::Sphere => (theta, d.y.atan2(r)),
        _ => (theta, d.y / r),
    }
}

/// Points per edge sampled on an image's border: between them a border's longitude or height
/// bulges by far less than a pixel at image sizes (the bounding boxes get a pixel of margin).
const BORDER_SAMPLES: usize = 64;

/// The footprint of a `width` x `height` image with `image_from_world` (K R) on `surface`.
/// Errors (`Degenerate`, naming the image): a cylinder and an image holding the vertical
/// direction (its footprint is unbounded).
pub(crate) fn surface_footprint(
    surface: Surface,
    image_from_world: &Matrix3<f64>,
    width: usize,
    height: usize,
    index: usize,
) -> crate::Result<SurfaceFootprint> {
    let world_from_image =
        image_from_world.try_inverse().ok_or_else(|| crate::Error::degenerate(format!("image {index}: K R is singular")))?;
    let (w, h) = (width as f64 - 0.5, height as f64 - 0.5);
    let holds = |d: Vector3<f64>| {
        let p = image_from_world * d;
        p.z > 0.0 && {
            let (x, y) = (p.x / p.z, p.y / p.z);
            x >= -0.5 && x < w && y >= -0.5 && y < h
        }
    };
    let (north, south) = (holds(-Vector3::y()), holds(Vector3::y()));
    if surface == Surface::Cylinder && (north || south) {
        return Err(crate::Error::degenerate(format!(
            "image {index} sees straight up or down: its footprint on a cylinder is unbounded (use a sphere)"
        )));
    }
    let centre = world_from_image * Vector3::new((width as f64 - 1.0) / 2.0, (height as f64 - 1.0) / 2.0, 1.0);
    let (tc, _) = coords(surface, &centre);
    let (mut lo, mut hi) = ((f64::INFINITY, f64::INFINITY), (f64::NEG_INFINITY, f64::NEG_INFINITY));
    let n = BORDER_SAMPLES;
    for k in 0..n {
        let s = k as f64 / n as f64;
        for (x, y) in
            [(-0.5 + s * width as f64, -0.5), (w, -0.5 + s * height as f64), (w - s * width as f64, h), (-0.5, h - s * height as f64)]
        {
            let (th, t) = coords(surface, &(world_from_image * Vector3::new(x, y, 1.0)));
            let rel = (th - tc + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
            lo = (lo.0.min(rel), lo.1.min(t));
            hi = (hi.0.max(rel), hi.1.max(t));
        }
    }
    let pi = std::f64::consts::PI;
    if north || south {
        // Every longitude meets the image near its pole.
        return Ok(SurfaceFootprint {
            theta: (tc - pi, tc + pi),
            t: (if north { -pi / 2.0 } else { lo.1 }, if south { pi / 2.0 } else { hi.1 }),
        });
    }
    Ok(SurfaceFootprint { theta: (tc + lo.0, tc + hi.0), t: (lo.1, hi.1) })
}

/// The canvas holding every footprint at `f` pixels per radian: a full turn when the
/// longitudes leave no gap of a pixel, otherwise the arc from the end of the largest gap; and
/// each footprint's longitudes re-expressed on it (within [u0 / f, u0 / f + 2 pi) of their
/// start).
pub(crate) fn surface_canvas(
    surface: Surface,
    feet: &[SurfaceFootprint],
    f: f64,
    max_pixels: usize,
) -> crate::Result<(SurfaceCanvas, Vec<(f64, f64)>)> {
    let two_pi = 2.0 * std::f64::consts::PI;
    // Intervals as [start, start + len) with start in [0, 2 pi).
    let mut iv: Vec<(f64, f64)> = feet.iter().map(|ft| (ft.theta.0.rem_euclid(two_pi), (ft.theta.1 - ft.theta.0).min(two_pi))).collect();
    iv.sort_by(|a, b| a.0.total_cmp(&b.0));
    // The largest gap between the covered arcs (going round once).
    let (mut gap, mut gap_end) = (0.0f64, iv[0].0);
    let mut reach = iv[0].0 + iv[0].1;
    for &(s, l) in iv.iter().skip(1) {
        if s - reach > gap {
            gap = s - reach;
            gap_end = s;
        }
        reach = reach.max(s + l);
    }
    if iv[0].0 + two_pi - reach > gap {
        gap = iv[0].0 + two_pi - reach;
        gap_end = iv[0].0;
    }
    let (t0, t1) = feet.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, ft| (a.0.min(ft.t.0), a.1.max(ft.t.1)));
    let wraps = gap * f < 1.0;
    let (ppr, start, span) = if wraps {
        let w = (two_pi * f).round().max(1.0);
        // A whole number of pixels per turn; the seam behind the reference (longitude -pi).
        (w / two_pi, -std::f64::consts::PI, two_pi)
    } else {
        let start = if gap_end > std::f64::consts::PI { gap_end - two_pi } else { gap_end };
        (f, start, two_pi - gap)
    };
    let width = if wraps { (span * ppr).round() } else { (span * ppr).floor() + 1.0 };
    let height = ((t1 - t0) * ppr).floor() + 1.0;
    let fits = width * height <= max_pixels as f64;
    if !fits {
        return Err(crate::Error::invalid(
            "cam_from_world",
            format!("expected rotations giving a canvas of at most {max_pixels} pixels, got {width:.0} x {height:.0} pixels"),
        ));
    }
    let canvas = SurfaceCanvas {
        surface,
        pixels_per_radian: ppr,
        u0: start * ppr,
        v0: t0 * ppr,
        width: width as usize,
        height: height as usize,
        wraps,
    };
    let thetas = feet
        .iter()
        .map(|ft| {
            let lo = start + (ft.theta.0 - start).rem_euclid(two_pi);
            (lo, lo + (ft.theta.1 - ft.theta.0))
        })
        .collect();
    Ok((canvas, thetas))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn yaw(a: f64) -> Matrix3<f64> {
        crate::rotation::matrix_from_rvec(&[0.0, a, 0.0])
    }

    #[test]
    fn footprints_and_canvases_of_a_partial_and_a_full_turn() {
        let k = Matrix3::new(500.0, 0.0, 319.5, 0.0, 500.0, 239.5, 0.0, 0.0, 1.0);
        // The reference: its edges 320 px from the centre at f 500, atan(320 / 500) either side,
        // heights 240 / 500 (on the cylinder, the top and bottom edges' centres).
        let ft = surface_footprint(Surface::Cylinder, &k, 640, 480, 0).unwrap();
        let a = (0.64f64).atan();
        assert!((ft.theta.0 + a).abs() < 1e-12 && (ft.theta.1 - a).abs() < 1e-12, "{ft:?}");
        assert!((ft.t.0 + 0.48).abs() < 1e-12 && (ft.t.1 - 0.48).abs() < 1e-12);
        // Three views 0.5 rad apart: an arc, no wrap, starting at the first one's left edge.
        let feet: Vec<_> =
            (0..3).map(|i| surface_footprint(Surface::Cylinder, &(k * yaw(0.5 * i as f64).transpose()), 640, 480, i).unwrap()).collect();
        let (c, th) = surface_canvas(Surface::Cylinder, &feet, 500.0, 1 << 28).unwrap();
        assert!(!c.wraps);
        assert!((c.u0 / 500.0 - feet[0].theta.0).abs() < 1e-9);
        assert_eq!(c.width, ((feet[2].theta.1 - feet[0].theta.0) * 500.0).floor() as usize + 1);
        assert!((th[2].0 - feet[2].theta.0).abs() < 1e-12);
        // Eight views 45 degrees apart: a full turn of exactly round(2 pi 500) pixels.
        let feet: Vec<_> = (0..8)
            .map(|i| {
                surface_footprint(Surface::Sphere, &(k * yaw(std::f64::consts::FRAC_PI_4 * i as f64).transpose()), 640, 480, i).unwrap()
            })
            .collect();
        let (c, th) = surface_canvas(Surface::Sphere, &feet, 500.0, 1 << 28).unwrap();
        assert!(c.wraps && c.width == 3142);
        assert!((c.pixels_per_radian * 2.0 * std::f64::consts::PI - 3142.0).abs() < 1e-9);
        // Longitudes re-expressed from the seam at -pi: the one behind the reference straddles it.
        assert!(th.iter().all(|t| t.0 >= -std::f64::consts::PI - 1e-12 && t.0 < std::f64::consts::PI));
        // Looking straight up: unbounded on a cylinder, every longitude on a sphere.
        let up = k * crate::rotation::matrix_from_rvec(&[-(std::f64::consts::FRAC_PI_2 - 3e-8), 0.0, 0.0]);
        assert!(surface_footprint(Surface::Cylinder, &up, 640, 480, 3).is_err());
        let ft = surface_footprint(Surface::Sphere, &up, 640, 480, 3).unwrap();
        assert!((ft.theta.1 - ft.theta.0 - 2.0 * std::f64::consts::PI).abs() < 1e-12 && ft.t.0 == -std::f64::consts::PI / 2.0);
    }

    #[test]
    fn the_centre_column_of_the_reference_is_its_optical_axis() {
        let k = Matrix3::new(500.0, 0.0, 319.5, 0.0, 500.0, 239.5, 0.0, 0.0, 1.0);
        for surface in [Surface::Cylinder, Surface::Sphere] {
            let m = SurfaceMap { surface, pixels_per_radian: 500.0, u0: -100.0, v0: -50.0, image_from_world: k, scale: 1.0 };
            let grid = Grid { x0: 100, y0: 50, step: 1, width: 1, height: 1 };
            let (xs, ys) = m.source_points(&grid);
            assert!((xs[0] - 319.5).abs() < 1e-12 && (ys[0] - 239.5).abs() < 1e-12);
            // Half a turn away: behind the camera.
            let behind = Grid { x0: 100 + (500.0 * std::f64::consts::PI) as i64, ..grid };
            assert!(m.source_points(&behind).0[0].is_nan());
            // Along the equator the longitude is the pixel's angle from the axis.
            let right = Grid { x0: 150, ..grid };
            let (xr, yr) = m.source_points(&right);
            assert!((xr[0] - (319.5 + 500.0 * (0.1f64).tan())).abs() < 1e-9 && (yr[0] - 239.5).abs() < 1e-9);
        }
    }
}
