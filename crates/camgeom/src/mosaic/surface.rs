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
        let (theta, t) = (
            (u + self.u0) / self.pixels_per_radian,
            (v + self.v0) / self.pixels_per_radian,
        );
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
        let cols: Vec<(f64, f64)> = (0..grid.width)
            .map(|a| ((grid.x0 as f64 + s * a as f64 + self.u0) / f).sin_cos())
            .collect();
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_centre_column_of_the_reference_is_its_optical_axis() {
        let k = Matrix3::new(500.0, 0.0, 319.5, 0.0, 500.0, 239.5, 0.0, 0.0, 1.0);
        for surface in [Surface::Cylinder, Surface::Sphere] {
            let m = SurfaceMap {
                surface,
                pixels_per_radian: 500.0,
                u0: -100.0,
                v0: -50.0,
                image_from_world: k,
                scale: 1.0,
            };
            let grid = Grid {
                x0: 100,
                y0: 50,
                step: 1,
                width: 1,
                height: 1,
            };
            let (xs, ys) = m.source_points(&grid);
            assert!((xs[0] - 319.5).abs() < 1e-12 && (ys[0] - 239.5).abs() < 1e-12);
            // Half a turn away: behind the camera.
            let behind = Grid {
                x0: 100 + (500.0 * std::f64::consts::PI) as i64,
                ..grid
            };
            assert!(m.source_points(&behind).0[0].is_nan());
            // Along the equator the longitude is the pixel's angle from the axis.
            let right = Grid { x0: 150, ..grid };
            let (xr, yr) = m.source_points(&right);
            assert!(
                (xr[0] - (319.5 + 500.0 * (0.1f64).tan())).abs() < 1e-9
                    && (yr[0] - 239.5).abs() < 1e-9
            );
        }
    }
}
