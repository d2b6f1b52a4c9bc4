//! Rigid transforms between frames, named `b_from_a`: p_b = R p_a + T (the chapter's Eq. 5 with
//! a = world, b = camera, so `cam_from_world` is the chapter's extrinsic (R, T)).

use nalgebra::{Matrix3, Matrix3x4, Vector3};

/// A rigid transform `b_from_a`: `apply(p_a) = r * p_a + t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rigid3 {
    /// Rotation matrix (orthonormal, det +1) taking frame-a directions to frame-b directions.
    pub r: Matrix3<f64>,
    /// Translation: the origin of frame a expressed in frame b.
    pub t: Vector3<f64>,
}

impl Rigid3 {
    pub fn identity() -> Self {
        Rigid3 { r: Matrix3::identity(), t: Vector3::zeros() }
    }

    /// From (R, T) without checking R; see [`crate::rotation::check_rotation`] for checked input.
    pub fn new(r: Matrix3<f64>, t: Vector3<f64>) -> Self {
        Rigid3 { r, t }
    }

    /// p_b = R p_a + T.
    #[inline]
    pub fn apply(&self, p: &[f64; 3]) -> [f64; 3] {
        let q = self.r * Vector3::new(p[0], p[1], p[2]) + self.t;
        [q.x, q.y, q.z]
    }

    /// `a_from_b` = (R^T, -R^T T) (the chapter's Eq. 15).
    pub fn inverse(&self) -> Self {
        let rt = self.r.transpose();
        Rigid3 { r: rt, t: -(rt * self.t) }
    }

    /// `c_from_a = self (c_from_b) * other (b_from_a)`.
    pub fn compose(&self, other: &Rigid3) -> Self {
        Rigid3 { r: self.r * other.r, t: self.r * other.t + self.t }
    }

    /// Where the origin of frame b lies in frame a: -R^T T. For `cam_from_world` this is the
    /// camera centre in world coordinates.
    pub fn origin_of_b_in_a(&self) -> Vector3<f64> {
        -(self.r.transpose() * self.t)
    }

    /// [R | T] as a 3x4 matrix (the chapter's M_ext, Eq. 22).
    pub fn matrix3x4(&self) -> Matrix3x4<f64> {
        let mut m = Matrix3x4::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.r);
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.t);
        m
    }
}
