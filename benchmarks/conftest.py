import pytest

from casadi_tyre import Tyre


@pytest.fixture(scope="session")
def complete_linear():
    tyre = Tyre(sidewall="linear", modes="complete")
    tyre.solve_static(0.03, mu=0.0)  # build once: the benchmarks time warm solves
    return tyre


@pytest.fixture(scope="session")
def complete_string():
    tyre = Tyre(sidewall="string", modes="complete")
    tyre.solve_static(0.03, mu=0.0)
    return tyre
