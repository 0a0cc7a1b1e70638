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


@pytest.fixture
def capture_build(monkeypatch):
    """``capture_build(module)`` patches a stepper module's ``_result`` so that a run also rebuilds its
    result from the output states with ``TransientResult.build`` (the integrator path's post-processing,
    the hybrid model's output Functions); returns the dict that receives it under "build"."""
    import numpy as np

    from casadi_tyre.results import TransientResult

    def patch(module):
        seen = {}
        original = module._result

        def capture(st, grid, outputs, par, stats, scenario, mu, snapshot_times):
            result = original(st, grid, outputs, par, stats, scenario, mu, snapshot_times)
            states = np.array([o[0] for o in outputs]).T
            seen["build"] = TransientResult.build(st.h.model, st.h, grid, states, par, stats, scenario, mu,
                                                  snapshot_times)
            return result

        monkeypatch.setattr(module, "_result", capture)
        return seen

    return patch
