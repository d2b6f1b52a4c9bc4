//! General remapping: every destination pixel samples the source at coordinates given per pixel
//! (undistortion maps, lens models, any inverse mapping).

use super::engine::{self, CoordSource, Isa};
use super::interp::{all_in_rect, ForKernel};
use super::{WarpOptions, Warped};
use crate::image::{Image, ImageView, Pixel};
use crate::{Error, Result};

/// Per-destination-pixel source coordinates: destination pixel (x, y) samples the source at
/// `(map_x[y * width + x], map_y[y * width + x])`, in source pixels ((0, 0) = centre of the
/// top-left pixel). A NaN or infinite entry means "no source point": that pixel is invalid.
#[derive(Debug, Clone, Copy)]
pub struct RemapMaps<'a> {
    map_x: &'a [f64],
    map_y: &'a [f64],
    width: usize,
}

impl<'a> RemapMaps<'a> {
    /// Maps of a `width x height` destination (row-major, `width * height` entries each).
    pub fn new(map_x: &'a [f64], map_y: &'a [f64], width: usize, height: usize) -> Result<Self> {
        if width == 0 || height == 0 {
            return Err(Error::invalid("map_x", format!("expected non-empty maps, got {width}x{height}")));
        }
        for (name, m) in [("map_x", map_x), ("map_y", map_y)] {
            if m.len() != width * height {
                return Err(Error::invalid(name, format!("expected {} entries ({width}x{height}), got {}", width * height, m.len())));
            }
        }
        Ok(RemapMaps { map_x, map_y, width })
    }

    pub fn width(&self) -> usize {
        self.width
    }
    pub fn height(&self) -> usize {
        self.map_x.len() / self.width
    }
}

impl CoordSource for RemapMaps<'_> {
    #[inline(always)]
    fn fill<const AVX2: bool>(&self, y: usize, x0: usize, xs: &mut [f64], ys: &mut [f64], kernel: ForKernel<'_>) -> bool {
        let i = y * self.width + x0;
        xs.copy_from_slice(&self.map_x[i..i + xs.len()]);
        ys.copy_from_slice(&self.map_y[i..i + ys.len()]);
        #[cfg(target_arch = "x86_64")]
        if let (true, Some((spec, t))) = (AVX2, kernel.taps) {
            // SAFETY: AVX2 is only true in the engine's AVX2 instantiation.
            unsafe { super::avx2::taps_all(xs, ys, spec, t) };
        }
        all_in_rect(xs, ys, kernel.lim)
    }
}

/// Source coordinates computed per chunk by a function `(y, x0, xs, ys)` that writes the points
/// of destination pixels (x0 + i, y) as the maps would hold them: a remap whose maps are never
/// stored (undistortion evaluates its lens model chunk by chunk, in L1).
struct MapFn<F>(F);

impl<F: Fn(usize, usize, &mut [f64], &mut [f64]) + Sync> CoordSource for MapFn<F> {
    #[inline(always)]
    fn fill<const AVX2: bool>(&self, y: usize, x0: usize, xs: &mut [f64], ys: &mut [f64], kernel: ForKernel<'_>) -> bool {
        (self.0)(y, x0, xs, ys);
        #[cfg(target_arch = "x86_64")]
        if let (true, Some((spec, t))) = (AVX2, kernel.taps) {
            // SAFETY: AVX2 is only true in the engine's AVX2 instantiation.
            unsafe { super::avx2::taps_all(xs, ys, spec, t) };
        }
        all_in_rect(xs, ys, kernel.lim)
    }
}

/// [`remap`] with the maps given as a function `(y, x0, xs, ys)` filling the source points of
/// destination pixels (x0 + i, y) of a `width x height` output (NaN: no source point); the
/// result equals [`remap`] of the maps the function describes.
pub(crate) fn remap_with<T: Pixel, F: Fn(usize, usize, &mut [f64], &mut [f64]) + Sync>(
    src: &ImageView<T>,
    coords: F,
    width: usize,
    height: usize,
    opts: &WarpOptions,
) -> Result<Warped<T>> {
    if width == 0 || height == 0 {
        return Err(Error::invalid("size", format!("expected a non-empty output, got {width}x{height}")));
    }
    engine::run_new(src, &MapFn(coords), width, height, opts, Isa::best())
}

pub(crate) fn remap_into_isa<T: Pixel>(
    src: &ImageView<T>,
    maps: &RemapMaps,
    dst: &mut Image<T>,
    opts: &WarpOptions,
    isa: Isa,
) -> Result<Vec<bool>> {
    if dst.width() != maps.width() || dst.height() != maps.height() {
        return Err(Error::invalid(
            "dst",
            format!("expected the maps' size {}x{}, got {}x{}", maps.width(), maps.height(), dst.width(), dst.height()),
        ));
    }
    engine::run(src, maps, dst, opts, isa)
}

/// Remap `src` into `dst` (same size as the maps): destination pixel (x, y) takes the source
/// interpolated at the maps' coordinates. Writing, borders and the returned validity mask are as
/// in [`warp_perspective_into`](super::warp_perspective_into): `true` where the source point lies
/// in the source footprint `[-0.5, w - 0.5) x [-0.5, h - 0.5)`.
pub fn remap_into<T: Pixel>(src: &ImageView<T>, maps: &RemapMaps, dst: &mut Image<T>, opts: &WarpOptions) -> Result<Vec<bool>> {
    remap_into_isa(src, maps, dst, opts, Isa::best())
}

/// Remap `src` into a new image of the maps' size. See [`remap_into`].
pub fn remap<T: Pixel>(src: &ImageView<T>, maps: &RemapMaps, opts: &WarpOptions) -> Result<Warped<T>> {
    engine::run_new(src, maps, maps.width(), maps.height(), opts, Isa::best())
}

#[cfg(test)]
mod tests {
    use super::super::{warp_perspective, Border, Interpolation};
    use super::*;
    use nalgebra::{Matrix3, Vector3};

    #[test]
    fn remap_by_a_homography_map_is_the_perspective_warp() {
        let (w, h) = (31, 22);
        let src = Image::from_vec((0..w * h * 3).map(|i| ((i * 37) % 251) as u8).collect(), w, h, 3).unwrap();
        let hm = Matrix3::new(0.9, 0.1, 2.0, -0.05, 1.1, -1.0, 0.002, -0.001, 1.0);
        let g = hm.try_inverse().unwrap();
        let (mut mx, mut my) = (vec![0.0; 35 * 25], vec![0.0; 35 * 25]);
        for y in 0..25 {
            for x in 0..35 {
                let p = g * Vector3::new(x as f64, y as f64, 1.0);
                mx[y * 35 + x] = p[0] / p[2];
                my[y * 35 + x] = p[1] / p[2];
            }
        }
        mx[0] = f64::NAN;
        let maps = RemapMaps::new(&mx, &my, 35, 25).unwrap();
        let opts = WarpOptions { interpolation: Interpolation::Bilinear, border: Border::Constant, border_value: [5.0; 4], threads: 0 };
        let r = remap(&src.view(), &maps, &opts).unwrap();
        let p = warp_perspective(&src.view(), &hm, 35, 25, &opts).unwrap();
        assert!(!r.mask[0] && r.image.pixel(0, 0) == [5, 5, 5]);
        for i in 1..35 * 25 {
            assert_eq!(r.mask[i], p.mask[i]);
            for c in 0..3 {
                // The two compute the same point with different roundings (1e-13 px): the
                // rounded outputs can differ by one where the exact value is near a half.
                let d = (r.image.data()[i * 3 + c] as i32 - p.image.data()[i * 3 + c] as i32).abs();
                assert!(d <= 1);
            }
        }
    }

    #[test]
    fn maps_are_checked() {
        let m = vec![0.0; 6];
        assert!(RemapMaps::new(&m, &m[..5], 3, 2).is_err());
        assert!(RemapMaps::new(&m, &m, 0, 2).is_err());
        let maps = RemapMaps::new(&m, &m, 3, 2).unwrap();
        let src = Image::<u8>::new(4, 4, 1).unwrap();
        let mut dst = Image::<u8>::new(2, 3, 1).unwrap();
        assert!(remap_into(&src.view(), &maps, &mut dst, &WarpOptions::default()).is_err());
    }
}
