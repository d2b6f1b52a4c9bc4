//! Mesh files: OBJ (with its MTL materials) through `tobj`, PLY (ASCII and binary) through
//! `ply-rs`. Texture images are not decoded here (the core has no image codecs): a mesh whose
//! material has a diffuse texture comes back with that image's path, for the caller to read and
//! attach as [`Mesh::texture`].

use super::mesh::Mesh;
use crate::{Error, Result};
use std::path::{Path, PathBuf};

/// A mesh read from a file, with the path of its diffuse texture image (relative paths resolved
/// against the mesh file's folder) when its material has one.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedMesh {
    pub mesh: Mesh,
    pub texture_path: Option<PathBuf>,
}

/// Read an OBJ or PLY file (by extension): one mesh per OBJ object and material, one for a PLY.
/// Polygons are split into triangle fans.
pub fn load(path: &Path) -> Result<Vec<LoadedMesh>> {
    let ext = path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase());
    match ext.as_deref() {
        Some("obj") => load_obj(path),
        Some("ply") => load_ply(path).map(|m| vec![m]),
        _ => Err(Error::invalid("path", format!("expected a .obj or .ply mesh file, got {}", path.display()))),
    }
}

fn file_error(path: &Path, what: impl std::fmt::Display) -> Error {
    Error::invalid("path", format!("{}: {what}", path.display()))
}

fn rows<const D: usize>(flat: &[f32]) -> Vec<[f64; D]> {
    flat.chunks_exact(D).map(|c| std::array::from_fn(|k| c[k] as f64)).collect()
}

/// An OBJ file with its materials.
pub fn load_obj(path: &Path) -> Result<Vec<LoadedMesh>> {
    if !path.is_file() {
        return Err(file_error(path, "no such file"));
    }
    let opts = tobj::LoadOptions { single_index: true, triangulate: true, ignore_points: true, ignore_lines: true };
    let (models, materials) = tobj::load_obj(path, &opts).map_err(|e| file_error(path, e))?;
    // A missing or broken MTL file leaves the geometry readable, drawn in the default colour.
    let materials = materials.unwrap_or_default();
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut out = Vec::new();
    for m in models {
        let g = &m.mesh;
        if g.indices.is_empty() {
            continue;
        }
        let triangles = g.indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
        let mut mesh = Mesh::new(rows::<3>(&g.positions), triangles).map_err(|e| file_error(path, e))?;
        if !g.vertex_color.is_empty() {
            mesh.colors = Some(g.vertex_color.chunks_exact(3).map(|c| [c[0], c[1], c[2]].map(|v| v.clamp(0.0, 1.0))).collect());
        }
        if !g.normals.is_empty() {
            mesh.normals = Some(rows::<3>(&g.normals));
        }
        if !g.texcoords.is_empty() {
            mesh.uvs = Some(rows::<2>(&g.texcoords));
        }
        let mut texture_path = None;
        if let Some(mat) = g.material_id.and_then(|i| materials.get(i)) {
            if let Some(d) = mat.diffuse {
                mesh.color = d.map(|v| v.clamp(0.0, 1.0));
            }
            if let (Some(t), Some(_)) = (&mat.diffuse_texture, &mesh.uvs) {
                texture_path = Some(dir.join(t.trim()));
            }
        }
        mesh.validate().map_err(|e| file_error(path, e))?;
        out.push(LoadedMesh { mesh, texture_path });
    }
    if out.is_empty() {
        return Err(file_error(path, "no faces"));
    }
    Ok(out)
}

/// A PLY file: vertex x, y, z (any numeric type), optional red, green, blue (8-bit or float in
/// [0, 1]), nx, ny, nz and texture coordinates (s, t / u, v / texture_u, texture_v); faces as a
/// list property vertex_indices (or vertex_index).
pub fn load_ply(path: &Path) -> Result<LoadedMesh> {
    use ply_rs::ply::Property;
    let mut f = std::fs::File::open(path).map_err(|e| file_error(path, e))?;
    let ply = ply_rs::parser::Parser::<ply_rs::ply::DefaultElement>::new().read_ply(&mut f).map_err(|e| file_error(path, e))?;
    let num = |p: &Property| -> Option<f64> {
        Some(match p {
            Property::Char(v) => *v as f64,
            Property::UChar(v) => *v as f64,
            Property::Short(v) => *v as f64,
            Property::UShort(v) => *v as f64,
            Property::Int(v) => *v as f64,
            Property::UInt(v) => *v as f64,
            Property::Float(v) => *v as f64,
            Property::Double(v) => *v,
            _ => return None,
        })
    };
    let list = |p: &Property| -> Option<Vec<i64>> {
        Some(match p {
            Property::ListChar(v) => v.iter().map(|&x| x as i64).collect(),
            Property::ListUChar(v) => v.iter().map(|&x| x as i64).collect(),
            Property::ListShort(v) => v.iter().map(|&x| x as i64).collect(),
            Property::ListUShort(v) => v.iter().map(|&x| x as i64).collect(),
            Property::ListInt(v) => v.iter().map(|&x| x as i64).collect(),
            Property::ListUInt(v) => v.iter().map(|&x| x as i64).collect(),
            _ => return None,
        })
    };
    let verts = ply.payload.get("vertex").ok_or_else(|| file_error(path, "no vertex element"))?;
    let get = |e: &ply_rs::ply::DefaultElement, names: &[&str]| names.iter().find_map(|n| e.get(*n).and_then(num));
    let mut vertices = Vec::with_capacity(verts.len());
    let (mut colors, mut normals, mut uvs) = (Vec::new(), Vec::new(), Vec::new());
    let first = verts.first();
    let has = |names: &[&str]| first.is_some_and(|e| names.iter().any(|n| e.contains_key(*n)));
    let (has_c, has_n, has_uv) = (has(&["red"]), has(&["nx"]), has(&["s", "u", "texture_u"]));
    let color_scale = match first.and_then(|e| e.get("red")) {
        Some(Property::Float(_)) | Some(Property::Double(_)) => 1.0,
        Some(Property::UShort(_)) => 65535.0,
        _ => 255.0,
    };
    for (i, e) in verts.iter().enumerate() {
        let xyz = [get(e, &["x"]), get(e, &["y"]), get(e, &["z"])];
        let [Some(x), Some(y), Some(z)] = xyz else {
            return Err(file_error(path, format!("vertex {i} lacks a numeric x, y or z")));
        };
        vertices.push([x, y, z]);
        if has_c {
            let c = [get(e, &["red"]), get(e, &["green"]), get(e, &["blue"])];
            colors.push(c.map(|v| (v.unwrap_or(0.0) / color_scale).clamp(0.0, 1.0) as f32));
        }
        if has_n {
            normals.push([get(e, &["nx"]), get(e, &["ny"]), get(e, &["nz"])].map(|v| v.unwrap_or(0.0)));
        }
        if has_uv {
            uvs.push([get(e, &["s", "u", "texture_u"]).unwrap_or(0.0), get(e, &["t", "v", "texture_v"]).unwrap_or(0.0)]);
        }
    }
    let mut triangles = Vec::new();
    let n = vertices.len() as i64;
    for (i, f) in ply.payload.get("face").map(|v| v.as_slice()).unwrap_or(&[]).iter().enumerate() {
        let idx = ["vertex_indices", "vertex_index"].iter().find_map(|k| f.get(*k).and_then(list));
        let Some(idx) = idx else {
            return Err(file_error(path, format!("face {i} has no vertex_indices list")));
        };
        if let Some(bad) = idx.iter().find(|&&k| k < 0 || k >= n) {
            return Err(file_error(path, format!("face {i} refers to vertex {bad}, expected below {n}")));
        }
        for k in 1..idx.len().saturating_sub(1) {
            triangles.push([idx[0] as u32, idx[k] as u32, idx[k + 1] as u32]);
        }
    }
    if triangles.is_empty() {
        return Err(file_error(path, "no faces"));
    }
    let mut mesh = Mesh::new(vertices, triangles).map_err(|e| file_error(path, e))?;
    mesh.colors = has_c.then_some(colors);
    mesh.normals = has_n.then_some(normals);
    mesh.uvs = has_uv.then_some(uvs);
    mesh.validate().map_err(|e| file_error(path, e))?;
    Ok(LoadedMesh { mesh, texture_path: None })
}
