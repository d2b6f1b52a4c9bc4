import camgeom
from camgeom import errors


def test_version_is_the_crate_version():
    assert camgeom.__version__ == "0.1.0"


def test_error_hierarchy():
    assert issubclass(errors.InvalidArgumentError, ValueError)
    assert issubclass(errors.InvalidArgumentError, errors.CamgeomError)
    assert issubclass(errors.NotEnoughPointsError, errors.DegenerateGeometryError)
    assert issubclass(errors.NoConsensusError, errors.EstimationError)
    assert not issubclass(errors.DegenerateGeometryError, ValueError)
