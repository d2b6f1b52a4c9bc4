//! From visibility to pixels: for each sample its triangle's barycentrics at the sample's own
//! ray, in f64, then depth, normal and colour (vertex colours, or the texture at
//! perspective-correct texture coordinates with a mip level from the analytic derivative of the
//! texture coordinates along the sample grid), lit flat or by Lambert's law; then the samples of
//! each pixel are averaged. Every output buffer is written once.
//!
//! The texture footprint: with E_k = n_k . d and u = sum(E_k u_k) / sum(E), a step dd of the ray
//! moves u by sum((n_k . dd)(u_k - u)) / sum(E), exactly to first order. The steps dd to the next
//! sample along a row and a column are (1, 0, 0) and (0, 1, 0) in a lattice's sample space,
//! and the differences to the neighbouring samples' rays for binned samples.

use super::camera::RayModel;
use super::grid::{dot, Binned, Lattice, Layout, SampleGrid, LATTICE_TILE};
use super::mesh::{Mesh, Scene};
use super::raster::{cross, SharedMut, TriSetup};
use super::texture::Texture;
use super::{quantise, quantise4, ColorFormat, RenderOptions, Shading};
use crate::memory::reuse::{self, Recycled};
use crate::pose::Rigid3;
use crate::simd::Isa;
use rayon::prelude::*;
use std::mem::MaybeUninit;

mod lanes;

/// One shaded sample.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sample {
    pub color: [f32; 4],
    pub key: f64,
    pub depth: f32,
    pub id: i32,
    pub normal: [f32; 3],
}

impl Sample {
    pub fn empty(bg: [f32; 3]) -> Self {
        Sample { color: [bg[0], bg[1], bg[2], 0.0], key: f64::INFINITY, depth: f32::NAN, id: -1, normal: [f32::NAN; 3] }
    }
}

/// Which buffers the shading fills (see [`Want`]'s fields), the others left empty.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Want {
    pub color: Option<ColorFormat>,
    pub depth: bool,
    pub ids: bool,
    pub normals: bool,
    /// The depth key of each pixel, for the depth test of points and lines.
    pub keys: bool,
}

/// The output buffers of a rendering, row-major; those not wanted are empty.
pub(crate) struct Frame {
    pub width: usize,
    pub height: usize,
    pub color: Vec<[f32; 4]>,
    pub rgba8: Vec<[u8; 4]>,
    pub depth: Vec<f32>,
    pub ids: Vec<i32>,
    pub normals: Vec<[f32; 3]>,
    pub keys: Vec<f64>,
}

impl Frame {
    /// Whether pixel `i` may be drawn over at depth key `key` (within a relative `bias`).
    #[inline]
    pub fn in_front(&self, i: usize, key: f64, bias: f64) -> bool {
        let k = self.keys[i];
        key < k || key <= k + bias * k.abs()
    }

    /// Pixel `i` now shows a point or line at (`key`, `depth`): no triangle, no normal.
    #[inline]
    pub fn cover(&mut self, i: usize, key: f64, depth: f32) {
        self.keys[i] = key;
        self.depth[i] = depth;
        self.ids[i] = -1;
        if !self.normals.is_empty() {
            self.normals[i] = [f32::NAN; 3];
        }
    }
}

/// Where triangle `id` (counted over all meshes) lives: (mesh, triangle within it).
#[inline]
pub(crate) fn locate(offsets: &[usize], id: usize) -> (usize, usize) {
    let m = offsets.partition_point(|&o| o <= id) - 1;
    (m, id - offsets[m])
}

fn normalise(v: [f64; 3]) -> [f64; 3] {
    let n = dot(&v, &v).sqrt();
    if n > 0.0 {
        [v[0] / n, v[1] / n, v[2] / n]
    } else {
        [f64::NAN; 3]
    }
}

enum Samples<'a> {
    Lattice(&'a Lattice),
    Binned(&'a Binned),
}

struct Ctx<'a> {
    samples: Samples<'a>,
    model: RayModel,
    sw: usize,
    sh: usize,
    meshes: Vec<MeshPaint<'a>>,
    offsets: &'a [usize],
    setups: &'a [Option<TriSetup>],
    pose: &'a Rigid3,
    opts: &'a RenderOptions,
    /// The light direction in the world frame (towards the light), or `None` for a headlight.
    light: Option<[f64; 3]>,
    /// Whether the colour is wanted (else only depth, id and normal are computed).
    color: bool,
    need_normal: bool,
    /// Whether the depth keys are needed.
    keys: bool,
}

impl Ctx<'_> {
    /// The triangle sample (x, y) sees, if any.
    #[inline]
    fn hit(&self, ids: &[u32], x: usize, y: usize) -> Option<u32> {
        let i = y * self.sw + x;
        let id = match &self.samples {
            Samples::Lattice(_) => ids[i],
            Samples::Binned(b) => {
                let p = b.pos[i];
                if p == u32::MAX {
                    return None;
                }
                ids[p as usize]
            }
        };
        (id != u32::MAX).then_some(id)
    }

    /// The steps of the ray to the next sample along the row and the column (for the texture
    /// footprint); `None` for a step with no neighbour on either side.
    #[inline]
    fn ray_steps(&self, x: usize, y: usize, d: &[f64; 3]) -> [Option<[f64; 3]>; 2] {
        match &self.samples {
            Samples::Lattice(_) => [Some([1.0, 0.0, 0.0]), Some([0.0, 1.0, 0.0])],
            Samples::Binned(b) => {
                let at = |xx: usize, yy: usize| {
                    let r = &b.rays[yy * self.sw + xx];
                    r[0].is_finite().then_some(r)
                };
                let step = |fwd: Option<&[f64; 3]>, back: Option<&[f64; 3]>| {
                    fwd.map(|r| [r[0] - d[0], r[1] - d[1], r[2] - d[2]]).or_else(|| back.map(|r| [d[0] - r[0], d[1] - r[1], d[2] - r[2]]))
                };
                [
                    step((x + 1 < self.sw).then(|| at(x + 1, y)).flatten(), (x > 0).then(|| at(x - 1, y)).flatten()),
                    step((y + 1 < self.sh).then(|| at(x, y + 1)).flatten(), (y > 0).then(|| at(x, y - 1)).flatten()),
                ]
            }
        }
    }

    /// Shade sample (x, y), which sees triangle `id`.
    #[inline]
    fn shade(&self, x: usize, y: usize, id: u32) -> Sample {
        self.shade_with(x, y, id, None)
    }

    /// Shade sample (x, y), which sees triangle `id`, with the surface colour `color` when
    /// known (from the plane's warped texture).
    #[inline]
    fn shade_with(&self, x: usize, y: usize, id: u32, color: Option<[f32; 3]>) -> Sample {
        let Some(s) = &self.setups[id as usize] else { unreachable!("visible triangles are set up") };
        let (d, z_per_hit) = match &self.samples {
            Samples::Lattice(_) => ([x as f64, y as f64, 1.0], 1.0),
            Samples::Binned(b) => {
                let d = b.rays[y * self.sw + x];
                (d, d[2])
            }
        };
        let e = s.edges(&d);
        let inv = 1.0 / (e[0] + e[1] + e[2]);
        let (depth, key) = match self.model {
            RayModel::Central => {
                let hit = s.det * inv;
                // The distance only where points or lines are drawn over the surfaces.
                let key = if self.keys {
                    let c = self.cam_ray(x, y, &d);
                    hit * dot(&c, &c).sqrt()
                } else {
                    f64::INFINITY
                };
                (hit * z_per_hit, key)
            }
            RayModel::Parallel => {
                let z = (e[0] * s.z[0] + e[1] * s.z[1] + e[2] * s.z[2]) * inv;
                (z, z)
            }
        };
        let (m, local) = if self.offsets.len() == 2 { (0, id as usize) } else { locate(self.offsets, id as usize) };
        let mesh = &self.meshes[m];
        let tri = &mesh.triangles[local];
        let b = [e[0] * inv, e[1] * inv, e[2] * inv];
        let mut color = match (color, mesh.paint) {
            _ if !self.color => [0.0; 3],
            (Some(c), _) => c,
            (None, Paint::Plain(c)) => c,
            (None, Paint::Vertex(cs)) => {
                let (p, q, r) = (cs[tri[0] as usize], cs[tri[1] as usize], cs[tri[2] as usize]);
                let bf = b.map(|x| x as f32);
                [0, 1, 2].map(|k| bf[0] * p[k] + bf[1] * q[k] + bf[2] * r[k])
            }
            (None, Paint::Texture(tex, uvs)) => self.texel(tex, uvs, tri, s, &b, inv, x, y, &d),
        };
        let mut normal = [f32::NAN; 3];
        if self.need_normal {
            let n = self.normal(mesh, tri, &b);
            if let (Shading::Lambert { ambient }, true) = (self.opts.shading, self.color) {
                let f = self.lambert(&n, ambient, x, y, &d);
                color = color.map(|c| c * f);
            }
            normal = n.map(|v| v as f32);
        }
        Sample { color: [color[0], color[1], color[2], 1.0], key, depth: depth as f32, id: id as i32, normal }
    }

    /// The camera-frame direction of sample (x, y) with ray `d` (not unit on a lattice).
    #[inline]
    fn cam_ray(&self, x: usize, y: usize, d: &[f64; 3]) -> [f64; 3] {
        match &self.samples {
            Samples::Lattice(l) => l.ray(x as f64, y as f64),
            Samples::Binned(_) => *d,
        }
    }

    /// The texture's colour at the barycentrics `b` of triangle `tri`, filtered for the
    /// footprint of the sample.
    #[allow(clippy::too_many_arguments)]
    #[inline(never)]
    fn texel(
        &self,
        tex: &Texture,
        uvs: &[[f64; 2]],
        tri: &[u32; 3],
        s: &TriSetup,
        b: &[f64; 3],
        inv: f64,
        x: usize,
        y: usize,
        d: &[f64; 3],
    ) -> [f32; 3] {
        let t = tri.map(|i| uvs[i as usize]);
        let uv = [0, 1].map(|k| b[0] * t[0][k] + b[1] * t[1][k] + b[2] * t[2][k]);
        // Footprint: texels the texture coordinates move by per sample step.
        let (tw, th) = (tex.width() as f64, tex.height() as f64);
        let mut rho2 = 0.0f64;
        for dd in self.ray_steps(x, y, d).into_iter().flatten() {
            let g = [dot(&s.n[0], &dd), dot(&s.n[1], &dd), dot(&s.n[2], &dd)];
            let du = [0, 1].map(|k| (g[0] * (t[0][k] - uv[k]) + g[1] * (t[1][k] - uv[k]) + g[2] * (t[2][k] - uv[k])) * inv);
            let (du, dv) = (du[0] * tw, du[1] * th);
            rho2 = rho2.max(du * du + dv * dv);
        }
        let c = tex.sample(uv[0], uv[1], if rho2.is_finite() { rho2.sqrt() } else { 0.0 });
        [c[0], c[1], c[2]]
    }

    /// The world-frame unit normal at barycentrics `b` (interpolated vertex normals, or the
    /// face's).
    #[inline(never)]
    fn normal(&self, mesh: &MeshPaint<'_>, tri: &[u32; 3], b: &[f64; 3]) -> [f64; 3] {
        match mesh.normals {
            Some(nr) => {
                let (p, q, r) = (nr[tri[0] as usize], nr[tri[1] as usize], nr[tri[2] as usize]);
                normalise([0, 1, 2].map(|k| b[0] * p[k] + b[1] * q[k] + b[2] * r[k]))
            }
            None => {
                let vw = tri.map(|i| mesh.vertices[i as usize]);
                let e1 = [0, 1, 2].map(|k| vw[1][k] - vw[0][k]);
                let e2 = [0, 1, 2].map(|k| vw[2][k] - vw[0][k]);
                normalise(cross(&e1, &e2))
            }
        }
    }

    /// Lambert's factor ambient + (1 - ambient) |n . l| (two-sided: the side facing the camera
    /// is lit), l the light or, for a headlight, the way back along the sample's ray.
    #[inline(never)]
    fn lambert(&self, n: &[f64; 3], ambient: f32, x: usize, y: usize, d: &[f64; 3]) -> f32 {
        let l = match self.light {
            Some(l) => l,
            None => {
                let dir = match self.model {
                    RayModel::Central => normalise(self.cam_ray(x, y, d)),
                    RayModel::Parallel => [0.0, 0.0, 1.0],
                };
                let r = &self.pose.r;
                // -R^T d: from the surface back towards the camera, in the world frame.
                [0, 1, 2].map(|k| -(r[(0, k)] * dir[0] + r[(1, k)] * dir[1] + r[(2, k)] * dir[2]))
            }
        };
        let lambert = dot(n, &l).abs();
        ambient + (1.0 - ambient) * if lambert.is_finite() { lambert as f32 } else { 0.0 }
    }
}

/// How a mesh's surface is coloured (decided once per mesh and rendering).
#[derive(Clone, Copy)]
enum Paint<'a> {
    Plain([f32; 3]),
    Vertex(&'a [[f32; 3]]),
    Texture(&'a Texture, &'a [[f64; 2]]),
}

/// What shading reads of a mesh.
struct MeshPaint<'a> {
    triangles: &'a [[u32; 3]],
    vertices: &'a [[f64; 3]],
    normals: Option<&'a [[f64; 3]]>,
    paint: Paint<'a>,
}

impl<'a> MeshPaint<'a> {
    fn new(m: &'a Mesh) -> Self {
        MeshPaint {
            triangles: &m.triangles,
            vertices: &m.vertices,
            normals: m.normals.as_deref(),
            paint: match (&m.texture, &m.uvs, &m.colors) {
                (Some(t), Some(uv), _) => Paint::Texture(t, uv),
                (_, _, Some(c)) => Paint::Vertex(c),
                _ => Paint::Plain(m.color),
            },
        }
    }
}

/// A vector of `n` values left uninitialised, for a pass that writes every one. Its memory is
/// fresh (the buffers are handed to the caller): a large one is asked for in huge pages, where
/// the system gives them on request, since faulting in 4 kB pages one by one costs about as
/// much as the shading that writes them.
pub(crate) fn uninit<T>(n: usize) -> Vec<T> {
    let v: Vec<T> = Vec::with_capacity(n);
    huge_pages(v.as_ptr().cast(), v.capacity() * std::mem::size_of::<T>());
    v
}

/// [`uninit`], but a recycled output buffer where one of the size is kept
/// ([`crate::memory::reuse`]: the binding hands outputs back when numpy frees them), already
/// mapped: a rendering in a loop then writes into memory it has touched before.
pub(crate) fn recycled<T: Recycled>(n: usize) -> Vec<T> {
    match n {
        0 => Vec::new(),
        _ => reuse::take_output(n).unwrap_or_else(|| uninit(n)),
    }
}

/// [`recycled`] RGBA 8-bit pixels, kept as bytes.
fn recycled_rgba8(n: usize) -> Vec<[u8; 4]> {
    super::plane::rgba_pixels(recycled(4 * n)).unwrap_or_else(|_| uninit(n))
}

/// Advise the kernel to back `len` bytes at `ptr` (not yet touched) with huge pages; a no-op
/// below 4 MB, off Linux, or where the advice is refused (it changes no contents).
#[cfg(target_os = "linux")]
fn huge_pages(ptr: *const u8, len: usize) {
    const PAGE: usize = 4096;
    if len < 4 << 20 {
        return;
    }
    let start = (ptr as usize).next_multiple_of(PAGE);
    let end = (ptr as usize + len) / PAGE * PAGE;
    // SAFETY: the range lies inside one live allocation; MADV_HUGEPAGE only sets how its pages
    // are backed (the result is ignored: without it the pages are ordinary ones).
    unsafe {
        libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
    }
}

#[cfg(not(target_os = "linux"))]
fn huge_pages(_: *const u8, _: usize) {}

/// The entries of `v`'s allocation (initialised or not), shared by the rows writing them.
fn spare<T>(v: &mut Vec<T>) -> SharedMut<MaybeUninit<T>> {
    SharedMut(v.as_mut_ptr().cast())
}

/// Where shading finds the triangle each sample sees.
pub(crate) enum Hits<'a> {
    /// Visibility's result for every sample (indexed as [`super::raster::visibility`] returns it).
    Ids(&'a [u32]),
    /// Visibility on the grid's lattice (one sample per pixel), run inside the shading: each
    /// tile is shaded as soon as it is drawn, its triangle ids still in cache.
    Lattice { verts_cam: &'a [[[f64; 3]; 3]], near: f64 },
}

/// Shade every sample and reduce each pixel's samples: colour and coverage averaged; depth,
/// key, triangle id and normal of the centre sample. Only the buffers of `want` are filled (with
/// supersampling: colour in float32). `lanes`: one sample per pixel of one plainly or
/// vertex-coloured mesh is shaded eight pixels at a time in version `isa` (the same bits as
/// sample by sample, which `lanes: false` forces, for tests comparing them).
#[allow(clippy::too_many_arguments)]
pub(crate) fn shade(
    grid: &SampleGrid,
    scene: &Scene,
    offsets: &[usize],
    setups: &[Option<TriSetup>],
    hits: Hits<'_>,
    pose: &Rigid3,
    opts: &RenderOptions,
    want: Want,
    isa: Isa,
    lanes: bool,
) -> Frame {
    let s = grid.supersample;
    let (w, h) = (grid.width, grid.height);
    let color8 = want.color == Some(ColorFormat::U8);
    let color32 = want.color == Some(ColorFormat::Float32);
    debug_assert!(s == 1 || !color8, "supersampled colour is averaged in float32");
    let ctx = Ctx {
        samples: match &grid.layout {
            Layout::Lattice(l) => Samples::Lattice(l),
            Layout::Binned(b) => Samples::Binned(b),
        },
        model: grid.model,
        sw: w * s,
        sh: h * s,
        meshes: scene.meshes.iter().map(|m| MeshPaint::new(m)).collect(),
        offsets,
        setups,
        pose,
        opts,
        light: opts.light.map(normalise),
        color: want.color.is_some(),
        need_normal: want.normals || (want.color.is_some() && matches!(opts.shading, Shading::Lambert { .. })),
        keys: want.keys,
    };
    let mut plane = want.color.and_then(|_| super::plane::plane_colors(grid, scene, setups, opts));
    let n = w * h;
    let empty = Sample::empty(opts.background);
    let empty8 = empty.color.map(quantise);
    let only = |on: bool| if on { n } else { 0 };
    let mut color: Vec<[f32; 4]> = uninit(only(color32));
    // In 8 bits, the plane's warped texture is the colour buffer, corrected where it is not the
    // per-sample lookup (see `plane`).
    let mut rgba8: Vec<[u8; 4]> = match plane.as_mut().filter(|_| color8) {
        Some(p) => p.take_rgba8(),
        None => None,
    }
    .unwrap_or_else(|| recycled_rgba8(only(color8)));
    let warped8 = color8 && rgba8.len() == n;
    let mut depth: Vec<f32> = recycled(only(want.depth));
    let mut idsv: Vec<i32> = recycled(only(want.ids));
    let mut normals: Vec<[f32; 3]> = uninit(only(want.normals));
    let mut keys: Vec<f64> = uninit(only(want.keys));
    let (pc, pc8, pd, pi, pn, pk) =
        (spare(&mut color), spare(&mut rgba8), spare(&mut depth), spare(&mut idsv), spare(&mut normals), spare(&mut keys));
    let plane = plane.as_ref();
    let rest = want.depth || want.ids || want.normals || want.keys;
    let lanes = lanes && plane.is_none() && lanes::applies(&ctx);
    // Pixels x0 .. x0 + hits.len() of row py (one sample per pixel), seeing triangles `hits`
    // (`u32::MAX`: none).
    let span = |py: usize, x0: usize, hits: &[u32]| {
        let len = hits.len();
        // SAFETY: each span of pixels is shaded once, by one call, which writes every entry of
        // it in each buffer allocated.
        let (mut c, mut c8) = unsafe { (span_if(&pc, color32, py * w + x0, len), span_if(&pc8, color8, py * w + x0, len)) };
        let (mut d, mut i) = unsafe { (span_if(&pd, want.depth, py * w + x0, len), span_if(&pi, want.ids, py * w + x0, len)) };
        let (mut nr, mut kr) = unsafe { (span_if(&pn, want.normals, py * w + x0, len), span_if(&pk, want.keys, py * w + x0, len)) };
        if lanes {
            let mut o = lanes::Out { c32: c, c8, depth: d, ids: i, normals: nr };
            lanes::span(isa, &ctx, py, x0, hits, &empty, &mut o);
            return;
        }
        let mut put = |k: usize, smp: &Sample| {
            if let Some(d) = d.as_mut() {
                d[k].write(smp.depth);
            }
            if let Some(i) = i.as_mut() {
                i[k].write(smp.id);
            }
            if let Some(nr) = nr.as_mut() {
                nr[k].write(smp.normal);
            }
            if let Some(kr) = kr.as_mut() {
                kr[k].write(smp.key);
            }
        };
        if warped8 {
            // The warped texture is in the colour buffer: background where no triangle is seen,
            // the sample's own lookup where the warp is not it, alpha 255 where it is (already
            // so for an opaque texture).
            let p = plane.expect("the 8-bit colour is the plane's warped texture");
            let c8 = c8.as_mut().expect("8-bit colour is wanted");
            let opaque = p.opaque();
            let mut valid = [false; VALID_CHUNK];
            for (ci, chunk) in hits.chunks(VALID_CHUNK).enumerate() {
                let k0 = ci * VALID_CHUNK;
                p.valid_row(isa, py, x0 + k0, &mut valid[..chunk.len()]);
                for (j, (&id, &ok)) in chunk.iter().zip(&valid).enumerate() {
                    let (k, x) = (k0 + j, x0 + k0 + j);
                    if id == u32::MAX {
                        c8[k].write(empty8);
                        put(k, &empty);
                        continue;
                    }
                    if ok {
                        if !opaque {
                            // SAFETY: the warped texture initialised every entry.
                            let t = unsafe { c8[k].assume_init() };
                            c8[k].write([t[0], t[1], t[2], 255]);
                        }
                        if rest {
                            put(k, &ctx.shade_with(x, py, id, Some([0.0; 3])));
                        }
                        continue;
                    }
                    let smp = ctx.shade_with(x, py, id, None);
                    c8[k].write(quantise4(smp.color));
                    put(k, &smp);
                }
            }
            return;
        }
        for (k, &id) in hits.iter().enumerate() {
            let x = x0 + k;
            if id == u32::MAX {
                if let Some(c) = c.as_mut() {
                    c[k].write(empty.color);
                }
                if let Some(c8) = c8.as_mut() {
                    c8[k].write(empty8);
                }
                put(k, &empty);
                continue;
            }
            let smp = ctx.shade_with(x, py, id, plane.and_then(|p| p.color(x, py)));
            if let Some(c) = c.as_mut() {
                c[k].write(smp.color);
            }
            if let Some(c8) = c8.as_mut() {
                c8[k].write(quantise4(smp.color));
            }
            put(k, &smp);
        }
    };
    match hits {
        Hits::Lattice { verts_cam, near } => {
            let Layout::Lattice(l) = &grid.layout else { unreachable!("lattice hits come from a lattice") };
            debug_assert!(s == 1, "lattice visibility is shaded in place with one sample per pixel");
            super::lattice::visibility(l, grid.model, verts_cam, setups, near, isa, |t| {
                for j in 0..t.h {
                    span(t.y0 + j, t.x0, &t.id[j * LATTICE_TILE..j * LATTICE_TILE + t.w]);
                }
            });
        }
        Hits::Ids(ids) if s == 1 => (0..h).into_par_iter().for_each(|py| match &ctx.samples {
            Samples::Lattice(_) => span(py, 0, &ids[py * w..(py + 1) * w]),
            Samples::Binned(b) => {
                // The row's hits gathered a chunk at a time into a stack buffer (no heap buffer per row).
                let mut hit = [u32::MAX; VALID_CHUNK];
                for (ci, pos) in b.pos[py * w..(py + 1) * w].chunks(VALID_CHUNK).enumerate() {
                    for (o, &p) in hit.iter_mut().zip(pos) {
                        *o = if p == u32::MAX { u32::MAX } else { ids[p as usize] };
                    }
                    span(py, ci * VALID_CHUNK, &hit[..pos.len()]);
                }
            }
        }),
        Hits::Ids(ids) => (0..h).into_par_iter().for_each(|py| {
            // SAFETY: row py alone writes entries py * w .. (py + 1) * w of each buffer, all of
            // them (of the buffers allocated).
            let c = unsafe { span_if(&pc, color32, py * w, w) };
            let (mut d, mut i) = unsafe { (span_if(&pd, want.depth, py * w, w), span_if(&pi, want.ids, py * w, w)) };
            let (mut nr, mut kr) = unsafe { (span_if(&pn, want.normals, py * w, w), span_if(&pk, want.keys, py * w, w)) };
            let mut acc = vec![[0.0f32; 4]; w];
            for sy in 0..s {
                let y = py * s + sy;
                for x in 0..w * s {
                    let smp = match ctx.hit(ids, x, y) {
                        Some(id) => ctx.shade(x, y, id),
                        None => empty,
                    };
                    let px = x / s;
                    for (a, v) in acc[px].iter_mut().zip(smp.color) {
                        *a += v;
                    }
                    if sy == s / 2 && x % s == s / 2 {
                        if let Some(d) = d.as_mut() {
                            d[px].write(smp.depth);
                        }
                        if let Some(i) = i.as_mut() {
                            i[px].write(smp.id);
                        }
                        if let Some(nr) = nr.as_mut() {
                            nr[px].write(smp.normal);
                        }
                        if let Some(kr) = kr.as_mut() {
                            kr[px].write(smp.key);
                        }
                    }
                }
            }
            let inv = 1.0 / (s * s) as f32;
            if let Some(c) = c {
                for (o, a) in c.iter_mut().zip(&acc) {
                    o.write(a.map(|v| v * inv));
                }
            }
        }),
    }
    // SAFETY: the spans and rows above wrote every entry of each buffer allocated.
    unsafe {
        color.set_len(only(color32));
        rgba8.set_len(only(color8));
        depth.set_len(only(want.depth));
        idsv.set_len(only(want.ids));
        normals.set_len(only(want.normals));
        keys.set_len(only(want.keys));
    }
    Frame { width: w, height: h, color, rgba8, depth, ids: idsv, normals, keys }
}

/// Pixels whose plane validity is computed at once (a lattice tile's row).
const VALID_CHUNK: usize = LATTICE_TILE;

/// Entries `start .. start + len` of a buffer, if it is allocated (`on`).
///
/// # Safety
/// When `on`, the buffer holds at least start + len entries and no one else uses these
/// meanwhile.
#[allow(clippy::mut_from_ref)]
unsafe fn span_if<T>(p: &SharedMut<MaybeUninit<T>>, on: bool, start: usize, len: usize) -> Option<&mut [MaybeUninit<T>]> {
    on.then(|| std::slice::from_raw_parts_mut(p.get().add(start), len))
}
