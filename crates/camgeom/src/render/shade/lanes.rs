//! The shading of a row's pixels [`LANES`] at a time, for one mesh coloured plainly or by its
//! vertices (the common case): each lane's barycentrics and depth come from its triangle's
//! set-up, and its vertex attributes are gathered into lane arrays; then colour, normal,
//! Lambert's factor and the 8-bit colour are computed lane-wise, which the AVX2 version runs
//! in vector registers. Every step is the
//! per-sample shading's ([`Ctx::shade_with`]) operation for operation, unfused, so both give
//! the same bits (tested); this version only skips the per-pixel `Sample` round trip, the
//! per-pixel dispatch on the paint and output set, and the scalar quantisation.

use super::super::camera::RayModel;
use super::super::{quantise, Shading};
use super::{Ctx, MeshPaint, Paint, Sample, Samples};
use crate::simd::Isa;
use std::mem::MaybeUninit;

/// Pixels shaded at once: two AVX2 registers of f64, one of f32.
const LANES: usize = 8;

/// The output entries of one span of pixels (`None`: that buffer is not made).
pub(super) struct Out<'a> {
    pub c32: Option<&'a mut [MaybeUninit<[f32; 4]>]>,
    pub c8: Option<&'a mut [MaybeUninit<[u8; 4]>]>,
    pub depth: Option<&'a mut [MaybeUninit<f32>]>,
    pub ids: Option<&'a mut [MaybeUninit<i32>]>,
    pub normals: Option<&'a mut [MaybeUninit<[f32; 3]>]>,
}

/// Whether `ctx` is shaded here: one mesh, coloured plainly or by vertex (any paint when no
/// colour is wanted), without depth keys (points and lines) and without a plane's warped
/// texture.
pub(super) fn applies(ctx: &Ctx<'_>) -> bool {
    ctx.meshes.len() == 1
        && ctx.offsets.len() == 2
        && !ctx.keys
        && (!ctx.color || matches!(ctx.meshes[0].paint, Paint::Plain(_) | Paint::Vertex(_)))
}

/// Shade pixels x0 .. x0 + hits.len() of row `py` (one sample per pixel), seeing triangles
/// `hits` (`u32::MAX`: none, then `empty`), into `out`.
pub(super) fn span(isa: Isa, ctx: &Ctx<'_>, py: usize, x0: usize, hits: &[u32], empty: &Sample, out: &mut Out<'_>) {
    match isa {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: Isa::Avx2 is only chosen after detecting AVX2 and FMA on this CPU.
        Isa::Avx2 => unsafe { span_avx2(ctx, py, x0, hits, empty, out) },
        _ => span_body(ctx, py, x0, hits, empty, out),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn span_avx2(ctx: &Ctx<'_>, py: usize, x0: usize, hits: &[u32], empty: &Sample, out: &mut Out<'_>) {
    span_body(ctx, py, x0, hits, empty, out)
}

type Lanes = [f64; LANES];

/// The three vertices' 3-vectors (`attr`) of each lane's triangle, [vertex][component][lane];
/// lanes without a triangle keep zeros.
#[inline(always)]
fn gather3(attr: &[[f64; 3]], tri: &[[u32; 3]; LANES], on: &[bool; LANES]) -> [[Lanes; 3]; 3] {
    let mut v = [[[0.0; LANES]; 3]; 3];
    for k in 0..LANES {
        if on[k] {
            for (i, vi) in v.iter_mut().enumerate() {
                let a = &attr[tri[k][i] as usize];
                vi[0][k] = a[0];
                vi[1][k] = a[1];
                vi[2][k] = a[2];
            }
        }
    }
    v
}

/// `super::normalise`, lane-wise.
#[inline(always)]
fn normalise(v: &mut [Lanes; 3]) {
    for k in 0..LANES {
        let n = (v[0][k] * v[0][k] + v[1][k] * v[1][k] + v[2][k] * v[2][k]).sqrt();
        for c in v.iter_mut() {
            c[k] = if n > 0.0 { c[k] / n } else { f64::NAN };
        }
    }
}

#[inline(always)]
fn span_body(ctx: &Ctx<'_>, py: usize, x0: usize, hits: &[u32], empty: &Sample, out: &mut Out<'_>) {
    let mesh: &MeshPaint<'_> = &ctx.meshes[0];
    let central = ctx.model == RayModel::Central;
    let lambert = match (ctx.opts.shading, ctx.color) {
        (Shading::Lambert { ambient }, true) => Some(ambient),
        _ => None,
    };
    let need_tri = ctx.need_normal || (ctx.color && matches!(mesh.paint, Paint::Vertex(_)));
    // (Lambert's factor needs the normal, so a headlight's rays are read with the triangles.)
    let need_depth = out.depth.is_some();
    let empty8 = super::super::quantise4(empty.color);
    // A plain unlit colour and only the 8-bit colour asked for: every hit sample takes the same
    // bits (the quantised mesh colour, as below), every other one the empty colour.
    if let (Paint::Plain(c), true, false, None, None, None, None, Some(o)) =
        (mesh.paint, ctx.color, ctx.need_normal, &out.c32, &out.depth, &out.ids, &out.normals, out.c8.as_deref_mut())
    {
        let hit8 = [quantise(c[0]), quantise(c[1]), quantise(c[2]), 255];
        for (o, &id) in o[..hits.len()].iter_mut().zip(hits) {
            o.write(if id == u32::MAX { empty8 } else { hit8 });
        }
        return;
    }
    let yf = py as f64;
    for (ci, chunk) in hits.chunks(LANES).enumerate() {
        let k0 = ci * LANES;
        let n = chunk.len();
        if chunk.iter().all(|&id| id == u32::MAX) {
            fill(out, k0..k0 + n, empty, empty8);
            continue;
        }
        // Per lane, from its triangle's set-up (scattered over the mesh, so read one lane at a
        // time): barycentrics and depth, as `TriSetup::edges` and the per-sample shading compute
        // them. Neither is computed where no output or colour needs it (flat plain colour).
        let mut on = [false; LANES];
        let mut d = [[0.0; LANES]; 3];
        let mut b = [[0.0; LANES]; 3];
        let mut depth = [0.0f32; LANES];
        let mut tri = [[0u32; 3]; LANES];
        for k in 0..n {
            let id = chunk[k];
            on[k] = id != u32::MAX;
            if !(on[k] && (need_tri || need_depth)) {
                continue;
            }
            let x = x0 + k0 + k;
            let r = match &ctx.samples {
                Samples::Lattice(_) => [x as f64, yf, 1.0],
                Samples::Binned(bn) => bn.rays[py * ctx.sw + x],
            };
            for c in 0..3 {
                d[c][k] = r[c];
            }
            let Some(s) = &ctx.setups[id as usize] else { unreachable!("visible triangles are set up") };
            let e = s.edges(&r);
            let inv = 1.0 / (e[0] + e[1] + e[2]);
            // The lattice's sample-space ray has z 1; a binned ray is a unit direction.
            depth[k] = if central { (s.det * inv * r[2]) as f32 } else { ((e[0] * s.z[0] + e[1] * s.z[1] + e[2] * s.z[2]) * inv) as f32 };
            for i in 0..3 {
                b[i][k] = e[i] * inv;
            }
            if need_tri {
                tri[k] = mesh.triangles[id as usize];
            }
        }
        let mut col = [[0.0f32; LANES]; 3];
        if ctx.color {
            match mesh.paint {
                Paint::Plain(c) => {
                    for (ch, v) in col.iter_mut().zip(c) {
                        *ch = [v; LANES];
                    }
                }
                Paint::Vertex(cs) => {
                    for k in 0..LANES {
                        if on[k] {
                            let t = tri[k];
                            let (p, q, r) = (cs[t[0] as usize], cs[t[1] as usize], cs[t[2] as usize]);
                            let bf = [b[0][k] as f32, b[1][k] as f32, b[2][k] as f32];
                            for c in 0..3 {
                                col[c][k] = bf[0] * p[c] + bf[1] * q[c] + bf[2] * r[c];
                            }
                        }
                    }
                }
                Paint::Texture(..) => unreachable!("textured meshes are shaded sample by sample"),
            }
        }
        let mut nrm = [[f64::NAN; LANES]; 3];
        if ctx.need_normal {
            match mesh.normals {
                Some(vn) => {
                    let v = gather3(vn, &tri, &on);
                    for k in 0..LANES {
                        for c in 0..3 {
                            nrm[c][k] = b[0][k] * v[0][c][k] + b[1][k] * v[1][c][k] + b[2][k] * v[2][c][k];
                        }
                    }
                }
                None => {
                    let v = gather3(mesh.vertices, &tri, &on);
                    for k in 0..LANES {
                        let e1 = [0, 1, 2].map(|c| v[1][c][k] - v[0][c][k]);
                        let e2 = [0, 1, 2].map(|c| v[2][c][k] - v[0][c][k]);
                        nrm[0][k] = e1[1] * e2[2] - e1[2] * e2[1];
                        nrm[1][k] = e1[2] * e2[0] - e1[0] * e2[2];
                        nrm[2][k] = e1[0] * e2[1] - e1[1] * e2[0];
                    }
                }
            }
            normalise(&mut nrm);
            if let Some(ambient) = lambert {
                let mut l = [[0.0; LANES]; 3];
                match ctx.light {
                    Some(lw) => {
                        for (c, lc) in l.iter_mut().enumerate() {
                            *lc = [lw[c]; LANES];
                        }
                    }
                    None => {
                        // A headlight: -R^T dir, dir the sample's unit camera-frame ray.
                        let mut dir = [[0.0; LANES]; 3];
                        match (&ctx.samples, central) {
                            (_, false) => dir[2] = [1.0; LANES],
                            (Samples::Lattice(lat), true) => {
                                for k in 0..LANES {
                                    let r = lat.ray((x0 + k0 + k) as f64, yf);
                                    for c in 0..3 {
                                        dir[c][k] = r[c];
                                    }
                                }
                                normalise(&mut dir);
                            }
                            (Samples::Binned(_), true) => {
                                dir = d;
                                normalise(&mut dir);
                            }
                        }
                        let r = &ctx.pose.r;
                        for (c, lc) in l.iter_mut().enumerate() {
                            for k in 0..LANES {
                                lc[k] = -(r[(0, c)] * dir[0][k] + r[(1, c)] * dir[1][k] + r[(2, c)] * dir[2][k]);
                            }
                        }
                    }
                }
                for k in 0..LANES {
                    let lam = (nrm[0][k] * l[0][k] + nrm[1][k] * l[1][k] + nrm[2][k] * l[2][k]).abs();
                    let f = ambient + (1.0 - ambient) * if lam.is_finite() { lam as f32 } else { 0.0 };
                    for ch in col.iter_mut() {
                        ch[k] *= f;
                    }
                }
            }
        }
        let mut q8 = [[0u8; LANES]; 3];
        if out.c8.is_some() {
            for (qc, cc) in q8.iter_mut().zip(&col) {
                for k in 0..LANES {
                    qc[k] = quantise(cc[k]);
                }
            }
        }
        for k in 0..n {
            if on[k] {
                let c = [col[0][k], col[1][k], col[2][k], 1.0];
                let c8 = [q8[0][k], q8[1][k], q8[2][k], 255];
                let nr = [nrm[0][k] as f32, nrm[1][k] as f32, nrm[2][k] as f32];
                write(out, k0 + k, c, c8, depth[k], chunk[k] as i32, nr);
            } else {
                write(out, k0 + k, empty.color, empty8, empty.depth, -1, empty.normal);
            }
        }
    }
}

/// Entries `r` of every buffer made: no triangle.
#[inline(always)]
fn fill(out: &mut Out<'_>, r: std::ops::Range<usize>, empty: &Sample, empty8: [u8; 4]) {
    if let Some(o) = out.c32.as_mut() {
        o[r.clone()].fill(MaybeUninit::new(empty.color));
    }
    if let Some(o) = out.c8.as_mut() {
        o[r.clone()].fill(MaybeUninit::new(empty8));
    }
    if let Some(o) = out.depth.as_mut() {
        o[r.clone()].fill(MaybeUninit::new(empty.depth));
    }
    if let Some(o) = out.ids.as_mut() {
        o[r.clone()].fill(MaybeUninit::new(-1));
    }
    if let Some(o) = out.normals.as_mut() {
        o[r].fill(MaybeUninit::new(empty.normal));
    }
}

/// Entry `k` of every buffer made.
#[inline(always)]
fn write(out: &mut Out<'_>, k: usize, c: [f32; 4], c8: [u8; 4], depth: f32, id: i32, normal: [f32; 3]) {
    if let Some(o) = out.c32.as_mut() {
        o[k].write(c);
    }
    if let Some(o) = out.c8.as_mut() {
        o[k].write(c8);
    }
    if let Some(o) = out.depth.as_mut() {
        o[k].write(depth);
    }
    if let Some(o) = out.ids.as_mut() {
        o[k].write(id);
    }
    if let Some(o) = out.normals.as_mut() {
        o[k].write(normal);
    }
}
