import pytest

from casadi_tyre import load_parameters


@pytest.fixture(scope="session")
def params():
    """The default parameter set, tsotras2009."""
    return load_parameters()
