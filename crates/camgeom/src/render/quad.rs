//! The textured quad: a scene of one plane quad carrying its whole texture (two triangles over
//! the texture's unit square, sharing its diagonal, with a clamped texture), drawn flat through
//! an ideal pinhole camera (a lattice of one sample per pixel), all of it in front of the camera
//! and its texture nowhere minified in view. Each pixel then sees the texel that the plane's
//! homography maps it to, at full resolution: its colour is the texture warped by that
//! homography, and the warp engine computes all of them in one pass. Nothing is rasterised: a
//! pixel is covered where its texel lies on the texture's footprint (closed, as the triangles
//! are), which per row is one interval; depth (the plane's own equation) and the triangle id
//! (the side of the shared diagonal) are computed per pixel only where asked for. Every other
//! scene goes through the rasteriser (and [`super::plane`] for other textured planes).

use super::camera::RayModel;
use super::grid::{dot, Layout, SampleGrid};
use super::mesh::Scene;
use super::plane::{texel_from_sample, warp_texture};
use super::raster::TriSetup;
use super::shade::{recycled, uninit, Frame, Sample, Want};
use super::texture::{Texture, Wrap};
use super::{quantise, ColorFormat, RenderOptions, Shading};
use nalgebra::Matrix3;
use rayon::prelude::*;

/// A textured quad that the warp draws (see the module's docs).
pub(crate) struct Quad<'a> {
    tex: &'a Texture,
    /// texel_from_sample, signed so that its w is positive over the quad.
    t: Matrix3<f64>,
    /// The half-planes of the covered samples: h . (i, j, 1) >= 0 for the texel's four footprint
    /// bounds, and w > 0 (in front of the plane's horizon) as the fifth.
    bounds: [[f64; 3]; 5],
    /// Depth = det / (N . (i, j, 1)): N = n_0 + n_1 + n_2 of the first triangle (sample space),
    /// as the shading computes it from the edge values.
    n_sum: [f64; 3],
    det: f64,
    /// The first triangle's edge function along the shared diagonal (>= 0 on its side).
    diagonal: [f64; 3],
    width: usize,
    height: usize,
}

/// A margin on the footprint bound (texels per sample step, squared), far above the rounding of
/// the bound and far below a visible change of mip level (a blend weight of log2 of 1 + 1e-6).
const MAGNIFIED: f64 = 1.0 - 1e-6;

impl<'a> Quad<'a> {
    /// The quad of `scene` as the warp draws it, if the scene is one (see the module's docs).
    /// `verts_cam` and `setups` (in sample space) are those of the scene's triangles.
    pub fn new(
        grid: &SampleGrid,
        scene: &'a Scene,
        verts_cam: &[[[f64; 3]; 3]],
        setups: &[Option<TriSetup>],
        opts: &RenderOptions,
        near: f64,
    ) -> Option<Self> {
        let Layout::Lattice(l) = &grid.layout else {
            return None;
        };
        if grid.model != RayModel::Central || grid.supersample != 1 || opts.shading != Shading::Flat {
            return None;
        }
        if scene.meshes.len() != 1 || !scene.points.is_empty() || !scene.lines.is_empty() {
            return None;
        }
        let mesh = &scene.meshes[0];
        let (tex, uvs) = (mesh.texture.as_deref()?, mesh.uvs.as_ref()?);
        if mesh.triangles.len() != 2 || tex.wrap != Wrap::Clamp {
            return None;
        }
        let (Some(s0), Some(_)) = (&setups[0], &setups[1]) else {
            return None;
        };
        let (t0, t1) = (mesh.triangles[0], mesh.triangles[1]);
        // The two triangles share two vertices, each has one of its own.
        let own = |a: &[u32; 3], b: &[u32; 3]| {
            let k: Vec<usize> = (0..3).filter(|&k| !b.contains(&a[k])).collect();
            (k.len() == 1).then(|| k[0])
        };
        let (k0, k1) = (own(&t0, &t1)?, own(&t1, &t0)?);
        let shared: Vec<u32> = t0.iter().copied().filter(|i| t1.contains(i)).collect();
        // Shared and own vertices at opposite corners of the unit square of texture coordinates:
        // the two halves of the square, the whole texture.
        let uv = |i: u32| uvs[i as usize];
        let corner = |p: [f64; 2]| p.iter().all(|&c| c == 0.0 || c == 1.0);
        let opposite = |a: [f64; 2], b: [f64; 2]| corner(a) && corner(b) && a[0] != b[0] && a[1] != b[1];
        if !(opposite(uv(shared[0]), uv(shared[1])) && opposite(uv(t0[k0]), uv(t1[k1]))) {
            return None;
        }
        // All of it in front of the camera and beyond `near` (a point's distance is at least
        // its Z).
        if !verts_cam[..2].iter().flatten().all(|p| p[2] > near.max(0.0)) {
            return None;
        }
        let mut t = texel_from_sample(mesh, setups)?;
        let quad_cam = [verts_cam[0][0], verts_cam[0][1], verts_cam[0][2], verts_cam[1][k1]];
        let corners = quad_cam.map(|p| {
            let q = l.point(&p, RayModel::Central);
            [q[0] / q[2], q[1] / q[2]]
        });
        let c = corners.iter().fold([0.0, 0.0], |a, p| [a[0] + 0.25 * p[0], a[1] + 0.25 * p[1]]);
        if t[(2, 0)] * c[0] + t[(2, 1)] * c[1] + t[(2, 2)] < 0.0 {
            t = -t;
        }
        let [w, h] = l.size;
        if !magnified(&t, &clip(&corners, (w - 1) as f64, (h - 1) as f64)) {
            return None;
        }
        let row = |r: usize| [t[(r, 0)], t[(r, 1)], t[(r, 2)]];
        let (tx, ty, tw) = (row(0), row(1), row(2));
        let (sw, sh) = (tex.width() as f64, tex.height() as f64);
        // -0.5 <= tx / w <= W - 0.5 and the same for ty, with w > 0.
        let comb = |a: &[f64; 3], ka: f64, kb: f64| [0, 1, 2].map(|c| ka * a[c] + kb * tw[c]);
        let bounds = [comb(&tx, 1.0, 0.5), comb(&tx, -1.0, sw - 0.5), comb(&ty, 1.0, 0.5), comb(&ty, -1.0, sh - 0.5), tw];
        let n = &s0.n;
        Some(Quad {
            tex,
            t,
            bounds,
            n_sum: [0, 1, 2].map(|c| n[0][c] + n[1][c] + n[2][c]),
            det: s0.det,
            diagonal: n[k0],
            width: w,
            height: h,
        })
    }

    /// Whether sample (x, y) is covered: every bound >= 0, w > 0.
    #[inline]
    fn covers(&self, x: f64, y: f64) -> bool {
        let d = [x, y, 1.0];
        self.bounds[..4].iter().all(|b| dot(b, &d) >= 0.0) && dot(&self.bounds[4], &d) > 0.0
    }

    /// The covered samples of row `y`, an interval (the quad is convex): from the bounds' cuts
    /// of the row, then settled on the per-sample test.
    fn row_span(&self, y: usize) -> Option<(usize, usize)> {
        let yf = y as f64;
        let (mut lo, mut hi) = (0.0f64, (self.width - 1) as f64);
        for b in &self.bounds {
            let (a, c) = (b[0], b[1] * yf + b[2]);
            if a > 0.0 {
                lo = lo.max((-c / a).ceil());
            } else if a < 0.0 {
                hi = hi.min((-c / a).floor());
            } else if !(c >= 0.0) {
                return None;
            }
        }
        if !(lo <= hi) {
            // The cuts may be off by a rounding: a sample there is tested on its own.
            let x = lo.min((self.width - 1) as f64).max(0.0);
            return self.covers(x, yf).then_some((x as usize, x as usize));
        }
        let (mut lo, mut hi) = (lo as usize, hi as usize);
        while lo > 0 && self.covers((lo - 1) as f64, yf) {
            lo -= 1;
        }
        while lo <= hi && !self.covers(lo as f64, yf) {
            lo += 1;
        }
        while hi + 1 < self.width && self.covers((hi + 1) as f64, yf) {
            hi += 1;
        }
        while hi >= lo && !self.covers(hi as f64, yf) {
            if hi == 0 {
                return None;
            }
            hi -= 1;
        }
        (lo <= hi).then_some((lo, hi))
    }

    /// Draw the quad: the buffers of `want` (never normals or depth keys: the caller checks).
    pub fn draw(&self, opts: &RenderOptions, want: Want) -> Option<Frame> {
        debug_assert!(!want.normals && !want.keys, "the quad draws no normals or keys");
        let (w, h) = (self.width, self.height);
        let n = w * h;
        let empty = Sample::empty(opts.background);
        let empty8 = empty.color.map(quantise);
        let opaque = self.tex.opaque();
        let (c8_on, c32_on) = (want.color == Some(ColorFormat::U8), want.color == Some(ColorFormat::Float32));
        // The warp writes every pixel (border texels extended past the footprint); the rows
        // below put the background outside the quad. In 8 bits it is the colour buffer itself.
        let warped = match want.color {
            Some(_) => warp_texture(self.tex, &self.t, w, h)?.image.into_vec(),
            None => Vec::new(),
        };
        let (mut rgba8, warped) = if c8_on { (into_pixels(warped), Vec::new()) } else { (Vec::new(), warped) };
        let mut color: Vec<[f32; 4]> = uninit(if c32_on { n } else { 0 });
        let mut depth: Vec<f32> = recycled(if want.depth { n } else { 0 });
        let mut ids: Vec<i32> = recycled(if want.ids { n } else { 0 });
        let src: Vec<Option<&[u8]>> = if c32_on { warped.chunks(4 * w).map(Some).collect() } else { vec![None; h] };
        let r8 = rows(&mut rgba8[..], c8_on, w, h);
        let r32 = rows(&mut color.spare_capacity_mut()[..if c32_on { n } else { 0 }], c32_on, w, h);
        let rd = rows(&mut depth.spare_capacity_mut()[..if want.depth { n } else { 0 }], want.depth, w, h);
        let ri = rows(&mut ids.spare_capacity_mut()[..if want.ids { n } else { 0 }], want.ids, w, h);
        src.into_par_iter().zip(r8).zip(r32).zip(rd).zip(ri).enumerate().for_each(|(y, ((((src, c8), c32), d), i))| {
            // Covered: lo..hi (empty when lo == hi).
            let (lo, hi) = self.row_span(y).map_or((0, 0), |(a, b)| (a, b + 1));
            let yf = y as f64;
            if let Some(c8) = c8 {
                c8[..lo].fill(empty8);
                c8[hi..].fill(empty8);
                if !opaque {
                    for p in &mut c8[lo..hi] {
                        p[3] = 255;
                    }
                }
            }
            if let (Some(c32), Some(src)) = (c32, src) {
                for (x, o) in c32.iter_mut().enumerate() {
                    let p = &src[4 * x..4 * x + 4];
                    o.write(if (lo..hi).contains(&x) {
                        [p[0] as f32 / 255.0, p[1] as f32 / 255.0, p[2] as f32 / 255.0, 1.0]
                    } else {
                        empty.color
                    });
                }
            }
            if let Some(d) = d {
                for (x, o) in d.iter_mut().enumerate() {
                    o.write(if (lo..hi).contains(&x) { (self.det / dot(&self.n_sum, &[x as f64, yf, 1.0])) as f32 } else { f32::NAN });
                }
            }
            if let Some(i) = i {
                for (x, o) in i.iter_mut().enumerate() {
                    let side = dot(&self.diagonal, &[x as f64, yf, 1.0]) >= 0.0;
                    o.write(if !(lo..hi).contains(&x) {
                        -1
                    } else if side {
                        0
                    } else {
                        1
                    });
                }
            }
        });
        // SAFETY: the rows above wrote every entry of each buffer allocated.
        unsafe {
            color.set_len(if c32_on { n } else { 0 });
            depth.set_len(if want.depth { n } else { 0 });
            ids.set_len(if want.ids { n } else { 0 });
        }
        Some(Frame { width: w, height: h, color, rgba8, depth, ids, normals: Vec::new(), keys: Vec::new() })
    }
}

/// The `h` rows of `v` (each `w` long) when `on`, else `h` times `None`.
fn rows<T: Send>(v: &mut [T], on: bool, w: usize, h: usize) -> Vec<Option<&mut [T]>> {
    if on {
        v.chunks_mut(w).map(Some).collect()
    } else {
        (0..h).map(|_| None).collect()
    }
}

/// RGBA bytes as pixels, without a copy where the allocation allows it.
fn into_pixels(v: Vec<u8>) -> Vec<[u8; 4]> {
    match super::plane::rgba_pixels(v) {
        Ok(p) => p,
        Err(v) => v.chunks_exact(4).map(|p| [p[0], p[1], p[2], p[3]]).collect(),
    }
}

/// The convex polygon `p` clipped to the rectangle [0, xmax] x [0, ymax] (Sutherland-Hodgman).
fn clip(p: &[[f64; 2]], xmax: f64, ymax: f64) -> Vec<[f64; 2]> {
    let mut poly = p.to_vec();
    // (axis, bound, keep the side above the bound)
    for (k, b, above) in [(0, 0.0, true), (0, xmax, false), (1, 0.0, true), (1, ymax, false)] {
        let inside = |q: &[f64; 2]| if above { q[k] >= b } else { q[k] <= b };
        let mut out = Vec::with_capacity(poly.len() + 4);
        for i in 0..poly.len() {
            let (a, c) = (poly[i], poly[(i + 1) % poly.len()]);
            if inside(&a) {
                out.push(a);
            }
            if inside(&a) != inside(&c) {
                let s = (b - a[k]) / (c[k] - a[k]);
                out.push([a[0] + s * (c[0] - a[0]), a[1] + s * (c[1] - a[1])]);
            }
        }
        poly = out;
        if poly.is_empty() {
            break;
        }
    }
    poly
}

/// Whether the texture is at full resolution or magnified everywhere in the convex polygon
/// `poly` (sample space) under texel_from_sample `t` (w > 0 on it): the footprint (the larger
/// of the texel steps per sample step along a row and a column, as the shading measures it) is
/// |L_k| / w^2 with L_k affine in the sample, so it is at most max |L_k| / min w^2 over the
/// polygon's vertices (|L_k| is convex, w affine).
fn magnified(t: &Matrix3<f64>, poly: &[[f64; 2]]) -> bool {
    let (mut l2, mut wmin) = (0.0f64, f64::INFINITY);
    for q in poly {
        let p = [q[0], q[1], 1.0];
        let r = |k: usize| t[(k, 0)] * p[0] + t[(k, 1)] * p[1] + t[(k, 2)];
        let (tx, ty, w) = (r(0), r(1), r(2));
        for k in 0..2 {
            let lx = t[(0, k)] * w - tx * t[(2, k)];
            let ly = t[(1, k)] * w - ty * t[(2, k)];
            l2 = l2.max(lx * lx + ly * ly);
        }
        wmin = wmin.min(w);
    }
    poly.is_empty() || (wmin > 0.0 && l2.is_finite() && l2 <= MAGNIFIED * wmin.powi(4))
}
