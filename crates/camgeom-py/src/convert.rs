//! Array conversion at the boundary: any array-like of real numbers in, float64 numpy arrays out.
//! Shapes and dtypes are checked here once, with messages that name the argument. The caller's
//! arrays are only read (a converted copy is made where the dtype or layout requires it).

use crate::errors::{invalid, IntoPy};
use nalgebra::{Matrix3, SMatrix, Vector3};
use numpy::{PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;

/// An integer argument: any Python int within `T`'s range. Outside it (negative for an unsigned
/// count, 2**70 for a seed) an `InvalidArgumentError` rather than pyo3's `OverflowError`; pyo3
/// notes which argument it was processing, and `InvalidArgumentError` puts that name first.
#[derive(Clone, Copy, Debug)]
pub struct Int<T>(pub T);

macro_rules! int_argument {
    ($($t:ty),*) => {$(
        impl<'a, 'py> FromPyObject<'a, 'py> for Int<$t> {
            type Error = PyErr;
            fn extract(obj: pyo3::Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
                match obj.extract::<$t>() {
                    Ok(v) => Ok(Int(v)),
                    Err(e) if e.is_instance_of::<pyo3::exceptions::PyOverflowError>(obj.py()) => Err(crate::errors::raise(
                        obj.py(),
                        "InvalidArgumentError",
                        format!("expected an integer from {} to {}, got {}", <$t>::MIN, <$t>::MAX, obj.as_any()),
                    )),
                    Err(e) => Err(e),
                }
            }
        }
    )*};
}
int_argument!(usize, u64, u32, u16, u8, i64, i32, isize);

/// A C-contiguous float64 array borrowed read-only from Python.
pub fn f64_array<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<PyReadonlyArrayDyn<'py, f64>> {
    let py = obj.py();
    if let Ok(a) = obj.cast::<PyArrayDyn<f64>>() {
        // An unaligned buffer (`np.frombuffer(b, offset=1)`) cannot be read as f64 slices.
        if a.is_c_contiguous() && (a.data() as usize).is_multiple_of(std::mem::align_of::<f64>()) {
            return Ok(a.readonly());
        }
    }
    let np = py.import("numpy")?;
    let arr = np.call_method1("asarray", (obj,)).map_err(|_| invalid(py, name, "expected an array of real numbers"))?;
    let dtype = arr.getattr("dtype")?;
    let kind: String = dtype.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "i" | "u" | "f") {
        let dname: String = dtype.getattr("name")?.extract()?;
        return Err(invalid(py, name, format!("expected an array of real numbers, got dtype {dname}")));
    }
    // A fresh native-order float64 copy: `ascontiguousarray` returns an already contiguous
    // float64 array as it is, unaligned or byte-swapped.
    let kwargs = pyo3::types::PyDict::new(py);
    kwargs.set_item("dtype", "float64")?;
    kwargs.set_item("order", "C")?;
    kwargs.set_item("copy", true)?;
    let arr = np.call_method("array", (arr,), Some(&kwargs))?;
    Ok(arr.cast_into::<PyArrayDyn<f64>>()?.readonly())
}

fn shape_str(shape: &[usize]) -> String {
    let parts: Vec<String> = shape.iter().map(|s| s.to_string()).collect();
    if parts.len() == 1 {
        format!("({},)", parts[0])
    } else {
        format!("({})", parts.join(", "))
    }
}

/// Points of dimension D, borrowed without a copy where possible: an (N, D) array.
pub struct Points<'py, const D: usize> {
    arr: PyReadonlyArrayDyn<'py, f64>,
}

impl<'py, const D: usize> Points<'py, D> {
    pub fn extract(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Self> {
        let arr = f64_array(obj, name)?;
        let shape = arr.shape();
        if shape.len() != 2 || shape[1] != D {
            return Err(invalid(obj.py(), name, format!("expected an array of shape (N, {D}), got shape {}", shape_str(shape))));
        }
        Ok(Points { arr })
    }

    pub fn len(&self) -> usize {
        self.arr.shape()[0]
    }

    /// The rows as `[f64; D]`, valid while `self` lives; `Send`, so usable with the GIL released.
    pub fn as_slice(&self) -> &[[f64; D]] {
        let flat = self.arr.as_slice().expect("f64_array returns C-contiguous arrays");
        let n = flat.len() / D;
        // SAFETY: [f64; D] has the size D * 8 and the alignment of f64, and the buffer holds
        // exactly n * D contiguous f64 values.
        unsafe { std::slice::from_raw_parts(flat.as_ptr() as *const [f64; D], n) }
    }
}

/// (points (N, D), valid (N,)) as numpy arrays: what every point map of the core returns.
pub type PointsValid<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<bool>>);

/// The core's (points, valid) as arrays.
pub fn points_valid_out<'py, const D: usize>(py: Python<'py>, r: (Vec<[f64; D]>, Vec<bool>)) -> PyResult<PointsValid<'py>> {
    Ok((array2(py, r.0)?, mask1(py, r.1)))
}

/// A point map of the core over the (N, D) array `obj` (the argument `name`): the shape check,
/// the call with the GIL released (given the rows and `name`, for the core's messages) and the
/// conversion of its (points, valid), in one place for every camera class.
pub fn map_points<'py, const D: usize, const E: usize, F>(obj: &Bound<'py, PyAny>, name: &str, f: F) -> PyResult<PointsValid<'py>>
where
    F: FnOnce(&[[f64; D]], &str) -> camgeom::Result<(Vec<[f64; E]>, Vec<bool>)> + Send,
{
    let py = obj.py();
    let p = Points::<D>::extract(obj, name)?;
    let s = p.as_slice();
    let r = py.detach(|| f(s, name)).py_err(py)?;
    points_valid_out(py, r)
}

/// A `frame` argument of ray methods: whether it asks for world-frame rays ("world") rather
/// than camera-frame ones ("camera").
pub fn frame_is_world(py: Python<'_>, frame: &str) -> PyResult<bool> {
    match frame {
        "camera" => Ok(false),
        "world" => Ok(true),
        other => Err(invalid(py, "frame", format!("expected \"camera\" or \"world\", got {other:?}"))),
    }
}

/// A fixed-size R x C matrix.
pub fn matrix<const R: usize, const C: usize>(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<SMatrix<f64, R, C>> {
    let arr = f64_array(obj, name)?;
    let shape = arr.shape();
    if shape != [R, C] {
        return Err(invalid(obj.py(), name, format!("expected an array of shape ({R}, {C}), got shape {}", shape_str(shape))));
    }
    let flat = arr.as_slice()?;
    if let Some(v) = flat.iter().find(|v| !v.is_finite()) {
        return Err(invalid(obj.py(), name, format!("expected finite entries, found {v}")));
    }
    Ok(SMatrix::<f64, R, C>::from_row_slice(flat))
}

pub fn matrix3(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Matrix3<f64>> {
    matrix::<3, 3>(obj, name)
}

/// A vector of exactly `n` entries (any of the shapes (n,), (n, 1), (1, n)), finite.
pub fn vector(obj: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<Vec<f64>> {
    let arr = f64_array(obj, name)?;
    let shape = arr.shape().to_vec();
    let ok = match shape.as_slice() {
        [a] => *a == n,
        [a, b] => (*a == n && *b == 1) || (*a == 1 && *b == n),
        _ => false,
    };
    if !ok {
        return Err(invalid(obj.py(), name, format!("expected {n} values, got shape {}", shape_str(&shape))));
    }
    let v = arr.as_slice()?.to_vec();
    if let Some(x) = v.iter().find(|x| !x.is_finite()) {
        return Err(invalid(obj.py(), name, format!("expected finite values, found {x}")));
    }
    Ok(v)
}

pub fn vector3(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vector3<f64>> {
    let v = vector(obj, name, 3)?;
    Ok(Vector3::new(v[0], v[1], v[2]))
}

/// A 1-D vector of any length (shape (n,)), finite.
pub fn vector_any(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<f64>> {
    let arr = f64_array(obj, name)?;
    if arr.shape().len() != 1 {
        return Err(invalid(obj.py(), name, format!("expected a 1-D sequence of numbers, got shape {}", shape_str(arr.shape()))));
    }
    let n = arr.len();
    vector(obj, name, n)
}

/// A vector whose length is one of `allowed` (e.g. distortion coefficients: 4, 5 or 8).
pub fn vector_of_len(obj: &Bound<'_, PyAny>, name: &str, allowed: &[usize]) -> PyResult<Vec<f64>> {
    let arr = f64_array(obj, name)?;
    let n = arr.len();
    if !allowed.contains(&n) || arr.shape().iter().filter(|&&s| s != 1).count() > 1 {
        let list: Vec<String> = allowed.iter().map(|a| a.to_string()).collect();
        return Err(invalid(
            obj.py(),
            name,
            format!("expected a vector of {} values, got shape {}", list.join(" or "), shape_str(arr.shape())),
        ));
    }
    vector(obj, name, n)
}

/// (N, D) float64 array from rows.
pub fn array2<'py, const D: usize>(py: Python<'py>, rows: Vec<[f64; D]>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let n = rows.len();
    PyArray1::from_vec(py, rows.into_flattened()).reshape([n, D])
}

/// The memory of a fresh C-contiguous array as uninitialised values (for the core to write
/// once, without a zero-fill pass before).
///
/// # Safety
/// `a` is C-contiguous, not aliased by any other slice or by Python code while the slice lives.
#[allow(clippy::mut_from_ref)]
pub unsafe fn uninit_slice<'a, T: numpy::Element, D: numpy::ndarray::Dimension>(
    a: &'a Bound<'_, numpy::PyArray<T, D>>,
) -> &'a mut [std::mem::MaybeUninit<T>] {
    std::slice::from_raw_parts_mut(a.data() as *mut std::mem::MaybeUninit<T>, a.len())
}

/// (N,) float64 array.
pub fn array1<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, v)
}

/// (N,) bool array.
pub fn mask1<'py>(py: Python<'py>, v: Vec<bool>) -> Bound<'py, PyArray1<bool>> {
    PyArray1::from_vec(py, v)
}

/// A fixed-size matrix as an (R, C) float64 array.
pub fn matrix_out<'py, const R: usize, const C: usize>(py: Python<'py>, m: &SMatrix<f64, R, C>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let mut flat = Vec::with_capacity(R * C);
    for r in 0..R {
        for c in 0..C {
            flat.push(m[(r, c)]);
        }
    }
    PyArray1::from_vec(py, flat).reshape([R, C])
}
