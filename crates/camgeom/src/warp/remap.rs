//! General remapping: every destination pixel samples the source at coordinates given per pixel
//! (undistortion maps, lens models, any inverse mapping).

use super::engine::{self, CoordSource, Isa};
use super::image::{Image, ImageView, Pixel};
use super::{WarpOptions, Warped};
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
    fn fill(&self, y: usize, x0: usize, xs: &mut [f64], ys: &mut [f64]) {
        let i = y * self.width + x0;
        xs.copy_from_slice(&self.map_x[i..i + xs.len()]);
        ys.copy_from_slice(&self.map_y[i..i + ys.len()]);
    }
}

pub(crate) fn remap_into_isa<T: Pixel>(src: &ImageView<T>, maps: &RemapMaps, dst: &mut Image<T>, opts: &WarpOptions, isa: Isa) -> Result<Vec<bool>> {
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
    let mut image = Image::new(maps.width(), maps.height(), src.channels())?;
    let mask = remap_into(src, maps, &mut image, opts)?;
    Ok(Warped { image, mask })
}
