//! The sample grid: every output sample's exact ray, laid out so that a triangle finds the
//! samples under it without knowing the lens.
//!
//! Rays are compared on an ideal image plane, where a projection through (or parallel to) the
//! rays keeps straight 3D edges straight: for central cameras the faces of a cube around the
//! camera centre (a ray goes to the face of its largest coordinate, at (d.u / d.n, d.v / d.n) on
//! that face; a narrow camera uses only the +Z face, the ideal pinhole image plane (x/z, y/z));
//! for parallel cameras the plane Z = 0, at the ray's start. Two layouts:
//!
//! - [`Lattice`]: where every sample's point on the +Z face (or start) is an affine function of
//!   the sample's column and row, to 1e-8 of a sample spacing (an ideal pinhole camera with any
//!   intrinsics, every parallel camera of the crate), the samples are a regular grid there and
//!   the rasteriser walks them with edge functions affine in (column, row). Nothing per sample
//!   is stored.
//! - [`Binned`]: otherwise (a lens), the samples are binned in cells of the faces, sized to the
//!   local sample spacing (median over the face), grouped in tiles of [`TILE`] x [`TILE`]
//!   cells, the unit of parallel work; samples are stored sorted by (face, tile, cell), so each
//!   tile owns a contiguous range of them and each cell row inside a tile is contiguous too. A
//!   triangle covers, on each face, the interior of the projection of its vertices (clipped
//!   where it crosses behind the face), and its bounding box there bounds the samples it may hit.

use super::camera::{RayModel, RenderCamera};
use crate::{Error, Result};
use rayon::prelude::*;

/// Cells per tile side (binned layout).
pub(crate) const TILE: usize = 16;
/// Samples per tile side (lattice layout): a tile's depth and id buffers (32 kB) stay in L1.
pub(crate) const LATTICE_TILE: usize = 64;
/// Zero entries after the sorted rays, so that 8-lane loads at the end of a range stay inside.
pub(crate) const PAD: usize = 8;

/// One binning plane: a cube face (central cameras) or the plane Z = 0 (parallel cameras).
#[derive(Debug, Clone)]
pub(crate) struct Face {
    /// (u, v, n): coordinates on the face are (d.u / d.n, d.v / d.n) for central rays, (x, y)
    /// for parallel ones.
    pub axes: [[f64; 3]; 3],
    /// Lower corner of cell (0, 0) and cell size, along u and v.
    pub origin: [f64; 2],
    pub cell: [f64; 2],
    /// Cells along u and v.
    pub cells: [usize; 2],
    /// Tiles along u and v.
    pub tiles: [usize; 2],
    /// Index of this face's first cell among all cells, and of its first tile among all tiles.
    pub cell_base: usize,
    pub tile_base: usize,
}

impl Face {
    /// Global cell index of cell (a, b) (cell coordinates on this face).
    #[inline(always)]
    pub fn cell_index(&self, a: usize, b: usize) -> usize {
        let (ta, tb) = (a / TILE, b / TILE);
        self.cell_base + ((tb * self.tiles[0] + ta) * TILE + b % TILE) * TILE + a % TILE
    }

    /// Cell range [lo, hi] (inclusive, clamped) covering face coordinates [lo, hi] along
    /// axis k, or `None` if it misses the grid.
    #[inline]
    pub fn cell_range(&self, k: usize, lo: f64, hi: f64) -> Option<(usize, usize)> {
        let n = self.cells[k] as f64;
        let a = (lo - self.origin[k]) / self.cell[k];
        let b = (hi - self.origin[k]) / self.cell[k];
        // With n an integer, floor(b) >= 0 iff b >= 0 and floor(a) < n iff a < n; clamped to
        // [0, n - 1] first, the floors are truncations (no library call: this runs per triangle
        // and per cell row). NaN is refused as before.
        if !(b >= 0.0) || !(a < n) {
            return None;
        }
        Some((a.max(0.0) as usize, b.min(n - 1.0) as usize))
    }
}

/// A tile: its face, its tile coordinates, and its samples' range in sorted order.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Tile {
    pub face: usize,
    pub t: [usize; 2],
    pub start: usize,
    pub end: usize,
}

/// Samples on a regular lattice of the ideal plane: sample (i, j) (column and row of the sample
/// grid) sees the ray through face point m (i, j, 1): (x / z, y / z) of its direction for a
/// central camera, its start (x, y) for a parallel one.
#[derive(Debug, Clone)]
pub(crate) struct Lattice {
    pub m: [[f64; 3]; 2],
    /// The inverse map, (i, j) = inv (x, y, 1).
    pub inv: [[f64; 3]; 2],
    /// Samples along a row and a column, and tiles of [`LATTICE_TILE`] samples along each.
    pub size: [usize; 2],
    pub tiles: [usize; 2],
}

impl Lattice {
    /// An edge vector N (of E = N . d for d = (x, y, 1) on the face) in sample space: N . d =
    /// (M^T N) . (i, j, 1), M the 3 x 3 form of `m`. Linear in N, so exactly odd: a shared
    /// edge keeps exactly opposite coefficients in its two triangles.
    #[inline(always)]
    pub fn to_samples(&self, n: &[f64; 3]) -> [f64; 3] {
        let m = &self.m;
        [m[0][0] * n[0] + m[1][0] * n[1], m[0][1] * n[0] + m[1][1] * n[1], m[0][2] * n[0] + m[1][2] * n[1] + n[2]]
    }

    /// A camera-frame point in homogeneous sample coordinates: (i z, j z, z) for a central
    /// camera (its sample is (i, j) when z > 0), (i, j, 1) for a parallel one.
    #[inline(always)]
    pub fn point(&self, p: &[f64; 3], model: RayModel) -> [f64; 3] {
        let w = match model {
            RayModel::Central => p[2],
            RayModel::Parallel => 1.0,
        };
        let q = &self.inv;
        [q[0][0] * p[0] + q[0][1] * p[1] + q[0][2] * w, q[1][0] * p[0] + q[1][1] * p[1] + q[1][2] * w, w]
    }

    /// The face point of sample (i, j): the direction (x, y, 1) of a central ray, the start
    /// (x, y) (and 1) of a parallel one.
    #[inline(always)]
    pub fn ray(&self, i: f64, j: f64) -> [f64; 3] {
        let m = &self.m;
        [m[0][0] * i + m[0][1] * j + m[0][2], m[1][0] * i + m[1][1] * j + m[1][2], 1.0]
    }
}

/// Samples binned on the faces (see the module's docs).
#[derive(Debug, Clone)]
pub(crate) struct Binned {
    /// Ray of each sample in sample order (row-major): the unit direction of a central ray,
    /// (x, y, 1) for a parallel ray starting at (x, y, 0); NaN where the camera has no ray.
    pub rays: Vec<[f64; 3]>,
    /// Sorted position of each sample (`u32::MAX` where it has no ray).
    pub pos: Vec<u32>,
    /// The rays in sorted order, one array per coordinate, [`PAD`] zeros after the last.
    pub sorted: [Vec<f64>; 3],
    /// First sorted position of each cell, plus the end.
    pub cell_start: Vec<u32>,
    pub faces: Vec<Face>,
    pub tiles: Vec<Tile>,
}

impl Binned {
    /// The number of samples with a ray.
    pub fn len(&self) -> usize {
        self.sorted[0].len() - PAD
    }
}

#[derive(Debug, Clone)]
pub(crate) enum Layout {
    Lattice(Lattice),
    Binned(Binned),
}

/// The samples of an image through one camera: reusable for every pose of that camera (rays are
/// in the camera frame).
#[derive(Debug, Clone)]
pub struct SampleGrid {
    /// Output size in pixels and samples per pixel side (odd).
    pub(crate) width: usize,
    pub(crate) height: usize,
    pub(crate) supersample: usize,
    pub(crate) model: RayModel,
    pub(crate) layout: Layout,
}

const CENTRAL_FACES: usize = 6;

/// (u, v, n) of cube face f: n = +-e_k, u = e_(k+1), v = e_(k+2) (k = f / 2, sign + for even f).
fn cube_axes(f: usize) -> [[f64; 3]; 3] {
    let k = f / 2;
    let s = if f.is_multiple_of(2) { 1.0 } else { -1.0 };
    let mut e = [[0.0; 3]; 3];
    e[0][(k + 1) % 3] = 1.0;
    e[1][(k + 2) % 3] = 1.0;
    e[2][k] = s;
    e
}

#[inline(always)]
pub(crate) fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The face and face coordinates of a ray (`None` for a ray the camera does not have).
#[inline]
fn face_of(d: &[f64; 3], model: RayModel) -> Option<(usize, [f64; 2])> {
    if !d[0].is_finite() {
        return None;
    }
    if model == RayModel::Parallel {
        return Some((0, [d[0], d[1]]));
    }
    let (ax, ay, az) = (d[0].abs(), d[1].abs(), d[2].abs());
    let k = if az >= ax && az >= ay {
        2
    } else if ax >= ay {
        0
    } else {
        1
    };
    let f = 2 * k + usize::from(d[k] < 0.0);
    let w = d[k].abs();
    Some((f, [d[(k + 1) % 3] / w, d[(k + 2) % 3] / w]))
}

/// The pixel coordinates of sample (i, j) with `s` samples per pixel side.
#[inline(always)]
fn sample_pixel(i: usize, j: usize, s: usize) -> [f64; 2] {
    let s = s as f64;
    [(i as f64 + 0.5) / s - 0.5, (j as f64 + 0.5) / s - 0.5]
}

/// The rays of samples (i0 + k, j), k < `out.len()`, into `out` (NaN where the camera has none;
/// (x, y, 1) for a parallel ray starting at (x, y, 0)).
fn row_rays(camera: &dyn RenderCamera, model: RayModel, s: usize, i0: usize, j: usize, out: &mut [[f64; 3]]) {
    let px: Vec<[f64; 2]> = (0..out.len()).map(|k| sample_pixel(i0 + k, j, s)).collect();
    let mut valid = vec![false; out.len()];
    camera.ray_from_pixel(&px, out, &mut valid);
    for (r, v) in out.iter_mut().zip(valid) {
        if !v || !r.iter().all(|x| x.is_finite()) {
            *r = [f64::NAN; 3];
        } else if model == RayModel::Parallel {
            r[2] = 1.0;
        }
    }
}

impl SampleGrid {
    /// The samples of a `width` x `height` image through `camera`, `supersample` x
    /// `supersample` per pixel (odd, 1 to 7; the centre sample sits on the pixel centre).
    pub fn new(camera: &dyn RenderCamera, width: usize, height: usize, supersample: usize) -> Result<Self> {
        Self::build(camera, width, height, supersample, true)
    }

    /// As [`Self::new`]; `lattice: false` bins the samples even where they form a lattice (for
    /// tests comparing the two rasterisers).
    pub(crate) fn build(camera: &dyn RenderCamera, width: usize, height: usize, supersample: usize, lattice: bool) -> Result<Self> {
        if width == 0 || height == 0 || width > 1 << 14 || height > 1 << 14 {
            return Err(Error::invalid("size", format!("expected a width and height in 1..=16384, got {width} x {height}")));
        }
        if !(1..=7).contains(&supersample) || supersample.is_multiple_of(2) {
            return Err(Error::invalid(
                "supersample",
                format!("expected 1, 3, 5 or 7 samples per pixel side (odd, so one sits on the pixel centre), got {supersample}"),
            ));
        }
        let s = supersample;
        let (sw, sh) = (width * s, height * s);
        if sw * sh > u32::MAX as usize / 2 {
            return Err(Error::invalid("supersample", format!("{sw} x {sh} samples are too many")));
        }
        let model = camera.ray_model();
        let layout = match lattice.then(|| lattice_of(camera, model, sw, sh, s)).flatten() {
            Some(l) => Layout::Lattice(l),
            None => Layout::Binned(binned(camera, model, sw, sh, s)?),
        };
        Ok(SampleGrid { width, height, supersample: s, model, layout })
    }

    /// Output width and height in pixels.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Samples per pixel side.
    pub fn supersample(&self) -> usize {
        self.supersample
    }

    /// The ray model of the camera the grid was built for.
    pub fn ray_model(&self) -> RayModel {
        self.model
    }

    /// The number of samples with a ray.
    pub fn valid_samples(&self) -> usize {
        match &self.layout {
            Layout::Lattice(l) => l.size[0] * l.size[1],
            Layout::Binned(b) => b.len(),
        }
    }

    /// Whether the samples form a regular lattice of the ideal image plane (an ideal pinhole
    /// camera, a parallel camera), drawn by incremental edge functions over the lattice, rather
    /// than scattered by a lens (binned by where their rays meet the plane).
    pub fn is_lattice(&self) -> bool {
        matches!(self.layout, Layout::Lattice(_))
    }
}

/// The lattice of the camera's samples on the +Z face (start plane), if they form one: fitted
/// through three corner samples, then every sample checked against it (to 1e-8 of a sample
/// spacing, beyond the rays' own rounding).
fn lattice_of(camera: &dyn RenderCamera, model: RayModel, sw: usize, sh: usize, s: usize) -> Option<Lattice> {
    if sw < 2 || sh < 2 {
        return None;
    }
    let face = |d: &[f64; 3]| -> Option<[f64; 2]> {
        match model {
            RayModel::Central => (d[2] > 0.0).then(|| [d[0] / d[2], d[1] / d[2]]),
            RayModel::Parallel => Some([d[0], d[1]]),
        }
        .filter(|c| c[0].is_finite() && c[1].is_finite())
    };
    let mut corner = [[0.0; 3]; 1];
    let mut at = |i: usize, j: usize| {
        row_rays(camera, model, s, i, j, &mut corner);
        face(&corner[0])
    };
    let (c00, c10, c01) = (at(0, 0)?, at(sw - 1, 0)?, at(0, sh - 1)?);
    let di = [(c10[0] - c00[0]) / (sw - 1) as f64, (c10[1] - c00[1]) / (sw - 1) as f64];
    let dj = [(c01[0] - c00[0]) / (sh - 1) as f64, (c01[1] - c00[1]) / (sh - 1) as f64];
    let det = di[0] * dj[1] - dj[0] * di[1];
    if !(det.abs() > 0.0) || !det.is_finite() {
        return None;
    }
    let m = [[di[0], dj[0], c00[0]], [di[1], dj[1], c00[1]]];
    let a = [[dj[1] / det, -dj[0] / det], [-di[1] / det, di[0] / det]];
    let inv = [[a[0][0], a[0][1], -(a[0][0] * c00[0] + a[0][1] * c00[1])], [a[1][0], a[1][1], -(a[1][0] * c00[0] + a[1][1] * c00[1])]];
    let spacing = (di[0].hypot(di[1])).min(dj[0].hypot(dj[1]));
    let lat = Lattice { m, inv, size: [sw, sh], tiles: [sw.div_ceil(LATTICE_TILE), sh.div_ceil(LATTICE_TILE)] };
    let on_lattice = (0..sh).into_par_iter().all(|j| {
        let mut rays = vec![[0.0; 3]; sw];
        row_rays(camera, model, s, 0, j, &mut rays);
        rays.iter().enumerate().all(|(i, d)| {
            let Some(c) = face(d) else { return false };
            let f = lat.ray(i as f64, j as f64);
            let tol = 1e-8 * spacing + 16.0 * f64::EPSILON * (c[0].abs() + c[1].abs());
            (c[0] - f[0]).abs() <= tol && (c[1] - f[1]).abs() <= tol
        })
    });
    on_lattice.then_some(lat)
}

/// Per-face bounds of the samples' face coordinates, and their count.
#[derive(Clone, Copy)]
struct FaceStats {
    lo: [f64; 2],
    hi: [f64; 2],
    n: usize,
}

impl FaceStats {
    const EMPTY: FaceStats = FaceStats { lo: [f64::INFINITY; 2], hi: [f64::NEG_INFINITY; 2], n: 0 };
}

fn binned(camera: &dyn RenderCamera, model: RayModel, sw: usize, sh: usize, s: usize) -> Result<Binned> {
    let n = sw * sh;
    // Rays, positions, sorted rays, cells of the samples and up to ~4 cells per sample.
    let bytes = (n as u128) * (24 + 4 + 24 + 4 + 16);
    crate::memory::check("size", &|| format!("the rays of {sw} x {sh} samples"), Some(bytes))?;
    let mut rays = vec![[f64::NAN; 3]; n];
    rays.par_chunks_mut(sw).enumerate().for_each(|(j, r)| row_rays(camera, model, s, 0, j, r));
    let nfaces = if model == RayModel::Central { CENTRAL_FACES } else { 1 };
    let stats = rays
        .par_chunks(8192)
        .map(|chunk| {
            let mut st = [FaceStats::EMPTY; CENTRAL_FACES];
            for d in chunk {
                if let Some((f, c)) = face_of(d, model) {
                    let s = &mut st[f];
                    for (k, &ck) in c.iter().enumerate() {
                        s.lo[k] = s.lo[k].min(ck);
                        s.hi[k] = s.hi[k].max(ck);
                    }
                    s.n += 1;
                }
            }
            st
        })
        .reduce(
            || [FaceStats::EMPTY; CENTRAL_FACES],
            |mut a, b| {
                for (x, y) in a.iter_mut().zip(b) {
                    for k in 0..2 {
                        x.lo[k] = x.lo[k].min(y.lo[k]);
                        x.hi[k] = x.hi[k].max(y.hi[k]);
                    }
                    x.n += y.n;
                }
                a
            },
        );
    let mut faces = Vec::new();
    let (mut cell_base, mut tile_base) = (0usize, 0usize);
    let mut face_slot = [usize::MAX; CENTRAL_FACES];
    for (f, slot) in face_slot.iter_mut().enumerate().take(nfaces) {
        if stats[f].n == 0 {
            continue;
        }
        let mut face = face_grid(&rays, model, sw, sh, f, &stats[f]);
        face.axes = if model == RayModel::Central { cube_axes(f) } else { [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] };
        face.cell_base = cell_base;
        face.tile_base = tile_base;
        cell_base += face.tiles[0] * face.tiles[1] * TILE * TILE;
        tile_base += face.tiles[0] * face.tiles[1];
        *slot = faces.len();
        faces.push(face);
    }
    if cell_base > u32::MAX as usize / 2 {
        return Err(Error::invalid("size", "too many binning cells for this camera's rays"));
    }
    // Cell of every sample, then a counting sort by cell.
    let cell_of: Vec<u32> = rays
        .par_iter()
        .map(|d| {
            let Some((f, c)) = face_of(d, model) else {
                return u32::MAX;
            };
            let face = &faces[face_slot[f]];
            let a = (((c[0] - face.origin[0]) / face.cell[0]).floor().max(0.0) as usize).min(face.cells[0] - 1);
            let b = (((c[1] - face.origin[1]) / face.cell[1]).floor().max(0.0) as usize).min(face.cells[1] - 1);
            face.cell_index(a, b) as u32
        })
        .collect();
    let mut cell_start = vec![0u32; cell_base + 1];
    for &c in &cell_of {
        if c != u32::MAX {
            cell_start[c as usize + 1] += 1;
        }
    }
    for i in 0..cell_base {
        cell_start[i + 1] += cell_start[i];
    }
    let n_sorted = cell_start[cell_base] as usize;
    let mut next = cell_start.clone();
    let mut pos = vec![u32::MAX; n];
    let mut sorted = [vec![0.0f64; n_sorted + PAD], vec![0.0f64; n_sorted + PAD], vec![0.0f64; n_sorted + PAD]];
    for (i, &c) in cell_of.iter().enumerate() {
        if c != u32::MAX {
            let p = next[c as usize];
            next[c as usize] += 1;
            pos[i] = p;
            for (k, sk) in sorted.iter_mut().enumerate() {
                sk[p as usize] = rays[i][k];
            }
        }
    }
    let mut tiles = Vec::with_capacity(tile_base);
    for (fi, face) in faces.iter().enumerate() {
        for tb in 0..face.tiles[1] {
            for ta in 0..face.tiles[0] {
                let first = face.cell_base + (tb * face.tiles[0] + ta) * TILE * TILE;
                tiles.push(Tile {
                    face: fi,
                    t: [ta, tb],
                    start: cell_start[first] as usize,
                    end: cell_start[first + TILE * TILE] as usize,
                });
            }
        }
    }
    Ok(Binned { rays, pos, sorted, cell_start, faces, tiles })
}

/// The cell grid of face `f` from its samples' bounds: cells of the median spacing between
/// neighbouring samples on the face.
fn face_grid(rays: &[[f64; 3]], model: RayModel, sw: usize, sh: usize, f: usize, st: &FaceStats) -> Face {
    let (lo, hi, n) = (st.lo, st.hi, st.n);
    let on_face = |i: usize| face_of(&rays[i], model).filter(|(g, _)| *g == f).map(|x| x.1);
    // Spacing along each face axis: the larger of its steps to the right and down neighbours,
    // over a sparse subset of the samples (the median does not need them all).
    let step = ((sw * sh) / 20_000).max(1);
    let mut sp: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    for i in (0..sw * sh).step_by(step) {
        let (x, y) = (i % sw, i / sw);
        if x + 1 >= sw || y + 1 >= sh {
            continue;
        }
        let (Some(c), Some(r), Some(d)) = (on_face(i), on_face(i + 1), on_face(i + sw)) else {
            continue;
        };
        for (k, spk) in sp.iter_mut().enumerate() {
            let s = (r[k] - c[k]).abs().max((d[k] - c[k]).abs());
            if s > 0.0 && s.is_finite() {
                spk.push(s);
            }
        }
    }
    let extent = [hi[0] - lo[0], hi[1] - lo[1]];
    let mut cell = [0.0; 2];
    for k in 0..2 {
        let v = &mut sp[k];
        cell[k] = if v.is_empty() {
            // Too few neighbours on this face to measure: as many cells as samples.
            (extent[0].max(extent[1]).max(1e-12)) / (n as f64).sqrt()
        } else {
            let m = v.len() / 2;
            *v.select_nth_unstable_by(m, |a, b| a.total_cmp(b)).1
        };
        if !(cell[k] > 0.0) {
            cell[k] = 1e-12;
        }
    }
    // At most ~4 cells per sample: a few isolated samples must not make a huge empty grid.
    loop {
        let c0 = (extent[0] / cell[0]).floor() + 2.0;
        let c1 = (extent[1] / cell[1]).floor() + 2.0;
        if c0 * c1 <= 4.0 * n as f64 + 64.0 {
            break;
        }
        cell[0] *= 1.5;
        cell[1] *= 1.5;
    }
    let origin = [lo[0] - 0.5 * cell[0], lo[1] - 0.5 * cell[1]];
    let cells = [((hi[0] - origin[0]) / cell[0]).floor() as usize + 1, ((hi[1] - origin[1]) / cell[1]).floor() as usize + 1];
    let tiles = [cells[0].div_ceil(TILE), cells[1].div_ceil(TILE)];
    Face { axes: [[0.0; 3]; 3], origin, cell, cells, tiles, cell_base: 0, tile_base: 0 }
}
