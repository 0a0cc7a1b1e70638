"""The time-stepped numpy reference (the paper's algorithm) against the static NLP and the event-driven run."""

import numpy as np
import pytest

from casadi_tyre import ParameterError, Tyre

from test_transient import compare_with_static


@pytest.fixture(scope="module")
def reduced():
    return Tyre(modes=200.0)


@pytest.mark.parametrize("mu, ramp", [(0.0, 0.05), (1.0, 0.3)])
def test_settled_time_stepped_equals_static(reduced, mu, ramp):
    dz, dv, dh, run = compare_with_static(reduced, mu, ramp, method="timestep")
    assert run.solver.extra["method"] == "timestep" and run.solver.extra["step_s"] < 1e-4
    assert dz <= 0.01 and dv <= 0.03 and dh <= 0.03


@pytest.mark.slow
@pytest.mark.parametrize("sidewall", ["linear", "string"])
def test_settled_time_stepped_equals_static_complete(sidewall):
    dz, dv, dh, run = compare_with_static(Tyre(sidewall=sidewall), 1.0, 0.3, method="timestep")
    assert dz <= 0.01 and dv <= 0.03


def test_independent_implementations_agree(reduced):
    """The numpy reference and the CasADi event-driven run are written separately: their load histories
    agree to the first-order error of the fixed step, and their event logs match."""
    a = reduced.run_transient(0.03, mu=1.0, method="integrator")
    b = reduced.run_transient(0.03, mu=1.0, method="timestep")
    peak = a.vertical_load_N.max()
    assert np.abs(a.vertical_load_N - b.vertical_load_N).max() <= 3e-3 * peak
    assert abs(a.final.vertical_load_N / b.final.vertical_load_N - 1) <= 1e-5
    assert a.events == b.events
    # halving the step halves the error (first order in time)
    c = reduced.run_transient(0.03, mu=1.0, method="timestep", step=b.solver.extra["step_s"] / 4)
    e_b = np.abs(a.vertical_load_N - b.vertical_load_N).max()
    e_c = np.abs(a.vertical_load_N - c.vertical_load_N).max()
    assert e_c < 0.6 * e_b


def test_time_step_must_be_stable_automatically(reduced):
    run = reduced.run_transient(0.01, hold_time=0.05, mu=0.0, method="timestep")
    assert np.all(np.isfinite(run.vertical_load_N))
    with pytest.raises(ParameterError, match="damped tread"):
        Tyre(reduced.params.with_overrides(c_tread_t=0.0, c_tread_r=0.0), modes=200.0).run_transient(
            0.01, mu=0.0, method="timestep")
