//! The mosaic plan and the tile loop.
//!
//! A plan holds everything decided once for the whole canvas: where each image lands
//! ([`Placed`]), the gains (solved from subsampled overlaps) and the seams (found on a
//! downsampled canvas). The canvas is then made tile by tile on a fixed grid of
//! `tile_size`-pixel squares from the canvas's top-left pixel: a tile samples only the images
//! that reach it, over the region it needs (the tile itself, plus for multi-band blending the
//! halo its pyramid levels read), and blends them. A tile's pixels depend on nothing but the
//! plan, the images and the tile's place on the grid, so any set of whole tiles (one region of a
//! larger job, a chunk of a distributed one) has the same bits as the same pixels of the whole
//! canvas; and since each tile reads everything its pixels depend on, tile borders do not show.
//! Memory is the output plus, per thread at work, the samples and pyramids of one tile.

use super::area::Area;
use super::placed::{Grid, Placed, Samples};
use super::seams::SeamPlan;
use super::{composite, multiband, Blend, Progress, Stage};
use crate::image::{Image, ImageView, Pixel};
use crate::warp::{Border, Interpolation};
use crate::{Error, Result};
use rayon::prelude::*;
use std::sync::Mutex;

/// One image sampled over an area of the canvas.
pub(crate) struct Layer<T> {
    /// Index of the image.
    pub image: usize,
    /// The canvas pixels sampled.
    pub area: Area,
    pub samples: Samples<T>,
}

/// What a plan decided for the whole canvas, from which any region of it can be made (see
/// the module documentation).
#[derive(Debug, Clone)]
pub struct MosaicPlan {
    /// Canvas size in pixels.
    pub width: usize,
    pub height: usize,
    /// Side of the square tiles the canvas is made in (their grid starts at pixel (0, 0)).
    pub tile_size: usize,
    /// The gain applied to each image (one per colour channel, or one for all).
    pub gains: Vec<Vec<f64>>,
    pub(crate) placed: Vec<Placed>,
    /// The gains per colour channel, as the blends apply them.
    pub(crate) gains_f32: Vec<[f32; 4]>,
    pub(crate) seams: SeamPlan,
    pub(crate) blend: Blend,
    pub(crate) interpolation: Interpolation,
    /// Colour channels of the output (1 or 3).
    pub(crate) colour: usize,
    /// Whether the last channel of 2- and 4-channel images is alpha.
    pub(crate) use_alpha: bool,
    /// Whether the output has an alpha channel (coverage).
    pub(crate) output_alpha: bool,
    /// Sample type range (1 for floats, the maximum for integers).
    pub(crate) full_range: f32,
}

/// A plan and the images it is made from, as the tile functions see them.
pub(crate) struct TileJob<'a, T> {
    pub plan: &'a MosaicPlan,
    pub images: &'a [ImageView<'a, T>],
    /// Working buffers handed from tile to tile (and from one mosaic to the next).
    pub pool: &'static Pool,
}

/// Working buffers reused between tiles and between mosaics: a fresh large allocation costs a
/// page fault per 4 KiB on first touch (measured: a third of a multi-band mosaic's time), more
/// than the blending done in it. At most [`Pool::KEEP`] bytes are kept between uses.
pub(crate) struct Pool(Mutex<Vec<Vec<f32>>>);

/// The process's pool.
pub(crate) static POOL: Pool = Pool(Mutex::new(Vec::new()));

impl Pool {
    /// Bytes of free buffers kept at most.
    const KEEP: usize = 64 << 20;

    /// A buffer of `len` values: zeros if `zeroed`, otherwise whatever it held (for buffers
    /// the caller writes in full).
    pub fn take(&self, len: usize, zeroed: bool) -> Vec<f32> {
        let found = {
            let mut free = self.0.lock().unwrap_or_else(|e| e.into_inner());
            // The smallest that fits, else the largest (it grows once).
            let fit = (0..free.len()).filter(|&i| free[i].capacity() >= len).min_by_key(|&i| free[i].capacity());
            let pick = fit.or_else(|| (0..free.len()).max_by_key(|&i| free[i].capacity()));
            pick.map(|i| free.swap_remove(i))
        };
        let mut v = found.unwrap_or_default();
        if zeroed {
            v.clear();
        }
        v.resize(len, 0.0);
        v.truncate(len);
        v
    }

    /// Return a buffer for reuse (dropped if the pool holds enough already).
    pub fn give(&self, v: Vec<f32>) {
        if v.capacity() == 0 {
            return;
        }
        let mut free = self.0.lock().unwrap_or_else(|e| e.into_inner());
        let held: usize = free.iter().map(|b| b.capacity() * 4).sum();
        if held + v.capacity() * 4 <= Self::KEEP {
            free.push(v);
        }
    }
}

impl<T: Pixel> TileJob<'_, T> {
    /// Every image whose footprint reaches `area`, sampled over `region(i, reach)` where
    /// `reach` is the part of `area` it may reach (skipped if that region is empty), with
    /// `border` and, if `weights`, feather weights.
    pub fn layers(&self, area: &Area, region: impl Fn(usize, Area) -> Area, border: Border, weights: bool) -> Result<Vec<Layer<T>>> {
        let plan = self.plan;
        let mut out = Vec::new();
        for (i, (p, img)) in plan.placed.iter().zip(self.images).enumerate() {
            let reach = p.reach_in(area);
            if reach.is_empty() {
                continue;
            }
            let r = region(i, reach);
            if r.is_empty() {
                continue;
            }
            let samples = p.sample(img, &Grid::of(&r), border, plan.interpolation, weights)?;
            out.push(Layer { image: i, area: r, samples });
        }
        Ok(out)
    }
}

/// Tiles made in parallel at a time: enough to keep every thread busy, few enough that their
/// buffers stay small.
fn batch() -> usize {
    4 * rayon::current_num_threads().max(1)
}

impl MosaicPlan {
    /// Set the gains (one per image, each one for all channels or one per colour channel).
    pub(crate) fn set_gains(&mut self, g: Vec<Vec<f64>>) {
        self.gains_f32 = g.iter().map(|gi| std::array::from_fn(|ch| gi[ch.min(gi.len() - 1)] as f32)).collect();
        self.gains = g;
    }

    /// The tiles of the canvas grid that `area` crosses, each clipped to the canvas.
    pub(crate) fn tiles_of(&self, area: &Area) -> Vec<Area> {
        let ts = self.tile_size as i64;
        let mut tiles = Vec::new();
        for ty in area.y0.div_euclid(ts)..=(area.y1 - 1).div_euclid(ts) {
            for tx in area.x0.div_euclid(ts)..=(area.x1 - 1).div_euclid(ts) {
                tiles.push(Area::new(tx * ts, ty * ts, (tx + 1) * ts, (ty + 1) * ts).intersect(&self.canvas()));
            }
        }
        tiles
    }

    /// The canvas as one area.
    pub fn canvas(&self) -> Area {
        Area::of_size(self.width, self.height)
    }

    /// Output channels: the colour channels, then alpha (coverage) unless flattened.
    pub fn output_channels(&self) -> usize {
        self.colour + self.output_alpha as usize
    }

    /// Check that `images` are the ones the plan was made for (count, size, channels).
    pub(crate) fn check_images<T: Pixel>(&self, images: &[ImageView<T>], channels: usize) -> Result<()> {
        if images.len() != self.placed.len() {
            return Err(Error::invalid("images", format!("expected the plan's {} images, got {}", self.placed.len(), images.len())));
        }
        for (i, (img, p)) in images.iter().zip(&self.placed).enumerate() {
            if (img.width(), img.height()) != (p.width, p.height) || img.channels() != channels {
                return Err(Error::invalid(
                    "images",
                    format!(
                        "expected image {i} of {}x{} with {channels} channels as planned, got {}x{} with {}",
                        p.width,
                        p.height,
                        img.width(),
                        img.height(),
                        img.channels()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Make the canvas pixels of `area` (which must lie in the canvas) from `images` (the
    /// plan's images, in its order): colour channels then, unless flattened, alpha (full range
    /// where an image covers the pixel, 0 elsewhere; colour 0 where none does). Any area gives
    /// the same bits as the same pixels of the whole canvas. `progress` is told of each batch of
    /// tiles done ([`Stage::Blend`]).
    pub fn render<T: Pixel>(&self, images: &[ImageView<T>], area: Area, progress: Option<Progress>) -> Result<Image<T>> {
        if area.is_empty() || !self.canvas().contains_area(&area) {
            return Err(Error::invalid(
                "area",
                format!("expected a non-empty area inside the {}x{} canvas, got {area:?}", self.width, self.height),
            ));
        }
        let channels = images.first().map_or(0, |im| im.channels());
        self.check_images(images, channels)?;
        let job = TileJob { plan: self, images, pool: &POOL };
        let tiles = self.tiles_of(&area);
        let out_c = self.output_channels();
        let (aw, ah) = (area.width(), area.height());
        let mut data = vec![T::default(); aw * ah * out_c];
        let total = tiles.len();
        if let Some(p) = progress {
            p(Stage::Blend, 0, total);
        }
        let mut done = 0;
        for chunk in tiles.chunks(batch()) {
            let made: Vec<(Area, Vec<T>)> = chunk
                .par_iter()
                .map(|core| {
                    let samples = match self.blend {
                        Blend::MultiBand { levels } => multiband::multiband_tile(&job, *core, levels)?,
                        _ => composite::composite_tile(&job, *core)?,
                    };
                    Ok((*core, samples))
                })
                .collect::<Result<_>>()?;
            // Each output row takes its pieces from the tiles that cross it.
            let y_lo = made.iter().map(|m| m.0.y0).min().unwrap_or(0).max(area.y0);
            let y_hi = made.iter().map(|m| m.0.y1).max().unwrap_or(0).min(area.y1);
            if y_lo < y_hi {
                let rows = &mut data[(y_lo - area.y0) as usize * aw * out_c..(y_hi - area.y0) as usize * aw * out_c];
                rows.par_chunks_mut(aw * out_c).enumerate().for_each(|(r, drow)| {
                    let y = y_lo + r as i64;
                    for (core, samples) in &made {
                        if y < core.y0 || y >= core.y1 {
                            continue;
                        }
                        let (x0, x1) = (core.x0.max(area.x0), core.x1.min(area.x1));
                        let src = ((y - core.y0) as usize * core.width() + (x0 - core.x0) as usize) * out_c;
                        let dst = (x0 - area.x0) as usize * out_c;
                        let len = (x1 - x0) as usize * out_c;
                        drow[dst..dst + len].copy_from_slice(&samples[src..src + len]);
                    }
                });
            }
            done += chunk.len();
            if let Some(p) = progress {
                p(Stage::Blend, done, total);
            }
        }
        Image::from_vec(data, aw, ah, out_c)
    }
}
