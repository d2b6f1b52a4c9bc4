//! What the renderer draws: triangle meshes (per-vertex colours or a UV texture), point clouds and
//! line segments, all in world coordinates.

use super::texture::Texture;
use crate::error::check_finite_points;
use crate::{Error, Result};
use std::sync::Arc;

/// A triangle mesh in world coordinates. Triangles index `vertices` (counter-clockwise seen from
/// the front: the front normal is (v1 - v0) x (v2 - v0)). Colour comes from, in this order of
/// precedence: `texture` with `uvs`, `colors`, `color`.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    pub vertices: Vec<[f64; 3]>,
    pub triangles: Vec<[u32; 3]>,
    /// Per-vertex RGB in [0, 1].
    pub colors: Option<Vec<[f32; 3]>>,
    /// Per-vertex normals (any length; normalised after interpolation), for smooth shading.
    pub normals: Option<Vec<[f64; 3]>>,
    /// Per-vertex texture coordinates (u right, v up, (0, 0) = bottom-left corner of the texture,
    /// (1, 1) its top-right corner, as OBJ and OpenGL).
    pub uvs: Option<Vec<[f64; 2]>>,
    /// Shared, so meshes and scenes copy cheaply.
    pub texture: Option<Arc<Texture>>,
    /// The colour without texture or vertex colours, RGB in [0, 1].
    pub color: [f32; 3],
}

impl Mesh {
    /// A mesh of one colour (light grey), without normals or texture; checked.
    pub fn new(vertices: Vec<[f64; 3]>, triangles: Vec<[u32; 3]>) -> Result<Self> {
        let m = Mesh { vertices, triangles, colors: None, normals: None, uvs: None, texture: None, color: [0.8, 0.8, 0.8] };
        m.validate()?;
        Ok(m)
    }

    /// Check every array: finite coordinates, indices in range, one colour / normal / uv per
    /// vertex, colours in [0, 1], uvs with a texture.
    pub fn validate(&self) -> Result<()> {
        check_finite_points("vertices", &self.vertices)?;
        let n = self.vertices.len();
        if n > u32::MAX as usize {
            return Err(Error::invalid("vertices", format!("expected at most 2^32 - 1 vertices, got {n}")));
        }
        if let Some((i, t)) = self.triangles.iter().enumerate().find(|(_, t)| t.iter().any(|&k| k as usize >= n)) {
            return Err(Error::invalid("triangles", format!("expected vertex indices below {n}, triangle {i} is {t:?}")));
        }
        let per_vertex = |arg: &str, len: Option<usize>| -> Result<()> {
            match len {
                Some(l) if l != n => Err(Error::invalid(arg, format!("expected one row per vertex ({n}), got {l}"))),
                _ => Ok(()),
            }
        };
        per_vertex("colors", self.colors.as_ref().map(|c| c.len()))?;
        per_vertex("normals", self.normals.as_ref().map(|c| c.len()))?;
        per_vertex("uvs", self.uvs.as_ref().map(|c| c.len()))?;
        if let Some(c) = &self.colors {
            if let Some(i) = c.iter().position(|c| c.iter().any(|v| !(0.0..=1.0).contains(v))) {
                return Err(Error::invalid("colors", format!("expected RGB in [0, 1], row {i} is {:?}", c[i])));
            }
        }
        if let Some(nr) = &self.normals {
            check_finite_points("normals", nr)?;
        }
        if let Some(uv) = &self.uvs {
            check_finite_points("uvs", uv)?;
        }
        if self.texture.is_some() && self.uvs.is_none() {
            return Err(Error::invalid("uvs", "expected texture coordinates with a texture, got none"));
        }
        if !self.color.iter().all(|v| (0.0..=1.0).contains(v)) {
            return Err(Error::invalid("color", format!("expected RGB in [0, 1], got {:?}", self.color)));
        }
        Ok(())
    }
}

/// Points drawn as square splats `size` pixels wide, centred on each point's exact pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct PointSet {
    pub points: Vec<[f64; 3]>,
    /// One RGB in [0, 1] per point, or `None` for `color`.
    pub colors: Option<Vec<[f32; 3]>>,
    pub color: [f32; 3],
    /// Splat width in output pixels (> 0).
    pub size: f64,
}

/// 3D line segments drawn `width` pixels wide, curved as the lens bends them.
#[derive(Debug, Clone, PartialEq)]
pub struct LineSet {
    /// Segment k runs from `points[segments[k][0]]` to `points[segments[k][1]]`.
    pub points: Vec<[f64; 3]>,
    pub segments: Vec<[u32; 2]>,
    /// One RGB per segment, or `None` for `color`.
    pub colors: Option<Vec<[f32; 3]>>,
    pub color: [f32; 3],
    /// Line width in output pixels (> 0).
    pub width: f64,
}

fn check_rgb(arg: &str, c: &[f32; 3]) -> Result<()> {
    if c.iter().all(|v| (0.0..=1.0).contains(v)) {
        Ok(())
    } else {
        Err(Error::invalid(arg, format!("expected RGB in [0, 1], got {c:?}")))
    }
}

fn check_rgbs(arg: &str, c: &Option<Vec<[f32; 3]>>, n: usize, what: &str) -> Result<()> {
    if let Some(c) = c {
        if c.len() != n {
            return Err(Error::invalid(arg, format!("expected one colour per {what} ({n}), got {}", c.len())));
        }
        for x in c {
            check_rgb(arg, x)?;
        }
    }
    Ok(())
}

fn check_size(arg: &str, v: f64) -> Result<()> {
    // Beyond 1024 pixels a splat or line is a mistake, not a drawing.
    if v > 0.0 && v <= 1024.0 {
        Ok(())
    } else {
        Err(Error::invalid(arg, format!("expected a size in (0, 1024] pixels, got {v}")))
    }
}

impl PointSet {
    pub fn validate(&self) -> Result<()> {
        check_finite_points("points", &self.points)?;
        check_rgbs("point_colors", &self.colors, self.points.len(), "point")?;
        check_rgb("point_color", &self.color)?;
        check_size("point_size", self.size)
    }
}

impl LineSet {
    pub fn validate(&self) -> Result<()> {
        check_finite_points("line_points", &self.points)?;
        let n = self.points.len();
        if let Some((i, s)) = self.segments.iter().enumerate().find(|(_, s)| s.iter().any(|&k| k as usize >= n)) {
            return Err(Error::invalid("segments", format!("expected point indices below {n}, segment {i} is {s:?}")));
        }
        check_rgbs("line_colors", &self.colors, self.segments.len(), "segment")?;
        check_rgb("line_color", &self.color)?;
        check_size("line_width", self.width)
    }
}

/// Everything drawn in one image. Triangle ids in the output count the triangles of `meshes` in
/// order (mesh 0's first, then mesh 1's...). Meshes are shared, so a scene built for each
/// rendering (as the Python binding does) does not copy their arrays.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Scene {
    pub meshes: Vec<Arc<Mesh>>,
    pub points: Vec<PointSet>,
    pub lines: Vec<LineSet>,
}

impl Scene {
    pub fn validate(&self) -> Result<()> {
        let total: usize = self.meshes.iter().map(|m| m.triangles.len()).sum();
        if total >= i32::MAX as usize {
            return Err(Error::invalid("scene", format!("expected fewer than 2^31 - 1 triangles in all, got {total}")));
        }
        self.meshes.iter().try_for_each(|m| m.validate())?;
        self.points.iter().try_for_each(PointSet::validate)?;
        self.lines.iter().try_for_each(LineSet::validate)
    }

    /// A scene of one mesh.
    pub fn from_mesh(mesh: impl Into<Arc<Mesh>>) -> Self {
        Scene { meshes: vec![mesh.into()], ..Default::default() }
    }
}
