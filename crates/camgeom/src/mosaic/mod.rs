//! Mosaics: N images, each with its homography to a reference image's plane, warped onto one
//! canvas and blended.
//!
//! Frames and conventions:
//! - `ref_from_image[i]` maps pixels of image i to pixels of the reference plane
//!   (x_ref ~ H x_i, pixel centres at integer coordinates, (0, 0) = centre of the top-left pixel).
//!   With [`MosaicOptions::reference`] = `Some(r)` the homographies may map to any common plane:
//!   they are re-expressed as `ref_from_image[r]^-1 * ref_from_image[i]`, so that image r is the
//!   reference (its pixels land on the canvas unresampled, up to the integer offset).
//! - The canvas is the smallest pixel rectangle of the reference plane holding every pixel centre
//!   of the union of the footprints; canvas pixel (u, v) is reference pixel
//!   (u + offset[0], v + offset[1]), i.e. canvas = reference - offset.
//! - The footprint of image i is, as in [`crate::warp`], the set of canvas pixels whose source
//!   point lies in `[-0.5, w - 0.5) x [-0.5, h - 0.5)` of image i (restricted, for a 2- or
//!   4-channel image with [`MosaicOptions::use_alpha`], to source alpha >= half the full range).
//! - The output has the colour channels (1 for gray or gray+alpha inputs, 3 for RGB or RGBA) and
//!   an alpha channel: full range (255, 65535 or 1.0) where some image covers the pixel, 0
//!   elsewhere (and colour 0 there).
//!
//! Pipeline: warp every image (in f32, so integer images are rounded once, at the end) onto its
//! rectangle of the canvas; optionally compensate gains; blend.

mod blend;
mod canvas;
mod feather;
mod gain;
mod layer;
mod multiband;

pub use feather::distance_to_outside;
pub use multiband::MAX_LEVELS;

use crate::warp::{warp_perspective, Border, Image, ImageView, Interpolation, Pixel, WarpOptions};
use crate::{Error, Result};
use blend::Composite;
use layer::Layer;
use nalgebra::Matrix3;
use rayon::prelude::*;

/// How overlapping pixels are combined.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Blend {
    /// The first image (in input order) that covers the pixel.
    First,
    /// The last image that covers the pixel.
    Last,
    /// The mean of the images covering the pixel.
    Average,
    /// The mean weighted by each image's distance (in canvas pixels) to the nearest canvas pixel
    /// outside its footprint: weights fall to zero at each image's edge.
    Feather,
    /// Burt-Adelson multi-band blending with `levels` Laplacian levels below full resolution
    /// (1 ..= [`MAX_LEVELS`]): each pixel is owned by the image whose feather weight is largest
    /// there, and the ownership masks, blurred to each band's scale, weight the bands. Where a
    /// single image has weight in the pixel's neighbourhood (about 4 (2^levels - 1) pixels) the
    /// output is that image, to f32 rounding.
    MultiBand { levels: usize },
}

/// Gain compensation between images (Brown & Lowe 2007): gains chosen by least squares so that
/// the images agree on the mean of their overlaps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GainCompensation {
    Off,
    /// One gain per image, on the mean of the colour channels.
    PerImage,
    /// One gain per image and colour channel.
    PerChannel,
}

/// Options of [`mosaic`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MosaicOptions {
    pub blend: Blend,
    pub gain: GainCompensation,
    /// Standard deviation of the intensity error in the gain objective, as a fraction of the full
    /// range (Brown & Lowe: 10 on 0..255, the default 10/255).
    pub gain_sigma_n: f64,
    /// Standard deviation of the gains about 1 (Brown & Lowe: 0.1). It anchors the gains and also
    /// pulls their ratios towards 1: larger values follow the data more closely.
    pub gain_sigma_g: f64,
    pub interpolation: Interpolation,
    /// Re-express the homographies relative to this image (see the module documentation).
    pub reference: Option<usize>,
    /// For 2- and 4-channel images: the last channel is alpha and restricts the footprint.
    /// Otherwise it is ignored.
    pub use_alpha: bool,
    /// Largest canvas accepted (pixels), so that a nearly degenerate homography is refused
    /// instead of exhausting memory.
    pub max_canvas_pixels: usize,
}

impl Default for MosaicOptions {
    fn default() -> Self {
        MosaicOptions {
            blend: Blend::Feather,
            gain: GainCompensation::Off,
            gain_sigma_n: 10.0 / 255.0,
            gain_sigma_g: 0.1,
            interpolation: Interpolation::Bilinear,
            reference: None,
            use_alpha: true,
            max_canvas_pixels: 1 << 28,
        }
    }
}

/// A progress callback: called with (steps done, total steps), from the calling thread, with
/// `done` increasing from 0 to `total`.
pub type Progress<'a> = &'a (dyn Fn(usize, usize) + Sync);

/// The result of [`mosaic`].
#[derive(Debug, Clone, PartialEq)]
pub struct Mosaic<T> {
    /// The canvas: colour channels then alpha (coverage), in the input's sample type.
    pub image: Image<T>,
    /// Canvas pixel (u, v) is reference pixel (u + offset[0], v + offset[1]).
    pub offset: [i64; 2],
    /// The gains applied to each image: one per colour channel, or one for all channels; all 1
    /// without gain compensation.
    pub gains: Vec<Vec<f64>>,
    /// `canvas_from_image[i]`: where image i's pixels land on the canvas.
    pub canvas_from_image: Vec<Matrix3<f64>>,
}

/// The full range of a sample type: 1 for floats, the maximum for integers.
fn full_range<T: Pixel>() -> f32 {
    if T::MAX.is_finite() {
        T::MAX
    } else {
        1.0
    }
}

fn validate(images_len: usize, homographies: &[Matrix3<f64>], o: &MosaicOptions) -> Result<()> {
    if images_len == 0 {
        return Err(Error::not_enough("a mosaic (images)", 1, 0));
    }
    if homographies.len() != images_len {
        return Err(Error::invalid(
            "ref_from_image",
            format!("expected one homography per image ({images_len}), got {}", homographies.len()),
        ));
    }
    if let Some(i) = homographies.iter().position(|h| h.iter().any(|v| !v.is_finite())) {
        return Err(Error::invalid("ref_from_image", format!("expected finite entries, homography {i} is {:?}", homographies[i])));
    }
    if let Blend::MultiBand { levels } = o.blend {
        if !(1..=MAX_LEVELS).contains(&levels) {
            return Err(Error::invalid("levels", format!("expected 1 to {MAX_LEVELS} levels, got {levels}")));
        }
    }
    if o.gain != GainCompensation::Off {
        if !(o.gain_sigma_n.is_finite() && o.gain_sigma_n > 0.0) {
            return Err(Error::invalid("gain_sigma_n", format!("expected a positive number, got {}", o.gain_sigma_n)));
        }
        if !(o.gain_sigma_g.is_finite() && o.gain_sigma_g > 0.0) {
            return Err(Error::invalid("gain_sigma_g", format!("expected a positive number, got {}", o.gain_sigma_g)));
        }
    }
    if let Some(r) = o.reference {
        if r >= images_len {
            return Err(Error::invalid("reference", format!("expected an image index below {images_len}, got {r}")));
        }
    }
    Ok(())
}

/// The homographies to the reference plane, re-expressed relative to `reference` if given.
fn to_reference(homographies: &[Matrix3<f64>], reference: Option<usize>) -> Result<Vec<Matrix3<f64>>> {
    let Some(r) = reference else { return Ok(homographies.to_vec()) };
    let inv = homographies[r]
        .try_inverse()
        .filter(|m| m.iter().all(|v| v.is_finite()))
        .ok_or_else(|| Error::degenerate(format!("ref_from_image[{r}] (the reference) is singular")))?;
    Ok(homographies.iter().map(|h| inv * h).collect())
}

/// Colour channels (without alpha) and whether an alpha channel is read.
fn colour_layout(channels: usize, use_alpha: bool) -> (usize, bool) {
    match channels {
        1 | 2 => (1, channels == 2 && use_alpha),
        _ => (3, channels == 4 && use_alpha),
    }
}

/// The image as f32 samples: its colour channels, then alpha if it is read. Refuses non-finite
/// samples (float images), naming the image.
fn to_f32<T: Pixel>(img: &ImageView<T>, index: usize, colour: usize, alpha: bool) -> Result<Image<f32>> {
    let (w, c) = (img.width(), img.channels());
    if let Some(y) = (0..img.height()).into_par_iter().find_first(|&y| img.row(y).iter().any(|v| !v.to_f32().is_finite())) {
        return Err(Error::invalid("images", format!("expected finite samples, image {index} has a non-finite one in row {y}")));
    }
    let out_c = colour + alpha as usize;
    let mut data = vec![0f32; w * img.height() * out_c];
    data.par_chunks_mut(w * out_c).enumerate().for_each(|(y, row)| {
        let src = img.row(y);
        for x in 0..w {
            for k in 0..colour {
                row[x * out_c + k] = src[x * c + k].to_f32();
            }
            if alpha {
                row[x * out_c + colour] = src[x * c + c - 1].to_f32();
            }
        }
    });
    Image::from_vec(data, w, img.height(), out_c)
}

/// Warp one image onto its rectangle of the canvas.
fn warp_layer<T: Pixel>(
    img: &ImageView<T>,
    index: usize,
    canvas_from_image: &Matrix3<f64>,
    rect: Option<canvas::Rect>,
    colour: usize,
    alpha: bool,
    interpolation: Interpolation,
) -> Result<Layer> {
    let Some(r) = rect else {
        return Ok(Layer { x0: 0, y0: 0, width: 0, height: 0, channels: colour, values: vec![], mask: vec![] });
    };
    let src = to_f32(img, index, colour, alpha)?;
    let rect_from_canvas = Matrix3::new(1.0, 0.0, -(r.x0 as f64), 0.0, 1.0, -(r.y0 as f64), 0.0, 0.0, 1.0);
    // Transparent: a pixel just inside the footprint interpolates the image's own edge pixels
    // (replicated), never a border colour (which would darken the seams), and the pixels outside,
    // which no blend reads (they are masked out), are skipped instead of sampled.
    let opts = WarpOptions { interpolation, border: Border::Transparent, ..WarpOptions::default() };
    let warped = warp_perspective(&src.view(), &(rect_from_canvas * canvas_from_image), r.width, r.height, &opts)?;
    let mut mask = warped.mask;
    let data = warped.image.into_vec();
    let values = if alpha {
        let half = 0.5 * full_range::<T>();
        let stride = colour + 1;
        let mut values = Vec::with_capacity(r.width * r.height * colour);
        for (px, m) in data.chunks_exact(stride).zip(mask.iter_mut()) {
            values.extend_from_slice(&px[..colour]);
            *m &= px[colour] >= half;
        }
        values
    } else {
        data
    };
    Ok(Layer { x0: r.x0, y0: r.y0, width: r.width, height: r.height, channels: colour, values, mask })
}

/// Seam weights for multi-band blending: each canvas pixel belongs to the covering layer with the
/// largest feather weight (ties to the lower index); layer i's weight is 1 on its pixels.
fn seams(layers: &[Layer], feather: &[Vec<f32>], width: usize, height: usize) -> Vec<Vec<f32>> {
    let mut best = vec![0f32; width * height];
    let mut owner = vec![u32::MAX; width * height];
    for (i, (layer, w)) in layers.iter().zip(feather).enumerate() {
        for y in layer.rows() {
            let r = y - layer.y0;
            for k in 0..layer.width {
                let d = w[r * layer.width + k];
                let ci = y * width + layer.x0 + k;
                if layer.mask[r * layer.width + k] && d > best[ci] {
                    best[ci] = d;
                    owner[ci] = i as u32;
                }
            }
        }
    }
    layers
        .par_iter()
        .enumerate()
        .map(|(i, layer)| {
            let mut s = vec![0f32; layer.width * layer.height];
            for y in layer.rows() {
                let r = y - layer.y0;
                for k in 0..layer.width {
                    if owner[y * width + layer.x0 + k] == i as u32 {
                        s[r * layer.width + k] = 1.0;
                    }
                }
            }
            s
        })
        .collect()
}

/// Build the mosaic of `images`, image i mapped to the reference plane by `ref_from_image[i]`
/// (pixels, x_ref ~ H x_i). All images share the sample type and the colour layout (gray or
/// RGB, each with or without alpha). `progress`, if given, is called after each step (one per
/// warped image, one for gain compensation, one for the weights, one per image for multi-band
/// blending or one for the other blends).
///
/// Errors: no images, a homography count other than the image count, non-finite homographies,
/// an image whose footprint is unbounded in the reference plane (`Error::Degenerate`), a canvas
/// beyond `max_canvas_pixels`, images of different colour layouts, invalid options.
pub fn mosaic<T: Pixel>(
    images: &[ImageView<T>],
    ref_from_image: &[Matrix3<f64>],
    options: &MosaicOptions,
    progress: Option<Progress>,
) -> Result<Mosaic<T>> {
    validate(images.len(), ref_from_image, options)?;
    let (colour, _) = colour_layout(images[0].channels(), options.use_alpha);
    if let Some(i) = images.iter().position(|im| colour_layout(im.channels(), options.use_alpha).0 != colour) {
        return Err(Error::invalid(
            "images",
            format!(
                "expected images of one colour layout (gray or RGB), image 0 has {} channels and image {i} has {}",
                images[0].channels(),
                images[i].channels()
            ),
        ));
    }
    let homographies = to_reference(ref_from_image, options.reference)?;
    let footprints = homographies
        .iter()
        .zip(images)
        .enumerate()
        .map(|(i, (h, im))| canvas::footprint_corners(h, im.width(), im.height(), -0.5, i))
        .collect::<Result<Vec<_>>>()?;
    let canvas = canvas::canvas_for(&footprints, options.max_canvas_pixels)?;
    let (width, height) = (canvas.width, canvas.height);
    let canvas_from_image: Vec<Matrix3<f64>> = homographies.iter().map(|h| canvas.canvas_from_ref() * h).collect();

    let gain_on = options.gain != GainCompensation::Off;
    let blend_steps = if let Blend::MultiBand { .. } = options.blend { images.len() } else { 1 };
    let total = images.len() + gain_on as usize + 1 + blend_steps;
    let done = std::sync::atomic::AtomicUsize::new(0);
    let report = |n: usize| {
        if let Some(p) = progress {
            p(done.fetch_add(n, std::sync::atomic::Ordering::Relaxed) + n, total);
        }
    };
    report(0);

    let mut layers = Vec::with_capacity(images.len());
    for (i, img) in images.iter().enumerate() {
        let (_, alpha) = colour_layout(img.channels(), options.use_alpha);
        let rect = canvas.rect_of(&footprints[i]);
        layers.push(warp_layer(img, i, &canvas_from_image[i], rect, colour, alpha, options.interpolation)?);
        report(1);
    }

    let mut gains = vec![vec![1.0]; images.len()];
    if gain_on {
        let sigma_n = options.gain_sigma_n * full_range::<T>() as f64;
        gains = gain::gains(&layers, options.gain == GainCompensation::PerChannel, sigma_n, options.gain_sigma_g)?;
        gain::apply(&mut layers, &gains);
        report(1);
    }

    let needs_weights = matches!(options.blend, Blend::Feather | Blend::MultiBand { .. });
    let weights: Vec<Vec<f32>> = if needs_weights {
        layers.iter().map(blend::feather_weights).collect()
    } else {
        vec![Vec::new(); layers.len()]
    };
    report(1);

    let (values, covered) = match options.blend {
        Blend::MultiBand { levels } => {
            let seam = seams(&layers, &weights, width, height);
            drop(weights);
            multiband::multiband(&layers, &seam, width, height, colour, levels, &|| report(1))
        }
        other => {
            let mode = match other {
                Blend::First => Composite::First,
                Blend::Last => Composite::Last,
                Blend::Average => Composite::Average,
                _ => Composite::Feather,
            };
            let out = blend::composite(&layers, &weights, width, height, colour, mode);
            report(1);
            out
        }
    };

    let out_c = colour + 1;
    let opaque = T::from_f32(full_range::<T>());
    let mut data = vec![T::default(); width * height * out_c];
    data.par_chunks_mut(width * out_c)
        .zip(values.par_chunks(width * colour))
        .zip(covered.par_chunks(width))
        .for_each(|((row, vrow), crow)| {
            for x in 0..width {
                if crow[x] {
                    for k in 0..colour {
                        row[x * out_c + k] = T::from_f32(vrow[x * colour + k]);
                    }
                    row[x * out_c + colour] = opaque;
                }
            }
        });
    Ok(Mosaic { image: Image::from_vec(data, width, height, out_c)?, offset: canvas.offset, gains, canvas_from_image })
}

#[cfg(test)]
mod tests;
