//! The textured-plane path: where every visible triangle of the only mesh lies on one plane with
//! texture coordinates affine on it, seen through a lattice of samples (an ideal pinhole or a
//! parallel camera), the texel under sample (i, j) is a homography of (i, j), the one the plane
//! induces, and the colours are the texture warped by that homography. This computes them with
//! the warp engine's kernels (bilinear, the same as the per-sample texture lookup at full
//! resolution) in one pass; the shading takes a sample's colour from it wherever the per-sample
//! lookup would sample level 0 with every bilinear tap inside the texture, and shades the rest
//! (minified texture, texture borders) sample by sample.
//!
//! Texel (tx, ty) of a sample: with E_k = n_k . (i, j, 1) its triangle's edge values, u =
//! sum(E_k u_k) / sum(E), so (u, v, 1) ~ U (i, j, 1) with the rows of U sum(u_k n_k),
//! sum(v_k n_k), sum(n_k); triangles of one plane with one affine texture map have proportional
//! U. Texel centres: tx = u W - 0.5, ty = (1 - v) H - 0.5.

use super::grid::{Layout, SampleGrid};
use super::mesh::{Mesh, Scene};
use super::raster::TriSetup;
use super::texture::Texture;
use super::{RenderOptions, Shading};
use crate::image::ImageView;
use crate::simd::Isa;
use crate::warp::{warp_perspective, Border, Interpolation, WarpOptions, Warped};
use nalgebra::Matrix3;

/// The warped texture of a plane over the sample lattice.
pub(crate) struct PlaneColors {
    /// RGBA, 8 bits, row-major over the samples.
    rgba: Vec<u8>,
    /// texel_from_sample: (tx w, ty w, w) = T (i, j, 1).
    t: [[f64; 3]; 3],
    /// Texture size minus one: the largest texel coordinate whose bilinear taps stay inside.
    max: [f64; 2],
    width: usize,
    opaque: bool,
}

impl PlaneColors {
    /// The plane's colour at sample (x, y), where the per-sample lookup would sample level 0
    /// with every bilinear tap inside the texture.
    #[inline]
    pub fn color(&self, x: usize, y: usize) -> Option<[f32; 3]> {
        if !self.valid(x, y) {
            return None;
        }
        let p = &self.rgba[(y * self.width + x) * 4..][..3];
        Some([0, 1, 2].map(|k| p[k] as f32 / 255.0))
    }

    /// The warped texture as the RGBA buffer it is (without a copy), if its allocation allows
    /// it; [`color`](Self::color) has no colours after that.
    pub fn take_rgba8(&mut self) -> Option<Vec<[u8; 4]>> {
        match rgba_pixels(std::mem::take(&mut self.rgba)) {
            Ok(p) => Some(p),
            Err(v) => {
                self.rgba = v;
                None
            }
        }
    }

    /// Whether the per-sample lookup at sample (x, y) would sample level 0 with every bilinear
    /// tap inside the texture (then the warped texture is that lookup).
    #[inline(always)]
    pub fn valid(&self, x: usize, y: usize) -> bool {
        let (xf, yf) = (x as f64, y as f64);
        let t = &self.t;
        let iw = 1.0 / (t[2][0] * xf + t[2][1] * yf + t[2][2]);
        let tx = (t[0][0] * xf + t[0][1] * yf + t[0][2]) * iw;
        let ty = (t[1][0] * xf + t[1][1] * yf + t[1][2]) * iw;
        let inside = (tx >= 0.0) & (ty >= 0.0) & (tx <= self.max[0]) & (ty <= self.max[1]);
        // The footprint (texels per sample step, the larger of the two steps) as the shading
        // measures it: the derivative of the homography, |d(tx, ty)| w per step.
        let (dx0, dy0) = (t[0][0] - tx * t[2][0], t[1][0] - ty * t[2][0]);
        let (dx1, dy1) = (t[0][1] - tx * t[2][1], t[1][1] - ty * t[2][1]);
        let rho2w2 = (dx0 * dx0 + dy0 * dy0).max(dx1 * dx1 + dy1 * dy1);
        // Without branches, so that a row's tests run in vector lanes.
        inside & (rho2w2 * iw * iw <= 1.0)
    }

    /// [`valid`](Self::valid) for the samples x0 .. x0 + out.len() of row `y`. Every version
    /// compiles the same source (no fused multiply-adds), so they agree bit for bit.
    pub fn valid_row(&self, isa: Isa, y: usize, x0: usize, out: &mut [bool]) {
        match isa {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: Isa::Avx2 is only chosen after detecting AVX2 and FMA on this CPU.
            Isa::Avx2 => unsafe { self.valid_row_avx2(y, x0, out) },
            _ => self.valid_row_body(y, x0, out),
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn valid_row_avx2(&self, y: usize, x0: usize, out: &mut [bool]) {
        self.valid_row_body(y, x0, out)
    }

    #[inline(always)]
    fn valid_row_body(&self, y: usize, x0: usize, out: &mut [bool]) {
        for (k, o) in out.iter_mut().enumerate() {
            *o = self.valid(x0 + k, y);
        }
    }

    /// Whether every texel is opaque: then the warped texture's alpha is already the coverage
    /// (1) wherever it is valid.
    pub fn opaque(&self) -> bool {
        self.opaque
    }
}

/// The plane's warped texture, if the scene is one such plane (see the module's docs) drawn
/// flat, one sample per pixel, on a lattice.
pub(crate) fn plane_colors(grid: &SampleGrid, scene: &Scene, setups: &[Option<TriSetup>], opts: &RenderOptions) -> Option<PlaneColors> {
    let Layout::Lattice(l) = &grid.layout else {
        return None;
    };
    if grid.supersample != 1 || opts.shading != Shading::Flat || scene.meshes.len() != 1 {
        return None;
    }
    let mesh = &scene.meshes[0];
    let tex = mesh.texture.as_ref()?;
    let t = texel_from_sample(mesh, setups)?;
    let warped = warp_texture(tex, &t, l.size[0], l.size[1])?;
    let (tw, th) = (tex.width() as f64, tex.height() as f64);
    Some(PlaneColors {
        rgba: warped.image.into_vec(),
        t: [0, 1, 2].map(|r| [0, 1, 2].map(|c| t[(r, c)])),
        max: [tw - 1.0, th - 1.0],
        width: l.size[0],
        opaque: tex.opaque(),
    })
}

/// texel_from_sample T of a textured mesh whose drawn triangles (`setups`, in sample space) all
/// lie on one plane with one affine texture map: (tx w, ty w, w) = T (i, j, 1) for the texel
/// coordinates (tx, ty) seen by sample (i, j); `None` for any other mesh.
pub(crate) fn texel_from_sample(mesh: &Mesh, setups: &[Option<TriSetup>]) -> Option<Matrix3<f64>> {
    let (tex, uvs) = (mesh.texture.as_ref()?, mesh.uvs.as_ref()?);
    // U of every drawn triangle, normalised; all must agree.
    let mut first: Option<[[f64; 3]; 3]> = None;
    for (s, tri) in setups.iter().zip(&mesh.triangles) {
        let Some(s) = s else { continue };
        let uv = tri.map(|i| uvs[i as usize]);
        let row = |w: [f64; 3]| [0, 1, 2].map(|c| w[0] * s.n[0][c] + w[1] * s.n[1][c] + w[2] * s.n[2][c]);
        let mut u = [row([uv[0][0], uv[1][0], uv[2][0]]), row([uv[0][1], uv[1][1], uv[2][1]]), row([1.0; 3])];
        let norm = u.iter().flatten().map(|v| v * v).sum::<f64>().sqrt();
        if !(norm > 0.0 && norm.is_finite()) {
            return None;
        }
        u = u.map(|r| r.map(|v| v / norm));
        match &first {
            None => first = Some(u),
            Some(f) => {
                // The same map to 1e-9 (either sign: U and -U are the same homography).
                let close = |sg: f64| f.iter().flatten().zip(u.iter().flatten()).all(|(a, b)| (a - sg * b).abs() <= 1e-9);
                if !close(1.0) && !close(-1.0) {
                    return None;
                }
            }
        }
    }
    let u = Matrix3::from(first?).transpose();
    let (tw, th) = (tex.width() as f64, tex.height() as f64);
    let texel_from_uv = Matrix3::new(tw, 0.0, -0.5, 0.0, -th, th - 0.5, 0.0, 0.0, 1.0);
    Some(texel_from_uv * u)
}

/// Level 0 of `tex` warped onto a `width` x `height` lattice of samples by the inverse of
/// `texel_from_sample`: bilinear with the border texels extended (the per-sample lookup at full
/// resolution of a clamped texture), and the mask of the samples whose texel lies on the
/// texture's footprint.
pub(crate) fn warp_texture(tex: &Texture, texel_from_sample: &Matrix3<f64>, width: usize, height: usize) -> Option<Warped<u8>> {
    let sample_from_texel = texel_from_sample.try_inverse()?;
    let src = ImageView::new(tex.texels().as_flattened(), tex.width(), tex.height(), 4).ok()?;
    let wopts = WarpOptions { interpolation: Interpolation::Bilinear, border: Border::Replicate, ..Default::default() };
    warp_perspective(&src, &sample_from_texel, width, height, &wopts).ok()
}

/// RGBA bytes as whole pixels in the same allocation (no copy), if its length and capacity are
/// multiples of 4; else the bytes back.
pub(crate) fn rgba_pixels(v: Vec<u8>) -> std::result::Result<Vec<[u8; 4]>, Vec<u8>> {
    if !v.len().is_multiple_of(4) || !v.capacity().is_multiple_of(4) {
        return Err(v);
    }
    let mut v = std::mem::ManuallyDrop::new(v);
    // SAFETY: [u8; 4] has the alignment of u8 and four times its size, and the length and
    // capacity are multiples of 4: the same allocation, read as whole pixels.
    Ok(unsafe { Vec::from_raw_parts(v.as_mut_ptr().cast::<[u8; 4]>(), v.len() / 4, v.capacity() / 4) })
}
