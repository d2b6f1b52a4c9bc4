//! The orthographic camera (chapter section 2.3): x = X_c, y = Y_c in the image plane, depth
//! ignored. In pixels, u = m_x X_c + c_x, v = m_y Y_c + c_y, where m_x = 1 / s_x and m_y = 1 / s_y
//! are pixels per world unit (the chapter's Eq. 3 with its pixel sizes s_x, s_y), and
//! P_c = R P_w + T. Only t_x, t_y of T enter the projection.

use super::kind::CameraKind;
use crate::error::{check_finite, Error, Result};
use crate::pose::Rigid3;
use nalgebra::Matrix3x4;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrthographicCamera {
    /// Pixels per world unit along the camera's X axis (> 0).
    pub mx: f64,
    /// Pixels per world unit along the camera's Y axis (> 0).
    pub my: f64,
    /// Pixel of the camera's optical axis, x.
    pub cx: f64,
    /// Pixel of the camera's optical axis, y.
    pub cy: f64,
    pub cam_from_world: Rigid3,
}

impl OrthographicCamera {
    pub fn new(mx: f64, my: f64, cx: f64, cy: f64, cam_from_world: Rigid3) -> Result<Self> {
        for (n, v) in [("mx", mx), ("my", my), ("cx", cx), ("cy", cy)] {
            check_finite(n, v)?;
        }
        if mx <= 0.0 || my <= 0.0 {
            return Err(Error::invalid(
                if mx <= 0.0 { "mx" } else { "my" },
                format!("expected positive pixels per world unit, got mx={mx}, my={my}"),
            ));
        }
        let cam = OrthographicCamera { mx, my, cx, cy, cam_from_world };
        // pixels per unit times a large translation can overflow: refuse an inf matrix
        if cam.matrix3x4().is_some_and(|m| m.iter().any(|v| !v.is_finite())) {
            return Err(Error::invalid(
                "T",
                format!(
                    "expected a camera matrix within the float range, got T = {:?} with mx = {mx}, my = {my}",
                    cam_from_world.t.as_slice()
                ),
            ));
        }
        Ok(cam)
    }
}

impl CameraKind for OrthographicCamera {
    fn kind(&self) -> &'static str {
        "orthographic"
    }

    fn project_point(&self, p: &[f64; 3]) -> Option<[f64; 2]> {
        let c = self.cam_from_world.apply(p);
        Some([self.mx * c[0] + self.cx, self.my * c[1] + self.cy])
    }

    fn matrix3x4(&self) -> Option<Matrix3x4<f64>> {
        let e = self.cam_from_world.matrix3x4();
        let mut m = Matrix3x4::zeros();
        for j in 0..4 {
            m[(0, j)] = self.mx * e[(0, j)];
            m[(1, j)] = self.my * e[(1, j)];
        }
        m[(0, 3)] += self.cx;
        m[(1, 3)] += self.cy;
        m[(2, 3)] = 1.0;
        Some(m)
    }

    fn parameters(&self) -> Vec<(&'static str, f64)> {
        // Depth does not reach the image, so tz is not a parameter of this model.
        let pose = self.cam_from_world.named_parameters();
        [("mx", self.mx), ("my", self.my), ("cx", self.cx), ("cy", self.cy)].into_iter().chain(pose[..5].iter().copied()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn depth_is_ignored() {
        let cam =
            OrthographicCamera::new(2.0, 3.0, 10.0, 20.0, Rigid3::new(nalgebra::Matrix3::identity(), Vector3::new(1.0, 1.0, 5.0))).unwrap();
        assert_eq!(cam.project_point(&[1.0, 2.0, 3.0]), Some([14.0, 29.0]));
        assert_eq!(cam.project_point(&[1.0, 2.0, -300.0]), Some([14.0, 29.0]));
        assert!(OrthographicCamera::new(0.0, 1.0, 0.0, 0.0, Rigid3::identity()).is_err());
    }
}
