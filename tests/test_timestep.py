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
    # measured: dz 7.8e-6 (mu = 0), 1.1e-5 (mu = 1); dv 2.8e-5, 6.1e-5; dh 6e-11 (frictionless), 2.2e-2
    assert dz <= 3e-5 and dv <= 2e-4 and dh <= (0.03 if mu else 1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("sidewall", ["linear", "string"])
def test_settled_time_stepped_equals_static_complete(sidewall):
    dz, dv, dh, run = compare_with_static(Tyre(sidewall=sidewall), 1.0, 0.3, method="timestep")
    # measured (linear / string): dz 2.3e-5 / 6.4e-5, dv 5.7e-4 / 5.1e-4, dh 2.27e-2 / 1.92e-2 of the peak
    # horizontal pressure (the friction path of the 0.3 s ramp against the quasi-static increments, as in the
    # event-driven runs; the vertical pressure agrees 40x better)
    assert run.solver.extra["method"] == "timestep"
    assert dz <= 1.5e-4 and dv <= 1.5e-3 and dh <= 0.05


def test_independent_implementations_agree():
    """The numpy reference and the CasADi event-driven run are written separately: their load histories
    agree to the first-order error of the fixed step, and their event logs match.

    Strict 200 Hz cut-off (no breathing): with breathing (610 Hz) kept, the error at the automatic step
    is no longer dominated by its first-order part (measured: 17.1 N at the step, 1.42 N at a quarter,
    ratio 0.083), so the order check below would not test what it says."""
    reduced = Tyre(modes=200.0, keep_breathing=False)
    a = reduced.run_transient(0.03, mu=1.0, method="integrator")
    b = reduced.run_transient(0.03, mu=1.0, method="timestep")
    peak = a.vertical_load_N.max()
    assert np.abs(a.vertical_load_N - b.vertical_load_N).max() <= 3e-3 * peak  # measured 1.4e-3
    assert abs(a.final.vertical_load_N / b.final.vertical_load_N - 1) <= 5e-7  # measured 2.2e-7
    assert a.events == b.events
    # a quarter of the step gives a quarter of the error (first order in time; measured ratio 0.28)
    c = reduced.run_transient(0.03, mu=1.0, method="timestep", step=b.solver.extra["step_s"] / 4)
    e_b = np.abs(a.vertical_load_N - b.vertical_load_N).max()
    e_c = np.abs(a.vertical_load_N - c.vertical_load_N).max()
    assert 0.2 * e_b < e_c < 0.35 * e_b


def test_time_step_must_be_stable_automatically(reduced):
    run = reduced.run_transient(0.01, hold_time=0.05, mu=0.0, method="timestep")
    assert np.all(np.isfinite(run.vertical_load_N))
    with pytest.raises(ParameterError, match="damped tread"):
        Tyre(reduced.params.with_overrides(c_tread_t=0.0, c_tread_r=0.0), modes=200.0).run_transient(
            0.01, mu=0.0, method="timestep")
