//! The sample grid: every output sample's exact ray, binned by where the ray meets an ideal
//! image plane, so a triangle finds the samples under it without knowing the lens.
//!
//! Central cameras bin on the six faces of a cube around the camera centre (a ray goes to the
//! face of its largest coordinate, at (d.u / d.n, d.v / d.n) on that face): a narrow camera uses
//! only the +Z face, which is the ideal pinhole image plane (x/z, y/z); a fisheye past 90 degrees
//! uses the side faces too. Parallel cameras bin on the plane Z = 0 by the ray's start. A
//! projection onto a plane through (or parallel to) the rays keeps straight 3D edges straight,
//! so a triangle covers, on each face, the interior of the projection of its vertices (clipped
//! where it crosses behind the face), and its bounding box there bounds the samples it may hit.
//!
//! Cells are sized to the local sample spacing (median over the face), so a pinhole camera has
//! one sample per cell and rasterisation degenerates to testing pixel centres. Cells are grouped
//! in tiles of [`TILE`] x [`TILE`], the unit of parallel work; samples are stored sorted by
//! (face, tile, cell), so each tile owns a contiguous range of them and each cell row inside a
//! tile is contiguous too.

use super::camera::{RayModel, RenderCamera};
use crate::{Error, Result};
use rayon::prelude::*;

/// Cells per tile side.
pub(crate) const TILE: usize = 16;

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
        let a = ((lo - self.origin[k]) / self.cell[k]).floor();
        let b = ((hi - self.origin[k]) / self.cell[k]).floor();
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

/// The samples of an image through one camera: reusable for every pose of that camera (rays are
/// in the camera frame).
#[derive(Debug, Clone)]
pub struct SampleGrid {
    /// Output size in pixels and samples per pixel side (odd).
    pub(crate) width: usize,
    pub(crate) height: usize,
    pub(crate) supersample: usize,
    pub(crate) model: RayModel,
    /// Ray of each sample in sample order (row-major over width * s x height * s): the unit
    /// direction of a central ray, (x, y, 1) for a parallel ray starting at (x, y, 0); NaN where
    /// the camera has no ray.
    pub(crate) rays: Vec<[f64; 3]>,
    /// Sorted position of each sample (`u32::MAX` where it has no ray).
    pub(crate) pos: Vec<u32>,
    /// Rays in sorted order.
    pub(crate) sorted: Vec<[f64; 3]>,
    /// First sorted position of each cell, plus the end.
    pub(crate) cell_start: Vec<u32>,
    pub(crate) faces: Vec<Face>,
    pub(crate) tiles: Vec<Tile>,
}

const CENTRAL_FACES: usize = 6;

/// (u, v, n) of cube face f: n = +-e_k, u = e_(k+1), v = e_(k+2) (k = f / 2, sign + for even f).
fn cube_axes(f: usize) -> [[f64; 3]; 3] {
    let k = f / 2;
    let s = if f % 2 == 0 { 1.0 } else { -1.0 };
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

/// The face and face coordinates of a central ray.
#[inline]
fn central_face(d: &[f64; 3]) -> (usize, [f64; 2]) {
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
    (f, [d[(k + 1) % 3] / w, d[(k + 2) % 3] / w])
}

impl SampleGrid {
    /// The samples of a `width` x `height` image through `camera`, `supersample` x
    /// `supersample` per pixel (odd, 1 to 7; the centre sample sits on the pixel centre).
    pub fn new(
        camera: &dyn RenderCamera,
        width: usize,
        height: usize,
        supersample: usize,
    ) -> Result<Self> {
        if width == 0 || height == 0 || width > 1 << 14 || height > 1 << 14 {
            return Err(Error::invalid(
                "size",
                format!("expected a width and height in 1..=16384, got {width} x {height}"),
            ));
        }
        if !(1..=7).contains(&supersample) || supersample % 2 == 0 {
            return Err(Error::invalid(
                "supersample",
                format!("expected 1, 3, 5 or 7 samples per pixel side (odd, so one sits on the pixel centre), got {supersample}"),
            ));
        }
        let s = supersample;
        let (sw, sh) = (width * s, height * s);
        if sw * sh > u32::MAX as usize / 2 {
            return Err(Error::invalid(
                "supersample",
                format!("{sw} x {sh} samples are too many"),
            ));
        }
        let model = camera.ray_model();
        // Rays, row by row in parallel.
        let mut rays = vec![[f64::NAN; 3]; sw * sh];
        let mut valid = vec![false; sw * sh];
        rays.par_chunks_mut(sw)
            .zip(valid.par_chunks_mut(sw))
            .enumerate()
            .for_each(|(j, (r, v))| {
                let y = (j as f64 + 0.5) / s as f64 - 0.5;
                let px: Vec<[f64; 2]> = (0..sw)
                    .map(|i| [(i as f64 + 0.5) / s as f64 - 0.5, y])
                    .collect();
                camera.ray_from_pixel(&px, r, v);
                for (ri, vi) in r.iter_mut().zip(v.iter_mut()) {
                    if *vi && !ri.iter().all(|x| x.is_finite()) {
                        *vi = false;
                    }
                    if !*vi {
                        *ri = [f64::NAN; 3];
                    } else if model == RayModel::Parallel {
                        // (x, y, 1): the homogeneous form the edge functions take.
                        ri[2] = 1.0;
                    }
                }
            });
        // Face and face coordinates of every sample.
        let nfaces = if model == RayModel::Central {
            CENTRAL_FACES
        } else {
            1
        };
        let coords: Vec<(u8, [f64; 2])> = rays
            .par_iter()
            .zip(valid.par_iter())
            .map(|(d, &ok)| match (ok, model) {
                (false, _) => (u8::MAX, [0.0; 2]),
                (true, RayModel::Central) => {
                    let (f, c) = central_face(d);
                    (f as u8, c)
                }
                (true, RayModel::Parallel) => (0, [d[0], d[1]]),
            })
            .collect();
        let mut faces = Vec::new();
        let (mut cell_base, mut tile_base) = (0usize, 0usize);
        let mut face_of = [usize::MAX; CENTRAL_FACES];
        for (f, slot) in face_of.iter_mut().enumerate().take(nfaces) {
            let Some(mut face) = face_grid(&coords, sw, sh, f as u8) else {
                continue;
            };
            face.axes = if model == RayModel::Central {
                cube_axes(f)
            } else {
                [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
            };
            face.cell_base = cell_base;
            face.tile_base = tile_base;
            cell_base += face.tiles[0] * face.tiles[1] * TILE * TILE;
            tile_base += face.tiles[0] * face.tiles[1];
            *slot = faces.len();
            faces.push(face);
        }
        if cell_base > u32::MAX as usize / 2 {
            return Err(Error::invalid(
                "size",
                "too many binning cells for this camera's rays",
            ));
        }
        // Cell of every sample, then a counting sort by cell.
        let cell_of: Vec<u32> = coords
            .par_iter()
            .map(|(f, c)| {
                if *f == u8::MAX {
                    return u32::MAX;
                }
                let face = &faces[face_of[*f as usize]];
                let a = (((c[0] - face.origin[0]) / face.cell[0]).floor().max(0.0) as usize)
                    .min(face.cells[0] - 1);
                let b = (((c[1] - face.origin[1]) / face.cell[1]).floor().max(0.0) as usize)
                    .min(face.cells[1] - 1);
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
        let mut pos = vec![u32::MAX; sw * sh];
        let mut sorted = vec![[0.0; 3]; n_sorted];
        for (i, &c) in cell_of.iter().enumerate() {
            if c != u32::MAX {
                let p = next[c as usize];
                next[c as usize] += 1;
                pos[i] = p;
                sorted[p as usize] = rays[i];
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
        Ok(SampleGrid {
            width,
            height,
            supersample: s,
            model,
            rays,
            pos,
            sorted,
            cell_start,
            faces,
            tiles,
        })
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
        self.sorted.len()
    }
}

/// The cell grid of face `f` from its samples' coordinates (`None` if it has none): the bounding
/// box of the samples, cells of the median spacing between neighbouring samples on the face.
fn face_grid(coords: &[(u8, [f64; 2])], sw: usize, sh: usize, f: u8) -> Option<Face> {
    let (mut lo, mut hi, mut n) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2], 0usize);
    for (g, c) in coords {
        if *g == f {
            for k in 0..2 {
                lo[k] = lo[k].min(c[k]);
                hi[k] = hi[k].max(c[k]);
            }
            n += 1;
        }
    }
    if n == 0 {
        return None;
    }
    // Spacing along each face axis: the larger of its steps to the right and down neighbours,
    // over a sparse subset of the samples (the median does not need them all).
    let step = ((sw * sh) / 20_000).max(1);
    let mut sp: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    for i in (0..sw * sh).step_by(step) {
        let (x, y) = (i % sw, i / sw);
        if coords[i].0 != f || x + 1 >= sw || y + 1 >= sh {
            continue;
        }
        let (r, d) = (&coords[i + 1], &coords[i + sw]);
        if r.0 != f || d.0 != f {
            continue;
        }
        for (k, spk) in sp.iter_mut().enumerate() {
            let s = (r.1[k] - coords[i].1[k])
                .abs()
                .max((d.1[k] - coords[i].1[k]).abs());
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
    let cells = [
        ((hi[0] - origin[0]) / cell[0]).floor() as usize + 1,
        ((hi[1] - origin[1]) / cell[1]).floor() as usize + 1,
    ];
    let tiles = [cells[0].div_ceil(TILE), cells[1].div_ceil(TILE)];
    Some(Face {
        axes: [[0.0; 3]; 3],
        origin,
        cell,
        cells,
        tiles,
        cell_base: 0,
        tile_base: 0,
    })
}
