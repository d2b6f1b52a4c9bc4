//! Warping every pixel: perspective warps (homographies) and general remapping by inverse mapping.
//!
//! For each destination pixel the engine computes the source coordinates it comes from (for a
//! homography, `src = dst_from_src^-1 * dst`, exactly, in `f64`; for a remap, the given maps),
//! interpolates the source there and writes the result. Conventions:
//! - Pixel (0, 0) is the centre of the top-left pixel; x runs along columns, y down rows.
//! - A source image of `w x h` pixels covers the rectangle `[-0.5, w - 0.5) x [-0.5, h - 0.5)`
//!   (its *footprint*). A destination pixel is *valid* in the returned mask iff its source point
//!   lies in the footprint; pixels that no source pixel reaches, including those whose source is
//!   at infinity or behind the projection (homogeneous `w <= 0`), are invalid.
//! - Interpolation weights are computed from the exact `f64` source coordinates (no 1/32-pixel
//!   quantisation as in OpenCV) and blended in `f32` with fused multiply-adds; integer outputs
//!   are rounded to nearest and saturated.
//! - Rows are processed in parallel with rayon (`threads`: 0 = all cores of the global pool) and
//!   the inner loops are compiled twice, for baseline x86-64 and for AVX2+FMA, chosen at run time;
//!   both give the same bits (on a CPU without FMA the fused operations are exact library calls,
//!   slower).
//! - New outputs are not zeroed before the warp writes every pixel (except with a transparent
//!   border, which leaves pixels unwritten and so starts from zero).

#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2;
mod border;
mod engine;
pub(crate) mod interp;
mod perspective;
mod remap;

use crate::image::{Image, Pixel};
pub use border::Border;
pub use interp::Interpolation;
pub use perspective::{warp_perspective, warp_perspective_auto, warp_perspective_into, warped_bounds, Bounds};
pub(crate) use remap::remap_with;
pub use remap::{remap, remap_into, RemapMaps};

use crate::{Error, Result};

/// How to warp: interpolation, border handling and parallelism.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WarpOptions {
    pub interpolation: Interpolation,
    pub border: Border,
    /// The value of every channel outside the source with [`Border::Constant`] (a value per
    /// channel; only the first `channels` entries are used). Must fit the sample type.
    pub border_value: [f64; 4],
    /// Worker threads: 0 = all (rayon's global pool), 1 = the calling thread only.
    pub threads: usize,
}

impl Default for WarpOptions {
    fn default() -> Self {
        WarpOptions { interpolation: Interpolation::Bilinear, border: Border::Constant, border_value: [0.0; 4], threads: 0 }
    }
}

impl WarpOptions {
    pub(crate) fn validate<T: Pixel>(&self, channels: usize) -> Result<()> {
        for (c, &v) in self.border_value.iter().take(channels).enumerate() {
            if !T::fits(v) {
                return Err(Error::invalid(
                    "border_value",
                    format!("expected a value representable in the image's sample type, got {v} (channel {c})"),
                ));
            }
        }
        if self.threads > 1024 {
            return Err(Error::invalid("threads", format!("expected 0 (all) to 1024 threads, got {}", self.threads)));
        }
        Ok(())
    }
}

/// The result of a warp: the destination image and its validity mask (row-major, one flag per
/// pixel, `true` where the source point lies in the source footprint).
#[derive(Debug, Clone, PartialEq)]
pub struct Warped<T> {
    pub image: Image<T>,
    pub mask: Vec<bool>,
}
