//! Mosaics: N images, each with its homography to a reference image's plane (or its rotation,
//! for a camera turning about its centre), projected onto one canvas and blended.
//!
//! Frames and conventions:
//! - `ref_from_image[i]` maps pixels of image i to pixels of the reference plane
//!   (x_ref ~ H x_i, pixel centres at integer coordinates, (0, 0) = centre of the top-left pixel).
//!   With [`MosaicOptions::reference`] = `Some(r)` the homographies may map to any common plane:
//!   they are re-expressed as `ref_from_image[r]^-1 * ref_from_image[i]`, so that image r is the
//!   reference (its pixels land on the canvas unresampled, up to the integer offset).
//! - The canvas is the smallest pixel rectangle of the reference plane holding every pixel centre
//!   of the union of the footprints; canvas pixel (u, v) is reference pixel
//!   (u + offset[0], v + offset[1]), i.e. canvas = reference - offset. (Cylindrical and
//!   spherical canvases: see [`surface`](SurfaceMap).)
//! - The footprint of image i is, as in [`crate::warp`], the set of canvas pixels whose source
//!   point lies in `[-0.5, w - 0.5) x [-0.5, h - 0.5)` of image i (restricted, for a 2- or
//!   4-channel image with [`MosaicOptions::use_alpha`], to source alpha >= half the full range).
//! - The output has the colour channels (1 for gray or gray+alpha inputs, 3 for RGB or RGBA)
//!   and, unless [`MosaicOptions::output_alpha`] is off, an alpha channel: full range (255, 65535
//!   or 1.0) where some image covers the pixel, 0 elsewhere (colour 0 there).
//!
//! Pipeline ([`MosaicPlan`]): place every image (footprint, bounding box, per-pixel feather
//! weights from its own geometry); optionally solve the gains from the overlaps, subsampled on
//! large canvases; find the seams; then make the canvas tile by tile, each tile sampling only the
//! images that reach it (warped by the warp engine straight from the input samples, so an
//! integer image is rounded once by the warp and once by the blend) and blending them. Memory is
//! the output plus the working buffers of the tiles in progress, whatever the number of images.

mod area;
mod canvas;
mod composite;
mod feather;
mod gain;
mod graphcut;
mod maxflow;
mod multiband;
mod placed;
mod plan;
mod region;
mod seams;
mod surface;

pub use area::Area;
pub use feather::distance_to_outside;
pub use multiband::MAX_LEVELS;

/// Multi-band levels when none are named (Brown & Lowe's choice for images of a megapixel).
pub const DEFAULT_LEVELS: usize = 5;
pub use plan::MosaicPlan;
pub use region::{plan_from_sizes, SeamLabels, Solved};
pub use seams::Seams;
pub use surface::{Surface, SurfaceCanvas, SurfaceMap};

use crate::image::{ImageView, Pixel};

use crate::warp::Interpolation;
use crate::{Error, Result};
use nalgebra::Matrix3;
use placed::{full_range, Placed};
use plan::TileJob;
use rayon::prelude::*;
use seams::SeamPlan;

/// How overlapping pixels are combined.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Blend {
    /// The first image (in input order) that covers the pixel.
    First,
    /// The last image that covers the pixel.
    Last,
    /// The mean of the images covering the pixel (and owning it, with seams).
    Average,
    /// The mean weighted by each image's feather weight: the distance, in canvas pixels, from
    /// the pixel to its footprint's edge plus 1/2 (for footprints aligned with the pixel grid,
    /// the distance to the nearest pixel outside), so weights fall to zero at each image's
    /// edge. Computed per pixel from the image's own geometry (the edge lines of a planar
    /// footprint; on a cylinder or sphere, the source-pixel distance to the image border times
    /// the canvas pixels per source pixel at the image centre; with alpha, the source's own
    /// distance to its alpha edge, scaled likewise).
    Feather,
    /// Burt-Adelson multi-band blending with `levels` Laplacian levels below full resolution
    /// (1 ..= [`MAX_LEVELS`]): the images' seam masks ([`MosaicOptions::seams`]), blurred to each
    /// band's scale, weight the bands. Where a single image has weight in the pixel's
    /// neighbourhood (about 4 (2^levels - 1) pixels) the output is that image, to f32 rounding.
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
    /// How overlaps are divided between images; `None`: the blend's own default,
    /// [`Seams::Distance`] for multi-band blending and [`Seams::None`] otherwise. First and Last
    /// ignore seams.
    pub seams: Option<Seams>,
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
    /// Give the output an alpha channel (coverage). Without it the output is the colour
    /// channels alone, black where no image covers the canvas (for formats without alpha, such
    /// as JPEG).
    pub output_alpha: bool,
    /// Largest canvas accepted (pixels), so that a nearly degenerate homography is refused
    /// instead of exhausting memory.
    pub max_canvas_pixels: usize,
    /// Side of the square tiles the canvas is made in (16 to 4096 pixels); `None`: 256, or 1024
    /// for multi-band blending (whose tiles read a halo of about 4 * 2^levels pixels at full
    /// resolution, a smaller share of a larger tile). A region made apart (see
    /// [`MosaicPlan::render`]) has the same bits as the whole canvas for the same tile size.
    pub tile_size: Option<usize>,
}

impl Default for MosaicOptions {
    fn default() -> Self {
        MosaicOptions {
            blend: Blend::Feather,
            seams: None,
            gain: GainCompensation::Off,
            gain_sigma_n: 10.0 / 255.0,
            gain_sigma_g: 0.1,
            interpolation: Interpolation::Bilinear,
            reference: None,
            use_alpha: true,
            output_alpha: true,
            max_canvas_pixels: 1 << 28,
            tile_size: None,
        }
    }
}

impl MosaicOptions {
    /// The seams used: the option, or the blend's default.
    pub fn seams_used(&self) -> Seams {
        self.seams.unwrap_or(match self.blend {
            Blend::MultiBand { .. } => Seams::Distance,
            _ => Seams::None,
        })
    }

    /// The tile size used: the option, or the blend's default.
    pub fn tile_size_used(&self) -> usize {
        self.tile_size.unwrap_or(match self.blend {
            Blend::MultiBand { .. } => 1024,
            _ => 256,
        })
    }

    fn validate(&self, images_len: usize) -> Result<()> {
        if let Blend::MultiBand { levels } = self.blend {
            if !(1..=MAX_LEVELS).contains(&levels) {
                return Err(Error::invalid("levels", format!("expected 1 to {MAX_LEVELS} levels, got {levels}")));
            }
        }
        if self.gain != GainCompensation::Off {
            if !(self.gain_sigma_n.is_finite() && self.gain_sigma_n > 0.0) {
                return Err(Error::invalid("gain_sigma_n", format!("expected a positive number, got {}", self.gain_sigma_n)));
            }
            if !(self.gain_sigma_g.is_finite() && self.gain_sigma_g > 0.0) {
                return Err(Error::invalid("gain_sigma_g", format!("expected a positive number, got {}", self.gain_sigma_g)));
            }
        }
        if let Some(r) = self.reference {
            if r >= images_len {
                return Err(Error::invalid("reference", format!("expected an image index below {images_len}, got {r}")));
            }
        }
        if let Some(t) = self.tile_size {
            if !(16..=4096).contains(&t) {
                return Err(Error::invalid("tile_size", format!("expected 16 to 4096 pixels, got {t}")));
            }
        }
        Ok(())
    }
}

/// The stages a mosaic reports progress on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Overlap statistics and the gains solved from them (one step).
    Gains,
    /// Seam finding (steps: pairs of overlapping images).
    Seams,
    /// Blending (steps: tiles of the canvas).
    Blend,
}

impl Stage {
    /// Its name, as the Python progress callback receives it.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Gains => "gains",
            Stage::Seams => "seams",
            Stage::Blend => "blend",
        }
    }
}

/// A progress callback: called with (stage, steps done, total steps), possibly from several
/// threads but never concurrently, with `done` increasing from 0 to `total` within a stage.
pub type Progress<'a> = &'a (dyn Fn(Stage, usize, usize) + Sync);

/// The result of [`mosaic`].
#[derive(Debug, Clone, PartialEq)]
pub struct Mosaic<T> {
    /// The canvas: colour channels then alpha (coverage), in the input's sample type.
    pub image: crate::image::Image<T>,
    /// Canvas pixel (u, v) is reference pixel (u + offset[0], v + offset[1]).
    pub offset: [i64; 2],
    /// The gains applied to each image: one per colour channel, or one for all channels; all 1
    /// without gain compensation.
    pub gains: Vec<Vec<f64>>,
    /// `canvas_from_image[i]`: where image i's pixels land on the canvas.
    pub canvas_from_image: Vec<Matrix3<f64>>,
}

fn check_homographies(images_len: usize, homographies: &[Matrix3<f64>]) -> Result<()> {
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
    Ok(())
}

/// The homographies to the reference plane, re-expressed relative to `reference` if given.
fn to_reference(homographies: &[Matrix3<f64>], reference: Option<usize>) -> Result<Vec<Matrix3<f64>>> {
    let Some(r) = reference else {
        return Ok(homographies.to_vec());
    };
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

/// Refuse images of different colour layouts and float images with non-finite samples.
fn check_images<T: Pixel>(images: &[ImageView<T>], use_alpha: bool) -> Result<usize> {
    let (colour, _) = colour_layout(images[0].channels(), use_alpha);
    if let Some(i) = images.iter().position(|im| colour_layout(im.channels(), use_alpha).0 != colour) {
        return Err(Error::invalid(
            "images",
            format!(
                "expected images of one colour layout (gray or RGB), image 0 has {} channels and image {i} has {}",
                images[0].channels(),
                images[i].channels()
            ),
        ));
    }
    if !T::MAX.is_finite() {
        for (index, img) in images.iter().enumerate() {
            if let Some(y) = (0..img.height()).into_par_iter().find_first(|&y| img.row(y).iter().any(|v| !v.to_f32().is_finite())) {
                return Err(Error::invalid("images", format!("expected finite samples, image {index} has a non-finite one in row {y}")));
            }
        }
    }
    Ok(colour)
}

/// A plan of `placed` on a `width` x `height` canvas with `colour` channels, before anything
/// is learnt from the images' pixels: no alpha, gains 1, seams none or by distance (graph-cut
/// seams start as none).
fn bare_plan<T: Pixel>(placed: Vec<Placed>, width: usize, height: usize, colour: usize, options: &MosaicOptions) -> MosaicPlan {
    let n = placed.len();
    MosaicPlan {
        width,
        height,
        tile_size: options.tile_size_used(),
        gains: vec![vec![1.0]; n],
        placed,
        gains_f32: vec![[1.0; 4]; n],
        seams: match options.seams_used() {
            Seams::Distance => SeamPlan::Distance,
            _ => SeamPlan::None,
        },
        blend: options.blend,
        interpolation: options.interpolation,
        colour,
        use_alpha: options.use_alpha,
        output_alpha: options.output_alpha,
        full_range: full_range::<T>(),
    }
}

/// Plan the mosaic of `images` placed on a `width` x `height` canvas: alpha, gains, seams.
fn plan<T: Pixel>(
    images: &[ImageView<T>],
    placed: Vec<Placed>,
    width: usize,
    height: usize,
    options: &MosaicOptions,
    progress: Option<Progress>,
) -> Result<MosaicPlan> {
    let colour = check_images(images, options.use_alpha)?;
    let mut plan = bare_plan::<T>(placed, width, height, colour, options);
    for (p, img) in plan.placed.iter_mut().zip(images) {
        p.apply_alpha(img, options.use_alpha, plan.full_range);
    }
    let n = plan.placed.len();
    if options.gain != GainCompensation::Off {
        if let Some(p) = progress {
            p(Stage::Gains, 0, 1);
        }
        let job = TileJob { plan: &plan, images, pool: &plan::POOL };
        let overlaps = gain::overlaps(&job, gain::gain_step(width, height), plan.tile_size)?;
        let sigma_n = options.gain_sigma_n * plan.full_range as f64;
        let g = gain::gains(&overlaps, n, colour, options.gain == GainCompensation::PerChannel, sigma_n, options.gain_sigma_g)?;
        plan.set_gains(g);
        if let Some(p) = progress {
            p(Stage::Gains, 1, 1);
        }
    }
    if options.seams_used() == Seams::GraphCut {
        let job = TileJob { plan: &plan, images, pool: &plan::POOL };
        plan.seams = SeamPlan::Labels(graphcut::find(&job, progress)?);
    }
    Ok(plan)
}

/// Where images of `sizes` (width, height) land on the canvas of their footprints' union,
/// image i mapped to the reference plane by `ref_from_image[i]`: each image placed, the canvas
/// size, its offset and `canvas_from_image`.
#[allow(clippy::type_complexity)]
fn place_planar(
    sizes: &[(usize, usize)],
    ref_from_image: &[Matrix3<f64>],
    options: &MosaicOptions,
) -> Result<(Vec<Placed>, usize, usize, [i64; 2], Vec<Matrix3<f64>>)> {
    check_homographies(sizes.len(), ref_from_image)?;
    options.validate(sizes.len())?;
    let homographies = to_reference(ref_from_image, options.reference)?;
    let footprints = homographies
        .iter()
        .zip(sizes)
        .enumerate()
        .map(|(i, (h, &(w, ht)))| canvas::footprint_corners(h, w, ht, -0.5, i))
        .collect::<Result<Vec<_>>>()?;
    let canvas = canvas::canvas_for(&footprints, options.max_canvas_pixels)?;
    let canvas_from_image: Vec<Matrix3<f64>> = homographies.iter().map(|h| canvas.canvas_from_ref() * h).collect();
    let off = [canvas.offset[0] as f64, canvas.offset[1] as f64];
    let placed = footprints
        .iter()
        .zip(&canvas_from_image)
        .zip(sizes)
        .map(|((f, h), &(w, ht))| {
            let corners = f.map(|c| [c[0] - off[0], c[1] - off[1]]);
            let bbox = canvas
                .rect_of(f)
                .map_or(Area::EMPTY, |r| Area::new(r.x0 as i64, r.y0 as i64, (r.x0 + r.width) as i64, (r.y0 + r.height) as i64));
            Placed::planar(*h, &corners, bbox, w, ht)
        })
        .collect();
    Ok((placed, canvas.width, canvas.height, canvas.offset, canvas_from_image))
}

/// Plan the mosaic of `images`, image i mapped to the reference plane by `ref_from_image[i]`
/// (see [`mosaic`]): the plan, the canvas offset (canvas pixel (u, v) is reference pixel
/// (u + offset[0], v + offset[1])) and `canvas_from_image`.
pub fn plan_mosaic<T: Pixel>(
    images: &[ImageView<T>],
    ref_from_image: &[Matrix3<f64>],
    options: &MosaicOptions,
    progress: Option<Progress>,
) -> Result<(MosaicPlan, [i64; 2], Vec<Matrix3<f64>>)> {
    let sizes: Vec<(usize, usize)> = images.iter().map(|im| (im.width(), im.height())).collect();
    let (placed, width, height, offset, canvas_from_image) = place_planar(&sizes, ref_from_image, options)?;
    let plan = plan(images, placed, width, height, options, progress)?;
    Ok((plan, offset, canvas_from_image))
}

/// Build the mosaic of `images`, image i mapped to the reference plane by `ref_from_image[i]`
/// (pixels, x_ref ~ H x_i). All images share the sample type and the colour layout (gray or
/// RGB, each with or without alpha). `progress`, if given, is told of each stage's steps.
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
    let (plan, offset, canvas_from_image) = plan_mosaic(images, ref_from_image, options, progress)?;
    let image = plan.render(images, plan.canvas(), progress)?;
    Ok(Mosaic { image, offset, gains: plan.gains.clone(), canvas_from_image })
}

/// The result of [`mosaic_rotations`].
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceMosaic<T> {
    /// The canvas: colour channels then alpha (coverage), in the input's sample type.
    pub image: crate::image::Image<T>,
    /// Where the canvas lies on its surface.
    pub canvas: SurfaceCanvas,
    /// The gains applied to each image (as [`Mosaic::gains`]).
    pub gains: Vec<Vec<f64>>,
}

/// Plan the mosaic of a camera turning about its centre on a cylinder or a sphere (see
/// [`mosaic_rotations`]).
pub fn plan_mosaic_rotations<T: Pixel>(
    images: &[ImageView<T>],
    cam_from_world: &[Matrix3<f64>],
    intrinsics: &[Matrix3<f64>],
    surface: Surface,
    pixels_per_radian: Option<f64>,
    options: &MosaicOptions,
    progress: Option<Progress>,
) -> Result<(MosaicPlan, SurfaceCanvas)> {
    let n = images.len();
    if n == 0 {
        return Err(Error::not_enough("a mosaic (images)", 1, 0));
    }
    for (name, v) in [("cam_from_world", cam_from_world.len()), ("intrinsics", intrinsics.len())] {
        if v != n {
            return Err(Error::invalid(name, format!("expected one per image ({n}), got {v}")));
        }
    }
    for (i, r) in cam_from_world.iter().enumerate() {
        crate::rotation::check_rotation(&format!("cam_from_world[{i}]"), r)?;
    }
    for (i, k) in intrinsics.iter().enumerate() {
        let ok = k.iter().all(|v| v.is_finite())
            && k[(2, 0)] == 0.0
            && k[(2, 1)] == 0.0
            && k[(2, 2)] == 1.0
            && k[(0, 0)] > 0.0
            && k[(1, 1)] > 0.0
            && k[(1, 0)] == 0.0;
        if !ok {
            return Err(Error::invalid(
                format!("intrinsics[{i}]"),
                format!("expected a camera matrix [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0, got {k:?}"),
            ));
        }
    }
    if surface == Surface::Plane {
        return Err(Error::invalid("surface", "expected Cylinder or Sphere (a plane is a mosaic of homographies: see mosaic())"));
    }
    options.validate(n)?;
    let reference = options.reference.unwrap_or(0);
    let f = match pixels_per_radian {
        Some(f) if f.is_finite() && f > 0.0 => f,
        Some(f) => return Err(Error::invalid("pixels_per_radian", format!("expected a positive number, got {f}"))),
        None => intrinsics[reference][(0, 0)],
    };
    let image_from_world: Vec<Matrix3<f64>> = intrinsics.iter().zip(cam_from_world).map(|(k, r)| k * r).collect();
    let feet = image_from_world
        .iter()
        .zip(images)
        .enumerate()
        .map(|(i, (m, im))| surface::surface_footprint(surface, m, im.width(), im.height(), i))
        .collect::<Result<Vec<_>>>()?;
    let (canvas, thetas) = surface::surface_canvas(surface, &feet, f, options.max_canvas_pixels)?;
    let area = Area::of_size(canvas.width, canvas.height);
    let wrap = if canvas.wraps { canvas.width as i64 } else { 0 };
    let ppr = canvas.pixels_per_radian;
    let placed = image_from_world
        .iter()
        .zip(&feet)
        .zip(&thetas)
        .zip(intrinsics.iter().zip(images))
        .map(|(((m, ft), th), (k, im))| {
            let map = SurfaceMap {
                surface,
                pixels_per_radian: ppr,
                u0: canvas.u0,
                v0: canvas.v0,
                image_from_world: *m,
                scale: ppr / k[(0, 0)].max(k[(1, 1)]),
            };
            let u = (th.0 * ppr - canvas.u0, th.1 * ppr - canvas.u0);
            let v = (ft.t.0 * ppr - canvas.v0, ft.t.1 * ppr - canvas.v0);
            Placed::surface(map, u, v, &area, wrap, im.width(), im.height())
        })
        .collect();
    let plan = plan(images, placed, canvas.width, canvas.height, options, progress)?;
    Ok((plan, canvas))
}

/// Build the mosaic of `images` taken by a camera turning about its centre, on a cylinder or a
/// sphere (see [`SurfaceMap`] for the frames): image i has rotation `cam_from_world[i]` and
/// camera matrix `intrinsics[i]` (pixels, `[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`, no
/// distortion). The canvas has `pixels_per_radian` (default: the reference image's fx, options'
/// `reference` or image 0) and holds every footprint: a full turn when they leave no gap (then
/// exactly a whole number of pixels per turn, its seam at longitude -pi, behind the world's
/// +Z), else the arc they cover. Blending options as in [`mosaic`] (`reference` only chooses
/// the default resolution).
///
/// Errors: counts that differ, matrices that are not rotations or camera matrices, a plane
/// surface, a cylinder and an image that sees straight up or down, a canvas beyond
/// `max_canvas_pixels`, and those of [`mosaic`].
pub fn mosaic_rotations<T: Pixel>(
    images: &[ImageView<T>],
    cam_from_world: &[Matrix3<f64>],
    intrinsics: &[Matrix3<f64>],
    surface: Surface,
    pixels_per_radian: Option<f64>,
    options: &MosaicOptions,
    progress: Option<Progress>,
) -> Result<SurfaceMosaic<T>> {
    let (plan, canvas) = plan_mosaic_rotations(images, cam_from_world, intrinsics, surface, pixels_per_radian, options, progress)?;
    let image = plan.render(images, plan.canvas(), progress)?;
    Ok(SurfaceMosaic { image, canvas, gains: plan.gains.clone() })
}

#[cfg(test)]
mod tests;
