"""camgeom's exceptions: one base class, specific subclasses.

Bad arguments are also ``ValueError`` so that generic code catching ``ValueError`` keeps working.
"""

import re

_PROCESSING = re.compile(r"while processing '(\w+)'")


class CamgeomError(Exception):
    """Base class of every error camgeom raises on purpose."""


class InvalidArgumentError(CamgeomError, ValueError):
    """An argument has the wrong shape, dtype, length, or a non-finite or out-of-range value.

    The message starts with the argument's name. For an integer out of range, found while the
    native module converts its arguments, the name comes from the note the converter adds
    ("while processing 'seed'").
    """

    def __str__(self) -> str:
        msg = super().__str__()
        for note in getattr(self, "__notes__", ()):
            m = _PROCESSING.fullmatch(note)
            if m and not msg.startswith(m[1] + ":"):
                return f"{m[1]}: {msg}"
        return msg


class FileAccessError(CamgeomError, OSError):
    """A file could not be opened, read or written (missing, a folder, no permission, disk full).

    A file that opens but whose content is malformed raises ``InvalidArgumentError`` instead.
    """


class DegenerateGeometryError(CamgeomError):
    """The geometry does not determine the answer (collinear or coplanar points, parallel rays...)."""


class NotEnoughPointsError(DegenerateGeometryError, ValueError):
    """Fewer points than the estimator needs."""


class EstimationError(CamgeomError):
    """An estimator failed to produce a trustworthy result."""


class NoConsensusError(EstimationError):
    """A robust estimator found no model with enough inliers."""


class NotConvergedError(EstimationError):
    """An iterative method did not reach its tolerance."""


__all__ = [
    "CamgeomError",
    "InvalidArgumentError",
    "FileAccessError",
    "DegenerateGeometryError",
    "NotEnoughPointsError",
    "EstimationError",
    "NoConsensusError",
    "NotConvergedError",
]
