//! Undistortion for every camera model: a distorted image of one camera resampled as another
//! camera with the same centre sees it. The target is any camera: a pinhole view (chosen to keep
//! every source pixel or only valid ones, or of a chosen field of view), or a lon-lat
//! (equirectangular) or cylindrical view for lenses wider than a pinhole can show. The maps feed
//! the warp engine's remap ([`crate::warp::remap`]).
//!
//! Conventions: pixel (0, 0) is the centre of the top-left pixel. The target's pose relative to
//! the source's is its own `cam_from_world` against the source's (both about the same centre; only
//! the rotation is used): identity poses give the same viewing direction.

use super::undistort_map::{build_maps, build_maps_into, check_size, converted, view_from_border, Keep, MapValue};
use super::{Camera, CameraModel};
use crate::error::{Error, Result};
use crate::image::{ImageView, Pixel};
use crate::intrinsics::Intrinsics;
use crate::warp::{WarpOptions, Warped};

/// Rays closer than this to the image plane (z of the unit ray, about 87 degrees off the axis)
/// have no usable pinhole image: a pinhole view of them is refused.
const MIN_Z: f64 = 0.05;

/// The source points of destination pixels (x0 + i, y), i < xs.len(): each pixel's ray of `dst`,
/// rotated by `rot` (src_from_dst; `None` for the identity), projected by `src`; NaN where the
/// destination pixel has no ray or the ray lies outside the source lens's valid domain.
fn reproject_row(src: &Camera, dst: &Camera, rot: Option<&nalgebra::Matrix3<f64>>, y: usize, x0: usize, xs: &mut [f64], ys: &mut [f64]) {
    const RUN: usize = 64;
    let (mut px, mut rays, mut out) = ([[0.0; 2]; RUN], [[0.0; 3]; RUN], [[0.0; 2]; RUN]);
    let (mut ok, mut sok) = ([false; RUN], [false; RUN]);
    for (j, (bx, by)) in xs.chunks_mut(RUN).zip(ys.chunks_mut(RUN)).enumerate() {
        let k = bx.len();
        for (i, p) in px[..k].iter_mut().enumerate() {
            *p = [(x0 + j * RUN + i) as f64, y as f64];
        }
        // the buffers have the pixels' length: these calls cannot fail, and a failure would
        // leave every point NaN
        let fine = dst.ray_from_pixel_into(&px[..k], &mut rays[..k], &mut ok[..k], "pixels").is_ok();
        for (r, o) in rays[..k].iter_mut().zip(&ok[..k]) {
            if !*o {
                // a stand-in the source refuses: the entry becomes NaN below
                *r = [0.0, 0.0, 0.0];
            } else if let Some(rot) = rot {
                let v = rot * nalgebra::Vector3::from(*r);
                *r = [v.x, v.y, v.z];
            }
        }
        let fine = fine && src.pixel_from_cam_into(&rays[..k], &mut out[..k], &mut sok[..k], "rays").is_ok();
        for i in 0..k {
            let p = if fine && ok[i] && sok[i] { out[i] } else { [f64::NAN; 2] };
            bx[i] = p[0];
            by[i] = p[1];
        }
    }
}

/// src_from_dst = R_src R_dst^T, `None` when it is the identity.
fn relative_rotation(src: &Camera, dst: &Camera) -> Option<nalgebra::Matrix3<f64>> {
    let rot = src.cam_from_world.r * dst.cam_from_world.r.transpose();
    ((rot - nalgebra::Matrix3::identity()).amax() != 0.0).then_some(rot)
}

/// Maps from `dst`'s pixels to `src`'s: destination pixel (x, y) of a `width x height` image
/// samples the source at `(map_x[y * width + x], map_y[y * width + x])`, the source pixel of the
/// destination pixel's ray (rotated by src_from_dst = R_src R_dst^T), stored as `T` (f64, or f32
/// with its rounding). NaN where the destination pixel has no ray or the ray lies outside the
/// source lens's valid domain. Rows in parallel.
pub fn reprojection_maps_as<T: MapValue>(src: &Camera, dst: &Camera, width: usize, height: usize) -> Result<(Vec<T>, Vec<T>)> {
    if !(1..=(1 << 20)).contains(&width) || !(1..=(1 << 20)).contains(&height) {
        return Err(Error::invalid("out_size", format!("expected a width and height in 1..=2^20, got {width} x {height}")));
    }
    let rot = relative_rotation(src, dst);
    build_maps(width, height, converted(|y, x0, xs: &mut [f64], ys: &mut [f64]| reproject_row(src, dst, rot.as_ref(), y, x0, xs, ys)))
}

/// [`reprojection_maps_as`] into caller-provided maps of `width * height` entries each
/// (uninitialised memory is fine: every entry is written once, nothing is read).
pub fn reprojection_maps_into<T: MapValue>(
    src: &Camera,
    dst: &Camera,
    width: usize,
    height: usize,
    map_x: &mut [std::mem::MaybeUninit<T>],
    map_y: &mut [std::mem::MaybeUninit<T>],
) -> Result<()> {
    if !(1..=(1 << 20)).contains(&width) || !(1..=(1 << 20)).contains(&height) {
        return Err(Error::invalid("out_size", format!("expected a width and height in 1..=2^20, got {width} x {height}")));
    }
    let rot = relative_rotation(src, dst);
    build_maps_into(
        width,
        height,
        converted(|y, x0, xs: &mut [f64], ys: &mut [f64]| reproject_row(src, dst, rot.as_ref(), y, x0, xs, ys)),
        map_x,
        map_y,
    )
}

/// [`reprojection_maps_as`] in float64.
pub fn reprojection_maps(src: &Camera, dst: &Camera, width: usize, height: usize) -> Result<(Vec<f64>, Vec<f64>)> {
    reprojection_maps_as(src, dst, width, height)
}

/// `image` (taken with `src`) as `dst` sees it, `width x height`: [`crate::warp::remap`] of the
/// maps of [`reprojection_maps`], each chunk's source points computed where they are sampled
/// (the maps are never stored).
pub fn reproject_image<T: Pixel>(
    image: &ImageView<T>,
    src: &Camera,
    dst: &Camera,
    width: usize,
    height: usize,
    opts: &WarpOptions,
) -> Result<Warped<T>> {
    if !(1..=(1 << 20)).contains(&width) || !(1..=(1 << 20)).contains(&height) {
        return Err(Error::invalid("out_size", format!("expected a width and height in 1..=2^20, got {width} x {height}")));
    }
    let rot = relative_rotation(src, dst);
    crate::warp::remap_with(image, |y, x0, xs, ys| reproject_row(src, dst, rot.as_ref(), y, x0, xs, ys), width, height, opts)
}

/// The pinhole view (model PINHOLE, no skew, the source's f_x / f_y) of a `width x height`
/// image taken through `src`, keeping all source pixels or only valid output pixels (see
/// [`Keep`]), at `out_width x out_height`; pose the source's. The border of the source image is
/// unprojected through the source's own lens; a border reaching within ~3 degrees of the image
/// plane (or beyond it: a fisheye) has no pinhole view of the whole image, and is refused (choose a
/// field of view with [`pinhole_view_fov`], or a lon-lat or cylindrical target).
pub fn pinhole_view(src: &Camera, width: usize, height: usize, keep: Keep, out_width: usize, out_height: usize) -> Result<Camera> {
    check_size("image_size", width, height)?;
    check_size("out_size", out_width, out_height)?;
    let ideal_of = |pixels: &[[f64; 2]]| -> Result<Vec<[f64; 2]>> {
        let (rays, ok) = src.ray_from_pixel(pixels, "image_size")?;
        if let Some(i) = ok.iter().zip(&rays).position(|(o, r)| !*o || r[2] <= MIN_Z) {
            return Err(Error::degenerate(format!(
                "the border of the {width}x{height} image has no pinhole view (pixel ({}, {}) {}): choose a field of view, or a lon-lat or cylindrical view",
                pixels[i][0],
                pixels[i][1],
                if ok[i] { "looks within 3 degrees of the image plane or behind it" } else { "has no ray: the lens folds inside the image" }
            )));
        }
        Ok(rays.iter().map(|r| [r[0] / r[2], r[1] / r[2]]).collect())
    };
    // a candidate pinhole view's pixels, through its rays, to the source's pixels (as the maps)
    let source_of = |nk: &Intrinsics, _r: f64, px: &[[f64; 2]], out: &mut [[f64; 2]]| {
        let rays: Vec<[f64; 3]> = px
            .iter()
            .map(|p| {
                let n = nk.normalized_from_pixel(p[0], p[1]);
                [n[0], n[1], 1.0]
            })
            .collect();
        let mut ok = vec![false; px.len()];
        let fine = src.pixel_from_cam_into(&rays, out, &mut ok, "rays").is_ok();
        for (o, k) in out.iter_mut().zip(&ok) {
            if !(fine && *k) {
                *o = [f64::NAN; 2];
            }
        }
    };
    let k = src.intrinsics();
    let nk = view_from_border((k.fx, k.fy), width, height, keep, out_width, out_height, &ideal_of, &source_of)?;
    Ok(Camera::new(CameraModel::Pinhole, &[nk.fx, nk.fy, nk.cx, nk.cy])?.with_pose(src.cam_from_world))
}

/// The pinhole view of horizontal field of view `hfov` (radians, between the outer edges of the
/// border pixels, below pi), square pixels, centred, `out_width x out_height`, pose `src`'s.
pub fn pinhole_view_fov(src: &Camera, hfov: f64, out_width: usize, out_height: usize) -> Result<Camera> {
    check_size("out_size", out_width, out_height)?;
    if !(hfov > 0.0 && hfov < std::f64::consts::PI) {
        return Err(Error::invalid("fov", format!("expected a field of view in (0, pi) radians for a pinhole view, got {hfov}")));
    }
    let f = out_width as f64 / 2.0 / (hfov / 2.0).tan();
    let k = Intrinsics::new(f, f, (out_width as f64 - 1.0) / 2.0, (out_height as f64 - 1.0) / 2.0, 0.0)?;
    Ok(Camera::new(CameraModel::Pinhole, &[k.fx, k.fy, k.cx, k.cy])?.with_pose(src.cam_from_world))
}

/// A lon-lat (`CameraModel::LonLat`) or cylindrical view spanning `hfov` horizontally (radians,
/// up to 2 pi) with square pixels (one angle per pixel along the horizon), centred, pose `src`'s.
pub fn panorama_view(src: &Camera, model: CameraModel, hfov: f64, out_width: usize, out_height: usize) -> Result<Camera> {
    check_size("out_size", out_width, out_height)?;
    if !matches!(model, CameraModel::LonLat | CameraModel::Cylindrical) {
        return Err(Error::invalid("model", format!("expected LONLAT or CYLINDRICAL for a panorama view, got {}", model.name())));
    }
    if !(hfov > 0.0 && hfov <= 2.0 * std::f64::consts::PI) {
        return Err(Error::invalid("fov", format!("expected a horizontal field of view in (0, 2 pi] radians, got {hfov}")));
    }
    let f = out_width as f64 / hfov;
    Ok(Camera::new(model, &[f, f, (out_width as f64 - 1.0) / 2.0, (out_height as f64 - 1.0) / 2.0])?.with_pose(src.cam_from_world))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maps_take_each_target_ray_to_its_source_pixel() {
        let fish = Camera::new(CameraModel::OpenCvFisheye, &[220.0, 218.0, 319.5, 239.5, -0.01, 0.002, 0.0, 0.0]).unwrap();
        for dst in [
            pinhole_view_fov(&fish, 1.8, 64, 48).unwrap(),
            panorama_view(&fish, CameraModel::LonLat, 3.6, 64, 32).unwrap(),
            panorama_view(&fish, CameraModel::Cylindrical, 3.0, 64, 32).unwrap(),
        ] {
            let (mx, my) = reprojection_maps(&fish, &dst, 64, dst.intrinsics().cy as usize * 2 + 1).unwrap();
            let h = mx.len() / 64;
            let mut finite = 0;
            for i in (0..mx.len()).step_by(7) {
                if !mx[i].is_finite() {
                    continue;
                }
                finite += 1;
                let a = fish.ray_of(&[mx[i], my[i]]).unwrap();
                let b = dst.ray_of(&[(i % 64) as f64, (i / 64) as f64]).unwrap();
                // both unit rays, through two Newton-free or converged inverses
                assert!(a.iter().zip(&b).all(|(u, v)| (u - v).abs() < 1e-12), "{:?}", dst.model());
            }
            assert!(finite > mx.len() / 14, "{:?} {h}", dst.model());
        }
    }

    #[test]
    fn fused_reprojection_is_the_remap_of_the_maps() {
        use crate::image::Image;
        use crate::warp::{remap, Border, Interpolation, RemapMaps};
        let (w, h) = (320, 240);
        let src = Image::from_vec((0..w * h).map(|i| ((i * 37) % 251) as u8).collect(), w, h, 1).unwrap();
        let fish = Camera::new(CameraModel::OpenCvFisheye, &[110.0, 109.0, 159.5, 119.5, -0.01, 0.002, 0.0, 0.0]).unwrap();
        let turned = pinhole_view_fov(&fish, 1.6, 200, 150)
            .unwrap()
            .with_pose(crate::pose::Rigid3::new(crate::rotation::matrix_from_rvec(&[0.05, -0.1, 0.02]), nalgebra::Vector3::zeros()));
        for dst in
            [pinhole_view_fov(&fish, 1.6, 200, 150).unwrap(), turned, panorama_view(&fish, CameraModel::LonLat, 3.6, 200, 150).unwrap()]
        {
            let opts = WarpOptions { interpolation: Interpolation::Bilinear, border: Border::Constant, border_value: [3.0; 4], threads: 0 };
            let (mx, my) = reprojection_maps(&fish, &dst, 200, 150).unwrap();
            let want = remap(&src.view(), &RemapMaps::new(&mx, &my, 200, 150).unwrap(), &opts).unwrap();
            let got = reproject_image(&src.view(), &fish, &dst, 200, 150, &opts).unwrap();
            // the same source points sampled by the same kernel: identical
            assert!(got.image.data() == want.image.data() && got.mask == want.mask, "{:?}", dst.model());
            let (fx, fy) = reprojection_maps_as::<f32>(&fish, &dst, 200, 150).unwrap();
            for (a, b) in mx.iter().chain(&my).zip(fx.iter().chain(&fy)) {
                // round to nearest: within half a float32 ulp; NaN where NaN
                assert!((a.is_nan() && b.is_nan()) || (*b as f64 - a).abs() <= a.abs() * 2f64.powi(-24));
            }
        }
    }

    #[test]
    fn a_fisheye_has_no_pinhole_view_of_its_whole_image() {
        let fish = Camera::new(CameraModel::OpenCvFisheye, &[150.0, 150.0, 319.5, 239.5, 0.0, 0.0, 0.0, 0.0]).unwrap();
        assert!(matches!(pinhole_view(&fish, 640, 480, Keep::All, 640, 480), Err(Error::Degenerate(_))));
        let lens = Camera::new(CameraModel::OpenCv5, &[600.0, 600.0, 319.5, 239.5, -0.25, 0.1, 0.0, 0.0, 0.0]).unwrap();
        for keep in [Keep::All, Keep::Valid] {
            let v = pinhole_view(&lens, 640, 480, keep, 640, 480).unwrap();
            assert_eq!(v.model(), CameraModel::Pinhole);
            // the same view as the Brown-Conrady-only path of the pinhole camera (its border
            // undistorted by the same lens, through the same code)
            let d = crate::distortion::Distortion::BrownConrady(
                crate::distortion::BrownConrady::from_opencv(&[-0.25, 0.1, 0.0, 0.0, 0.0]).unwrap(),
            );
            let k = super::super::new_intrinsics_for_undistortion(lens.intrinsics(), &d, 640, 480, keep, 640, 480).unwrap();
            let w = v.intrinsics();
            // rays normalised by z against Newton's ideal points directly: rounding apart
            assert!((w.fx - k.fx).abs() < 1e-9 * k.fx && (w.cx - k.cx).abs() < 1e-6 && (w.cy - k.cy).abs() < 1e-6, "{w:?} vs {k:?}");
        }
    }
}
