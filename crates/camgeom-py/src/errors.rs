//! The one place where core errors become Python exceptions (classes defined in camgeom/errors.py).

use camgeom::Error;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

pub(crate) fn raise(py: Python<'_>, class: &str, msg: String) -> PyErr {
    let made = py.import("camgeom.errors").and_then(|m| m.getattr(class)).and_then(|cls| cls.call1((msg.clone(),)));
    match made {
        Ok(exc) => PyErr::from_value(exc),
        // Only if the Python package is broken: still a clear error, never a crash.
        Err(_) => PyValueError::new_err(msg),
    }
}

/// A core error as the matching `camgeom.errors` exception.
pub fn to_py(py: Python<'_>, e: Error) -> PyErr {
    let class = match &e {
        Error::InvalidArgument { .. } => "InvalidArgumentError",
        Error::NotEnoughPoints { .. } => "NotEnoughPointsError",
        Error::Degenerate(_) => "DegenerateGeometryError",
        Error::NoConsensus(_) => "NoConsensusError",
        Error::NotConverged(_) => "NotConvergedError",
        Error::Io { .. } => "FileAccessError",
    };
    raise(py, class, e.to_string())
}

/// `InvalidArgumentError("<arg>: <expected>")`, for checks made at the boundary (shape, dtype).
pub fn invalid(py: Python<'_>, arg: &str, expected: impl std::fmt::Display) -> PyErr {
    raise(py, "InvalidArgumentError", format!("{arg}: {expected}"))
}

/// `result.py_err(py)?` turns a core `Result` into a `PyResult`.
pub trait IntoPy<T> {
    fn py_err(self, py: Python<'_>) -> PyResult<T>;
}

impl<T> IntoPy<T> for camgeom::Result<T> {
    fn py_err(self, py: Python<'_>) -> PyResult<T> {
        self.map_err(|e| to_py(py, e))
    }
}
