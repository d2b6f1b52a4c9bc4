//! Scenes with known geometry, for tests, demos and synthetic data: a textured plane, a
//! checkerboard, a box, a sphere. Each is a [`Mesh`] in world coordinates; the flat ones face
//! -Z of their own frame (their texture or board reads as an image, X right and Y down, to a
//! camera looking along +Z), and closed ones face outwards.

use super::mesh::Mesh;
use super::texture::Texture;
use crate::pose::Rigid3;
use crate::{Error, Result};

fn positive(arg: &str, v: f64) -> Result<()> {
    if v > 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(Error::invalid(arg, format!("expected a positive finite length, got {v}")))
    }
}

/// A `size[0]` x `size[1]` rectangle on the plane Z = 0 of `world_from_plane`, covering plane
/// coordinates [0, size[0]] x [0, size[1]], showing `texture` upright: texel (i, j) (column i,
/// row j) has its centre at plane point ((i + 0.5) size[0] / W, (j + 0.5) size[1] / H).
pub fn textured_plane(texture: std::sync::Arc<Texture>, size: [f64; 2], world_from_plane: &Rigid3) -> Result<Mesh> {
    positive("size", size[0])?;
    positive("size", size[1])?;
    let corners = [[0.0, 0.0], [size[0], 0.0], [size[0], size[1]], [0.0, size[1]]];
    let vertices = corners.iter().map(|c| world_from_plane.apply(&[c[0], c[1], 0.0])).collect();
    let uvs = corners.iter().map(|c| [c[0] / size[0], 1.0 - c[1] / size[1]]).collect();
    let mut m = Mesh::new(vertices, vec![[0, 2, 1], [0, 3, 2]])?;
    m.uvs = Some(uvs);
    m.texture = Some(texture);
    m.color = [1.0; 3];
    m.validate()?;
    Ok(m)
}

/// A checkerboard of `squares[0]` x `squares[1]` squares of side `square` on the plane Z = 0 of
/// `world_from_board`, with a white border `margin` wide. Its inner corners
/// ([`checkerboard_corners`]) are at board points (i square, j square, 0) for i < squares[0] - 1,
/// j < squares[1] - 1 (OpenCV's object points). Square (p, q) (column p, row q, the first at
/// (-square, -square)) is black where p + q is even.
pub fn checkerboard(squares: [usize; 2], square: f64, margin: f64, world_from_board: &Rigid3) -> Result<Mesh> {
    positive("square", square)?;
    if !(margin >= 0.0 && margin.is_finite()) {
        return Err(Error::invalid("margin", format!("expected a finite length >= 0, got {margin}")));
    }
    if squares[0] < 2 || squares[1] < 2 || squares[0] * squares[1] > 1 << 20 {
        return Err(Error::invalid("squares", format!("expected 2 to 2^20 squares, at least 2 a side, got {squares:?}")));
    }
    let (mut vertices, mut triangles, mut colors) = (Vec::new(), Vec::new(), Vec::new());
    let mut quad = |x0: f64, y0: f64, x1: f64, y1: f64, c: f32| {
        let k = vertices.len() as u32;
        for (x, y) in [(x0, y0), (x1, y0), (x1, y1), (x0, y1)] {
            vertices.push(world_from_board.apply(&[x, y, 0.0]));
            colors.push([c; 3]);
        }
        triangles.push([k, k + 2, k + 1]);
        triangles.push([k, k + 3, k + 2]);
    };
    let (nx, ny) = (squares[0], squares[1]);
    for q in 0..ny {
        for p in 0..nx {
            let (x0, y0) = ((p as f64 - 1.0) * square, (q as f64 - 1.0) * square);
            quad(x0, y0, x0 + square, y0 + square, if (p + q) % 2 == 0 { 0.0 } else { 1.0 });
        }
    }
    if margin > 0.0 {
        let (xa, ya) = (-square, -square);
        let (xb, yb) = ((nx as f64 - 1.0) * square, (ny as f64 - 1.0) * square);
        quad(xa - margin, ya - margin, xb + margin, ya, 1.0);
        quad(xa - margin, yb, xb + margin, yb + margin, 1.0);
        quad(xa - margin, ya, xa, yb, 1.0);
        quad(xb, ya, xb + margin, yb, 1.0);
    }
    let mut m = Mesh::new(vertices, triangles)?;
    m.colors = Some(colors);
    m.validate()?;
    Ok(m)
}

/// The inner corners of [`checkerboard`] in world coordinates, row by row (x fastest).
pub fn checkerboard_corners(squares: [usize; 2], square: f64, world_from_board: &Rigid3) -> Vec<[f64; 3]> {
    let mut out = Vec::new();
    for j in 0..squares[1].saturating_sub(1) {
        for i in 0..squares[0].saturating_sub(1) {
            out.push(world_from_board.apply(&[i as f64 * square, j as f64 * square, 0.0]));
        }
    }
    out
}

/// An axis-aligned box centred on `center` with edge lengths `size`, faces outwards, 12
/// triangles (faces do not share vertices, so flat normals are exact).
pub fn box_mesh(center: [f64; 3], size: [f64; 3]) -> Result<Mesh> {
    for s in size {
        positive("size", s)?;
    }
    let h = size.map(|s| 0.5 * s);
    let (mut vertices, mut triangles) = (Vec::new(), Vec::new());
    for axis in 0..3 {
        for sign in [-1.0, 1.0] {
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let k = vertices.len() as u32;
            for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                let mut p = center;
                p[axis] += sign * h[axis];
                p[u] += a * h[u];
                p[v] += b * h[v];
                vertices.push(p);
            }
            // (e_u, e_v, e_axis) is right-handed, so counter-clockwise in (u, v) faces +axis.
            if sign > 0.0 {
                triangles.extend([[k, k + 1, k + 2], [k, k + 2, k + 3]]);
            } else {
                triangles.extend([[k, k + 2, k + 1], [k, k + 3, k + 2]]);
            }
        }
    }
    Mesh::new(vertices, triangles)
}

/// A UV sphere: `rings` bands of latitude, `segments` of longitude, with outward vertex normals
/// and equirectangular texture coordinates (u = longitude / 2 pi, v = 1 - colatitude / pi).
pub fn sphere(center: [f64; 3], radius: f64, rings: usize, segments: usize) -> Result<Mesh> {
    positive("radius", radius)?;
    if rings < 2 || segments < 3 || rings * segments > 1 << 24 {
        return Err(Error::invalid("rings", format!("expected rings >= 2, segments >= 3, at most 2^24 in all, got {rings} x {segments}")));
    }
    let (mut vertices, mut normals, mut uvs, mut triangles) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for i in 0..=rings {
        let theta = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..=segments {
            let phi = 2.0 * std::f64::consts::PI * j as f64 / segments as f64;
            let n = [theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos()];
            vertices.push([center[0] + radius * n[0], center[1] + radius * n[1], center[2] + radius * n[2]]);
            normals.push(n);
            uvs.push([j as f64 / segments as f64, 1.0 - i as f64 / rings as f64]);
        }
    }
    let row = segments as u32 + 1;
    for i in 0..rings as u32 {
        for j in 0..segments as u32 {
            let (a, b, c, d) = (i * row + j, i * row + j + 1, (i + 1) * row + j, (i + 1) * row + j + 1);
            if i > 0 {
                triangles.push([a, c, b]);
            }
            if i + 1 < rings as u32 {
                triangles.push([b, c, d]);
            }
        }
    }
    let mut m = Mesh::new(vertices, triangles)?;
    m.normals = Some(normals);
    m.uvs = Some(uvs);
    m.validate()?;
    Ok(m)
}
