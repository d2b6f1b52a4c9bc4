//! Lens models: how a camera-frame direction becomes a point of the lens plane, which a camera's
//! pixel map (f_x, f_y, c_x, c_y, skew) then takes to pixels.
//!
//! Each model lives in one file and implements [`LensModel`]: its forward map (camera point ->
//! lens-plane point), which refuses points outside the model's valid domain (behind a perspective
//! lens, past the fold where the model stops being one-to-one); its safeguarded inverse (lens-plane
//! point -> unit ray, closed form where one exists, else Newton's method with a fold test and a
//! per-point convergence flag, from [`newton`]); and the Jacobians of the forward map with respect
//! to the point and to the coefficients.
//!
//! Two families share their first step:
//! - perspective lenses start from the normalised point (X/Z, Y/Z) (valid for Z > 0):
//!   [`perspective`];
//! - fisheye lenses start from the equidistant point theta (X, Y) / r, theta = atan2(r, Z) the
//!   angle from the optical axis (valid up to theta = pi, so fields of view beyond 180 degrees
//!   work): [`fisheye`].
//!
//! [`Lens`] is the run-time choice among the models, listed once in [`lens_list`]; code that
//! loops over points dispatches on it once, outside the loop ([`with_lens`]), and runs a loop
//! monomorphised for the model.

// `!(x > tol)` is deliberate throughout: it refuses NaN along with values out of range.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod newton;

pub mod brown_conrady;
pub mod chapter_radial;
pub mod cylindrical;
pub mod division;
pub mod double_sphere;
pub mod equirectangular;
pub mod eucm;
pub mod fov;
pub mod kannala_brandt;
pub mod latlon;
pub mod pinhole;
pub mod rad_tan_thin_prism_fisheye;
pub mod stereographic;
pub mod thin_prism_fisheye;

use crate::error::{Error, Result};

/// Most coefficients any lens has (OpenCV's 14-coefficient tilted model).
pub const MAX_COEFFS: usize = 14;

/// d (lens-plane point) / d (coefficients): two rows, one column per coefficient (columns beyond
/// the model's count are unused).
pub type CoeffJacobian = [[f64; MAX_COEFFS]; 2];

/// d (lens-plane point) / d (camera-frame point), 2 x 3.
pub type PointJacobian = [[f64; 3]; 2];

/// One lens model. Implementations are small `Copy` structs holding the coefficients and what
/// is precomputed from them (the fold bounding the valid domain).
pub trait LensModel: Copy + Send + Sync + std::fmt::Debug + PartialEq + 'static {
    /// Short lowercase name ("brown_conrady", "kannala_brandt", ...).
    const NAME: &'static str;
    /// Names of the coefficients, in the order of [`LensModel::new`] and
    /// [`LensModel::coefficients`].
    const COEFFS: &'static [&'static str];
    /// The coefficients of the lens that distorts nothing it need not (zeros, or the values that
    /// make the model the plain perspective or equidistant one).
    const DEFAULTS: &'static [f64];
    /// The model images rays beyond 90 degrees (calibration starts it from an equidistant lens
    /// rather than a pinhole).
    const WIDE: bool;
    /// Per lens-plane axis (x, y): a shift of the lens-plane point along it is exactly a turn of
    /// the camera (about its Y, X axis), as the longitude of a map projection is. A calibration
    /// cannot tell the principal point's coordinate along such an axis from the poses, so it
    /// holds it.
    const SHIFT_IS_TURN: [bool; 2] = [false, false];

    /// From coefficients in the order of [`LensModel::COEFFS`]; refuses non-finite values and
    /// values outside the model's domain, naming the coefficient.
    fn new(coefficients: &[f64]) -> Result<Self>;

    /// The coefficients, in the order of [`LensModel::COEFFS`].
    fn coefficients(&self) -> Vec<f64>;

    /// Lens-plane point of a camera-frame point (any non-zero length); `None` outside the valid
    /// domain (behind a perspective lens, past the fold).
    fn project(&self, p: &[f64; 3]) -> Option<[f64; 2]>;

    /// [`LensModel::project`] with its Jacobians: `d_point` (2 x 3) and the first
    /// `COEFFS.len()` columns of `d_coeffs` are written.
    fn project_jacobian(&self, p: &[f64; 3], d_point: &mut PointJacobian, d_coeffs: &mut CoeffJacobian) -> Option<[f64; 2]>;

    /// The unit ray (camera frame) of a lens-plane point; `None` where the inverse does not exist
    /// in the valid domain (beyond the fold, or an iteration that did not converge).
    fn unproject(&self, d: [f64; 2]) -> Option<[f64; 3]>;

    /// [`LensModel::project`] for a block of up to [`crate::batch::LANES`] points (models with a
    /// vectorised forward map override it, with the same answers).
    #[inline]
    fn project_block(&self, p: &[[f64; 3]], out: &mut [Option<[f64; 2]>]) {
        for (o, q) in out.iter_mut().zip(p) {
            *o = self.project(q);
        }
    }

    /// [`LensModel::unproject`] for a block of up to [`crate::batch::LANES`] points (models with
    /// an iterative inverse interleave the lanes).
    #[inline]
    fn unproject_block(&self, d: &[[f64; 2]], out: &mut [Option<[f64; 3]>]) {
        for (o, p) in out.iter_mut().zip(d) {
            *o = self.unproject(*p);
        }
    }

    /// The largest angle from the optical axis (radians) of a ray in the valid domain.
    fn max_angle(&self) -> f64;
}

/// Refuse a coefficient list of the wrong length or with a non-finite value.
pub(crate) fn check_coefficients(name: &str, expected: &[&str], c: &[f64]) -> Result<()> {
    if c.len() != expected.len() {
        return Err(Error::invalid(
            "coefficients",
            format!("expected {} coefficients ({}) for the {name} lens, got {}", expected.len(), expected.join(", "), c.len()),
        ));
    }
    if let Some(i) = c.iter().position(|v| !v.is_finite()) {
        return Err(Error::invalid(expected[i], format!("expected a finite coefficient, got {}", c[i])));
    }
    Ok(())
}

/// The items of [`LensModel`] of a lens with no coefficients (the ideal perspective lens and the
/// map projections): its name, whether it is wide, and the empty coefficient list it accepts.
macro_rules! no_coefficients {
    ($name:literal, wide = $wide:literal) => {
        const NAME: &'static str = $name;
        const COEFFS: &'static [&'static str] = &[];
        const DEFAULTS: &'static [f64] = &[];
        const WIDE: bool = $wide;

        fn new(c: &[f64]) -> $crate::error::Result<Self> {
            $crate::lens::check_coefficients(Self::NAME, Self::COEFFS, c)?;
            Ok(Self)
        }

        fn coefficients(&self) -> Vec<f64> {
            Vec::new()
        }
    };
}
pub(crate) use no_coefficients;

/// The normalised point (X/Z, Y/Z) and its Jacobian, for Z > 0 (`None` otherwise).
#[inline(always)]
pub fn perspective(p: &[f64; 3]) -> Option<([f64; 2], PointJacobian)> {
    if !(p[2] > 0.0) {
        return None;
    }
    let iz = 1.0 / p[2];
    let (x, y) = (p[0] * iz, p[1] * iz);
    Some(([x, y], [[iz, 0.0, -x * iz], [0.0, iz, -y * iz]]))
}

/// The normalised point (X/Z, Y/Z) for Z > 0.
#[inline(always)]
pub fn perspective_point(p: &[f64; 3]) -> Option<[f64; 2]> {
    if !(p[2] > 0.0) {
        return None;
    }
    let iz = 1.0 / p[2];
    Some([p[0] * iz, p[1] * iz])
}

/// The unit ray through the normalised point (x, y): (x, y, 1) / |(x, y, 1)|.
#[inline(always)]
pub fn ray_from_normalized(x: f64, y: f64) -> [f64; 3] {
    let n = 1.0 / (x * x + y * y + 1.0).sqrt();
    [x * n, y * n, n]
}

/// Below this ratio r / |Z| the equidistant factor theta / r is taken from its series (the
/// remainder, (r / Z)^6, is below rounding).
pub(crate) const SERIES_RATIO: f64 = 1e-4;

/// The equidistant point theta (X, Y) / r with theta = atan2(r, Z), r = |(X, Y)|, and the angle
/// theta; `None` for the zero vector and for points exactly behind on the axis (theta = pi, no
/// azimuth).
#[inline(always)]
pub fn fisheye_point(p: &[f64; 3]) -> Option<([f64; 2], f64)> {
    // sqrt of the squares, not hypot: a third of the time, and the squares of a camera-frame
    // point's coordinates are far from overflowing
    let r = (p[0] * p[0] + p[1] * p[1]).sqrt();
    let z = p[2];
    if r < SERIES_RATIO * z.abs() && z > 0.0 {
        let iz = 1.0 / z;
        let s = (r * iz) * (r * iz);
        let a = iz * (1.0 - s / 3.0 + s * s / 5.0);
        return Some(([p[0] * a, p[1] * a], r * a));
    }
    if !(r > 0.0) {
        return None;
    }
    let theta = angle_from_axis(r, z);
    let a = theta / r;
    Some(([p[0] * a, p[1] * a], theta))
}

/// Cephes' rational approximation of atan on [-0.66, 0.66]: atan(x) = x + x s P(s) / Q(s), s = x^2.
const ATAN_P: [f64; 5] = [-0.8750608600031904, -16.157537187333652, -75.00855792314705, -122.88666844901361, -64.85021904942025];
const ATAN_Q: [f64; 5] = [24.858464901423062, 165.02700983169885, 432.88106049129027, 485.3903996359137, 194.5506571482614];
/// pi/2 - fl(pi/2): the bits `FRAC_PI_2` drops, added back where the reduction subtracts from it.
const PI_2_LOW: f64 = 6.123233995736766e-17;

/// atan2(r, z) for r >= 0: the angle in [0, pi] of a ray from the optical axis. Cephes' atan
/// (range reduction to |x| <= 0.66 around 0, pi/4 and pi/2, one division choosing its numerator and
/// denominator first, a 4/5 rational) with no branches, so a loop over it vectorises and every
/// build gives the same bits; within 1 ulp of libm's atan2 (checked in the tests). NaN in, NaN out.
#[inline(always)]
pub fn angle_from_axis(r: f64, z: f64) -> f64 {
    let az = z.abs();
    let far = r > 2.414_213_562_373_095 * az;
    let mid = r > 0.66 * az;
    let num = if far {
        -az
    } else if mid {
        r - az
    } else {
        r
    };
    let den = if far {
        r
    } else if mid {
        r + az
    } else {
        az
    };
    let (base, low) = if far {
        (std::f64::consts::FRAC_PI_2, PI_2_LOW)
    } else if mid {
        (std::f64::consts::FRAC_PI_4, 0.5 * PI_2_LOW)
    } else {
        (0.0, 0.0)
    };
    let x = num / den;
    let s = x * x;
    let p = (((ATAN_P[0] * s + ATAN_P[1]) * s + ATAN_P[2]) * s + ATAN_P[3]) * s + ATAN_P[4];
    let q = ((((s + ATAN_Q[0]) * s + ATAN_Q[1]) * s + ATAN_Q[2]) * s + ATAN_Q[3]) * s + ATAN_Q[4];
    let t = base + ((x + x * (s * p / q)) + low);
    if z < 0.0 {
        std::f64::consts::PI - t
    } else {
        t
    }
}

/// [`fisheye_point`] and its Jacobian.
#[inline(always)]
pub fn fisheye(p: &[f64; 3]) -> Option<([f64; 2], f64, PointJacobian)> {
    let (x, y, z) = (p[0], p[1], p[2]);
    let r = x.hypot(y);
    // u = a (X, Y) with a = theta / r; q = (da/dr) / r and da/dZ give the Jacobian
    let (a, q, da_dz, theta) = if r < SERIES_RATIO * z.abs() && z > 0.0 {
        let iz = 1.0 / z;
        let s = (r * iz) * (r * iz);
        let a = iz * (1.0 - s / 3.0 + s * s / 5.0);
        let q = iz * iz * iz * (-2.0 / 3.0 + 4.0 / 5.0 * s);
        let da_dz = -iz * iz * (1.0 - s + s * s);
        (a, q, da_dz, r * a)
    } else {
        if !(r > 0.0) {
            return None;
        }
        let theta = r.atan2(z);
        let rho2 = r * r + z * z;
        let a = theta / r;
        let q = (z / rho2 - a) / (r * r);
        (a, q, -1.0 / rho2, theta)
    };
    let j = [[a + x * x * q, x * y * q, x * da_dz], [x * y * q, a + y * y * q, y * da_dz]];
    Some(([x * a, y * a], theta, j))
}

/// The unit ray of an equidistant point u = theta (cos phi, sin phi) (theta = |u| <= pi).
#[inline(always)]
pub fn ray_from_fisheye(u: [f64; 2], theta: f64) -> Option<[f64; 3]> {
    if !(theta <= std::f64::consts::PI) {
        return None;
    }
    let t = u[0].hypot(u[1]);
    let (s, c) = theta.sin_cos();
    if t == 0.0 {
        return Some([0.0, 0.0, 1.0]);
    }
    Some([s * u[0] / t, s * u[1] / t, c])
}

macro_rules! lens_list {
    ($($callback:ident)::+ ! $args:tt) => {
        $($callback)::+! { $args
            // Variant          type
            Pinhole(pinhole::Pinhole),
            BrownConrady(brown_conrady::BrownConrady),
            ChapterRadial(chapter_radial::ChapterRadial),
            KannalaBrandt(kannala_brandt::KannalaBrandt),
            ThinPrismFisheye(thin_prism_fisheye::ThinPrismFisheye),
            RadTanThinPrismFisheye(rad_tan_thin_prism_fisheye::RadTanThinPrismFisheye),
            Fov(fov::Fov),
            Division(division::Division),
            Eucm(eucm::Eucm),
            DoubleSphere(double_sphere::DoubleSphere),
            Equirectangular(equirectangular::Equirectangular),
            Cylindrical(cylindrical::Cylindrical),
            LatLon(latlon::LatLon),
            Stereographic(stereographic::Stereographic),
        }
    };
}
pub(crate) use lens_list;

macro_rules! define_lens_enum {
    ((()) $($variant:ident($ty:ty)),* $(,)?) => {
        /// A lens of any model, chosen at run time (one variant per lens file). Kept by value
        /// (Brown-Conrady's tilt homography makes it the largest): cameras are copied into the
        /// loops that use them, never boxed.
        #[derive(Debug, Clone, Copy, PartialEq)]
        #[allow(clippy::large_enum_variant)]
        pub enum Lens {
            $($variant($ty)),*
        }

        /// The lens models, without their coefficients.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum LensKind {
            $($variant),*
        }

        impl LensKind {
            /// Every lens model.
            pub const ALL: &'static [LensKind] = &[$(LensKind::$variant),*];

            /// The model's name ([`LensModel::NAME`]).
            pub fn name(self) -> &'static str {
                match self { $(LensKind::$variant => <$ty as LensModel>::NAME),* }
            }

            /// The model's coefficient names ([`LensModel::COEFFS`]).
            pub fn coefficient_names(self) -> &'static [&'static str] {
                match self { $(LensKind::$variant => <$ty as LensModel>::COEFFS),* }
            }

            /// The model's default coefficients ([`LensModel::DEFAULTS`]).
            pub fn defaults(self) -> &'static [f64] {
                match self { $(LensKind::$variant => <$ty as LensModel>::DEFAULTS),* }
            }

            /// [`LensModel::WIDE`].
            pub fn wide(self) -> bool {
                match self { $(LensKind::$variant => <$ty as LensModel>::WIDE),* }
            }

            /// [`LensModel::SHIFT_IS_TURN`].
            pub fn shift_is_turn(self) -> [bool; 2] {
                match self { $(LensKind::$variant => <$ty as LensModel>::SHIFT_IS_TURN),* }
            }

            /// The lens of this model with these coefficients (checked by the model).
            pub fn lens(self, coefficients: &[f64]) -> Result<Lens> {
                match self { $(LensKind::$variant => Ok(Lens::$variant(<$ty as LensModel>::new(coefficients)?))),* }
            }
        }

        impl Lens {
            /// The lens's model.
            pub fn kind(&self) -> LensKind {
                match self { $(Lens::$variant(_) => LensKind::$variant),* }
            }
        }
    };
}
lens_list!(define_lens_enum!(()));

macro_rules! dispatch_lens {
    ((($lens:expr, $l:ident, $body:expr)) $($variant:ident($ty:ty)),* $(,)?) => {
        match $lens {
            $($crate::lens::Lens::$variant($l) => $body),*
        }
    };
}
pub(crate) use dispatch_lens;

/// Run `$body` with `$l` bound to the concrete lens inside `$lens` (a `&Lens`): the body is
/// compiled once per model, so loops inside it are monomorphised.
macro_rules! with_lens {
    ($lens:expr, |$l:ident| $body:expr) => {
        $crate::lens::lens_list!($crate::lens::dispatch_lens!(($lens, $l, $body)))
    };
}
pub(crate) use with_lens;

impl Lens {
    /// The coefficients, in the order of the model's [`LensModel::COEFFS`].
    pub fn coefficients(&self) -> Vec<f64> {
        with_lens!(self, |l| l.coefficients())
    }

    /// [`LensModel::project`] (dispatching per call: use [`with_lens`] in loops).
    pub fn project(&self, p: &[f64; 3]) -> Option<[f64; 2]> {
        with_lens!(self, |l| l.project(p))
    }

    /// [`LensModel::unproject`] (dispatching per call).
    pub fn unproject(&self, d: [f64; 2]) -> Option<[f64; 3]> {
        with_lens!(self, |l| l.unproject(d))
    }

    /// [`LensModel::project_jacobian`] (dispatching per call).
    pub fn project_jacobian(&self, p: &[f64; 3], d_point: &mut PointJacobian, d_coeffs: &mut CoeffJacobian) -> Option<[f64; 2]> {
        with_lens!(self, |l| l.project_jacobian(p, d_point, d_coeffs))
    }

    /// [`LensModel::max_angle`].
    pub fn max_angle(&self) -> f64 {
        with_lens!(self, |l| l.max_angle())
    }
}

#[cfg(test)]
mod tests;
