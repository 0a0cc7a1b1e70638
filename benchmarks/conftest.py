import atexit
import os
import shutil
import tempfile

import pytest

# Compiled code goes to a temporary cache of this benchmark session (compiled in the untimed first
# calls), never into the user's real cache; CASADI_TYRE_TEST_CACHE names a persistent folder instead.
_CACHE = os.environ.get("CASADI_TYRE_TEST_CACHE") or tempfile.mkdtemp(prefix="casadi_tyre_bench_cache_")
if not os.environ.get("CASADI_TYRE_TEST_CACHE"):
    atexit.register(shutil.rmtree, _CACHE, True)
os.environ["CASADI_TYRE_CACHE"] = _CACHE

from casadi_tyre import Tyre  # noqa: E402


@pytest.fixture(scope="session")
def complete_linear():
    tyre = Tyre(sidewall="linear", modes="complete")
    for method in ("ipopt", "newton"):  # build once: the benchmarks time warm solves
        tyre.solve_static(0.03, mu=0.0, method=method)
    return tyre


@pytest.fixture(scope="session")
def complete_string():
    tyre = Tyre(sidewall="string", modes="complete")
    for method in ("ipopt", "newton"):
        tyre.solve_static(0.03, mu=0.0, method=method)
    return tyre
