//! Rendering: triangle meshes, point clouds and 3D lines drawn through any camera of the crate,
//! exactly through its lens model.
//!
//! # How it is exact through any lens
//! Moving a mesh's vertices through the lens and drawing straight edges between them is wrong
//! for every lens that bends lines (a long edge should come out curved), and rasterising in the
//! ideal image then resampling through the inverse lens blurs the picture and cannot show a
//! fisheye's field past 180 degrees. camgeom traces each output sample's exact ray instead, but
//! finds the triangles under a ray the way a rasteriser does:
//! 1. Every output sample (one per pixel, or s x s with supersampling) gets its exact ray from
//!    the camera's inverse ([`RenderCamera::ray_from_pixel`]: Newton's method for Brown-Conrady).
//! 2. The rays are binned by where they meet an ideal pinhole image plane ([`SampleGrid`]): the
//!    faces of a cube around the camera centre, of which a narrow camera uses one (the ideal
//!    plane z = 1) and a fisheye past 90 degrees several. Straight 3D edges stay straight there.
//! 3. Each triangle is projected onto those planes, and only the samples binned under its
//!    bounding box are tested, with exact edge functions on the 3D ray (`raster`): the
//!    barycentrics of the hit point come out of the same numbers, perspective-correct, and so
//!    do depth and texture coordinates.
//!
//! The grid depends only on the camera's intrinsic part, so a sequence of poses (an orbit, a
//! fly-through) reuses it ([`Renderer`]). For a pinhole camera the grid has one sample per cell
//! and this is ordinary rasterisation at pixel centres; through a lens, the samples are simply
//! not on a regular grid any more. Points are splats centred on each point's exact pixel
//! ([`RenderCamera::pixel_from_cam`]); lines are subdivided in 3D until their image is within
//! 0.05 px of the curve the lens makes of them.
//!
//! # Conventions
//! World points are `[f64; 3]`; the camera's pose is `cam_from_world` (P_cam = R P_world + T);
//! pixel (0, 0) is the centre of the top-left pixel. Outputs are row-major: colour RGBA in
//! [0, 1] (alpha = the covered fraction of the pixel), depth = camera-frame Z of the visible
//! surface (NaN where nothing is), triangle id (counted over the scene's meshes in order, -1
//! where no triangle is visible), unit normals in the world frame (NaN where nothing is).

// `!(x > tol)` is deliberate throughout: it refuses NaN along with values below the tolerance.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod binned;
mod camera;
mod grid;
pub mod io;
mod lattice;
mod mesh;
mod overlay;
mod plane;
mod quad;
mod raster;
mod shade;
mod texture;

pub mod paths;
pub mod scenes;

#[cfg(test)]
mod tests;

pub use camera::{pinhole, AffineRenderCamera, RayModel, RenderCamera};
pub use grid::SampleGrid;
pub use mesh::{LineSet, Mesh, PointSet, Scene};
pub use texture::{Texture, Wrap};

use crate::pose::Rigid3;
use crate::simd::Isa;
use crate::{Error, Result};
use rayon::prelude::*;

/// How surfaces are coloured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shading {
    /// The surface colour as it is (texture, vertex colours or mesh colour), unlit.
    Flat,
    /// colour * (ambient + (1 - ambient) |n . l|) with one directional light (two-sided: the
    /// side the camera sees is lit).
    Lambert { ambient: f32 },
}

/// Options of a rendering.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    pub shading: Shading,
    /// Direction towards the light in the world frame; `None`: a headlight (light from the
    /// camera along each ray).
    pub light: Option<[f64; 3]>,
    /// Skip triangles seen from the back (front = counter-clockwise, normal (v1 - v0) x (v2 - v0)
    /// towards the camera).
    pub cull_back_faces: bool,
    /// Samples per pixel side, odd (1, 3, 5, 7): anti-aliasing by supersampling. Depth, triangle
    /// id and normals are those of the centre sample, on the pixel centre.
    pub supersample: usize,
    /// RGB where nothing is drawn, in [0, 1].
    pub background: [f32; 3],
    /// Nearest distance drawn along the ray, for central cameras (parallel cameras project every
    /// point, as the chapter's orthographic, weak-perspective and affine models do).
    pub near: f64,
    /// Which buffers to compute: the others are not computed at all (and come back empty).
    /// Default: the colour alone.
    pub outputs: Outputs,
    /// The sample type of the colour output. Default: 8 bits.
    pub color_format: ColorFormat,
}

/// The buffers a rendering computes. Leaving out what a caller does not read saves its per-pixel
/// work and its memory traffic (colour is 16 bytes a pixel in float32, depth and triangle ids 4
/// each). The default is the colour alone, and [`RenderOptions`]' default colour format is 8
/// bits: an image is what most renderings are for, and 4 bytes a pixel is what it needs (a
/// warp writes as much); depth, triangle ids, normals and float colour are computed only when
/// asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Outputs {
    pub color: bool,
    pub depth: bool,
    pub triangle_id: bool,
    pub normals: bool,
}

impl Default for Outputs {
    fn default() -> Self {
        Outputs { color: true, depth: false, triangle_id: false, normals: false }
    }
}

impl Outputs {
    /// No buffer (to name the few wanted: `Outputs { depth: true, ..Outputs::none() }`).
    pub fn none() -> Self {
        Outputs { color: false, depth: false, triangle_id: false, normals: false }
    }
}

/// How the colour output is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColorFormat {
    /// RGBA float32 in [0, 1] ([`Rendered::color`]).
    Float32,
    /// RGBA 8-bit, each channel round(255 c) of the float32 colour, exactly ([`Rendered::rgba8`]);
    /// a texture seen at full resolution goes straight from its texels to the output.
    U8,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            shading: Shading::Lambert { ambient: 0.25 },
            light: None,
            cull_back_faces: false,
            supersample: 1,
            background: [0.0; 3],
            near: 0.0,
            outputs: Outputs::default(),
            color_format: ColorFormat::U8,
        }
    }
}

impl RenderOptions {
    fn validate(&self) -> Result<()> {
        if let Shading::Lambert { ambient } = self.shading {
            if !(0.0..=1.0).contains(&ambient) {
                return Err(Error::invalid("ambient", format!("expected a value in [0, 1], got {ambient}")));
            }
        }
        if let Some(l) = self.light {
            if !l.iter().all(|v| v.is_finite()) || l.iter().all(|&v| v == 0.0) {
                return Err(Error::invalid("light", format!("expected a finite non-zero direction, got {l:?}")));
            }
        }
        if !self.background.iter().all(|v| (0.0..=1.0).contains(v)) {
            return Err(Error::invalid("background", format!("expected RGB in [0, 1], got {:?}", self.background)));
        }
        if !(self.near >= 0.0 && self.near.is_finite()) {
            return Err(Error::invalid("near", format!("expected a finite distance >= 0, got {}", self.near)));
        }
        Ok(())
    }
}

/// A rendered image: every buffer row-major, `width * height` entries, or empty where
/// [`RenderOptions::outputs`] leaves it out.
#[derive(Debug, Clone, PartialEq)]
pub struct Rendered {
    pub width: usize,
    pub height: usize,
    /// RGBA in [0, 1]; alpha = covered fraction (1 where a surface covers every sample). With
    /// [`ColorFormat::Float32`] only.
    pub color: Vec<[f32; 4]>,
    /// The same colour in 8 bits ([`quantise`] of it). With [`ColorFormat::U8`] only.
    pub rgba8: Vec<[u8; 4]>,
    /// Camera-frame Z of the surface seen at the pixel centre; NaN where none.
    pub depth: Vec<f32>,
    /// The triangle seen at the pixel centre (over all meshes, in order); -1 where none (or where
    /// a point or line is in front).
    pub triangle_id: Vec<i32>,
    /// Unit normals in the world frame (interpolated vertex normals where the mesh has them);
    /// NaN where no triangle is seen. Only with [`Outputs::normals`].
    pub normals: Option<Vec<[f32; 3]>>,
}

impl Rendered {
    /// The buffers of a drawn frame (its normals only where they were asked for).
    fn of(frame: shade::Frame, normals: bool) -> Rendered {
        Rendered {
            width: frame.width,
            height: frame.height,
            color: frame.color,
            rgba8: frame.rgba8,
            depth: frame.depth,
            triangle_id: frame.ids,
            normals: normals.then_some(frame.normals),
        }
    }
}

/// A colour channel in [0, 1] as 8 bits, rounded to nearest (the U8 colour format).
#[inline(always)]
pub fn quantise(v: f32) -> u8 {
    (v * 255.0 + 0.5).clamp(0.0, 255.0) as u8
}

/// [`quantise`] of each channel of an RGBA colour. Written out: `array::map` is not always
/// inlined, and this runs for every pixel.
#[inline(always)]
pub(crate) fn quantise4(c: [f32; 4]) -> [u8; 4] {
    [quantise(c[0]), quantise(c[1]), quantise(c[2]), quantise(c[3])]
}

impl Rendered {
    /// The colour as 8-bit RGB (or RGBA with `alpha`), rounded to nearest (empty without a
    /// colour output).
    pub fn color_u8(&self, alpha: bool) -> Vec<u8> {
        let c = if alpha { 4 } else { 3 };
        if !self.rgba8.is_empty() {
            return self.rgba8.iter().flat_map(|p| p[..c].to_vec()).collect();
        }
        let mut out = Vec::with_capacity(self.color.len() * c);
        for p in &self.color {
            for v in &p[..c] {
                out.push(quantise(*v));
            }
        }
        out
    }
}

/// A renderer for one camera and image size: the sample grid is built once and reused for every
/// scene and pose drawn with it, and so are its working buffers.
pub struct Renderer<C: RenderCamera> {
    camera: C,
    grid: SampleGrid,
    options: RenderOptions,
    isa: Isa,
    /// Whether pixels are shaded eight at a time where they can be (else sample by sample).
    lanes: bool,
    scratch: std::sync::Mutex<Scratch>,
}

/// Buffers a rendering needs and does not return.
#[derive(Default)]
struct Scratch {
    verts_cam: Vec<[[f64; 3]; 3]>,
    setups: Vec<Option<raster::TriSetup>>,
    ids: Vec<u32>,
}

impl<C: RenderCamera> Renderer<C> {
    /// A `width` x `height` renderer through `camera` (its rays, with the supersampling of
    /// `options`).
    pub fn new(camera: C, width: usize, height: usize, options: RenderOptions) -> Result<Self> {
        options.validate()?;
        let grid = SampleGrid::new(&camera, width, height, options.supersample)?;
        Ok(Self::with_grid(camera, grid, options))
    }

    /// A renderer on a grid built for `camera`.
    pub(crate) fn with_grid(camera: C, grid: SampleGrid, options: RenderOptions) -> Self {
        Renderer { camera, grid, options, isa: Isa::best(), lanes: true, scratch: Default::default() }
    }

    /// The same renderer running the vectorised loops in version `isa` (for tests comparing
    /// them).
    #[cfg(test)]
    pub(crate) fn with_isa(mut self, isa: Isa) -> Self {
        self.isa = isa;
        self
    }

    /// The same renderer shading sample by sample (`lanes: false`), the reference of the
    /// vectorised shading (for tests comparing them).
    #[cfg(test)]
    pub(crate) fn with_lanes(mut self, lanes: bool) -> Self {
        self.lanes = lanes;
        self
    }

    pub fn camera(&self) -> &C {
        &self.camera
    }

    pub fn grid(&self) -> &SampleGrid {
        &self.grid
    }

    pub fn options(&self) -> &RenderOptions {
        &self.options
    }

    /// Draw `scene` with the camera at `cam_from_world` (default: the camera's own pose).
    pub fn render(&self, scene: &Scene, cam_from_world: Option<&Rigid3>) -> Result<Rendered> {
        scene.validate()?;
        let pose = cam_from_world.copied().unwrap_or_else(|| self.camera.cam_from_world());
        if !pose.r.iter().chain(pose.t.iter()).all(|v| v.is_finite()) {
            return Err(Error::invalid("cam_from_world", "expected a finite pose"));
        }
        let mut offsets = vec![0usize];
        for m in &scene.meshes {
            offsets.push(offsets.last().unwrap() + m.triangles.len());
        }
        let n_tris = *offsets.last().unwrap();
        let flat = crate::camera::central::FlatPose::new(&pose);
        // Another thread rendering with this renderer holds the buffers: use fresh ones.
        let mut own = Scratch::default();
        let mut guard = self.scratch.try_lock();
        let sc: &mut Scratch = match guard.as_mut() {
            Ok(g) => g,
            Err(_) => &mut own,
        };
        // Camera-frame vertices of every triangle, and their set-ups.
        sc.verts_cam.resize(n_tris, [[0.0; 3]; 3]);
        for (mi, m) in scene.meshes.iter().enumerate() {
            let cam: Vec<[f64; 3]> = m.vertices.par_iter().map(|p| flat.apply(p)).collect();
            sc.verts_cam[offsets[mi]..offsets[mi + 1]]
                .par_iter_mut()
                .zip(m.triangles.par_iter())
                .for_each(|(v, t)| *v = [cam[t[0] as usize], cam[t[1] as usize], cam[t[2] as usize]]);
        }
        let model = self.grid.model;
        let cull = self.options.cull_back_faces;
        let lattice = match &self.grid.layout {
            grid::Layout::Lattice(l) => Some(l),
            grid::Layout::Binned(_) => None,
        };
        sc.setups.clear();
        sc.verts_cam
            .par_iter()
            .map(|v| {
                let s = raster::TriSetup::new(v, model, cull)?;
                Some(match lattice {
                    Some(l) => s.in_samples(l),
                    None => s,
                })
            })
            .collect_into_vec(&mut sc.setups);
        // The chapter's parallel cameras project every point, behind their reference plane too.
        let near = if model == RayModel::Central { self.options.near } else { f64::NEG_INFINITY };
        let out = self.options.outputs;
        if !out.normals {
            if let Some(q) = quad::Quad::new(&self.grid, scene, &sc.verts_cam, &sc.setups, &self.options, near) {
                let want = shade::Want {
                    color: out.color.then_some(self.options.color_format),
                    depth: out.depth,
                    ids: out.triangle_id,
                    normals: false,
                    keys: false,
                };
                if let Some(frame) = q.draw(&self.options, want) {
                    return Ok(Rendered::of(frame, false));
                }
            }
        }
        // On a lattice with one sample per pixel, visibility runs inside the shading, tile by tile.
        let fused = self.grid.is_lattice() && self.grid.supersample == 1;
        if !fused {
            raster::visibility(&self.grid, &sc.verts_cam, &sc.setups, near, self.isa, &mut sc.ids);
        }
        let overlays = !scene.points.is_empty() || !scene.lines.is_empty();
        let u8_color = self.options.color_format == ColorFormat::U8;
        // Points and lines draw over every buffer of the frame, and supersampled colour is an
        // average: those are drawn in full and trimmed to the outputs afterwards.
        let want = if overlays || self.grid.supersample != 1 {
            shade::Want { color: Some(ColorFormat::Float32), depth: true, ids: true, normals: out.normals, keys: overlays }
        } else {
            shade::Want {
                color: out.color.then_some(self.options.color_format),
                depth: out.depth,
                ids: out.triangle_id,
                normals: out.normals,
                keys: false,
            }
        };
        let hits = if fused { shade::Hits::Lattice { verts_cam: &sc.verts_cam, near } } else { shade::Hits::Ids(&sc.ids) };
        let mut frame = shade::shade(&self.grid, scene, &offsets, &sc.setups, hits, &pose, &self.options, want, self.isa, self.lanes);
        let ov = overlay::Overlay { camera: &self.camera, pose: &flat, model, width: self.grid.width, height: self.grid.height, near };
        for p in &scene.points {
            ov.points(p, &mut frame);
        }
        for l in &scene.lines {
            ov.lines(l, &mut frame);
        }
        if !out.color {
            frame.color = Vec::new();
        } else if u8_color && frame.rgba8.is_empty() {
            frame.rgba8 = frame.color.par_iter().map(|&c| quantise4(c)).collect();
            frame.color = Vec::new();
        }
        if !out.depth {
            frame.depth = Vec::new();
        }
        if !out.triangle_id {
            frame.ids = Vec::new();
        }
        Ok(Rendered::of(frame, out.normals))
    }
}

/// Draw `scene` once through `camera` (at its own pose) into a `width` x `height` image.
pub fn render<C: RenderCamera>(scene: &Scene, camera: &C, width: usize, height: usize, options: &RenderOptions) -> Result<Rendered> {
    Renderer::new(camera, width, height, *options)?.render(scene, None)
}

impl<C: RenderCamera + ?Sized> RenderCamera for &C {
    fn cam_from_world(&self) -> Rigid3 {
        (**self).cam_from_world()
    }
    fn ray_model(&self) -> RayModel {
        (**self).ray_model()
    }
    fn pixel_from_cam(&self, points_cam: &[[f64; 3]], pixels: &mut [[f64; 2]], valid: &mut [bool]) {
        (**self).pixel_from_cam(points_cam, pixels, valid)
    }
    fn ray_from_pixel(&self, pixels: &[[f64; 2]], rays: &mut [[f64; 3]], valid: &mut [bool]) {
        (**self).ray_from_pixel(pixels, rays, valid)
    }
}

impl<C: RenderCamera + ?Sized + Send> RenderCamera for Box<C> {
    fn cam_from_world(&self) -> Rigid3 {
        (**self).cam_from_world()
    }
    fn ray_model(&self) -> RayModel {
        (**self).ray_model()
    }
    fn pixel_from_cam(&self, points_cam: &[[f64; 3]], pixels: &mut [[f64; 2]], valid: &mut [bool]) {
        (**self).pixel_from_cam(points_cam, pixels, valid)
    }
    fn ray_from_pixel(&self, pixels: &[[f64; 2]], rays: &mut [[f64; 3]], valid: &mut [bool]) {
        (**self).ray_from_pixel(pixels, rays, valid)
    }
}
