//! Points and lines over the shaded surfaces, depth-tested against them, at output resolution
//! with exact area coverage (anti-aliased without supersampling).
//!
//! A point is a square splat `size` pixels wide centred on the point's exact pixel; a pixel takes
//! the splat's colour in proportion to the area of the pixel it covers, and its depth where the
//! splat covers its centre. With an integer size the coverage-weighted centroid of a splat is its
//! centre exactly. A 3D segment is cut in 3D until each piece's midpoint projects within
//! [`LINE_TOLERANCE`] px of the piece's 2D chord (so a lens bends it as it bends the line), and
//! each piece is drawn as a band `width` pixels wide.

use super::camera::{RayModel, RenderCamera};
use super::mesh::{LineSet, PointSet};
use super::shade::Frame;
use crate::camera::central::FlatPose;
use rayon::prelude::*;

/// Largest distance (px) between a drawn line piece and the lens's image of the 3D segment.
pub(crate) const LINE_TOLERANCE: f64 = 0.05;
/// Longest line piece (px), so an S-shaped image of a segment is not missed by the midpoint test.
const MAX_PIECE: f64 = 32.0;
/// A line on a surface is drawn over it: its depth may exceed the surface's by this fraction.
const LINE_DEPTH_BIAS: f64 = 1e-6;

/// A line's fragment at one pixel: (pixel, coverage, depth key, depth, segment).
type Fragment = (u32, f32, f64, f32, u32);

pub(crate) struct Overlay<'a, C: RenderCamera> {
    pub camera: &'a C,
    pub pose: &'a FlatPose,
    pub model: RayModel,
    pub width: usize,
    pub height: usize,
    pub near: f64,
}

/// Length of the overlap of [a0, a1] and [b0, b1].
#[inline]
fn overlap(a0: f64, a1: f64, b0: f64, b1: f64) -> f64 {
    (a1.min(b1) - a0.max(b0)).max(0.0)
}

#[inline]
fn blend(px: &mut [f32; 4], rgb: &[f32; 3], cov: f32) {
    for k in 0..3 {
        px[k] = cov * rgb[k] + (1.0 - cov) * px[k];
    }
    px[3] = cov + (1.0 - cov) * px[3];
}

/// A camera-frame point's depth key (distance for central cameras, Z for parallel ones).
#[inline]
fn key_of(model: RayModel, p: &[f64; 3]) -> f64 {
    match model {
        RayModel::Central => (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt(),
        RayModel::Parallel => p[2],
    }
}

impl<C: RenderCamera> Overlay<'_, C> {
    /// Camera-frame points and their pixels (`None` where the camera cannot project them).
    fn project(&self, world: &[[f64; 3]]) -> (Vec<[f64; 3]>, Vec<Option<[f64; 2]>>) {
        let cam: Vec<[f64; 3]> = world.par_iter().map(|p| self.pose.apply(p)).collect();
        let mut px = vec![[0.0; 2]; cam.len()];
        let mut ok = vec![false; cam.len()];
        cam.par_chunks(1024).zip(px.par_chunks_mut(1024)).zip(ok.par_chunks_mut(1024)).for_each(|((c, p), o)| {
            self.camera.pixel_from_cam(c, p, o);
        });
        let out = px
            .into_iter()
            .zip(ok)
            .zip(&cam)
            .map(|((p, o), c)| (o && key_of(self.model, c) > self.near && p.iter().all(|v| v.is_finite())).then_some(p))
            .collect();
        (cam, out)
    }

    pub fn points(&self, set: &PointSet, out: &mut Frame) {
        let (cam, px) = self.project(&set.points);
        let half = 0.5 * set.size;
        let (w, h) = (self.width as i64, self.height as i64);
        for (i, (c, p)) in cam.iter().zip(&px).enumerate() {
            let Some(p) = p else { continue };
            let rgb = set.colors.as_ref().map_or(set.color, |cs| cs[i]);
            let key = key_of(self.model, c);
            let x0 = ((p[0] - half + 0.5).floor() as i64).max(0);
            let x1 = ((p[0] + half + 0.5).floor() as i64).min(w - 1);
            let y0 = ((p[1] - half + 0.5).floor() as i64).max(0);
            let y1 = ((p[1] + half + 0.5).floor() as i64).min(h - 1);
            for y in y0..=y1 {
                let oy = overlap(y as f64 - 0.5, y as f64 + 0.5, p[1] - half, p[1] + half);
                for x in x0..=x1 {
                    let ox = overlap(x as f64 - 0.5, x as f64 + 0.5, p[0] - half, p[0] + half);
                    let cov = (ox * oy) as f32;
                    let i = (y * w + x) as usize;
                    if cov <= 0.0 || !out.in_front(i, key, 0.0) {
                        continue;
                    }
                    blend(&mut out.color[i], &rgb, cov);
                    let inside = |q: f64, c: f64| q >= c - half && q < c + half;
                    if inside(x as f64, p[0]) && inside(y as f64, p[1]) {
                        out.cover(i, key, c[2] as f32);
                    }
                }
            }
        }
    }

    /// The pixel of one camera-frame point, if the camera maps it.
    fn pixel(&self, p: &[f64; 3]) -> Option<[f64; 2]> {
        if key_of(self.model, p) <= self.near {
            return None;
        }
        let mut px = [[0.0; 2]];
        let mut ok = [false];
        self.camera.pixel_from_cam(std::slice::from_ref(p), &mut px, &mut ok);
        (ok[0] && px[0].iter().all(|v| v.is_finite())).then_some(px[0])
    }

    /// Pieces (pixel a, pixel b, camera point a, camera point b) of the image of segment a-b.
    fn pieces(&self, a: [f64; 3], b: [f64; 3], pa: Option<[f64; 2]>, pb: Option<[f64; 2]>, level: u32, out: &mut Vec<[[f64; 3]; 4]>) {
        let mid = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2])];
        const MAX_LEVEL: u32 = 24;
        match (pa, pb) {
            (Some(p), Some(q)) => {
                let pm = self.pixel(&mid);
                let split = match pm {
                    None => true,
                    Some(m) => {
                        let (cx, cy) = (0.5 * (p[0] + q[0]), 0.5 * (p[1] + q[1]));
                        let len = (q[0] - p[0]).hypot(q[1] - p[1]);
                        (m[0] - cx).hypot(m[1] - cy) > LINE_TOLERANCE || len > MAX_PIECE
                    }
                };
                if split && level < MAX_LEVEL {
                    self.pieces(a, mid, pa, pm, level + 1, out);
                    self.pieces(mid, b, pm, pb, level + 1, out);
                } else if !split || pm.is_some() {
                    out.push([[p[0], p[1], 0.0], [q[0], q[1], 0.0], a, b]);
                }
            }
            // One end (or both) outside the camera's domain: halve towards the part it maps.
            _ if level < MAX_LEVEL => {
                let pm = self.pixel(&mid);
                if pa.is_some() || pm.is_some() {
                    self.pieces(a, mid, pa, pm, level + 1, out);
                }
                if pb.is_some() || pm.is_some() {
                    self.pieces(mid, b, pm, pb, level + 1, out);
                }
            }
            _ => {}
        }
    }

    pub fn lines(&self, set: &LineSet, out: &mut Frame) {
        let cam: Vec<[f64; 3]> = set.points.iter().map(|p| self.pose.apply(p)).collect();
        let px: Vec<Option<[f64; 2]>> = cam.iter().map(|p| self.pixel(p)).collect();
        // Fragments (pixel, coverage, key, depth, segment) of every piece; per pixel the most
        // covering one wins, so the joints of a polyline are not drawn twice.
        let view: &Frame = out;
        let frags: Vec<Vec<Fragment>> = set
            .segments
            .par_iter()
            .enumerate()
            .map(|(si, s)| {
                let (i, j) = (s[0] as usize, s[1] as usize);
                let mut pieces = Vec::new();
                self.pieces(cam[i], cam[j], px[i], px[j], 0, &mut pieces);
                let mut f = Vec::new();
                for pc in &pieces {
                    self.band(pc, set.width, si as u32, view, &mut f);
                }
                f
            })
            .collect();
        let mut frags: Vec<_> = frags.into_iter().flatten().collect();
        frags.sort_unstable_by(|a, b| a.0.cmp(&b.0).then(b.1.total_cmp(&a.1)).then(a.2.total_cmp(&b.2)));
        let mut last = u32::MAX;
        for (pix, cov, key, depth, si) in frags {
            if pix == last {
                continue;
            }
            last = pix;
            let rgb = set.colors.as_ref().map_or(set.color, |cs| cs[si as usize]);
            blend(&mut out.color[pix as usize], &rgb, cov);
            if cov >= 0.5 {
                out.cover(pix as usize, key, depth);
            }
        }
    }

    /// Fragments of one straight piece drawn `width` px wide, depth-tested against `out`.
    fn band(&self, pc: &[[f64; 3]; 4], width: f64, si: u32, out: &Frame, frags: &mut Vec<Fragment>) {
        let ([ax, ay, _], [bx, by, _]) = (pc[0], pc[1]);
        let (ka, kb) = (key_of(self.model, &pc[2]), key_of(self.model, &pc[3]));
        let (za, zb) = (pc[2][2], pc[3][2]);
        let r = 0.5 * width + 0.5;
        let (w, h) = (self.width as i64, self.height as i64);
        let x0 = ((ax.min(bx) - r).floor() as i64).max(0);
        let x1 = ((ax.max(bx) + r).ceil() as i64).min(w - 1);
        let y0 = ((ay.min(by) - r).floor() as i64).max(0);
        let y1 = ((ay.max(by) + r).ceil() as i64).min(h - 1);
        let (dx, dy) = (bx - ax, by - ay);
        let len2 = dx * dx + dy * dy;
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (cx, cy) = (x as f64 - ax, y as f64 - ay);
                let t = if len2 > 0.0 { ((cx * dx + cy * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
                let dist = (cx - t * dx).hypot(cy - t * dy);
                let cov = (r - dist).clamp(0.0, 1.0) as f32;
                if cov <= 0.0 {
                    continue;
                }
                let key = ka + t * (kb - ka);
                let i = (y * w + x) as usize;
                if out.in_front(i, key, LINE_DEPTH_BIAS) {
                    frags.push((i as u32, cov, key, (za + t * (zb - za)) as f32, si));
                }
            }
        }
    }
}
