//! Visibility: which triangle each sample sees.
//!
//! A triangle with camera-frame vertices V0, V1, V2 is set up once as three edge vectors
//! N_i = V_j x V_k ((i, j, k) cyclic). For a central ray d, E_i = N_i . d is det(V_j, V_k, d):
//! d passes through the triangle, in front of the camera, exactly when the three E_i have the
//! sign of det(V0, V1, V2), and then E_i / sum(E) are the barycentric coordinates of the hit
//! point (perspective-correct by construction) and the hit is at det / sum(E) along d. A
//! parallel ray starting at (x, y, 0) is the same with V_i replaced by (X_i, Y_i, 1) and d by
//! (x, y, 1): then E_i / sum(E) are the affine barycentrics and the depth is their blend of the
//! vertices' Z.
//!
//! The test runs in f64 ([`lattice`](super::lattice) on a pinhole's regular grid of samples,
//! with edge functions relative to each tile; [`binned`](super::binned) on each sample's own
//! ray), the same decision as testing each sample's exact ray; the shading recomputes the
//! visible triangle's barycentrics and depth from the same set-up. Meshes stay watertight: a
//! shared edge has exactly opposite N in its two triangles (the cross product is exactly
//! antisymmetric in floating point), every later step (the change to sample space, the tile
//! offset, the evaluation in a fixed order) is an odd function of N, so the two triangles' E at
//! any sample have exactly opposite values and every sample on either side of the edge is
//! inside one of them (both, on the edge itself).

use super::camera::RayModel;
use super::grid::{dot, Lattice, Layout, SampleGrid, LATTICE_TILE};
use crate::simd::Isa;
use rayon::prelude::*;

/// A triangle ready for the per-sample test, in the ray space of its grid (camera frame for
/// binned samples, sample space for a lattice): sign-normalised edge vectors (inside iff every
/// E_i = n_i . ray >= 0), |det(V0, V1, V2)|, and for parallel cameras the vertices' camera Z.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TriSetup {
    pub n: [[f64; 3]; 3],
    pub det: f64,
    pub z: [f64; 3],
}

#[inline(always)]
pub(crate) fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

impl TriSetup {
    /// The set-up of a triangle with camera-frame vertices `v`; `None` for a degenerate one (its
    /// plane through the camera centre, or zero area seen along parallel rays) and, with
    /// `cull_back`, for one seen from the back (front: counter-clockwise, normal
    /// (v1 - v0) x (v2 - v0) towards the camera).
    #[inline]
    pub fn new(v: &[[f64; 3]; 3], model: RayModel, cull_back: bool) -> Option<Self> {
        let w = match model {
            RayModel::Central => *v,
            RayModel::Parallel => [[v[0][0], v[0][1], 1.0], [v[1][0], v[1][1], 1.0], [v[2][0], v[2][1], 1.0]],
        };
        let n = [cross(&w[1], &w[2]), cross(&w[2], &w[0]), cross(&w[0], &w[1])];
        let det = dot(&w[0], &n[0]);
        if det == 0.0 || !det.is_finite() || (cull_back && det > 0.0) {
            return None;
        }
        let s = det.signum();
        // Written out: `array::map` is not always inlined, and this runs for every triangle.
        let flip = |e: &[f64; 3]| [e[0] * s, e[1] * s, e[2] * s];
        Some(TriSetup {
            n: [flip(&n[0]), flip(&n[1]), flip(&n[2])],
            det: det.abs(),
            z: match model {
                RayModel::Central => [0.0; 3],
                RayModel::Parallel => [v[0][2], v[1][2], v[2][2]],
            },
        })
    }

    /// The same triangle in the sample space of a lattice (its rays (i, j, 1)).
    #[inline]
    pub fn in_samples(&self, l: &Lattice) -> Self {
        TriSetup { n: [l.to_samples(&self.n[0]), l.to_samples(&self.n[1]), l.to_samples(&self.n[2])], ..*self }
    }

    /// (E_0, E_1, E_2) for a ray.
    #[inline(always)]
    pub fn edges(&self, d: &[f64; 3]) -> [f64; 3] {
        [dot(&self.n[0], d), dot(&self.n[1], d), dot(&self.n[2], d)]
    }

    /// The plane Q of the depth test, q = Q . ray, larger nearer: 1 / hit for a central camera
    /// (sum(N) / det), -Z for a parallel one.
    #[inline]
    pub fn q_plane(&self, model: RayModel) -> [f64; 3] {
        let n = &self.n;
        let (w, d) = match model {
            RayModel::Central => ([1.0; 3], self.det),
            RayModel::Parallel => (self.z, -self.det),
        };
        let q = |k: usize| (w[0] * n[0][k] + w[1] * n[1][k] + w[2] * n[2][k]) / d;
        [q(0), q(1), q(2)]
    }
}

/// Bounding box (lo_u, lo_v, hi_u, hi_v) on the plane with axes (u, v, n) of the part of the
/// triangle with vertices `v` that rays can reach (central: the projection (p.u / p.n,
/// p.v / p.n) of its part in front of the plane, infinite where it crosses behind; parallel:
/// (p.u, p.v)), or `None` if none. Widened by a rounding margin, so a sample on its edge stays
/// inside.
#[inline]
pub(crate) fn plane_bbox(v: &[[f64; 3]; 3], axes: &[[f64; 3]; 3], central: bool) -> Option<[f64; 4]> {
    let [u, vv, n] = axes;
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    let mut grow = |p: [f64; 2]| {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    };
    if !central {
        for p in v {
            grow([dot(p, u), dot(p, vv)]);
        }
    } else {
        let w = [dot(&v[0], n), dot(&v[1], n), dot(&v[2], n)];
        if w.iter().all(|&x| x <= 0.0) {
            return None;
        }
        let mut to_inf = [[false; 2]; 2]; // [axis][0 = -inf, 1 = +inf]
        for i in 0..3 {
            if w[i] > 0.0 {
                grow([dot(&v[i], u) / w[i], dot(&v[i], vv) / w[i]]);
            }
            let j = (i + 1) % 3;
            // Where an edge leaves the front half-space its projection runs off to infinity
            // in the direction of the crossing point (a crossing at the face's own axis
            // stays finite: the edge then projects onto its front end's coordinates).
            if (w[i] > 0.0) != (w[j] > 0.0) {
                let t = w[i] / (w[i] - w[j]);
                let q = [v[i][0] + t * (v[j][0] - v[i][0]), v[i][1] + t * (v[j][1] - v[i][1]), v[i][2] + t * (v[j][2] - v[i][2])];
                for (k, ax) in [u, vv].into_iter().enumerate() {
                    let c = dot(&q, ax);
                    if c > 0.0 {
                        to_inf[k][1] = true;
                    } else if c < 0.0 {
                        to_inf[k][0] = true;
                    }
                }
            }
        }
        for k in 0..2 {
            if to_inf[k][0] {
                lo[k] = f64::NEG_INFINITY;
            }
            if to_inf[k][1] {
                hi[k] = f64::INFINITY;
            }
        }
    }
    if !(lo[0] <= hi[0] && lo[1] <= hi[1]) {
        return None;
    }
    let m = |x: f64| 1e-9 * (1.0 + x.abs());
    Some([lo[0] - m(lo[0]), lo[1] - m(lo[1]), hi[0] + m(hi[0]), hi[1] + m(hi[1])])
}

/// Per-tile lists of entries, each tile's in item order: `emit(i, push)` calls `push(tile,
/// entry)` for every tile item `i` touches. Returns (start of each tile's list, plus the end;
/// the entries).
pub(crate) fn bin<E: Copy + Send + Default>(
    n_items: usize,
    n_tiles: usize,
    emit: impl Fn(usize, &mut dyn FnMut(usize, E)) + Sync,
) -> (Vec<usize>, Vec<E>) {
    const CHUNK: usize = 2048;
    let chunks: Vec<Vec<(u32, E)>> = (0..n_items.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut out = Vec::new();
            for i in c * CHUNK..((c + 1) * CHUNK).min(n_items) {
                emit(i, &mut |t, e| out.push((t as u32, e)));
            }
            out
        })
        .collect();
    let mut start = vec![0usize; n_tiles + 1];
    for (t, _) in chunks.iter().flatten() {
        start[*t as usize + 1] += 1;
    }
    for i in 0..n_tiles {
        start[i + 1] += start[i];
    }
    let mut next = start.clone();
    let mut entries = vec![E::default(); start[n_tiles]];
    for (t, e) in chunks.iter().flatten() {
        let p = &mut next[*t as usize];
        entries[*p] = *e;
        *p += 1;
    }
    (start, entries)
}

/// The per-sample result of visibility: the triangle each sample sees (`u32::MAX` for none),
/// indexed like the grid's samples (sample order for a lattice, sorted order for binned
/// samples).
pub(crate) fn visibility(
    grid: &SampleGrid,
    verts_cam: &[[[f64; 3]; 3]],
    setups: &[Option<TriSetup>],
    near: f64,
    isa: Isa,
    ids: &mut Vec<u32>,
) {
    match &grid.layout {
        Layout::Lattice(l) => {
            let [sw, sh] = l.size;
            ids.resize(sw * sh, u32::MAX);
            let out = SharedMut(ids.as_mut_ptr());
            super::lattice::visibility(l, grid.model, verts_cam, setups, near, isa, |t| {
                for y in 0..t.h {
                    // SAFETY: each tile comes once, and writes its own samples x0..x0 + w of
                    // rows y0..y0 + h.
                    unsafe {
                        std::ptr::copy_nonoverlapping(t.id.as_ptr().add(y * LATTICE_TILE), out.get().add((t.y0 + y) * sw + t.x0), t.w);
                    }
                }
            })
        }
        Layout::Binned(b) => super::binned::visibility(b, grid.model, verts_cam, setups, near, isa, ids),
    }
}

/// A raw pointer that tiles writing disjoint parts of one buffer share across threads.
#[derive(Clone, Copy)]
pub(crate) struct SharedMut<T>(pub *mut T);
// SAFETY: users write disjoint indices only (each tile its own samples).
unsafe impl<T> Send for SharedMut<T> {}
unsafe impl<T> Sync for SharedMut<T> {}

impl<T> SharedMut<T> {
    /// The pointer (a method, so that closures capture the `Sync` wrapper, not the pointer).
    #[inline(always)]
    pub fn get(&self) -> *mut T {
        self.0
    }
}
