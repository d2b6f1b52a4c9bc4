//! Exact conversion of a camera into another model of the list (for camera files whose formats
//! hold different model sets). A conversion either keeps every pixel bit for bit or is refused
//! with an error naming what the target model cannot hold: never a fitted approximation.

use super::central::Camera;
use super::models::{CameraModel, PixelMap};
use super::pinhole::PinholeCamera;
use crate::distortion::Distortion;
use crate::error::{Error, Result};
use crate::lens::LensKind;

impl From<&PinholeCamera> for Camera {
    /// The camera of the one list that projects exactly as `cam`: PINHOLE without distortion,
    /// OPENCV / OPENCV5 / FULL_OPENCV / OPENCV12 / OPENCV14 for OpenCV's 4 / 5 / 8 / 12 / 14
    /// Brown-Conrady coefficients, CHAPTER_RADIAL for the chapter's model; skew and pose kept.
    fn from(cam: &PinholeCamera) -> Camera {
        let k = cam.intrinsics;
        let (model, coeffs) = match &cam.distortion {
            Distortion::None => (CameraModel::Pinhole, vec![]),
            Distortion::BrownConrady(b) => {
                let c = b.opencv_coefficients();
                let model = match c.len() {
                    4 => CameraModel::OpenCv,
                    5 => CameraModel::OpenCv5,
                    8 => CameraModel::FullOpenCv,
                    12 => CameraModel::OpenCv12,
                    _ => CameraModel::OpenCv14,
                };
                (model, c)
            }
            Distortion::ChapterRadial(r) => (CameraModel::ChapterRadial, vec![r.k1(), r.k2()]),
        };
        // the coefficients come from a valid lens and the pixel map from valid intrinsics
        Camera::from_parts(model, k, &coeffs).expect("a PinholeCamera's lens is a valid lens").with_pose(cam.cam_from_world)
    }
}

impl Camera {
    /// This camera as a camera of `target`, with the same pixel map, lens and pose, when `target`
    /// expresses it exactly: the same lens (or the pinhole lens into Brown-Conrady, whose zero
    /// coefficients are the pinhole), every coefficient `target` does not list at its default,
    /// f_x = f_y for a one-focal model, the fixed pixel map of a full image for EQUIRECTANGULAR.
    /// Otherwise an error naming the parameter `target` cannot hold.
    pub fn to_model(&self, target: CameraModel) -> Result<Camera> {
        let source = self.model();
        if target == source {
            return Ok(*self);
        }
        let cannot = |what: &str, why: String| {
            Error::invalid(what, format!("{} cannot express this {} camera exactly: {why}", target.name(), source.name()))
        };
        let (src_kind, dst_kind) = (source.lens_kind(), target.lens_kind());
        let lens_coeffs = if src_kind == dst_kind {
            self.lens().coefficients()
        } else if src_kind == LensKind::Pinhole && dst_kind == LensKind::BrownConrady {
            dst_kind.defaults().to_vec()
        } else {
            return Err(cannot("model", format!("its lens is {}, {}'s is {}", src_kind.name(), target.name(), dst_kind.name())));
        };
        let defaults = dst_kind.defaults();
        for (slot, (v, d)) in lens_coeffs.iter().zip(defaults).enumerate() {
            if !target.slots().contains(&slot) && v != d {
                // the source model's name for the coefficient where it has one (COLMAP's "k")
                let name = source
                    .slots()
                    .iter()
                    .position(|s| *s == slot)
                    .map_or(dst_kind.coefficient_names()[slot], |i| source.coefficient_names()[i]);
                return Err(cannot(name, format!("{name} = {v}, and {} has no such coefficient (it would be {d})", target.name())));
            }
        }
        let k = *self.intrinsics();
        if target.pixel_map() == PixelMap::F && k.fx != k.fy {
            return Err(cannot("fy", format!("f_x = {} and f_y = {} differ, and {} has one focal length", k.fx, k.fy, target.name())));
        }
        if target.pixel_map() == PixelMap::Size && self.model().pixel_map() != PixelMap::Size {
            // the full-image pixel map is a function of (w, h): it must reproduce f_x, f_y exactly
            let (w, h) = ((k.cx + 0.5) * 2.0, (k.cy + 0.5) * 2.0);
            let back = Camera::new(target, &[w, h])?;
            let kb = back.intrinsics();
            if kb.fx != k.fx || kb.fy != k.fy || kb.cx != k.cx || kb.cy != k.cy || k.skew != 0.0 {
                return Err(cannot(
                    "intrinsics",
                    format!(
                        "its pixel map is not the one of a full {w} x {h} equirectangular image (f_x = w / 2 pi, f_y = h / pi, centred)"
                    ),
                ));
            }
        }
        let coeffs: Vec<f64> = target.slots().iter().map(|s| lens_coeffs[*s]).collect();
        let cam = Camera::from_parts(target, k, &coeffs)?;
        Ok(cam.with_pose(self.cam_from_world))
    }

    /// The camera shifted to another pixel convention: the principal point moves by `(dx, dy)`
    /// pixels (+0.5 takes camgeom's / OpenCV's (0, 0)-centred pixels to COLMAP's, +1 to MATLAB's),
    /// so the returned camera's pixels are this camera's plus (dx, dy). A full equirectangular
    /// image's pixel map is fixed by its size: its camera becomes the equivalent LONLAT one first.
    pub fn with_pixel_offset(&self, dx: f64, dy: f64) -> Result<Camera> {
        crate::error::check_finite("dx", dx)?;
        crate::error::check_finite("dy", dy)?;
        let base = if self.model().pixel_map() == PixelMap::Size { self.to_model(CameraModel::LonLat)? } else { *self };
        let mut k = *base.intrinsics();
        k.cx += dx;
        k.cy += dy;
        let cam = Camera::from_parts(base.model(), k, &base.coefficients())?;
        Ok(cam.with_pose(self.cam_from_world))
    }
}

#[cfg(test)]
mod tests {
    use super::super::central::tests::example;
    use super::*;

    fn pixels(cam: &Camera) -> Vec<[f64; 2]> {
        let pts: Vec<[f64; 3]> = (0..50).map(|i| [(i as f64 * 0.37).sin() * 0.4, (i as f64 * 0.53).cos() * 0.3, 1.0]).collect();
        cam.pixel_from_cam(&pts, "p").unwrap().0
    }

    #[test]
    fn conversions_keep_every_pixel_or_are_refused() {
        let mut converted = 0;
        for src in CameraModel::ALL {
            let cam = example(*src);
            for dst in CameraModel::ALL {
                match cam.to_model(*dst) {
                    Ok(c) => {
                        assert_eq!(c.model(), *dst);
                        // bit for bit: the same lens coefficients and pixel map
                        let (a, b) = (pixels(&cam), pixels(&c));
                        for (p, q) in a.iter().zip(&b) {
                            assert!(p == q || (p[0].is_nan() && q[0].is_nan()), "{src:?} -> {dst:?}: {p:?} {q:?}");
                        }
                        converted += 1;
                    }
                    Err(e) => {
                        let msg = e.to_string();
                        assert!(msg.contains("cannot express"), "{src:?} -> {dst:?}: {msg}");
                    }
                }
            }
        }
        // every model into itself, plus the real cross-model conversions (pinhole into any
        // Brown-Conrady model, SIMPLE_RADIAL into RADIAL and the OPENCV ones, ...)
        assert!(converted > CameraModel::ALL.len() + 20, "{converted}");
    }

    #[test]
    fn the_refusal_names_the_coefficient() {
        let full = example(CameraModel::FullOpenCv);
        let e = full.to_model(CameraModel::OpenCv).unwrap_err().to_string();
        assert!(e.starts_with("k3: OPENCV cannot express this FULL_OPENCV camera exactly"), "{e}");
        // the first parameter that does not fit is named: p1 here, then f_y once p1, p2 are zero
        let e = example(CameraModel::OpenCv).to_model(CameraModel::Radial).unwrap_err().to_string();
        assert!(e.starts_with("p1: "), "{e}");
        let radial_only = Camera::new(CameraModel::OpenCv, &[500.0, 490.0, 319.5, 239.5, -0.2, 0.05, 0.0, 0.0]).unwrap();
        let e = radial_only.to_model(CameraModel::Radial).unwrap_err().to_string();
        assert!(e.starts_with("fy: "), "{e}");
        let e = example(CameraModel::OpenCvFisheye).to_model(CameraModel::OpenCv).unwrap_err().to_string();
        assert!(e.starts_with("model: ") && e.contains("kannala_brandt"), "{e}");
        // the pinhole goes into Brown-Conrady, never the other way with distortion
        assert!(example(CameraModel::Pinhole).to_model(CameraModel::OpenCv14).is_ok());
        assert!(example(CameraModel::OpenCv).to_model(CameraModel::Pinhole).is_err());
        // UCM is EUCM with beta = 1 both ways; EUCM with beta != 1 is not UCM
        let ucm = example(CameraModel::Ucm);
        assert_eq!(ucm.to_model(CameraModel::Eucm).unwrap().to_model(CameraModel::Ucm).unwrap(), ucm);
        assert!(example(CameraModel::Eucm).to_model(CameraModel::Ucm).unwrap_err().to_string().starts_with("beta: "));
        // an equirectangular image and its LONLAT camera, both ways
        let eq = example(CameraModel::Equirectangular);
        let ll = eq.to_model(CameraModel::LonLat).unwrap();
        assert_eq!(ll.to_model(CameraModel::Equirectangular).unwrap(), eq);
        let off = ll.with_pixel_offset(0.5, 0.5).unwrap();
        assert!(off.to_model(CameraModel::Equirectangular).is_err());
    }

    #[test]
    fn a_pinhole_camera_becomes_the_camera_of_its_lens() {
        use crate::intrinsics::Intrinsics;
        use crate::lens::brown_conrady::BrownConrady;
        use crate::lens::chapter_radial::ChapterRadial;
        let k = Intrinsics::new(500.0, 490.0, 319.5, 239.5, 0.3).unwrap();
        let pose = crate::pose::Rigid3::new(nalgebra::Matrix3::identity(), nalgebra::Vector3::new(0.1, -0.2, 0.3));
        let c14: Vec<f64> = (0..14).map(|i| 0.001 * (i as f64 + 1.0) * if i % 2 == 0 { 1.0 } else { -1.0 }).collect();
        for (d, model) in [
            (Distortion::None, CameraModel::Pinhole),
            (Distortion::BrownConrady(BrownConrady::from_opencv(&c14[..4]).unwrap()), CameraModel::OpenCv),
            (Distortion::BrownConrady(BrownConrady::from_opencv(&c14[..5]).unwrap()), CameraModel::OpenCv5),
            (Distortion::BrownConrady(BrownConrady::from_opencv(&c14[..8]).unwrap()), CameraModel::FullOpenCv),
            (Distortion::BrownConrady(BrownConrady::from_opencv(&c14[..12]).unwrap()), CameraModel::OpenCv12),
            (Distortion::BrownConrady(BrownConrady::from_opencv(&c14).unwrap()), CameraModel::OpenCv14),
            (Distortion::ChapterRadial(ChapterRadial::new(0.2, 0.02).unwrap()), CameraModel::ChapterRadial),
        ] {
            let pin = PinholeCamera::new(k, d, pose);
            let cam = Camera::from(&pin);
            assert_eq!(cam.model(), model);
            let pts: Vec<[f64; 3]> = (0..40).map(|i| [(i as f64 * 0.37).sin() * 0.4, (i as f64 * 0.53).cos() * 0.3, 1.5]).collect();
            let (a, _) = cam.project(&pts, "p").unwrap();
            for (p, q) in pts.iter().zip(&a) {
                let b = pin.project(&[*p], "p").unwrap().0[0];
                // the same lens code behind both: rounding only
                assert!((b[0] - q[0]).abs() < 1e-9 && (b[1] - q[1]).abs() < 1e-9, "{model:?} {b:?} {q:?}");
            }
        }
    }

    #[test]
    fn a_pixel_offset_shifts_every_pixel() {
        for m in CameraModel::ALL {
            let cam = example(*m);
            let off = cam.with_pixel_offset(0.5, 1.0).unwrap();
            for (p, q) in pixels(&cam).iter().zip(pixels(&off)) {
                if p[0].is_nan() {
                    continue;
                }
                // the offset is added to c_x, c_y: one rounding of a value of a few hundred px
                assert!((q[0] - p[0] - 0.5).abs() < 1e-12 && (q[1] - p[1] - 1.0).abs() < 1e-12, "{m:?}");
            }
        }
    }
}
