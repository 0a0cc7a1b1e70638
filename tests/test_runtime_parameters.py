"""Parameters as runtime inputs: one build (and one compiled library) serves every parameter set.

Each check pairs a reuse with an independent construction: the run that reuses functions built for
another parameter set must equal, bit for bit, a run whose functions were built from scratch for its
own parameters (caches cleared). And the parameter input is live: derivatives with respect to it
match closed forms written out here in numpy.
"""

import math

import casadi as ca
import numpy as np
import pytest

from casadi_tyre import Tyre, codegen, load_parameters
from casadi_tyre.model.sidewall import string_node
from casadi_tyre.model.symbols import CONTINUOUS, parameter_vector
from casadi_tyre.model.tread import tread_element
from casadi_tyre.solvers import clear_caches as clear_structural_caches
from casadi_tyre.solvers import stepper, transient

#: a radial-only reduced model (the explicit list keeps the structure fixed while parameters move the
#: frequencies; a cut-off could select other modes)
MODES = [(0, "tangential")] + [(n, "radial") for n in range(1, 9)]
CHANGED = {"P": 2.5e5, "k_tread_r": 5.0e8, "beta": 2.0e-4, "E": 9.0e9, "l_tread": 0.012}


@pytest.fixture
def counting(monkeypatch, tmp_path):
    """A fresh compile cache and a counter of the code-generation calls of the transient paths."""
    monkeypatch.setenv("CASADI_TYRE_CACHE", str(tmp_path))
    calls = []
    real = codegen.compile_functions

    def counted(*args, **kw):
        calls.append(args[0])
        return real(*args, **kw)

    monkeypatch.setattr(transient, "compile_functions", counted)
    monkeypatch.setattr(stepper, "compile_functions", counted)
    clear_structural_caches()
    yield calls
    clear_structural_caches()


def _run(tyre, **options):
    return tyre.run_transient(0.01, ramp_time=0.01, hold_time=0.01, mu=1.0, **options)


@pytest.mark.parametrize("sidewall", ["linear", "string"])
def test_integrator_reused_after_parameter_change(counting, sidewall):
    first = _run(Tyre(sidewall=sidewall, modes=MODES), method="integrator")
    # the integrator, and the window check's free tips (after the run)
    assert counting == [f"transient_{sidewall}", "free_tips_400"] and first.solver.extra["compile_time_s"] > 0
    changed = Tyre(sidewall=sidewall, modes=MODES, overrides=CHANGED)
    second = _run(changed, method="integrator")
    assert counting == [f"transient_{sidewall}", "free_tips_400"]  # no new code generated
    assert second.to_dict()["integrator"]["compile_time_s"] == 0.0
    assert second.solver.extra["compiled"] is True
    # the new parameters took effect: a stiffer tread under more pressure carries a different load
    assert abs(second.final.vertical_load_N / first.final.vertical_load_N - 1) > 0.02
    # independent construction: functions built from scratch for the changed tyre (virtual machine)
    clear_structural_caches()
    fresh = _run(Tyre(sidewall=sidewall, modes=MODES, overrides=CHANGED), method="integrator", compile=False)
    assert np.array_equal(second.vertical_load_N, fresh.vertical_load_N)
    assert np.array_equal(second.eta, fresh.eta)


def test_stepper_reused_after_parameter_change(counting):
    params = load_parameters().with_overrides(n_nodes=80)  # complete model of 82 modes: stiff, stepper
    first = _run(Tyre(params), method="stepper")
    assert counting == ["stepper_linear", "free_tips_80"]
    second = _run(Tyre(params.with_overrides(CHANGED)), method="stepper")
    assert counting == ["stepper_linear", "free_tips_80"] and second.solver.extra["compile_time_s"] == 0.0
    assert abs(second.final.vertical_load_N / first.final.vertical_load_N - 1) > 0.02
    clear_structural_caches()
    fresh = _run(Tyre(params.with_overrides(CHANGED)), method="stepper", compile=False)
    assert np.array_equal(second.vertical_load_N, fresh.vertical_load_N)


@pytest.mark.parametrize("sidewall, mu", [("linear", 0.0), ("linear", 1.0), ("string", 0.0)])
def test_static_nlp_reused_after_parameter_change(monkeypatch, sidewall, mu):
    params = load_parameters().with_overrides(n_nodes=160)
    clear_structural_caches()
    built = []
    real = ca.nlpsol
    monkeypatch.setattr(ca, "nlpsol", lambda *a, **kw: built.append(a[0]) or real(*a, **kw))
    first = Tyre(params, sidewall=sidewall).solve_static(0.02, mu=mu, method="ipopt")
    n_built = len(built)
    assert n_built >= 1
    second = Tyre(params.with_overrides(CHANGED), sidewall=sidewall).solve_static(0.02, mu=mu, method="ipopt")
    assert len(built) == n_built  # every NLP of the changed tyre was one already built
    assert abs(second.vertical_load_N / first.vertical_load_N - 1) > 0.02
    clear_structural_caches()
    fresh = Tyre(params.with_overrides(CHANGED), sidewall=sidewall).solve_static(0.02, mu=mu, method="ipopt")
    assert len(built) > n_built
    assert np.array_equal(second.contact.force_y_N, fresh.contact.force_y_N)
    assert np.array_equal(second.eta, fresh.eta)
    clear_structural_caches()


def _unit(angle):
    return np.array([math.sin(angle), -math.cos(angle)]), np.array([math.cos(angle), math.sin(angle)])


def test_tread_kernel_derivative_in_its_parameter_input(params):
    """dF/dk_tread_r = b ds (delta . n) n and dF/dc_tread_t = b ds (delta_dot . t) t (the force law is
    linear in each), written out in numpy, against CasADi AD through the input p."""
    kernel = tread_element(params.n_nodes)
    p = ca.SX.sym("p", len(CONTINUOUS))
    theta, z, zdot = 0.05, np.array([-2e-3, 4e-4, 0.01]), np.array([0.1, -0.05, 0.3])
    c, cdot = np.array([0.02, -0.31]), np.array([0.2, 0.0])
    F = kernel(theta, z, zdot, c, cdot, p)[0]
    J = np.asarray(ca.Function("J", [p], [ca.jacobian(F, p)])(parameter_vector(params)))
    e_r, e_t = _unit(theta)
    n_, t_ = _unit(theta + z[2])
    r = (params.R + z[0]) * e_r + z[1] * e_t
    delta = c - (r + params.l_tread * n_)
    delta_dot = cdot - (zdot[0] * e_r + zdot[1] * e_t + params.l_tread * zdot[2] * t_)
    area = params.b * params.ds
    np.testing.assert_allclose(J[:, CONTINUOUS.index("k_tread_r")], area * (delta @ n_) * n_, rtol=1e-12)
    np.testing.assert_allclose(J[:, CONTINUOUS.index("c_tread_t")], area * (delta_dot @ t_) * t_, rtol=1e-12)


def test_string_kernel_derivative_in_pressure(params):
    """The string pull is proportional to the inflation pressure (T = P r): dF_s/dP = F_s / P."""
    kernel = string_node(params.n_nodes)
    p = ca.SX.sym("p", len(CONTINUOUS))
    F_s = kernel(ca.DM([-3e-3, 1e-3]), p)[4]
    f = ca.Function("f", [p], [F_s, ca.gradient(F_s, p)])
    value, grad = (np.asarray(v).ravel() for v in f(parameter_vector(params)))
    assert value[0] > 0
    assert grad[CONTINUOUS.index("P")] == pytest.approx(value[0] / params.P, rel=1e-12)
