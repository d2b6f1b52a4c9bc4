//! The one error type of the core. Each variant maps to one Python exception class.

/// Everything that can go wrong in camgeom.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// An argument is malformed: wrong length, non-finite, out of range, not a rotation...
    /// `arg` names the argument as the caller sees it; `expected` says what was expected and what
    /// was given.
    #[error("{arg}: {expected}")]
    InvalidArgument { arg: String, expected: String },
    /// Too few points for the estimator to be determined.
    #[error("{what} needs at least {needed} points, got {got}")]
    NotEnoughPoints { what: String, needed: usize, got: usize },
    /// The geometry does not determine the answer (collinear points, coplanar points for DLT,
    /// parallel rays, singular matrix...).
    #[error("degenerate configuration: {0}")]
    Degenerate(String),
    /// A robust estimator found no model supported by enough inliers.
    #[error("no consensus: {0}")]
    NoConsensus(String),
    /// An iterative method did not reach its tolerance.
    #[error("did not converge: {0}")]
    NotConverged(String),
    /// A file could not be opened, read or written (missing, a folder, no permission, disk
    /// full). A file whose content is malformed is an [`Error::InvalidArgument`] instead.
    #[error("{path}: {message}")]
    Io { path: String, message: String },
}

pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// `Error::InvalidArgument` with the argument's name and what was expected.
    pub fn invalid(arg: impl Into<String>, expected: impl Into<String>) -> Self {
        Error::InvalidArgument { arg: arg.into(), expected: expected.into() }
    }
    pub fn not_enough(what: impl Into<String>, needed: usize, got: usize) -> Self {
        Error::NotEnoughPoints { what: what.into(), needed, got }
    }
    pub fn degenerate(msg: impl Into<String>) -> Self {
        Error::Degenerate(msg.into())
    }
    /// The same error, with an argument named `from` called `to`: for a front end whose option
    /// has another name than the core's (e.g. PnP's `max_trials` for RANSAC's `max_iterations`).
    pub fn renamed(self, from: &str, to: &str) -> Self {
        match self {
            Error::InvalidArgument { arg, expected } if arg == from => Error::InvalidArgument { arg: to.into(), expected },
            e => e,
        }
    }
}

/// Refuse a non-finite scalar parameter.
pub fn check_finite(arg: &str, value: f64) -> Result<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(Error::invalid(arg, format!("expected a finite number, got {value}")))
    }
}

/// Largest coordinate magnitude the estimators accept: their design matrices multiply two
/// coordinates (and normalisations square them), which stays finite up to about 1e154; beyond
/// that the arithmetic overflows to inf and an answer would be NaN or wrong.
pub const MAX_COORDINATE: f64 = 1e150;

/// Refuse points with a coordinate that is non-finite or larger in magnitude than
/// [`MAX_COORDINATE`], naming the first offending row.
pub fn check_bounded_points<const D: usize>(arg: &str, points: &[[f64; D]]) -> Result<()> {
    check_finite_points(arg, points)?;
    match points.iter().position(|p| p.iter().any(|v| v.abs() > MAX_COORDINATE)) {
        None => Ok(()),
        Some(i) => Err(Error::invalid(
            arg,
            format!("expected coordinates of magnitude at most {MAX_COORDINATE:e} (larger ones overflow), row {i} is {:?}", points[i]),
        )),
    }
}

/// Refuse points with a non-finite coordinate, naming the first offending row.
pub fn check_finite_points<const D: usize>(arg: &str, points: &[[f64; D]]) -> Result<()> {
    match points.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
        None => Ok(()),
        Some(i) => Err(Error::invalid(arg, format!("expected finite coordinates, row {i} is {:?}", points[i]))),
    }
}
