//! From visibility to pixels: for each sample its triangle's barycentrics at the sample's own
//! ray, then depth, normal and colour (vertex colours, or the texture at perspective-correct
//! texture coordinates with a mip level from the ray differentials to the neighbouring samples),
//! lit flat or by Lambert's law; then the samples of each pixel are averaged.

use super::camera::RayModel;
use super::grid::{dot, SampleGrid};
use super::mesh::{Mesh, Scene};
use super::raster::{cross, TriSetup};
use super::{RenderOptions, Shading};
use crate::pose::Rigid3;
use rayon::prelude::*;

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
        Sample {
            color: [bg[0], bg[1], bg[2], 0.0],
            key: f64::INFINITY,
            depth: f32::NAN,
            id: -1,
            normal: [f32::NAN; 3],
        }
    }
}

/// The output buffers of a rendering, row-major. `keys` (the depth key of each pixel, for the
/// depth test of points and lines) and `normals` are empty when not needed.
pub(crate) struct Frame {
    pub width: usize,
    pub height: usize,
    pub color: Vec<[f32; 4]>,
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

struct Ctx<'a> {
    grid: &'a SampleGrid,
    scene: &'a Scene,
    offsets: &'a [usize],
    setups: &'a [Option<TriSetup>],
    pose: &'a Rigid3,
    opts: &'a RenderOptions,
    /// The light direction in the world frame (towards the light), or `None` for a headlight.
    light: Option<[f64; 3]>,
}

impl Ctx<'_> {
    /// Texture coordinates of the triangle's plane at ray `d` (`None` if the ray misses the plane).
    #[inline]
    fn uv_at(
        &self,
        s: &TriSetup,
        uvs: &[[f64; 2]],
        tri: &[u32; 3],
        d: &[f64; 3],
    ) -> Option<[f64; 2]> {
        let e = s.edges(d);
        let sum = e[0] + e[1] + e[2];
        if !(sum.abs() > 0.0) {
            return None;
        }
        let b = [e[0] / sum, e[1] / sum, e[2] / sum];
        let (p, q, r) = (
            uvs[tri[0] as usize],
            uvs[tri[1] as usize],
            uvs[tri[2] as usize],
        );
        Some([
            b[0] * p[0] + b[1] * q[0] + b[2] * r[0],
            b[0] * p[1] + b[1] * q[1] + b[2] * r[1],
        ])
    }

    /// The ray of the sample at (x + dx, y), or (x, y + dy): the neighbour, if it has a ray.
    #[inline]
    fn neighbour(&self, x: usize, y: usize, horizontal: bool) -> Option<(&[f64; 3], f64)> {
        let (sw, sh) = (
            self.grid.width * self.grid.supersample,
            self.grid.height * self.grid.supersample,
        );
        let at = |i: usize| {
            let r = &self.grid.rays[i];
            r[0].is_finite().then_some(r)
        };
        if horizontal {
            (x + 1 < sw)
                .then(|| at(y * sw + x + 1))
                .flatten()
                .map(|r| (r, 1.0))
                .or_else(|| {
                    (x > 0)
                        .then(|| at(y * sw + x - 1))
                        .flatten()
                        .map(|r| (r, -1.0))
                })
        } else {
            (y + 1 < sh)
                .then(|| at((y + 1) * sw + x))
                .flatten()
                .map(|r| (r, 1.0))
                .or_else(|| {
                    (y > 0)
                        .then(|| at((y - 1) * sw + x))
                        .flatten()
                        .map(|r| (r, -1.0))
                })
        }
    }

    fn shade(&self, x: usize, y: usize, key: f64, id: u32) -> Sample {
        let sw = self.grid.width * self.grid.supersample;
        let d = &self.grid.rays[y * sw + x];
        let s = self.setups[id as usize]
            .as_ref()
            .expect("visible triangles are set up");
        let e = s.edges(d);
        let sum = e[0] + e[1] + e[2];
        let b = [e[0] / sum, e[1] / sum, e[2] / sum];
        let depth = match self.grid.model {
            RayModel::Central => key * d[2],
            RayModel::Parallel => key,
        };
        let (m, local) = locate(self.offsets, id as usize);
        let mesh: &Mesh = &self.scene.meshes[m];
        let tri = &mesh.triangles[local];
        let vw = tri.map(|i| mesh.vertices[i as usize]);
        let need_normal = self.opts.normals || matches!(self.opts.shading, Shading::Lambert { .. });
        let normal = if !need_normal {
            [f64::NAN; 3]
        } else {
            match &mesh.normals {
                Some(nr) => {
                    let (p, q, r) = (
                        nr[tri[0] as usize],
                        nr[tri[1] as usize],
                        nr[tri[2] as usize],
                    );
                    normalise([
                        b[0] * p[0] + b[1] * q[0] + b[2] * r[0],
                        b[0] * p[1] + b[1] * q[1] + b[2] * r[1],
                        b[0] * p[2] + b[1] * q[2] + b[2] * r[2],
                    ])
                }
                None => {
                    let e1 = [
                        vw[1][0] - vw[0][0],
                        vw[1][1] - vw[0][1],
                        vw[1][2] - vw[0][2],
                    ];
                    let e2 = [
                        vw[2][0] - vw[0][0],
                        vw[2][1] - vw[0][1],
                        vw[2][2] - vw[0][2],
                    ];
                    normalise(cross(&e1, &e2))
                }
            }
        };
        let mut color = match (&mesh.texture, &mesh.uvs) {
            (Some(tex), Some(uvs)) => {
                let uv = self.uv_at(s, uvs, tri, d).unwrap_or([0.0; 2]);
                // Footprint: texels between this sample's and its neighbours' texture coordinates.
                let (tw, th) = (tex.width() as f64, tex.height() as f64);
                let mut rho2 = 0.0f64;
                for horizontal in [true, false] {
                    if let Some((dn, _)) = self.neighbour(x, y, horizontal) {
                        if let Some(q) = self.uv_at(s, uvs, tri, dn) {
                            let (du, dv) = ((q[0] - uv[0]) * tw, (q[1] - uv[1]) * th);
                            rho2 = rho2.max(du * du + dv * dv);
                        }
                    }
                }
                let c = tex.sample(uv[0], uv[1], rho2.sqrt());
                [c[0], c[1], c[2]]
            }
            _ => match &mesh.colors {
                Some(cs) => {
                    let (p, q, r) = (
                        cs[tri[0] as usize],
                        cs[tri[1] as usize],
                        cs[tri[2] as usize],
                    );
                    let bf = b.map(|x| x as f32);
                    [0, 1, 2].map(|k| bf[0] * p[k] + bf[1] * q[k] + bf[2] * r[k])
                }
                None => mesh.color,
            },
        };
        if let Shading::Lambert { ambient } = self.opts.shading {
            // Two-sided: the side facing the camera is lit.
            let l = match self.light {
                Some(l) => l,
                None => {
                    let dir = match self.grid.model {
                        RayModel::Central => *d,
                        RayModel::Parallel => [0.0, 0.0, 1.0],
                    };
                    let r = &self.pose.r;
                    // -R^T d: from the surface back towards the camera, in the world frame.
                    [0, 1, 2]
                        .map(|k| -(r[(0, k)] * dir[0] + r[(1, k)] * dir[1] + r[(2, k)] * dir[2]))
                }
            };
            let lambert = dot(&normal, &l).abs();
            let f = ambient
                + (1.0 - ambient)
                    * if lambert.is_finite() {
                        lambert as f32
                    } else {
                        0.0
                    };
            color = color.map(|c| c * f);
        }
        Sample {
            color: [color[0], color[1], color[2], 1.0],
            key,
            depth: depth as f32,
            id: id as i32,
            normal: normal.map(|x| x as f32),
        }
    }
}

/// Shade every sample and reduce each pixel's samples: colour and coverage averaged; depth,
/// key, triangle id and normal of the centre sample.
#[allow(clippy::too_many_arguments)]
pub(crate) fn shade(
    grid: &SampleGrid,
    scene: &Scene,
    offsets: &[usize],
    setups: &[Option<TriSetup>],
    keys: &[f64],
    ids: &[u32],
    pose: &Rigid3,
    opts: &RenderOptions,
    with_keys: bool,
) -> Frame {
    let light = opts.light.map(normalise);
    let ctx = Ctx {
        grid,
        scene,
        offsets,
        setups,
        pose,
        opts,
        light,
    };
    let s = grid.supersample;
    let (w, h) = (grid.width, grid.height);
    let sw = w * s;
    let bg = opts.background;
    let n = w * h;
    // Every buffer starts empty (background, NaN, -1): samples that hit nothing are not written.
    let e = Sample::empty(bg);
    let mut f = Frame {
        width: w,
        height: h,
        color: vec![if s == 1 { e.color } else { [0.0; 4] }; n],
        depth: vec![e.depth; n],
        ids: vec![e.id; n],
        normals: if opts.normals {
            vec![e.normal; n]
        } else {
            Vec::new()
        },
        keys: if with_keys {
            vec![e.key; n]
        } else {
            Vec::new()
        },
    };
    // One work item per output row, holding that row of every buffer.
    let mut normals = f.normals.chunks_mut(w);
    let mut keys_out = f.keys.chunks_mut(w);
    let rows: Vec<_> = f
        .color
        .chunks_mut(w)
        .zip(f.depth.chunks_mut(w))
        .zip(f.ids.chunks_mut(w))
        .enumerate()
        .map(|(py, ((c, d), i))| (py, c, d, i, normals.next(), keys_out.next()))
        .collect();
    rows.into_par_iter()
        .for_each(|(py, color, depth, id_row, mut nrow, mut krow)| {
            for sy in 0..s {
                let y = py * s + sy;
                for x in 0..sw {
                    let i = y * sw + x;
                    let p = grid.pos[i];
                    let hit = p != u32::MAX && ids[p as usize] != u32::MAX;
                    if !hit && s == 1 {
                        continue;
                    }
                    let smp = if hit {
                        ctx.shade(x, y, keys[p as usize], ids[p as usize])
                    } else {
                        e
                    };
                    let px = x / s;
                    if s == 1 {
                        color[px] = smp.color;
                    } else {
                        for (a, v) in color[px].iter_mut().zip(smp.color) {
                            *a += v;
                        }
                    }
                    if sy == s / 2 && x % s == s / 2 {
                        depth[px] = smp.depth;
                        id_row[px] = smp.id;
                        if let Some(nr) = nrow.as_mut() {
                            nr[px] = smp.normal;
                        }
                        if let Some(kr) = krow.as_mut() {
                            kr[px] = smp.key;
                        }
                    }
                }
            }
            if s > 1 {
                let inv = 1.0 / (s * s) as f32;
                for c in color.iter_mut() {
                    *c = c.map(|v| v * inv);
                }
            }
        });
    f
}
