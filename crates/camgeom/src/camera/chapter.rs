//! The chapter's camera, exactly as the chapter writes it.

use super::{chapter_flip, PinholeCamera};
use crate::batch::map_points;
use crate::distortion::{ChapterRadial, Distortion};
use crate::error::{check_finite, Error, Result};
use crate::intrinsics::Intrinsics;
use crate::pose::Rigid3;

/// The chapter's camera: p = R p_w + T (Eq. 5) in the chapter's camera frame, whose X and Y are
/// parallel to the physical image axes x, y, which run opposite to the pixel axes:
/// x = -(x_im - o_x) s_x, y = -(y_im - o_y) s_y (Eq. 3). The ideal physical image point is
/// (x, y) = f (X / Z, Y / Z) in mm, for Z > 0; pixels are M_int (X, Y, Z) with
/// M_int = [[-f_x, 0, o_x], [0, -f_y, o_y], [0, 0, 1]] (Eq. 23). With a lens, Eq. 4 relates the
/// observed (distorted) physical point (x_d, y_d) to the ideal one: x = x_d (1 + k1 r^2 + k2 r^4).
///
/// This is the standard camera with R' = D R, T' = D T, D = diag(-1, -1, 1): both give the same
/// pixels for every world point ([`Self::to_standard`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChapterCamera {
    /// f_x, f_y, o_x, o_y (and skew, 0 in the chapter) in pixels; M_int = `chapter_m_int()`.
    pub intrinsics: Intrinsics,
    /// The chapter's R, T: p = R p_w + T.
    pub cam_from_world: Rigid3,
    /// Eq. 4 in mm of the physical image plane; `None` for an ideal lens. Set only together with
    /// `pixel_size_mm` (the lens needs it to put pixels on that plane).
    pub radial: Option<ChapterRadial>,
    /// The pixel size (s_x, s_y) in mm, with f_x s_x = f_y s_y = f (the focal length in mm);
    /// `None` where only the pixel-unit intrinsics are known.
    pub pixel_size_mm: Option<[f64; 2]>,
}

impl ChapterCamera {
    /// An ideal-lens chapter camera.
    pub fn new(intrinsics: Intrinsics, cam_from_world: Rigid3) -> Self {
        ChapterCamera { intrinsics, cam_from_world, radial: None, pixel_size_mm: None }
    }

    /// From the chapter's physical parameters: focal length `f_mm`, pixel size (s_x, s_y) in mm,
    /// image centre (o_x, o_y) in pixels, Eq. 4's k1, k2 in mm^-2, mm^-4, and the pose.
    pub fn from_physical(
        f_mm: f64,
        pixel_size_mm: [f64; 2],
        center_px: [f64; 2],
        radial: Option<ChapterRadial>,
        cam_from_world: Rigid3,
    ) -> Result<Self> {
        let k = Intrinsics::from_physical(f_mm, pixel_size_mm[0], pixel_size_mm[1], center_px[0], center_px[1])?;
        let cam = ChapterCamera::new(k, cam_from_world).with_pixel_size(pixel_size_mm)?;
        match radial {
            None => Ok(cam),
            Some(m) => cam.with_radial(m, pixel_size_mm),
        }
    }

    /// The same camera on a sensor of pixel size (s_x, s_y) mm. The focal length in mm,
    /// f = f_x s_x, must equal f_y s_y (to 1e-12 relative): otherwise the pixel size does not
    /// belong to these intrinsics.
    pub fn with_pixel_size(mut self, pixel_size_mm: [f64; 2]) -> Result<Self> {
        for v in pixel_size_mm {
            check_finite("pixel_size_mm", v)?;
            if v <= 0.0 {
                return Err(Error::invalid("pixel_size_mm", format!("expected positive sizes in mm, got {pixel_size_mm:?}")));
            }
        }
        let (fx_mm, fy_mm) = (self.intrinsics.fx * pixel_size_mm[0], self.intrinsics.fy * pixel_size_mm[1]);
        if !fx_mm.is_finite() || (fx_mm - fy_mm).abs() > 1e-12 * fx_mm.max(fy_mm) {
            return Err(Error::invalid(
                "pixel_size_mm",
                format!("expected f_x s_x = f_y s_y (one focal length in mm), got {fx_mm} and {fy_mm}"),
            ));
        }
        self.pixel_size_mm = Some(pixel_size_mm);
        Ok(self)
    }

    /// The same camera with the lens of Eq. 4 (k1, k2 in mm^-2, mm^-4) on a sensor of pixel size
    /// (s_x, s_y) mm, checked as [`Self::with_pixel_size`].
    pub fn with_radial(self, radial: ChapterRadial, pixel_size_mm: [f64; 2]) -> Result<Self> {
        let mut cam = self.with_pixel_size(pixel_size_mm)?;
        cam.radial = Some(radial);
        Ok(cam)
    }

    /// The lens of Eq. 4 and the pixel size it works with, if the camera has that lens.
    pub fn radial_lens(&self) -> Option<(ChapterRadial, [f64; 2])> {
        self.radial.zip(self.pixel_size_mm)
    }

    /// The chapter's focal length in mm (f = f_x s_x), if the pixel size is known.
    pub fn focal_length_mm(&self) -> Option<f64> {
        self.pixel_size_mm.map(|s| self.intrinsics.fx * s[0])
    }

    /// M = M_int M_ext = M_int [R | T] (Eq. 21-23), ignoring the lens.
    pub fn projection_matrix(&self) -> nalgebra::Matrix3x4<f64> {
        self.intrinsics.chapter_m_int() * self.cam_from_world.matrix3x4()
    }

    /// Pixel of a chapter-frame point, computed the chapter's way: ideal physical point
    /// f (X/Z, Y/Z), Eq. 4 inverted, then x_im = o_x - x_d / s_x (M_int for skew 0).
    #[inline(always)]
    fn pixel_from_camera(&self, p: &[f64; 3]) -> Option<[f64; 2]> {
        if p[2].is_nan() || p[2] <= 0.0 {
            return None;
        }
        let (x, y) = (p[0] / p[2], p[1] / p[2]);
        let k = &self.intrinsics;
        let (xd, yd) = match &self.radial_lens() {
            None => (x, y),
            Some((m, s)) => {
                let f = k.fx * s[0];
                let d = m.distorted_from_corrected([f * x, f * y])?;
                (d[0] / f, d[1] / f)
            }
        };
        Some([k.cx - k.fx * xd - k.skew * yd, k.cy - k.fy * yd])
    }

    /// Project world points (N, 3) to pixels (N, 2); points at or behind the camera (Z <= 0 in
    /// the chapter's frame) or where Eq. 4 cannot be inverted are NaN with `false` in the mask.
    pub fn project(&self, points_world: &[[f64; 3]], arg: &str) -> Result<(Vec<[f64; 2]>, Vec<bool>)> {
        let pose = super::central::FlatPose::new(&self.cam_from_world);
        map_points(arg, points_world, |p| self.pixel_from_camera(&pose.apply(p)))
    }

    /// The standard camera giving the same pixels: R' = D R, T' = D T, D = diag(-1, -1, 1); the
    /// lens of Eq. 4 moves to normalised coordinates (k1 f^2, k2 f^4).
    pub fn to_standard(&self) -> PinholeCamera {
        let d = chapter_flip();
        let pose = Rigid3::new(d * self.cam_from_world.r, d * self.cam_from_world.t);
        let distortion = match &self.radial_lens() {
            None => Distortion::None,
            // x_n = x_mm / f: coefficients scale by f^2, f^4
            Some((m, s)) => Distortion::ChapterRadial(
                m.rescaled(1.0 / (self.intrinsics.fx * s[0])).expect("finite coefficients rescale to finite ones"),
            ),
        };
        PinholeCamera::new(self.intrinsics, distortion, pose)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn an_ideal_lens_keeps_its_focal_length_in_mm_and_pixel_size() {
        let c = ChapterCamera::from_physical(8.0, [0.005, 0.0052], [320.0, 240.0], None, Rigid3::identity()).unwrap();
        assert_eq!(c.pixel_size_mm, Some([0.005, 0.0052]));
        // f = f_x s_x = (8 / 0.005) 0.005, one rounding
        assert!((c.focal_length_mm().unwrap() - 8.0).abs() < 1e-14);
        assert!(c.radial.is_none() && c.radial_lens().is_none());
        assert!(ChapterCamera::new(c.intrinsics, Rigid3::identity()).with_pixel_size([0.005, 0.006]).is_err());
    }

    fn scene() -> Vec<[f64; 3]> {
        let mut v = Vec::new();
        for i in 0..7 {
            for j in 0..5 {
                v.push([-1.5 + 0.5 * i as f64, -1.0 + 0.5 * j as f64, 0.3 * (i + j) as f64 - 1.0]);
            }
        }
        v
    }

    #[test]
    fn chapter_and_standard_give_the_same_pixels() {
        let r = *nalgebra::Rotation3::from_euler_angles(0.2, 0.1, -0.4).matrix();
        let pose = Rigid3::new(r, Vector3::new(0.2, 0.1, 6.0));
        let radial = ChapterRadial::new(-2e-3, 5e-6).unwrap();
        for lens in [None, Some(radial)] {
            let ch = ChapterCamera::from_physical(8.0, [0.01, 0.011], [320.0, 240.0], lens, pose).unwrap();
            let st = ch.to_standard();
            let (a, oka) = ch.project(&scene(), "p").unwrap();
            let (b, okb) = st.project(&scene(), "p").unwrap();
            assert_eq!(oka, okb);
            for (p, q) in a.iter().zip(&b) {
                assert!((p[0] - q[0]).abs() < 1e-9 && (p[1] - q[1]).abs() < 1e-9, "{p:?} vs {q:?}");
            }
            let back = st.to_chapter(Some([0.01, 0.011])).unwrap();
            assert!((back.cam_from_world.r - r).abs().max() < 1e-15);
            if let (Some(m1), Some(m2)) = (back.radial, ch.radial) {
                assert!((m1.k1() - m2.k1()).abs() < 1e-15 && (m1.k2() - m2.k2()).abs() < 1e-18);
            }
        }
    }

    #[test]
    fn projection_matrix_is_m_int_m_ext() {
        let ch = ChapterCamera::new(
            Intrinsics::new(800.0, 700.0, 320.0, 240.0, 0.0).unwrap(),
            Rigid3::new(nalgebra::Matrix3::identity(), Vector3::new(0.0, 0.0, 5.0)),
        );
        let (px, ok) = ch.project(&[[1.0, 0.5, 0.0]], "p").unwrap();
        let h = ch.projection_matrix() * nalgebra::Vector4::new(1.0, 0.5, 0.0, 1.0);
        assert!(ok[0] && (px[0][0] - h.x / h.z).abs() < 1e-12 && (px[0][1] - h.y / h.z).abs() < 1e-12);
        // x = f X / Z > 0 lands left of the image centre: the pixel axes are flipped.
        assert!(px[0][0] < 320.0 && px[0][1] < 240.0);
    }

    proptest::proptest! {
        #[test]
        fn chapter_equals_standard_for_any_pose(a in -3.1f64..3.1, b in -1.5f64..1.5, g in -3.1f64..3.1,
                                                 tz in 2.0f64..20.0, k1 in -3e-3f64..3e-3,
                                                 x in -1.0f64..1.0, y in -1.0f64..1.0, z in -1.0f64..1.0) {
            let r = crate::rotation::matrix_from_chapter_angles(a, b, g);
            let pose = Rigid3::new(r, Vector3::new(0.1, -0.3, tz));
            let lens = ChapterRadial::new(k1, 1e-6).unwrap();
            let ch = ChapterCamera::from_physical(6.0, [0.005, 0.006], [640.0, 360.0], Some(lens), pose).unwrap();
            let (p, okp) = ch.project(&[[x, y, z]], "p").unwrap();
            let (q, okq) = ch.to_standard().project(&[[x, y, z]], "p").unwrap();
            proptest::prop_assert_eq!(&okp, &okq);
            if okp[0] {
                // identical arithmetic up to sign flips and the mm <-> normalised rescaling
                proptest::prop_assert!((p[0][0] - q[0][0]).abs() < 1e-9 && (p[0][1] - q[0][1]).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn inconsistent_pixel_size_is_refused() {
        let k = Intrinsics::new(800.0, 700.0, 320.0, 240.0, 0.0).unwrap();
        let m = ChapterRadial::new(-1e-3, 0.0).unwrap();
        assert!(ChapterCamera::new(k, Rigid3::identity()).with_radial(m, [0.01, 0.01]).is_err());
    }
}
