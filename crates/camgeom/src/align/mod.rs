//! Aligning N images from pairwise correspondences: which images belong together, and where each
//! lands on the reference image's plane (or, for a camera turning about its centre, its rotation
//! and the focal length).
//!
//! Input: for some pairs of images (i, j), matched pixels `points_i[k] <-> points_j[k]` (pixels,
//! (0, 0) = centre of the top-left pixel; from feature matching, or any other source), outliers
//! allowed. Pipeline:
//! 1. Each pair's homography `j_from_i` by RANSAC ([`find_homography_ransac`]); the pair is
//!    verified when its inliers number at least `min_inliers` and more than 8 + 0.3 x its
//!    matches (Brown & Lowe 2007's test of a true image match).
//! 2. The match graph of verified pairs and its connected components: the component holding the
//!    reference (given, or the largest) is aligned; every other image is left out, named with its
//!    reason (no verified pair, or a component apart), never glued on.
//! 3. The reference: given, or the centre of the maximum spanning tree (weights: inliers), from
//!    which chained homographies drift least; initial homographies along that tree.
//! 4. Bundle adjustment of every image's homography (or rotation, and the focal length) over
//!    all verified inliers of all pairs at once, with a robust (Huber) loss: loops close instead
//!    of accumulating the tree's errors.

mod bundle;
mod graph;
mod planar;
mod rotation;

pub use rotation::focal_from_homography;

use crate::homography::find_homography_ransac;
use crate::ransac::RansacOptions;
use crate::{Error, Result};
use bundle::{BundleOptions, Track};
use graph::Edge;
use nalgebra::Matrix3;
use rayon::prelude::*;

/// The motion between the images.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    /// Views of one plane: a homography per image to the reference's plane.
    Planar,
    /// A camera turning about its centre (any scene): a rotation per image and one focal
    /// length (principal points at the image centres, square pixels, no distortion).
    Rotation,
}

/// Matched pixels of images `i` and `j`: `points_i[k]` (in image i) and `points_j[k]` (in j).
#[derive(Debug, Clone, Copy)]
pub struct Matches<'a> {
    pub i: usize,
    pub j: usize,
    pub points_i: &'a [[f64; 2]],
    pub points_j: &'a [[f64; 2]],
}

/// Options of [`align`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlignOptions {
    pub motion: Motion,
    /// The reference image; `None`: the centre of the match graph.
    pub reference: Option<usize>,
    /// Each pair's RANSAC (its threshold is in pixels of image j).
    pub ransac: RansacOptions,
    /// Fewest inliers of a verified pair (besides Brown & Lowe's 8 + 0.3 x matches).
    pub min_inliers: usize,
    /// Huber scale of the bundle adjustment, pixels: residuals beyond it count linearly.
    pub loss_scale: f64,
    /// Bundle adjustment iterations, at most.
    pub max_iterations: usize,
}

impl Default for AlignOptions {
    fn default() -> Self {
        AlignOptions {
            motion: Motion::Planar,
            reference: None,
            ransac: RansacOptions::default(),
            min_inliers: 12,
            loss_scale: 1.5,
            max_iterations: 100,
        }
    }
}

/// Why an image is left out of the alignment.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Exclusion {
    /// No pair with it was verified.
    NoVerifiedPair,
    /// Its verified pairs join it only to these images (sorted, itself included), apart from the
    /// aligned ones.
    SeparateComponent(Vec<usize>),
}

/// What became of one pair.
#[derive(Debug, Clone, PartialEq)]
pub struct PairReport {
    pub i: usize,
    pub j: usize,
    pub matches: usize,
    pub inliers: usize,
    /// Whether it passed the verification (and so joins the match graph).
    pub verified: bool,
    /// The pair's own homography `j_from_i` (pixels), where RANSAC found one.
    pub j_from_i: Option<Matrix3<f64>>,
    /// RMS of its inliers' residuals after the bundle adjustment (pixels), for verified pairs in
    /// the aligned component.
    pub rms: Option<f64>,
}

/// The result of [`align`].
#[derive(Debug, Clone, PartialEq)]
pub struct Alignment {
    pub motion: Motion,
    /// The reference image (its homography is the identity, its rotation the identity).
    pub reference: usize,
    /// `ref_from_image[k]` (pixels, x_ref ~ H x_k); `None` for images left out. With rotations:
    /// the reference camera's view of the direction seen, `K R_ref R_k^T K^-1`.
    pub ref_from_image: Vec<Option<Matrix3<f64>>>,
    /// With [`Motion::Rotation`]: each image's `cam_from_world` rotation (world = the reference
    /// camera's frame), `None` for images left out.
    pub rotations: Vec<Option<Matrix3<f64>>>,
    /// With [`Motion::Rotation`]: the focal length (pixels).
    pub focal: Option<f64>,
    /// Images left out, with the reason, in index order.
    pub left_out: Vec<(usize, Exclusion)>,
    /// Every input pair, in input order.
    pub pairs: Vec<PairReport>,
    /// The spanning tree the initial estimate followed (pairs of images).
    pub tree: Vec<(usize, usize)>,
    /// RMS of all inlier residuals before and after the bundle adjustment (pixels).
    pub initial_rms: f64,
    pub rms: f64,
    /// Bundle adjustment iterations.
    pub iterations: usize,
}

fn check(sizes: &[(usize, usize)], matches: &[Matches], o: &AlignOptions) -> Result<()> {
    if sizes.is_empty() {
        return Err(Error::not_enough("an alignment (images)", 1, 0));
    }
    if let Some(k) = sizes.iter().position(|&(w, h)| w == 0 || h == 0) {
        return Err(Error::invalid("sizes", format!("expected non-empty images, image {k} is {}x{}", sizes[k].0, sizes[k].1)));
    }
    let n = sizes.len();
    for (p, m) in matches.iter().enumerate() {
        if m.i >= n || m.j >= n || m.i == m.j {
            return Err(Error::invalid(
                "matches",
                format!("expected pairs of two different images below {n}, pair {p} is ({}, {})", m.i, m.j),
            ));
        }
        if m.points_i.len() != m.points_j.len() {
            return Err(Error::invalid(
                "matches",
                format!("expected as many points in both images, pair {p} has {} and {}", m.points_i.len(), m.points_j.len()),
            ));
        }
        if let Some(k) = m.points_i.iter().chain(m.points_j).position(|q| !(q[0].is_finite() && q[1].is_finite())) {
            return Err(Error::invalid(
                "matches",
                format!("expected finite points, pair {p} has a non-finite one (row {})", k % m.points_i.len().max(1)),
            ));
        }
    }
    if let Some(r) = o.reference {
        if r >= n {
            return Err(Error::invalid("reference", format!("expected an image index below {n}, got {r}")));
        }
    }
    o.ransac.check()?;
    if !(o.loss_scale.is_finite() && o.loss_scale > 0.0) {
        return Err(Error::invalid("loss_scale", format!("expected a positive number, got {}", o.loss_scale)));
    }
    Ok(())
}

/// Align the images of sizes `sizes` (width, height) from the pairwise `matches` (see the
/// module documentation).
///
/// Errors: invalid sizes, pairs or options; `Error::NoConsensus` when no pair is verified with
/// the reference (or at all); `Error::Degenerate` when the images' homographies cannot be
/// chained (a singular one).
pub fn align(sizes: &[(usize, usize)], matches: &[Matches], options: &AlignOptions) -> Result<Alignment> {
    check(sizes, matches, options)?;
    let n = sizes.len();
    // 1. Pairwise verification.
    let fits: Vec<_> = matches
        .par_iter()
        .map(|m| {
            let fit = (m.points_i.len() >= 4).then(|| find_homography_ransac(m.points_i, m.points_j, &options.ransac).ok()).flatten();
            let verified = fit
                .as_ref()
                .is_some_and(|f| f.num_inliers >= options.min_inliers && f.num_inliers as f64 > 8.0 + 0.3 * m.points_i.len() as f64);
            (fit, verified)
        })
        .collect();
    let mut pairs: Vec<PairReport> = matches
        .iter()
        .zip(&fits)
        .map(|(m, (fit, verified))| PairReport {
            i: m.i,
            j: m.j,
            matches: m.points_i.len(),
            inliers: fit.as_ref().map_or(0, |f| f.num_inliers),
            verified: *verified,
            j_from_i: fit.as_ref().map(|f| f.dst_from_src),
            rms: None,
        })
        .collect();
    // 2. The match graph and the component aligned.
    let edges: Vec<Edge> = pairs.iter().filter(|p| p.verified).map(|p| Edge { i: p.i, j: p.j, weight: p.inliers as f64 }).collect();
    let comps = graph::components(n, &edges);
    let degree = |v: usize| edges.iter().filter(|e| e.i == v || e.j == v).count();
    let main = match options.reference {
        Some(r) => comps.iter().position(|c| c.contains(&r)).expect("every node is in a component"),
        None => {
            let weight = |c: &Vec<usize>| edges.iter().filter(|e| c.contains(&e.i)).map(|e| e.weight).sum::<f64>();
            (0..comps.len())
                .max_by(|&a, &b| comps[a].len().cmp(&comps[b].len()).then(weight(&comps[a]).total_cmp(&weight(&comps[b]))).then(b.cmp(&a)))
                .expect("at least one component")
        }
    };
    let members = comps[main].clone();
    if members.len() < 2 && n > 1 {
        return Err(Error::NoConsensus(match options.reference {
            Some(r) => format!("no pair with the reference image {r} was verified"),
            None => "no pair of images was verified: nothing to align".into(),
        }));
    }
    let mut left_out = Vec::new();
    for (c, comp) in comps.iter().enumerate() {
        if c == main {
            continue;
        }
        for &v in comp {
            left_out.push((v, if degree(v) == 0 { Exclusion::NoVerifiedPair } else { Exclusion::SeparateComponent(comp.clone()) }));
        }
    }
    left_out.sort_by_key(|l| l.0);
    // 3. Reference and initial estimate along the maximum spanning tree.
    let inside: Vec<bool> = (0..n).map(|v| members.contains(&v)).collect();
    let main_edges: Vec<Edge> = edges.iter().copied().filter(|e| inside[e.i]).collect();
    let tree = graph::max_spanning_tree(n, &main_edges);
    let reference = options.reference.unwrap_or_else(|| graph::centre(&members, &tree, n));
    let pair_of =
        |e: &Edge| pairs.iter().filter(|p| p.verified && p.i == e.i && p.j == e.j).max_by_key(|p| p.inliers).and_then(|p| p.j_from_i);
    let adj = graph::adjacency(n, &tree);
    let (_, order) = graph::bfs(&adj, reference);
    let mut initial = vec![None; n];
    initial[reference] = Some(Matrix3::identity());
    for &(w, e) in order.iter().skip(1) {
        let e = tree[e.expect("a tree edge")];
        let v = if e.i == w { e.j } else { e.i };
        let j_from_i = pair_of(&e).expect("tree edges are verified pairs");
        let hv: Matrix3<f64> = initial[v].expect("parents come first");
        // ref_from_w = ref_from_v * v_from_w.
        let v_from_w = if w == e.j { j_from_i.try_inverse() } else { Some(j_from_i) };
        let v_from_w = v_from_w.ok_or_else(|| Error::degenerate(format!("the homography of pair ({}, {}) is singular", e.i, e.j)))?;
        initial[w] = Some(hv * v_from_w);
    }
    // 4. Bundle adjustment over every verified inlier of the component.
    let mut tracks = Vec::new();
    let mut track_pair = Vec::new();
    for (pi, (m, (fit, verified))) in matches.iter().zip(&fits).enumerate() {
        if !*verified || !inside[m.i] {
            continue;
        }
        let fit = fit.as_ref().expect("verified pairs have a fit");
        for k in (0..m.points_i.len()).filter(|&k| fit.inliers[k]) {
            tracks.push(Track { obs: vec![(m.i, m.points_i[k]), (m.j, m.points_j[k])] });
            track_pair.push(pi);
        }
    }
    let free: Vec<bool> = (0..n).map(|v| inside[v] && v != reference).collect();
    let bundle_opts = BundleOptions { scale: options.loss_scale, max_iterations: options.max_iterations, cost_tolerance: 1e-12 };
    let refined = match options.motion {
        Motion::Planar => refine_planar(sizes, &initial, &tracks, &free, reference, &bundle_opts)?,
        Motion::Rotation => {
            let verified: Vec<(usize, usize, Matrix3<f64>)> =
                pairs.iter().filter(|p| p.verified && inside[p.i]).filter_map(|p| p.j_from_i.map(|h| (p.i, p.j, h))).collect();
            rotation::refine(sizes, &initial, &verified, &tracks, &free, reference, &bundle_opts)?
        }
    };
    // Per-pair and overall residuals.
    let mut sums = vec![(0.0, 0usize); pairs.len()];
    for (r2, &pi) in refined.residuals.iter().zip(&track_pair) {
        sums[pi].0 += r2;
        sums[pi].1 += 2;
    }
    for (p, (s, c)) in pairs.iter_mut().zip(sums) {
        if c > 0 {
            p.rms = Some((s / c as f64).sqrt());
        }
    }
    Ok(Alignment {
        motion: options.motion,
        reference,
        ref_from_image: refined.ref_from_image,
        rotations: refined.rotations,
        focal: refined.focal,
        left_out,
        pairs,
        tree: tree.iter().map(|e| (e.i, e.j)).collect(),
        initial_rms: refined.initial_rms,
        rms: refined.rms,
        iterations: refined.iterations,
    })
}

/// What a model's refinement gives back.
pub(crate) struct Refined {
    pub ref_from_image: Vec<Option<Matrix3<f64>>>,
    pub rotations: Vec<Option<Matrix3<f64>>>,
    pub focal: Option<f64>,
    /// Per track, the sum of its observations' squared residuals (pixels^2), after.
    pub residuals: Vec<f64>,
    pub initial_rms: f64,
    pub rms: f64,
    pub iterations: usize,
}

/// Per track, the sum of its observations' squared residuals under `model`.
pub(crate) fn track_residuals<M: bundle::Model>(model: &M, points: &[M::Point], tracks: &[Track]) -> Vec<f64> {
    let (mut jc, mut jp, mut jg) = (vec![0.0; 2 * M::CAM], [0.0; 4], vec![0.0; 2 * M::GLOBAL]);
    points
        .iter()
        .zip(tracks)
        .map(|(p, t)| {
            t.obs
                .iter()
                .map(|&(k, x)| match model.project(k, p, &mut jc, &mut jp, &mut jg) {
                    Some(y) => (y[0] - x[0]).powi(2) + (y[1] - x[1]).powi(2),
                    None => f64::INFINITY,
                })
                .sum()
        })
        .collect()
}

/// RMS over all observations of per-track squared-residual sums.
pub(crate) fn rms(residuals: &[f64], tracks: &[Track]) -> f64 {
    let obs: usize = tracks.iter().map(|t| t.obs.len()).sum();
    (residuals.iter().sum::<f64>() / obs.max(1) as f64).sqrt()
}

fn refine_planar(
    sizes: &[(usize, usize)],
    initial: &[Option<Matrix3<f64>>],
    tracks: &[Track],
    free: &[bool],
    reference: usize,
    opts: &BundleOptions,
) -> Result<Refined> {
    let norms: Vec<planar::Norm> = sizes.iter().map(|&(w, h)| planar::Norm::of(w, h)).collect();
    // Images outside the component keep a placeholder (never observed, never refined).
    let start: Vec<Matrix3<f64>> = initial.iter().map(|h| h.unwrap_or_else(Matrix3::identity)).collect();
    let mut model =
        planar::Planar::new(&start, norms.clone(), reference).ok_or_else(|| Error::degenerate("an initial homography is singular"))?;
    // The points: the mean of each match's two views on the reference plane (normalised).
    let nr = norms[reference].matrix();
    let mut points: Vec<planar::PlanePoint> = tracks
        .iter()
        .map(|t| {
            let mut acc = [0.0, 0.0];
            for &(k, x) in &t.obs {
                let p = nr * start[k] * nalgebra::Vector3::new(x[0], x[1], 1.0);
                acc[0] += p.x / p.z / t.obs.len() as f64;
                acc[1] += p.y / p.z / t.obs.len() as f64;
            }
            acc
        })
        .collect();
    // Orient each homography so that its observed points have w > 0 (a sign is free).
    for (k, g) in model.g.iter_mut().enumerate() {
        let first = tracks.iter().zip(&points).find(|(t, _)| t.obs.iter().any(|o| o.0 == k));
        if let Some((_, p)) = first {
            if (*g * nalgebra::Vector3::new(p[0], p[1], 1.0)).z < 0.0 {
                *g = -*g;
            }
        }
    }
    let initial_rms = rms(&track_residuals(&model, &points, tracks), tracks);
    let report = bundle::adjust(&mut model, &mut points, tracks, free, opts)?;
    let residuals = track_residuals(&model, &points, tracks);
    let ref_from_image =
        model.ref_from_image(reference).into_iter().zip(initial).map(|(h, i)| if i.is_some() { h } else { None }).collect();
    Ok(Refined {
        ref_from_image,
        rotations: vec![None; sizes.len()],
        focal: None,
        rms: rms(&residuals, tracks),
        residuals,
        initial_rms,
        iterations: report.iterations,
    })
}

#[cfg(test)]
mod tests;
