//! Bindings for the render area: meshes, point and line sets, the renderer, camera paths.

use crate::camera::{pose_arg, rigid3_out, PyChapterCamera, PyPinholeCamera};
use crate::convert::Int;
use crate::convert::{matrix, matrix3, vector, vector3, Points};
use crate::errors::{invalid, IntoPy};
use crate::image::{recycled_array, AnyImage};
use camgeom::camera::PinholeCamera;
use camgeom::camera::{AffineCamera, OrthographicCamera, WeakPerspectiveCamera};
use camgeom::pose::Rigid3;
use camgeom::render::{
    io, paths, scenes, AffineRenderCamera, ColorFormat, LineSet, Mesh, Outputs, PointSet, RenderCamera, RenderOptions, Renderer, Scene,
    Shading, Texture, Wrap,
};
use nalgebra::{Matrix2x3, Vector2};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyList, PyTuple};
use std::sync::Arc;

type BoxCamera = Box<dyn RenderCamera + Send>;

/// A camera argument: PinholeCamera, ChapterCamera, WeakPerspectiveCamera, OrthographicCamera or
/// AffineCamera (the models are rebuilt from their public parameters, which their classes check).
fn camera_arg(py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<BoxCamera> {
    if let Ok(c) = obj.cast::<PyPinholeCamera>() {
        return Ok(Box::new(c.get().0));
    }
    if let Ok(c) = obj.cast::<PyChapterCamera>() {
        return Ok(Box::new(c.get().0.to_standard()));
    }
    if let Ok(c) = obj.cast::<crate::central::PyCamera>() {
        return Ok(Box::new(c.get().0));
    }
    let kind: Option<String> = obj.getattr("kind").ok().and_then(|k| k.extract().ok());
    let pose = |r: &str, t: &str| -> PyResult<Rigid3> {
        camgeom::pose::checked_pose(matrix3(&obj.getattr(r)?, "camera.R")?, vector3(&obj.getattr(t)?, "camera.T")?, "R").py_err(py)
    };
    match kind.as_deref() {
        Some("weak_perspective") => {
            let k = camgeom::intrinsics::Intrinsics::from_k(&matrix3(&obj.getattr("K")?, "camera.K")?, "K").py_err(py)?;
            let z: f64 = obj.getattr("z_bar")?.extract()?;
            Ok(Box::new(WeakPerspectiveCamera::new(k, pose("R", "T")?, z).py_err(py)?))
        }
        Some("orthographic") => {
            let p = obj.call_method0("parameters")?;
            let g = |n: &str| -> PyResult<f64> { p.get_item(n)?.extract() };
            let r = camgeom::rotation::matrix_from_rvec(&[g("rx")?, g("ry")?, g("rz")?]);
            let pose = Rigid3::new(r, nalgebra::Vector3::new(g("tx")?, g("ty")?, 0.0));
            Ok(Box::new(OrthographicCamera::new(g("mx")?, g("my")?, g("cx")?, g("cy")?, pose).py_err(py)?))
        }
        Some("affine") => {
            let a: Matrix2x3<f64> = matrix::<2, 3>(&obj.getattr("A")?, "camera.A")?;
            let b = vector(&obj.getattr("b")?, "camera.b", 2)?;
            let cam = AffineCamera::new(a, Vector2::new(b[0], b[1])).py_err(py)?;
            Ok(Box::new(AffineRenderCamera::new(cam).py_err(py)?))
        }
        _ => Err(invalid(
            py,
            "camera",
            "expected a Camera, PinholeCamera, ChapterCamera, WeakPerspectiveCamera, OrthographicCamera or AffineCamera",
        )),
    }
}

/// RGB rows: uint8 (0..255) or real numbers in [0, 1]; `n` rows.
fn colors_arg(py: Python<'_>, obj: Option<&Bound<'_, PyAny>>, name: &str, n: usize) -> PyResult<Option<Vec<[f32; 3]>>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(None);
    };
    let is_u8 = obj
        .getattr("dtype")
        .ok()
        .and_then(|d| d.getattr("name").ok())
        .and_then(|s| s.extract::<String>().ok())
        .is_some_and(|s| s == "uint8");
    let p = Points::<3>::extract(obj, name)?;
    if p.len() != n {
        return Err(invalid(py, name, format!("expected {n} rows (one per item), got {}", p.len())));
    }
    let scale = if is_u8 { 1.0 / 255.0 } else { 1.0 };
    Ok(Some(p.as_slice().iter().map(|c| c.map(|v| (v * scale) as f32)).collect()))
}

fn rgb_arg(obj: Option<&Bound<'_, PyAny>>, name: &str, default: [f32; 3]) -> PyResult<[f32; 3]> {
    match obj.filter(|o| !o.is_none()) {
        None => Ok(default),
        Some(o) => {
            let v = vector(o, name, 3)?;
            Ok([v[0] as f32, v[1] as f32, v[2] as f32])
        }
    }
}

fn wrap_arg(py: Python<'_>, s: &str) -> PyResult<Wrap> {
    match s {
        "repeat" => Ok(Wrap::Repeat),
        "clamp" => Ok(Wrap::Clamp),
        s => Err(invalid(py, "texture_wrap", format!("expected 'repeat' or 'clamp', got {s:?}"))),
    }
}

fn texture_arg(py: Python<'_>, obj: &Bound<'_, PyAny>, wrap: &str) -> PyResult<Arc<Texture>> {
    let img = AnyImage::extract(obj, "texture")?;
    let AnyImage::U8(i) = &img else {
        return Err(invalid(py, "texture", format!("expected an 8-bit (uint8) image, got {}", img.dtype_name())));
    };
    let w = wrap_arg(py, wrap)?;
    let v = i.view();
    Ok(Arc::new(py.detach(|| Texture::new(&v, w)).py_err(py)?))
}

/// (M, 2 or 3) non-negative integers below `bound`, from a real or integer array.
fn indices<const D: usize>(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &str, bound: usize) -> PyResult<Vec<[u32; D]>> {
    let p = Points::<D>::extract(obj, name)?;
    let mut out = Vec::with_capacity(p.len());
    for (i, r) in p.as_slice().iter().enumerate() {
        if r.iter().any(|&v| !(v >= 0.0 && v < bound as f64 && v.fract() == 0.0)) {
            return Err(invalid(py, name, format!("expected integer indices in 0..{bound}, row {i} is {r:?}")));
        }
        out.push(r.map(|v| v as u32));
    }
    Ok(out)
}

fn pose_from(py: Python<'_>, r: Option<&Bound<'_, PyAny>>, t: Option<&Bound<'_, PyAny>>) -> PyResult<Rigid3> {
    pose_arg(py, None, r, t, None, None)
}

/// A triangle mesh in world coordinates: ``Mesh(vertices (N, 3), triangles (M, 3), *,
/// colors=None, normals=None, uvs=None, texture=None, texture_wrap="repeat", color=None)``.
/// Triangles are counter-clockwise seen from the front (normal (v1 - v0) x (v2 - v0)).
/// ``colors``: per-vertex RGB, uint8 or reals in [0, 1]; ``normals``: per-vertex, for smooth
/// shading; ``uvs``: per-vertex texture coordinates (u right, v up, (0, 0) the bottom-left corner
/// of the texture, as OBJ); ``texture``: an 8-bit image (H, W[, C]), mip-mapped once here;
/// ``color``: RGB in [0, 1] without texture or vertex colours (default light grey).
#[pyclass(name = "Mesh", module = "camgeom._camgeom", frozen)]
#[derive(Clone)]
pub struct PyMesh(pub Arc<Mesh>);

#[pymethods]
impl PyMesh {
    #[new]
    #[pyo3(signature = (vertices, triangles, *, colors = None, normals = None, uvs = None, texture = None, texture_wrap = "repeat", color = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        vertices: &Bound<'_, PyAny>,
        triangles: &Bound<'_, PyAny>,
        colors: Option<&Bound<'_, PyAny>>,
        normals: Option<&Bound<'_, PyAny>>,
        uvs: Option<&Bound<'_, PyAny>>,
        texture: Option<&Bound<'_, PyAny>>,
        texture_wrap: &str,
        color: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let v = Points::<3>::extract(vertices, "vertices")?.as_slice().to_vec();
        let n = v.len();
        let t = indices::<3>(py, triangles, "triangles", n)?;
        let mut m = Mesh::new(v, t).py_err(py)?;
        m.colors = colors_arg(py, colors, "colors", n)?;
        m.normals =
            normals.filter(|o| !o.is_none()).map(|o| Points::<3>::extract(o, "normals").map(|p| p.as_slice().to_vec())).transpose()?;
        m.uvs = uvs.filter(|o| !o.is_none()).map(|o| Points::<2>::extract(o, "uvs").map(|p| p.as_slice().to_vec())).transpose()?;
        m.texture = texture.filter(|o| !o.is_none()).map(|o| texture_arg(py, o, texture_wrap)).transpose()?;
        m.color = rgb_arg(color, "color", m.color)?;
        m.validate().py_err(py)?;
        Ok(PyMesh(Arc::new(m)))
    }

    /// This mesh with ``texture`` (an 8-bit image) over its ``uvs``.
    #[pyo3(signature = (texture, *, texture_wrap = "repeat"))]
    fn with_texture(&self, py: Python<'_>, texture: &Bound<'_, PyAny>, texture_wrap: &str) -> PyResult<Self> {
        let mut m = (*self.0).clone();
        m.texture = Some(texture_arg(py, texture, texture_wrap)?);
        m.validate().py_err(py)?;
        Ok(PyMesh(Arc::new(m)))
    }

    /// A ``size`` = (width, height) rectangle on the plane Z = 0 of ``world_from_plane`` = (R, T)
    /// (default identity), plane coordinates [0, width] x [0, height], showing ``texture`` upright
    /// to a camera looking along +Z: texel (i, j) is centred on plane point ((i + 0.5) width / W,
    /// (j + 0.5) height / H). Faces -Z. ``texture_wrap`` defaults to "clamp".
    #[staticmethod]
    #[pyo3(signature = (texture, size, *, R = None, T = None, texture_wrap = "clamp"))]
    #[allow(non_snake_case)]
    fn textured_plane(
        py: Python<'_>,
        texture: &Bound<'_, PyAny>,
        size: (f64, f64),
        R: Option<&Bound<'_, PyAny>>,
        T: Option<&Bound<'_, PyAny>>,
        texture_wrap: &str,
    ) -> PyResult<Self> {
        let tex = texture_arg(py, texture, texture_wrap)?;
        Ok(PyMesh(Arc::new(scenes::textured_plane(tex, [size.0, size.1], &pose_from(py, R, T)?).py_err(py)?)))
    }

    /// A checkerboard of ``squares`` = (nx, ny) squares of side ``square`` with a white border
    /// ``margin`` wide, on the plane Z = 0 of (R, T) (default identity), facing -Z. Its inner
    /// corners are at board points (i square, j square, 0) (``checkerboard_corners``, OpenCV's
    /// object points); square (p, q), the first at (-square, -square), is black where p + q is even.
    #[staticmethod]
    #[pyo3(signature = (squares, square, *, margin = 0.0, R = None, T = None))]
    #[allow(non_snake_case)]
    fn checkerboard(
        py: Python<'_>,
        squares: (usize, usize),
        square: f64,
        margin: f64,
        R: Option<&Bound<'_, PyAny>>,
        T: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        Ok(PyMesh(Arc::new(scenes::checkerboard([squares.0, squares.1], square, margin, &pose_from(py, R, T)?).py_err(py)?)))
    }

    /// An axis-aligned box (12 triangles, faces outwards).
    #[staticmethod]
    #[pyo3(name = "box")]
    fn box_(py: Python<'_>, center: &Bound<'_, PyAny>, size: &Bound<'_, PyAny>) -> PyResult<Self> {
        let (c, s) = (vector3(center, "center")?, vector3(size, "size")?);
        Ok(PyMesh(Arc::new(scenes::box_mesh([c.x, c.y, c.z], [s.x, s.y, s.z]).py_err(py)?)))
    }

    /// A UV sphere with outward vertex normals and equirectangular texture coordinates.
    #[staticmethod]
    #[pyo3(signature = (center, radius, *, rings = Int(32), segments = Int(64)))]
    fn sphere(py: Python<'_>, center: &Bound<'_, PyAny>, radius: f64, rings: Int<usize>, segments: Int<usize>) -> PyResult<Self> {
        let rings = rings.0;
        let segments = segments.0;
        let c = vector3(center, "center")?;
        Ok(PyMesh(Arc::new(scenes::sphere([c.x, c.y, c.z], radius, rings, segments).py_err(py)?)))
    }

    /// Read an OBJ (with MTL) or PLY (ASCII or binary) file: a list of (Mesh, texture path or
    /// None), one per OBJ object and material. ``camgeom.rendering.load_mesh`` also reads the
    /// textures.
    #[staticmethod]
    fn load_file(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Vec<(PyMesh, Option<String>)>> {
        let loaded = py.detach(|| io::load(&path)).py_err(py)?;
        Ok(loaded.into_iter().map(|l| (PyMesh(Arc::new(l.mesh)), l.texture_path.map(|p| p.to_string_lossy().into_owned()))).collect())
    }

    #[getter]
    fn vertices<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        crate::convert::array2(py, self.0.vertices.clone())
    }
    #[getter]
    fn triangles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let flat: Vec<i64> = self.0.triangles.iter().flatten().map(|&i| i as i64).collect();
        Ok(PyArray1::from_vec(py, flat).reshape([self.0.triangles.len(), 3])?.into_any())
    }
    #[getter]
    fn uvs<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, numpy::PyArray2<f64>>>> {
        self.0.uvs.clone().map(|u| crate::convert::array2(py, u)).transpose()
    }
    #[getter]
    fn has_texture(&self) -> bool {
        self.0.texture.is_some()
    }
    fn __len__(&self) -> usize {
        self.0.triangles.len()
    }
    fn __repr__(&self) -> String {
        format!(
            "Mesh({} vertices, {} triangles{})",
            self.0.vertices.len(),
            self.0.triangles.len(),
            if self.0.texture.is_some() { ", textured" } else { "" }
        )
    }
}

/// The inner corners (N, 3) of ``Mesh.checkerboard(squares, square, R=R, T=T)``, row by row.
#[pyfunction]
#[pyo3(signature = (squares, square, *, R = None, T = None))]
#[allow(non_snake_case)]
fn checkerboard_corners<'py>(
    py: Python<'py>,
    squares: (usize, usize),
    square: f64,
    R: Option<&Bound<'py, PyAny>>,
    T: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    crate::convert::array2(py, scenes::checkerboard_corners([squares.0, squares.1], square, &pose_from(py, R, T)?))
}

/// Points drawn as square splats ``size`` pixels wide centred on their exact pixels:
/// ``PointSet(points (N, 3), *, colors=None, color=(1, 1, 1), size=2.0)``.
#[pyclass(name = "PointSet", module = "camgeom._camgeom", frozen)]
#[derive(Clone)]
pub struct PyPointSet(pub PointSet);

#[pymethods]
impl PyPointSet {
    #[new]
    #[pyo3(signature = (points, *, colors = None, color = None, size = 2.0))]
    fn new(
        py: Python<'_>,
        points: &Bound<'_, PyAny>,
        colors: Option<&Bound<'_, PyAny>>,
        color: Option<&Bound<'_, PyAny>>,
        size: f64,
    ) -> PyResult<Self> {
        let p = Points::<3>::extract(points, "points")?.as_slice().to_vec();
        let n = p.len();
        let s = PointSet { points: p, colors: colors_arg(py, colors, "colors", n)?, color: rgb_arg(color, "color", [1.0; 3])?, size };
        s.validate().py_err(py)?;
        Ok(PyPointSet(s))
    }
    fn __len__(&self) -> usize {
        self.0.points.len()
    }
}

/// 3D segments drawn ``width`` pixels wide, curved as the lens bends them:
/// ``LineSet(points (N, 3), segments (M, 2), *, colors=None (one per segment), color=(1, 1, 1),
/// width=1.0)``.
#[pyclass(name = "LineSet", module = "camgeom._camgeom", frozen)]
#[derive(Clone)]
pub struct PyLineSet(pub LineSet);

#[pymethods]
impl PyLineSet {
    #[new]
    #[pyo3(signature = (points, segments, *, colors = None, color = None, width = 1.0))]
    fn new(
        py: Python<'_>,
        points: &Bound<'_, PyAny>,
        segments: &Bound<'_, PyAny>,
        colors: Option<&Bound<'_, PyAny>>,
        color: Option<&Bound<'_, PyAny>>,
        width: f64,
    ) -> PyResult<Self> {
        let p = Points::<3>::extract(points, "points")?.as_slice().to_vec();
        let seg = indices::<2>(py, segments, "segments", p.len())?;
        let m = seg.len();
        let s = LineSet {
            points: p,
            segments: seg,
            colors: colors_arg(py, colors, "colors", m)?,
            color: rgb_arg(color, "color", [1.0; 3])?,
            width,
        };
        s.validate().py_err(py)?;
        Ok(PyLineSet(s))
    }
    fn __len__(&self) -> usize {
        self.0.segments.len()
    }
}

/// A Mesh, PointSet, LineSet or a sequence of them.
fn scene_arg(py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<Scene> {
    let mut scene = Scene::default();
    let mut add = |o: &Bound<'_, PyAny>| -> PyResult<()> {
        if let Ok(m) = o.cast::<PyMesh>() {
            scene.meshes.push(Arc::clone(&m.get().0));
        } else if let Ok(p) = o.cast::<PyPointSet>() {
            scene.points.push(p.get().0.clone());
        } else if let Ok(l) = o.cast::<PyLineSet>() {
            scene.lines.push(l.get().0.clone());
        } else {
            return Err(invalid(py, "scene", "expected a Mesh, PointSet, LineSet or a sequence of them"));
        }
        Ok(())
    };
    if obj.cast::<PyMesh>().is_ok() || obj.cast::<PyPointSet>().is_ok() || obj.cast::<PyLineSet>().is_ok() {
        add(obj)?;
    } else {
        let items = obj.try_iter().map_err(|_| invalid(py, "scene", "expected a Mesh, PointSet, LineSet or a sequence of them"))?;
        for it in items {
            add(&it?)?;
        }
    }
    Ok(scene)
}

/// A renderer for one camera and image size; the camera's rays are computed once and reused by
/// every ``render`` call (a sequence of poses, an orbit). ``Renderer(camera, size, *, shading=
/// "lambert", ambient=0.25, light=None, cull_back_faces=False, supersample=1, background=(0, 0,
/// 0), near=0.0, normals=False, outputs=("color",), color_dtype="uint8")``: ``size`` = (width,
/// height); ``light`` a world direction towards the light (None: a headlight); ``supersample`` odd
/// (1, 3, 5, 7) samples per pixel side; ``outputs`` the buffers computed (any of "color",
/// "depth", "triangle_id", "normals"; ``normals=True`` adds normals), the others are not computed
/// at all: by default the colour alone, since an image is what most renderings are for;
/// ``color_dtype`` "uint8" (the default: round(255 c) of the float32 colour c, exactly; a texture
/// seen at full resolution goes straight to the output) or "float32".
#[pyclass(name = "Renderer", module = "camgeom._camgeom", frozen)]
pub struct PyRenderer(Renderer<BoxCamera>);

/// The `outputs` names: a sequence of strings, not one string (which pyo3 would split into
/// characters or refuse with a TypeError).
fn output_names(py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<Vec<String>> {
    let expected = "expected a sequence of names among 'color', 'depth', 'triangle_id', 'normals'";
    if let Ok(name) = obj.cast::<pyo3::types::PyString>() {
        return Err(invalid(py, "outputs", format!("{expected}, such as ({name:?},), got the string {name:?}")));
    }
    obj.extract::<Vec<String>>()
        .map_err(|_| invalid(py, "outputs", format!("{expected}, got {}", obj.repr().map_or_else(|_| "?".into(), |r| r.to_string()))))
}

#[allow(clippy::too_many_arguments)]
fn options(
    py: Python<'_>,
    shading: Option<&str>,
    ambient: Option<f32>,
    light: Option<&Bound<'_, PyAny>>,
    cull_back_faces: Option<bool>,
    supersample: Option<usize>,
    background: Option<&Bound<'_, PyAny>>,
    near: Option<f64>,
    normals: Option<bool>,
    outputs: Option<Vec<String>>,
    color_dtype: Option<&str>,
) -> PyResult<RenderOptions> {
    let d = RenderOptions::default();
    let mut out = match outputs {
        None => d.outputs,
        Some(names) => {
            let mut o = Outputs::none();
            for name in &names {
                match name.as_str() {
                    "color" => o.color = true,
                    "depth" => o.depth = true,
                    "triangle_id" => o.triangle_id = true,
                    "normals" => o.normals = true,
                    _ => {
                        return Err(invalid(
                            py,
                            "outputs",
                            format!("expected names among 'color', 'depth', 'triangle_id', 'normals', got {name:?}"),
                        ))
                    }
                }
            }
            o
        }
    };
    // `normals=True` adds normals to the outputs (it predates them).
    out.normals |= normals.unwrap_or(false);
    let color_format = match color_dtype {
        None => d.color_format,
        Some("float32") => ColorFormat::Float32,
        Some("uint8") => ColorFormat::U8,
        Some(s) => return Err(invalid(py, "color_dtype", format!("expected 'float32' or 'uint8', got {s:?}"))),
    };
    let default_ambient = match d.shading {
        Shading::Lambert { ambient } => ambient,
        Shading::Flat => 0.25,
    };
    let shading = match shading {
        None => match ambient {
            Some(a) => Shading::Lambert { ambient: a },
            None => d.shading,
        },
        Some("lambert") => Shading::Lambert { ambient: ambient.unwrap_or(default_ambient) },
        Some("flat") if ambient.is_none() => Shading::Flat,
        Some("flat") => return Err(invalid(py, "ambient", "expected None with shading='flat' (no lighting)")),
        Some(s) => return Err(invalid(py, "shading", format!("expected 'flat' or 'lambert', got {s:?}"))),
    };
    let light = light.filter(|o| !o.is_none()).map(|o| vector3(o, "light").map(|v| [v.x, v.y, v.z])).transpose()?;
    Ok(RenderOptions {
        shading,
        light,
        cull_back_faces: cull_back_faces.unwrap_or(d.cull_back_faces),
        supersample: supersample.unwrap_or(d.supersample),
        background: rgb_arg(background, "background", d.background)?,
        near: near.unwrap_or(d.near),
        outputs: out,
        color_format,
    })
}

#[pymethods]
impl PyRenderer {
    #[new]
    #[pyo3(signature = (camera, size, *, shading = None, ambient = None, light = None, cull_back_faces = None, supersample = None, background = None, near = None, normals = None, outputs = None, color_dtype = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        camera: &Bound<'_, PyAny>,
        size: (i64, i64),
        shading: Option<&str>,
        ambient: Option<f32>,
        light: Option<&Bound<'_, PyAny>>,
        cull_back_faces: Option<bool>,
        supersample: Option<Int<usize>>,
        background: Option<&Bound<'_, PyAny>>,
        near: Option<f64>,
        normals: Option<bool>,
        outputs: Option<&Bound<'_, PyAny>>,
        color_dtype: Option<&str>,
    ) -> PyResult<Self> {
        let outputs = outputs.map(|o| output_names(py, o)).transpose()?;
        let supersample = supersample.map(|v| v.0);
        let cam = camera_arg(py, camera)?;
        let (w, h) = crate::warp::size_arg(py, size)?;
        let opts = options(py, shading, ambient, light, cull_back_faces, supersample, background, near, normals, outputs, color_dtype)?;
        Ok(PyRenderer(py.detach(|| Renderer::new(cam, w, h, opts)).py_err(py)?))
    }

    /// Draw ``scene`` (a Mesh, PointSet, LineSet or a sequence of them) with the camera at
    /// ``cam_from_world`` (a Rigid3; default: the camera's own pose). Returns (color (H, W, 4)
    /// uint8 RGBA round(255 c), alpha the covered fraction, or float32 c in [0, 1] with
    /// ``color_dtype="float32"``; depth (H, W) float32 camera Z, NaN where empty; triangle_id (H, W)
    /// int32, -1 where no triangle; normals (H, W, 3) float32 in the world frame), each None
    /// where ``outputs`` leaves it out (all but the colour: by default).
    #[pyo3(signature = (scene, *, cam_from_world = None))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        scene: &Bound<'py, PyAny>,
        cam_from_world: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let scene = scene_arg(py, scene)?;
        let pose = match cam_from_world.filter(|o| !o.is_none()) {
            Some(p) => Some(pose_arg(py, Some(p), None, None, None, None)?),
            None => None,
        };
        let r = py.detach(|| self.0.render(&scene, pose.as_ref())).py_err(py)?;
        let (w, h) = (r.width, r.height);
        let out = self.0.options().outputs;
        let none = || py.None().into_bound(py);
        let color = match (out.color, self.0.options().color_format) {
            (false, _) => none(),
            (true, ColorFormat::Float32) => PyArray1::from_vec(py, r.color.into_flattened()).reshape([h, w, 4])?.into_any(),
            // These buffers go back to the output pool when numpy frees them, for the next rendering.
            (true, ColorFormat::U8) => recycled_array(py, r.rgba8.into_flattened(), vec![h, w, 4])?,
        };
        let depth = if out.depth { recycled_array(py, r.depth, vec![h, w])? } else { none() };
        let ids = if out.triangle_id { recycled_array(py, r.triangle_id, vec![h, w])? } else { none() };
        let normals = match r.normals {
            Some(n) => PyArray1::from_vec(py, n.into_flattened()).reshape([h, w, 3])?.into_any(),
            None => py.None().into_bound(py),
        };
        PyTuple::new(py, [color, depth, ids, normals])
    }

    /// (width, height).
    #[getter]
    fn size(&self) -> (usize, usize) {
        self.0.grid().size()
    }
    /// Samples per pixel side.
    #[getter]
    fn supersample(&self) -> usize {
        self.0.grid().supersample()
    }
}

fn poses_out<'py>(py: Python<'py>, poses: Vec<Rigid3>) -> PyResult<Bound<'py, PyList>> {
    let items: Vec<Bound<'py, PyAny>> = poses.iter().map(|p| rigid3_out(py, p)).collect::<PyResult<_>>()?;
    PyList::new(py, items)
}

fn point3(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<[f64; 3]> {
    let v = vector3(obj, name)?;
    Ok([v.x, v.y, v.z])
}

/// ``frames`` cam_from_world poses (Rigid3) on a circle of ``radius`` around ``target``, looking
/// at it, ``elevation`` radians above the plane orthogonal to ``up`` through ``target``, the first
/// towards ``start``, counter-clockwise seen from ``up``.
#[pyfunction]
#[pyo3(signature = (target, start, up, radius, frames, *, elevation = 0.0))]
fn orbit<'py>(
    py: Python<'py>,
    target: &Bound<'py, PyAny>,
    start: &Bound<'py, PyAny>,
    up: &Bound<'py, PyAny>,
    radius: f64,
    frames: Int<usize>,
    elevation: f64,
) -> PyResult<Bound<'py, PyList>> {
    let frames = frames.0;
    let p = paths::orbit(&point3(target, "target")?, &point3(start, "start")?, &point3(up, "up")?, radius, elevation, frames).py_err(py)?;
    poses_out(py, p)
}

/// One cam_from_world per (eye, target) row of ``eyes`` (N, 3), ``targets`` (N, 3).
#[pyfunction]
fn look_at_path<'py>(
    py: Python<'py>,
    eyes: &Bound<'py, PyAny>,
    targets: &Bound<'py, PyAny>,
    up: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyList>> {
    let (e, t) = (Points::<3>::extract(eyes, "eyes")?, Points::<3>::extract(targets, "targets")?);
    poses_out(py, paths::look_at_path(e.as_slice(), t.as_slice(), &point3(up, "up")?).py_err(py)?)
}

/// ``frames`` cameras at equal steps along the polyline ``waypoints`` (N, 3), each looking
/// ``look_ahead`` further along it.
#[pyfunction]
fn fly_through<'py>(
    py: Python<'py>,
    waypoints: &Bound<'py, PyAny>,
    up: &Bound<'py, PyAny>,
    look_ahead: f64,
    frames: Int<usize>,
) -> PyResult<Bound<'py, PyList>> {
    let frames = frames.0;
    let w = Points::<3>::extract(waypoints, "waypoints")?;
    poses_out(py, paths::fly_through(w.as_slice(), &point3(up, "up")?, look_ahead, frames).py_err(py)?)
}

/// The zoom sweep: ``camera`` (a PinholeCamera) with its focal lengths scaled by each of
/// ``factors``, lens and pose kept.
#[pyfunction]
fn zoom_sweep(py: Python<'_>, camera: PyRef<'_, PyPinholeCamera>, factors: Vec<f64>) -> PyResult<Vec<PyPinholeCamera>> {
    let c = camera.0;
    let ks = paths::zoom(&c.intrinsics, &factors).py_err(py)?;
    Ok(ks.into_iter().map(|k| PyPinholeCamera(PinholeCamera::new(k, c.distortion, c.cam_from_world))).collect())
}

/// The dolly zoom: ``camera`` with focal lengths scaled by each of ``factors`` and moved along
/// its axis so the plane through ``target`` keeps its image size.
#[pyfunction]
fn dolly_zoom(
    py: Python<'_>,
    camera: PyRef<'_, PyPinholeCamera>,
    target: &Bound<'_, PyAny>,
    factors: Vec<f64>,
) -> PyResult<Vec<PyPinholeCamera>> {
    let c = camera.0;
    let out = paths::dolly_zoom(&c.intrinsics, &c.cam_from_world, &point3(target, "target")?, &factors).py_err(py)?;
    Ok(out.into_iter().map(|(k, p)| PyPinholeCamera(PinholeCamera::new(k, c.distortion, p))).collect())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyMesh>()?;
    m.add_class::<PyPointSet>()?;
    m.add_class::<PyLineSet>()?;
    m.add_class::<PyRenderer>()?;
    m.add_function(wrap_pyfunction!(checkerboard_corners, m)?)?;
    m.add_function(wrap_pyfunction!(orbit, m)?)?;
    m.add_function(wrap_pyfunction!(look_at_path, m)?)?;
    m.add_function(wrap_pyfunction!(fly_through, m)?)?;
    m.add_function(wrap_pyfunction!(zoom_sweep, m)?)?;
    m.add_function(wrap_pyfunction!(dolly_zoom, m)?)?;
    Ok(())
}
