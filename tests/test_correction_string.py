"""The string sidewall's corrected model (docs/MODEL.md 2.3) on the structured solvers: the frictionless Newton
solver (solvers/newton_corrected.py with solvers/newton_corrected_string.py) and the exact friction path
(solvers/friction_corrected.py).

The reference is IPOPT on the corrected string model's own NLP (solvers/static_nlp.py with the residual
coordinates and the strings' remainder, solvers/residual.py): the same equations, another algorithm and
another code for the energy, its derivatives and the search. With friction IPOPT follows the incremental
path with its increments ending at the exact path's events. The wheel-force balance is the corrected
model's own (StaticCorrection.wheel_force: the derivative of its sidewall energy under a rigid translation),
which the summed contact forces match only at a stationary point.
"""

import casadi as ca
import pytest

from casadi_tyre import ParameterError, Road, Tyre

from test_correction import pressure_error


@pytest.fixture(scope="module")
def corrected():
    return {modes: Tyre(sidewall="string", modes=modes, static_correction=True) for modes in (200.0, 1000.0)}


@pytest.mark.parametrize("deflection", [0.01, 0.03, 0.05])
@pytest.mark.parametrize("modes", [200.0, 1000.0])
def test_corrected_string_newton_solves_the_corrected_nlp(corrected, modes, deflection):
    tyre = corrected[modes]
    r = tyre.solve_static(deflection, mu=0.0, method="newton")
    ref = tyre.solve_static(deflection, mu=0.0, method="ipopt")
    assert (r.solver.method, ref.solver.method) == ("newton-corrected", "ipopt")
    assert r.contact.in_contact.tolist() == ref.contact.in_contact.tolist()
    # measured (400 nodes) 7.2e-13 .. 1.1e-11 of the load, 8.3e-13 .. 9.4e-10 of the peak pressure (IPOPT's tolerance)
    assert r.vertical_load_N == pytest.approx(ref.vertical_load_N, rel=5e-11)
    assert pressure_error(r, ref) <= 5e-9
    # its KKT check with the original kernels: measured stationarity <= 1.5e-12, |F_x| / peak <= 1.5e-14
    e = r.solver.extra
    assert e["kkt_stationarity"] <= 1e-11 and e["kkt_tangential"] <= 1e-13
    assert e["kkt_feasibility"] == 0.0 and e["kkt_normal_sign"] == 0.0
    # the corrected model's own wheel force: measured |balance| <= 4.8e-12 of the load (IPOPT's <= 2.4e-12)
    assert abs(r.force_balance_N[1]) <= 3e-11 * r.vertical_load_N
    assert abs(r.force_balance_N[0]) <= 3e-11 * r.vertical_load_N
    assert r.solver.iterations <= 10  # measured 4-6


def _friction_case(tyre, deflection):
    r = tyre.solve_static(deflection, mu=1.0, method="newton")
    assert r.solver.method == "newton-path"
    ref = tyre.static_solver(method="ipopt", friction_tol=1e-8).solve(deflection, 1.0,
                                                                      breakpoints=r.solver.extra["breakpoints_m"])
    assert ref.solver.method == "ipopt"
    assert list(r.contact.state) == list(ref.contact.state)
    # measured (200 Hz and 1 kHz, 10-50 mm) 2.7e-10 .. 1.6e-9 of the load, 5.3e-9 .. 1.5e-8 of the peak p_y,
    # 2.2e-7 .. 6.1e-7 of the peak p_x: IPOPT's friction fixed point stops at 1e-8 of the friction bound
    assert r.vertical_load_N == pytest.approx(ref.vertical_load_N, rel=1e-8)
    assert pressure_error(r, ref) <= 6e-8
    assert pressure_error(r, ref, "pressure_horizontal_Pa") <= 3e-6
    # measured |balance| <= 8.0e-14 of the load; KKT stationarity <= 2.5e-13, the cone and slip law exact
    assert abs(r.force_balance_N[1]) <= 5e-13 * r.vertical_load_N
    assert abs(r.force_balance_N[0]) <= 5e-13 * r.vertical_load_N
    e = r.solver.extra
    assert e["kkt_stationarity"] <= 1e-12 and e["kkt_cone"] == 0.0 and e["kkt_slip_law"] == 0.0
    assert e["events"] >= 10  # measured 17 (10 mm) .. 53 (50 mm): the path is followed event by event


def test_corrected_string_friction_path_solves_the_corrected_nlp(corrected):
    _friction_case(corrected[200.0], 0.01)


@pytest.mark.slow
@pytest.mark.parametrize("modes,deflection", [(200.0, 0.03), (200.0, 0.05), (1000.0, 0.01), (1000.0, 0.03),
                                              (1000.0, 0.05)])
def test_corrected_string_friction_path_solves_the_corrected_nlp_slow(corrected, modes, deflection):
    _friction_case(corrected[modes], deflection)


def test_corrected_string_structured_solvers_scope():
    """Where the closed-form contact point does not exist (a road profile) method='newton' names why, for
    Newton and for the friction path; method='auto' solves the corrected string NLP with IPOPT."""
    X = ca.SX.sym("X")
    bump = Road(ca.Function("bump", [X], [1e-3 * ca.exp(-(X / 0.05) ** 2)]))
    tyre = Tyre(sidewall="string", modes=200.0, static_correction=True, road=bump)
    with pytest.raises(ParameterError, match="method = 'newton' does not apply: the road is not flat"):
        tyre.solve_static(0.01, mu=0.0, method="newton")
    with pytest.raises(ParameterError, match=r"\(the exact friction path\) does not apply: the road is not flat"):
        tyre.solve_static(0.01, mu=1.0, method="newton")
    assert tyre.solve_static(0.01, mu=0.0).solver.method == "ipopt"
