//! Vanishing points and lines (chapter section 2.2 and Question 2; section 3.2.2, point 4).
//!
//! A camera is a 3x4 matrix M = [M3 | m4] (world frame, any non-zero scale). The vanishing point
//! of a world direction d is the image of the point at infinity (d, 0): v ~ M3 d. A world line
//! projects to an image line l (homogeneous, l . (u, v, 1) = 0), and the plane through the camera
//! centre and the line (its interpretation plane) is M^T l. Image lines are returned scaled to
//! a^2 + b^2 = 1, so l . (u, v, 1) is the signed distance in pixels.

use crate::camera::kind::check_finite_camera;
use crate::error::{check_finite_points, Error, Result};
use crate::intrinsics::Intrinsics;
use nalgebra::{Matrix2, Matrix3, Matrix3x4, Vector2, Vector3, Vector4};

fn finite3(arg: &str, v: &Vector3<f64>) -> Result<()> {
    if v.iter().any(|x| !x.is_finite()) {
        return Err(Error::invalid(arg, "expected finite values"));
    }
    Ok(())
}

fn block(camera: &Matrix3x4<f64>) -> Matrix3<f64> {
    camera.fixed_view::<3, 3>(0, 0).into_owned()
}

/// Pixels of the vanishing points of world directions (N x 3, need not be unit). `mask[i]` is
/// false (pixel NaN) where the direction is parallel to the image plane (its vanishing point is
/// at infinity). A zero direction is an error. Any 3x4 camera, finite or not.
pub fn vanishing_points(camera: &Matrix3x4<f64>, directions_world: &[[f64; 3]]) -> Result<(Vec<[f64; 2]>, Vec<bool>)> {
    if camera.iter().any(|v| !v.is_finite()) {
        return Err(Error::invalid("camera", "expected a 3x4 matrix with finite entries"));
    }
    if let Some(i) = directions_world.iter().position(|d| d.iter().all(|x| *x == 0.0)) {
        return Err(Error::invalid("directions", format!("expected non-zero directions, row {i} is zero")));
    }
    let m3 = block(camera);
    crate::batch::map_points("directions", directions_world, |d| {
        let v = m3 * Vector3::from(*d);
        // w tiny against (x, y): the direction is parallel to the image plane to rounding.
        (v.z.abs() > 1e-14 * v.norm()).then(|| [v.x / v.z, v.y / v.z])
    })
}

/// Unit world directions whose vanishing points are the given pixels, chosen pointing into the
/// scene (positive depth in the camera). d ~ M3^{-1} (u, v, 1). Needs a finite camera.
pub fn directions_from_vanishing_points(camera: &Matrix3x4<f64>, pixels: &[[f64; 2]]) -> Result<Vec<[f64; 3]>> {
    let sign = check_finite_camera("camera", camera)?;
    check_finite_points("pixels", pixels)?;
    let inv = block(camera).try_inverse().expect("checked non-singular");
    Ok(pixels
        .iter()
        .map(|p| {
            // M3 d = (u, v, 1) has positive third coordinate; sign(det M3) turns that into depth.
            let d = (inv * Vector3::new(p[0], p[1], 1.0) * sign).normalize();
            [d.x, d.y, d.z]
        })
        .collect())
}

/// Scale an image line to a^2 + b^2 = 1, refusing the line at infinity.
fn unit_line(l: Vector3<f64>, what: &str) -> Result<Vector3<f64>> {
    let ab = l.x.hypot(l.y);
    // (a, b) negligible against the entries it was computed from: no finite image line.
    if !(ab > 1e-14 * l.norm()) || !ab.is_finite() {
        return Err(Error::degenerate(format!("{what}: the image line is at infinity or undefined")));
    }
    Ok(l / ab)
}

/// The image line of the world line through `point_world` with direction `direction_world`:
/// the line through the image of the point and the direction's vanishing point. Degenerate if
/// the world line passes through the camera centre (it projects to a single point).
pub fn project_line(camera: &Matrix3x4<f64>, point_world: &Vector3<f64>, direction_world: &Vector3<f64>) -> Result<Vector3<f64>> {
    if camera.iter().any(|v| !v.is_finite()) {
        return Err(Error::invalid("camera", "expected a 3x4 matrix with finite entries"));
    }
    finite3("point", point_world)?;
    finite3("direction", direction_world)?;
    if direction_world.norm() == 0.0 {
        return Err(Error::invalid("direction", "expected a non-zero direction"));
    }
    let x1 = camera * Vector4::new(point_world.x, point_world.y, point_world.z, 1.0);
    let x2 = block(camera) * direction_world;
    // The point's image vanishing against |M| |(P, 1)|: the point is the camera centre.
    let scale = camera.norm() * (1.0 + point_world.norm());
    if !(x1.norm() > 1e-12 * scale) || !(x2.norm() > 1e-12 * camera.norm() * direction_world.norm()) {
        return Err(Error::degenerate("project_line: the line passes through the camera centre"));
    }
    let l = x1.normalize().cross(&x2.normalize());
    // The two image points coincide (up to rounding): the line passes through the camera centre.
    if l.norm() < 1e-12 {
        return Err(Error::degenerate("project_line: the line passes through the camera centre"));
    }
    unit_line(l, "project_line")
}

/// The interpretation plane of an image line (a, b, c): the world plane through the camera
/// centre (for an affine camera: containing the projection direction) that projects onto it, as
/// (unit normal n, d) with n^T P_w = d.
pub fn interpretation_plane(camera: &Matrix3x4<f64>, line: &Vector3<f64>) -> Result<(Vector3<f64>, f64)> {
    if camera.iter().any(|v| !v.is_finite()) {
        return Err(Error::invalid("camera", "expected a 3x4 matrix with finite entries"));
    }
    finite3("line", line)?;
    if line.x == 0.0 && line.y == 0.0 {
        return Err(Error::invalid("line", "expected an image line with (a, b) != (0, 0)"));
    }
    let pi = camera.transpose() * line;
    let n = Vector3::new(pi[0], pi[1], pi[2]);
    let len = n.norm();
    // A normal negligible against the camera's scale: the camera is rank-deficient.
    if !(len > 1e-12 * camera.norm() * line.norm()) {
        return Err(Error::degenerate("interpretation_plane: the camera matrix maps no plane onto this line"));
    }
    Ok((n / len, -pi[3] / len))
}

/// The vanishing line (horizon) of all world planes with normal `normal_world`: l ~ M3^{-T} n,
/// scaled to a^2 + b^2 = 1. Degenerate if the planes are parallel to the image plane.
pub fn vanishing_line(camera: &Matrix3x4<f64>, normal_world: &Vector3<f64>) -> Result<Vector3<f64>> {
    check_finite_camera("camera", camera)?;
    finite3("normal", normal_world)?;
    if normal_world.norm() == 0.0 {
        return Err(Error::invalid("normal", "expected a non-zero normal"));
    }
    let inv_t = block(camera).try_inverse().expect("checked non-singular").transpose();
    unit_line(inv_t * normal_world.normalize(), "vanishing_line")
}

fn check_vps(vps: &[[f64; 2]; 3]) -> Result<()> {
    check_finite_points("vanishing_points", vps)
}

/// Focal length f and principal point (c_x, c_y), in pixels, from the vanishing points of three
/// mutually orthogonal world directions, for square pixels and zero skew: the principal point is
/// the orthocentre of the triangle of the vanishing points and f^2 = -(v1 - c) . (v2 - c).
/// Degenerate if the points are collinear, or if the triangle is not acute (no real f: the
/// points cannot come from orthogonal directions; an infinite vanishing point, a direction
/// parallel to the image plane, cannot be passed here).
pub fn intrinsics_from_vanishing_points(vps: &[[f64; 2]; 3]) -> Result<(f64, f64, f64)> {
    check_vps(vps)?;
    let [v1, v2, v3] = vps.map(Vector2::from);
    let a = Matrix2::from_rows(&[(v1 - v2).transpose(), (v2 - v3).transpose()]);
    let rhs = Vector2::new(v3.dot(&(v1 - v2)), v1.dot(&(v2 - v3)));
    let scale = (v1 - v2).norm() * (v2 - v3).norm();
    // det relative to the sides' product is sin of the angle at v2: collinear to 1e-12 rad.
    if !(a.determinant().abs() > 1e-12 * scale) {
        return Err(Error::degenerate("intrinsics_from_vanishing_points: the vanishing points are collinear"));
    }
    let c = a.try_inverse().expect("checked non-singular") * rhs;
    let f2 = -(v1 - c).dot(&(v2 - c));
    if !(f2 > 0.0) {
        return Err(Error::degenerate(
            "intrinsics_from_vanishing_points: the triangle of vanishing points is not acute, so they \
             are not the images of three orthogonal directions",
        ));
    }
    Ok((f2.sqrt(), c.x, c.y))
}

/// The rotation `cam_from_world` whose world X, Y, Z axes have the given vanishing points, for
/// known intrinsics. Columns r_i ~ K^{-1} (v_i, 1); r1 and r2 are taken pointing into the scene
/// (positive depth), r3 with the sign that makes the frame right-handed, and the result is the
/// nearest rotation (SVD). The other valid answers are R diag(s1, s2, s1 s2) for signs s1, s2,
/// which the vanishing points cannot tell apart.
pub fn rotation_from_vanishing_points(intrinsics: &Intrinsics, vps: &[[f64; 2]; 3]) -> Result<Matrix3<f64>> {
    check_vps(vps)?;
    let cols: Vec<Vector3<f64>> = vps
        .iter()
        .map(|v| {
            let n = intrinsics.normalized_from_pixel(v[0], v[1]);
            Vector3::new(n[0], n[1], 1.0).normalize()
        })
        .collect();
    let mut r3 = cols[2];
    if cols[0].cross(&cols[1]).dot(&r3) < 0.0 {
        r3 = -r3;
    }
    let m = Matrix3::from_columns(&[cols[0], cols[1], r3]);
    let svd = crate::linalg::svd(m, true, true)
        .ok_or_else(|| Error::degenerate("rotation_from_vanishing_points: the directions are not finite"))?;
    let (u, vt) = (svd.u.expect("requested"), svd.v_t.expect("requested"));
    if !(svd.singular_values.min() >= 1e-6 * svd.singular_values.max()) {
        return Err(Error::degenerate("rotation_from_vanishing_points: two vanishing points coincide"));
    }
    let r = u * vt;
    if r.determinant() < 0.0 {
        return Err(Error::degenerate("rotation_from_vanishing_points: the directions are far from orthogonal"));
    }
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{CameraKind, ProjectiveCamera};
    use crate::pose::Rigid3;
    use crate::rotation::matrix_from_rvec;

    fn cam() -> (Intrinsics, Rigid3, ProjectiveCamera) {
        let k = Intrinsics::new(700.0, 700.0, 310.0, 250.0, 0.0).unwrap();
        let pose = Rigid3::new(matrix_from_rvec(&[0.4, -0.6, 0.3]), Vector3::new(0.1, 0.2, 8.0));
        (k, pose, ProjectiveCamera::from_intrinsics_pose(&k, &pose))
    }

    #[test]
    fn vanishing_point_is_where_parallel_lines_meet() {
        let (_, _, c) = cam();
        let d = Vector3::new(1.0, 0.5, 0.3);
        let l1 = project_line(c.matrix(), &Vector3::new(0.0, 0.0, 0.0), &d).unwrap();
        let l2 = project_line(c.matrix(), &Vector3::new(1.0, -1.0, 0.5), &d).unwrap();
        let x = l1.cross(&l2);
        let (v, mask) = vanishing_points(c.matrix(), &[[d.x, d.y, d.z]]).unwrap();
        assert!(mask[0]);
        // 1e-8 px: two lines meeting at a moderate angle, pixel values ~1e3.
        assert!((x.x / x.z - v[0][0]).abs() < 1e-8 && (x.y / x.z - v[0][1]).abs() < 1e-8);
        let back = directions_from_vanishing_points(c.matrix(), &v).unwrap();
        let dn = d.normalize();
        let b = Vector3::from(back[0]);
        assert!((b - dn).norm() < 1e-12 || (b + dn).norm() < 1e-12);
    }

    #[test]
    fn interpretation_plane_contains_the_line_and_the_centre() {
        let (_, pose, c) = cam();
        let (p, d) = (Vector3::new(0.3, 0.2, -0.1), Vector3::new(-0.2, 1.0, 0.4));
        let l = project_line(c.matrix(), &p, &d).unwrap();
        let (n, dd) = interpretation_plane(c.matrix(), &l).unwrap();
        let centre = pose.origin_of_b_in_a();
        for x in [p, p + d * 3.0, centre] {
            assert!((n.dot(&x) - dd).abs() < 1e-9);
        }
    }

    #[test]
    fn focal_length_principal_point_and_rotation_from_three_orthogonal_directions() {
        let (k, pose, c) = cam();
        let (v, mask) = vanishing_points(c.matrix(), &[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]).unwrap();
        assert!(mask.iter().all(|m| *m));
        let (f, cx, cy) = intrinsics_from_vanishing_points(&[v[0], v[1], v[2]]).unwrap();
        // 1e-9 px: a 2x2 solve on pixel coordinates of ~1e3.
        assert!((f - 700.0).abs() < 1e-9 && (cx - 310.0).abs() < 1e-9 && (cy - 250.0).abs() < 1e-9);
        let r = rotation_from_vanishing_points(&k, &[v[0], v[1], v[2]]).unwrap();
        // Equal to the truth up to the documented sign ambiguity.
        let s = r.transpose() * pose.r;
        for i in 0..3 {
            assert!((s[(i, i)].abs() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn degenerate_inputs() {
        let (_, pose, c) = cam();
        let centre = pose.origin_of_b_in_a();
        assert!(matches!(project_line(c.matrix(), &centre, &Vector3::x()), Err(Error::Degenerate(_))));
        assert!(matches!(intrinsics_from_vanishing_points(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]), Err(Error::Degenerate(_))));
        // Obtuse triangle: no orthogonal triple produces it.
        assert!(matches!(intrinsics_from_vanishing_points(&[[0.0, 0.0], [100.0, 0.0], [50.0, 5.0]]), Err(Error::Degenerate(_))));
        let along_image = pose.r.row(0).transpose();
        let (v, mask) = vanishing_points(c.matrix(), &[[along_image.x, along_image.y, along_image.z]]).unwrap();
        assert!(!mask[0] && v[0][0].is_nan());
        assert!(vanishing_points(c.matrix(), &[[0.0, 0.0, 0.0]]).is_err());
        let _ = c.project(&[[0.0; 3]]).unwrap();
    }

    #[test]
    fn horizon_contains_vanishing_points_of_in_plane_directions() {
        let (_, _, c) = cam();
        let n = Vector3::new(0.2, 1.0, -0.3);
        let l = vanishing_line(c.matrix(), &n).unwrap();
        let d = n.cross(&Vector3::new(1.0, 0.0, 0.0));
        let (v, _) = vanishing_points(c.matrix(), &[[d.x, d.y, d.z]]).unwrap();
        assert!((l.dot(&Vector3::new(v[0][0], v[0][1], 1.0))).abs() < 1e-9);
    }
}
