"""Exact static sensitivities (issue 13, item 1) against central finite differences.

Tyre: not the default (n_nodes 120, R 0.31 m, P 2.2 bar, k_r 1.2e6, k_theta 0.8e6), d = 20 mm, mu = 0,
both sidewalls. FD: central differences with Richardson extrapolation, (4 D(h/2) - D(h)) / 3, step
h = 1e-3 of the parameter value (1e-5 m for the deflection), solver tolerance 1e-12; every FD solve must
have the contact set of the base solution (asserted), so the derivative compared is that of one smooth
branch. Tolerance: 1e-5 relative, with a floor for parameters of negligible influence: the error allowed
is 1e-5 * max(|dF/dp|, 1e-3 * F / p) (an elasticity (p/F) dF/dp below 1e-3, e.g. k_tread_t's 3e-5,
moves the load by less than the solver's round-off over a usable FD step).
"""

import numpy as np
import pytest

from casadi_tyre import ParameterError, Tyre, load_parameters
from casadi_tyre.identification import static_sensitivities

OVER = dict(n_nodes=120, R=0.31, P=2.2e5, k_r=1.2e6, k_theta=0.8e6)
D = 0.02
NAMES = {"linear": ["E", "d", "R", "b", "P", "k_r", "k_theta", "l_tread", "k_tread_r", "k_tread_t", "deflection"],
         "string": ["E", "d", "R", "b", "P", "k_theta", "R_w", "l_string", "l_tread", "k_tread_r", "deflection"]}


def _solve(params, sidewall, d=D):
    return Tyre(params, sidewall=sidewall).static_solver(tol=1e-12).solve(d, mu=0.0)


def _fd(base, sidewall, name, reference):
    """Richardson-extrapolated central difference of (load, wheel force Y, pressures) w.r.t. ``name``."""
    def outputs(delta):
        if name == "deflection":
            r = _solve(base, sidewall, D + delta)
        else:
            r = _solve(base.with_overrides({name: base[name] + delta}), sidewall)
        c = r.contact
        assert np.array_equal(c.node[c.in_contact], reference), f"contact set changed in the FD solve of {name}"
        return np.r_[r.vertical_load_N, r.wheel_force_N[1], c.pressure_vertical_Pa[c.in_contact]]

    h = 1e-5 if name == "deflection" else 1e-3 * base[name]
    diff = lambda s: (outputs(s) - outputs(-s)) / (2 * s)  # noqa: E731
    return (4 * diff(h / 2) - diff(h)) / 3


@pytest.fixture(scope="module", params=["linear", "string"])
def case(request):
    base = load_parameters().with_overrides(OVER)
    result = _solve(base, request.param)
    tyre = Tyre(base, sidewall=request.param)
    sens = static_sensitivities(tyre.model, result, NAMES[request.param])
    return request.param, base, result, sens


def test_formulation_is_the_solvers_equilibrium(case):
    """The harmonic-coordinate residual at the solver's solution is at round-off (N)."""
    _, _, result, sens = case
    assert sens.residual_N < 1e-6 * result.vertical_load_N


@pytest.mark.parametrize("index", range(11))
def test_against_finite_differences(case, index):
    sidewall, base, result, sens = case
    name = NAMES[sidewall][index]
    c = result.contact
    reference = c.node[c.in_contact]
    fd = _fd(base, sidewall, name, reference)
    load, wheel, pressure = sens["vertical_load_N"][name], sens["wheel_force_N"][name][1], sens["pressure_vertical_Pa"][name]
    scale = result.vertical_load_N / (D if name == "deflection" else base[name])
    assert abs(fd[0] - load) <= 1e-5 * max(abs(load), 1e-3 * scale), (name, fd[0], load)
    assert abs(fd[1] - wheel) <= 1e-5 * max(abs(wheel), 1e-3 * scale), (name, fd[1], wheel)
    # profiles: away from the contact edges (the two outermost elements each side), 1e-4 of the peak
    inner = slice(2, -2)
    peak = np.max(np.abs(pressure))
    assert np.max(np.abs(fd[2:][inner] - pressure[inner])) <= 1e-4 * peak, name


def test_tangent_stiffness_and_json(case):
    sidewall, base, result, sens = case
    data = sens.to_dict()
    assert set(data["vertical_load_N"]) == set(NAMES[sidewall])
    assert len(data["u_r_m"]["P"]) == base.n_nodes
    assert len(data["pressure_vertical_Pa"]["k_tread_r"]) == int(result.contact.in_contact.sum())
    assert data["vertical_load_N"]["deflection"] > 0


def test_parameters_without_static_effect_are_zero():
    tyre = Tyre(overrides=OVER)
    r = tyre.solve_static(D, mu=0.0, sensitivities=["rho", "beta", "c_tread_r", "c_tread_t", "l_string", "R_w"])
    for name in ("rho", "beta", "c_tread_r", "c_tread_t", "l_string", "R_w"):  # linear: no string
        assert r.sensitivities["vertical_load_N"][name] == 0.0
    assert "sensitivities" in r.to_dict()


def test_bad_requests():
    tyre = Tyre(overrides=OVER)
    with pytest.raises(ParameterError, match="path"):
        tyre.solve_static(D, mu=0.5, sensitivities=["k_r"])
    with pytest.raises(ParameterError, match="'mu' is not defined"):
        tyre.solve_static(D, mu=0.0, sensitivities=["mu"])
    with pytest.raises(ParameterError, match="n_nodes"):
        tyre.solve_static(D, mu=0.0, sensitivities=["n_nodes"])
    with pytest.raises(ParameterError, match="unknown sensitivity parameter 'kr'"):
        tyre.solve_static(D, mu=0.0, sensitivities=["kr"])
    with pytest.raises(ParameterError, match="complete model"):
        Tyre(overrides=OVER, modes=1000.0).solve_static(D, mu=0.0, sensitivities=["k_r"])


def test_no_contact_gives_inflation_derivatives():
    tyre = Tyre(overrides=OVER)
    r = tyre.solve_static(0.0, mu=0.0, sensitivities=["P", "deflection"])
    assert r.sensitivities["vertical_load_N"]["P"] == 0.0
    # linear: u_r0 = P b R^2 / (K + k_r R^2) -> d u_r0 / dP = u_r0 / P
    assert r.sensitivities["u_r0_m"]["P"] == pytest.approx(r.inflation.u_r0 / OVER["P"], rel=1e-12)


def test_woodbury_solve_equals_the_dense_solve():
    """The linear sidewall's IFT system solved by elimination + Woodbury (_solve_linear) against
    numpy's dense solve of the assembled matrix, on random data of the same structure: 2 x 2 SPD ring
    blocks, element Hessians of rank 3 in [z; X_c] plus a positive X_c entry (measured: 1.1e-13)."""
    from casadi_tyre.identification.sensitivity import _solve_linear

    rng = np.random.default_rng(3)
    nq, na, k = 42, 5, 7
    A = np.zeros((nq, nq))
    for i in range(0, nq, 2):
        m = rng.normal(size=(2, 2))
        A[i:i + 2, i:i + 2] = m @ m.T + 0.5 * np.eye(2)
    Tz = [rng.normal(size=(na, nq)) for _ in range(3)]
    Hv = np.zeros((na, 4, 4))
    for e in range(na):
        g = rng.normal(size=(4, 3))
        Hv[e] = g @ g.T + np.diag([0, 0, 0, 1.0])
    H = np.zeros((nq + na, nq + na))
    H[:nq, :nq] = A
    for f in range(3):
        for h in range(3):
            H[:nq, :nq] += (Tz[f].T * Hv[:, f, h]) @ Tz[h]
        H[:nq, nq:] += Tz[f].T * Hv[:, f, 3]
        H[nq:, :nq] += (Tz[f].T * Hv[:, 3, f]).T
    H[nq:, nq:] = np.diag(Hv[:, 3, 3])
    B = rng.normal(size=(nq + na, k))
    X = _solve_linear(A, Tz, Hv, B)
    np.testing.assert_allclose(X, np.linalg.solve(H, B), rtol=0, atol=1e-12 * np.abs(X).max())
