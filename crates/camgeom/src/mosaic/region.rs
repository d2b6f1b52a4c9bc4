//! Regions of a planar mosaic made apart, as the chunks of a distributed job are: the plan
//! rebuilt from the images' sizes and what was solved once from their pixels (gains, graph-cut
//! seams), the images a region needs, and the region made from those images alone.
//!
//! A region made so has the bits of the same pixels of the whole mosaic: the plan is the same
//! (placement is a function of the sizes and homographies; gains and seams are given), and a
//! tile reads only the images reaching what it samples, which [`MosaicPlan::sources`] lists.
//! Dropping the other images changes nothing a tile computes: they are skipped where they do not
//! reach, the distance seam's ties go to the lower index (the order is kept), and a graph-cut
//! label of an image that does not cover a pixel gives it no share there.

use super::area::Area;
use super::graphcut::LabelMap;
use super::plan::MosaicPlan;
use super::seams::SeamPlan;
use super::{bare_plan, colour_layout, multiband, place_planar, Blend, GainCompensation, MosaicOptions, Progress, Seams};
use crate::image::{Image, ImageView, Pixel};
use crate::{Error, Result};
use nalgebra::Matrix3;

/// Graph-cut seams as found on the coarse grid: grid point (a, b) is canvas pixel
/// (off + step a, off + step b) with off = (step - 1) / 2; `labels` (row-major, `width` x
/// `height`) holds the image each point is taken from, `u32::MAX` where none covers it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SeamLabels {
    pub step: usize,
    pub width: usize,
    pub height: usize,
    pub labels: Vec<u32>,
}

/// What a plan learnt from the images' pixels, to rebuild it elsewhere from their sizes.
#[derive(Debug, Clone, PartialEq)]
pub struct Solved {
    /// One gain per image (one for all channels, or one per colour channel).
    pub gains: Vec<Vec<f64>>,
    /// The graph-cut seams, if the plan has them.
    pub seams: Option<SeamLabels>,
}

impl MosaicPlan {
    /// The gains and seams this plan solved from the images.
    pub fn solved(&self) -> Solved {
        Solved {
            gains: self.gains.clone(),
            seams: match &self.seams {
                SeamPlan::Labels(m) => Some(SeamLabels { step: m.step, width: m.width, height: m.height, labels: m.labels.clone() }),
                _ => None,
            },
        }
    }

    /// The images (indices, ascending) that making `area` samples: those reaching what any tile
    /// crossing it reads. Empty for an area outside the canvas.
    pub fn sources(&self, area: &Area) -> Vec<usize> {
        let area = area.intersect(&self.canvas());
        if area.is_empty() {
            return Vec::new();
        }
        let mut used = vec![false; self.placed.len()];
        for core in self.tiles_of(&area) {
            let samples = match self.blend {
                Blend::MultiBand { levels } => multiband::tile_samples(self, core, levels),
                _ => core,
            };
            for (u, p) in used.iter_mut().zip(&self.placed) {
                *u |= !p.reach_in(&samples).is_empty();
            }
        }
        (0..used.len()).filter(|&i| used[i]).collect()
    }

    /// The plan restricted to images `keep` (ascending, distinct), in that order.
    fn subset(&self, keep: &[usize]) -> MosaicPlan {
        let mut renumber = vec![u32::MAX; self.placed.len()];
        for (k, &i) in keep.iter().enumerate() {
            renumber[i] = k as u32;
        }
        let seams = match &self.seams {
            SeamPlan::Labels(m) => SeamPlan::Labels(LabelMap {
                labels: m.labels.iter().map(|&l| renumber.get(l as usize).copied().unwrap_or(u32::MAX)).collect(),
                ..m.clone()
            }),
            other => other.clone(),
        };
        MosaicPlan {
            placed: keep.iter().map(|&i| self.placed[i].clone()).collect(),
            gains: keep.iter().map(|&i| self.gains[i].clone()).collect(),
            gains_f32: keep.iter().map(|&i| self.gains_f32[i]).collect(),
            seams,
            width: self.width,
            height: self.height,
            tile_size: self.tile_size,
            blend: self.blend,
            interpolation: self.interpolation,
            colour: self.colour,
            use_alpha: self.use_alpha,
            output_alpha: self.output_alpha,
            full_range: self.full_range,
        }
    }

    /// Make the canvas pixels of `area` from some of the plan's images, given as (index,
    /// image): at least every image [`Self::sources`] names for it. The same bits as
    /// [`Self::render`] with all the images.
    pub fn render_from<T: Pixel>(&self, images: &[(usize, ImageView<T>)], area: Area, progress: Option<Progress>) -> Result<Image<T>> {
        let n = self.placed.len();
        for w in images.windows(2) {
            if w[0].0 >= w[1].0 {
                return Err(Error::invalid(
                    "indices",
                    format!("expected ascending, distinct image indices, got {} then {}", w[0].0, w[1].0),
                ));
            }
        }
        if let Some((i, _)) = images.iter().find(|(i, _)| *i >= n) {
            return Err(Error::invalid("indices", format!("expected image indices below the plan's {n} images, got {i}")));
        }
        let given: Vec<usize> = images.iter().map(|(i, _)| *i).collect();
        if let Some(m) = self.sources(&area).into_iter().find(|i| given.binary_search(i).is_err()) {
            return Err(Error::invalid("images", format!("the area {area:?} needs image {m}, which was not given")));
        }
        let mut sub = self.subset(&given);
        for (p, (_, img)) in sub.placed.iter_mut().zip(images) {
            p.apply_alpha(img, self.use_alpha, self.full_range);
        }
        let views: Vec<ImageView<T>> = images.iter().map(|(_, v)| *v).collect();
        sub.render(&views, area, progress)
    }
}

/// The plan of a planar mosaic (as [`super::plan_mosaic`] makes it) rebuilt from the images'
/// sizes (width, height), their channel count and sample type `T`, with the gains and seams
/// `solved` from their pixels before (by [`MosaicPlan::solved`]). Without `solved`, only
/// plans that learn nothing from the pixels (no gain compensation, no graph-cut seams) can be
/// made. Alpha footprints are read from the images when regions are made
/// ([`MosaicPlan::render_from`]). Returns the plan, the canvas offset and `canvas_from_image`.
pub fn plan_from_sizes<T: Pixel>(
    sizes: &[(usize, usize)],
    channels: usize,
    ref_from_image: &[Matrix3<f64>],
    options: &MosaicOptions,
    solved: Option<&Solved>,
) -> Result<(MosaicPlan, [i64; 2], Vec<Matrix3<f64>>)> {
    if !(1..=4).contains(&channels) {
        return Err(Error::invalid("channels", format!("expected 1 to 4 channels, got {channels}")));
    }
    let (placed, width, height, offset, canvas_from_image) = place_planar(sizes, ref_from_image, options)?;
    let colour = colour_layout(channels, options.use_alpha).0;
    let mut plan = bare_plan::<T>(placed, width, height, colour, options);
    let n = sizes.len();
    let gains_asked = options.gain != GainCompensation::Off;
    let graphcut = options.seams_used() == Seams::GraphCut;
    let Some(s) = solved else {
        if gains_asked || graphcut {
            return Err(Error::invalid(
                "solved",
                "gain compensation and graph-cut seams are solved from the images' pixels: give \
                 what a plan made from the images solved",
            ));
        }
        return Ok((plan, offset, canvas_from_image));
    };
    let per_image = if options.gain == GainCompensation::PerChannel { colour } else { 1 };
    if s.gains.len() != n || s.gains.iter().any(|g| g.len() != per_image) {
        return Err(Error::invalid("gains", format!("expected {n} gains of {per_image} value(s) each, as the options solve")));
    }
    if s.gains.iter().flatten().any(|g| !(g.is_finite() && *g > 0.0)) {
        return Err(Error::invalid("gains", "expected positive finite gains"));
    }
    plan.set_gains(s.gains.clone());
    match (&s.seams, graphcut) {
        (Some(l), true) => {
            if l.step == 0
                || l.width == 0
                || l.height == 0
                || l.labels.len() != l.width * l.height
                || l.labels.iter().any(|&v| v != u32::MAX && v as usize >= n)
            {
                return Err(Error::invalid(
                    "seam_labels",
                    format!("expected a {}x{} grid of image indices below {n} (or none), step >= 1", l.width, l.height),
                ));
            }
            plan.seams = SeamPlan::Labels(LabelMap { step: l.step, width: l.width, height: l.height, labels: l.labels.clone() });
        }
        (None, false) => {}
        _ => return Err(Error::invalid("seam_labels", "expected seam labels exactly when the options ask for graph-cut seams")),
    }
    Ok((plan, offset, canvas_from_image))
}
