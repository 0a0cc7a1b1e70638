import atexit
import os
import shutil
import tempfile

import pytest

# Compiled code goes to a temporary cache of this test session, never into the user's real cache
# (~/.cache/casadi_tyre). Set before casadi_tyre is imported, so that every Tyre of every test (and every
# subprocess) sees it. CASADI_TYRE_TEST_CACHE names a persistent folder instead (e.g. a CI cache).
_CACHE = os.environ.get("CASADI_TYRE_TEST_CACHE") or tempfile.mkdtemp(prefix="casadi_tyre_test_cache_")
if not os.environ.get("CASADI_TYRE_TEST_CACHE"):
    atexit.register(shutil.rmtree, _CACHE, True)
os.environ["CASADI_TYRE_CACHE"] = _CACHE

from casadi_tyre import load_parameters  # noqa: E402


@pytest.fixture(scope="session")
def params():
    """The default parameter set, tsotras2009."""
    return load_parameters()


@pytest.fixture(scope="session")
def session_cache():
    """The compiled-code cache folder of this test session."""
    return _CACHE
