"""The structured Newton solver (solvers/newton.py) against IPOPT on the same static problem (mu = 0).

Tolerances are the agreement measured on 2026-12-14 (these cases, 2-core machine), per sidewall, with
a margin of at most 10x; the limit is IPOPT's accuracy (its contact points sit ~1e-13 m off the road,
compl_inf_tol = 1e-12 N*m), not Newton's: the KKT residual of the Newton points is 3e-17 .. 4e-12.
"""

from __future__ import annotations

import numpy as np
import pytest

from casadi_tyre import Tyre, load_parameters
from casadi_tyre.cli import main
from casadi_tyre.errors import ParameterError, SolverError
from casadi_tyre.model import Road
from casadi_tyre.solvers import newton
from casadi_tyre.solvers.gram import TrigMap
from casadi_tyre.solvers.window import grown_half


def _tyre(sidewall: str, modes, n_nodes: int = 400) -> Tyre:
    return Tyre(load_parameters().with_overrides(n_nodes=n_nodes), sidewall=sidewall, modes=modes)


def _by_node(result) -> dict[int, float]:
    c = result.contact
    return {int(k): float(f) for k, f, on in zip(c.node, c.force_y_N, c.in_contact) if on}


def _agreement(tyre: Tyre, d: float) -> tuple:
    """(relative load difference, largest vertical pressure difference / peak, Newton result, IPOPT result)."""
    a = tyre.solve_static(d, mu=0.0, method="newton")
    b = tyre.solve_static(d, mu=0.0, method="ipopt")
    assert (a.solver.method, a.solver.status) == ("newton", newton.STATUS)
    assert b.solver.method == "ipopt"
    pa, pb = _by_node(a), _by_node(b)
    assert set(pa) == set(pb)  # the same contact set
    peak = max(pb.values())
    dp = max(abs(pa[k] - pb[k]) for k in pa) / peak
    return abs(a.vertical_load_N / b.vertical_load_N - 1), dp, a, b


def _modal_residual(tyre: Tyre, result) -> float:
    """Stationarity of the NLP at a result, with dense mode shapes (independent of the FFT maps):
    K eta - f_inflation - T^T Q_tread - Phi^T Q_string, relative to the largest inflation modal force."""
    m, c = tyre.model, result.contact
    tread = m.evaluate_tread(result.eta, c.node, np.array([c.x_m, c.y_m]))
    Q = np.where(c.in_contact, tread["Q"], 0.0)
    g = m.stiffness * result.eta - m.inflation_load - m.node_operator(c.node).T @ Q.ravel()
    if m.string is not None:
        Qs = m.string_forces(result.eta)["Q"]
        g -= m.basis.phi_r.T @ Qs[0] + m.basis.phi_t.T @ Qs[1]
    return float(np.abs(g).max() / np.abs(m.inflation_load).max())


# 30 mm, the matrix and the odd node counts. Measured largest (linear / string): relative load 8.0e-12
# (101 nodes) / 1.5e-11 (401 nodes), peak pressure 8.6e-11 (200 Hz) / 1.3e-9 (401 nodes), wheel force
# 1.2e-12 / 1.1e-11 of the load. Limits: at most 10x these.
AT_30_MM = {"linear": (5e-11, 5e-10, 1e-11), "string": (1e-10, 1e-8, 1e-10)}
MATRIX = [("linear", 200.0), ("linear", 1000.0), ("linear", "complete"), ("string", 200.0), ("string", 1000.0),
          pytest.param("string", "complete", marks=pytest.mark.slow)]


@pytest.mark.parametrize("sidewall, modes", MATRIX)
def test_newton_agrees_with_ipopt_on_the_frictionless_matrix(sidewall, modes):
    load, pressure, wheel = AT_30_MM[sidewall]
    dl, dp, a, b = _agreement(_tyre(sidewall, modes), 0.03)
    assert dl <= load and dp <= pressure
    assert np.abs(a.wheel_force_N - b.wheel_force_N).max() <= wheel * b.vertical_load_N


@pytest.mark.parametrize("sidewall", ["linear", "string"])
@pytest.mark.parametrize("n_nodes", [9, 15, 101, 401])
def test_newton_agrees_on_odd_node_counts(sidewall, n_nodes):
    """Odd node counts (9 and 15: the window covers the whole belt)."""
    load, pressure, _ = AT_30_MM[sidewall]
    dl, dp, a, _ = _agreement(_tyre(sidewall, "complete", n_nodes), 0.03)
    assert dl <= load and dp <= pressure
    assert len(a.theta_rad) == n_nodes


@pytest.mark.parametrize("n_nodes", [9, 100, 1600])
def test_window_growth_reaches_the_whole_belt_then_fails(n_nodes):
    """The window growth every solver shares (solvers/window.py grown_half): each step at least 1.5x, a
    multiple of 4 below the cap, ends at the whole belt (n_nodes - 1) // 2, where a further growth is a
    SolverError naming the case and the status."""
    cap, half, steps = (n_nodes - 1) // 2, 4, 0
    while half < cap:
        new = grown_half(half, n_nodes, "d = 1 m")
        assert new == cap or (new % 4 == 0 and new >= 1.5 * half)
        half, steps = new, steps + 1
    assert half == cap and steps <= 1 + np.log(cap / 4) / np.log(1.5)
    with pytest.raises(SolverError, match="whole belt") as info:
        grown_half(half, n_nodes, "d = 1 m", status="WindowTooSmall")
    assert (info.value.status, info.value.case) == ("WindowTooSmall", "d = 1 m")


@pytest.mark.parametrize("sidewall", ["linear", "string"])
@pytest.mark.parametrize("d", [1e-3, 1e-2, 5e-2])
def test_newton_agrees_at_several_deflections(sidewall, d):
    """f_cut = 1 kHz. Measured largest (linear / string): load 5.1e-9 (1 mm) / 1.1e-10 (1 mm), peak
    pressure 8.0e-10 / 9.4e-10 (50 mm): IPOPT's barrier weighs more on small loads."""
    load, pressure = {"linear": (5e-8, 5e-9), "string": (1e-9, 5e-9)}[sidewall]
    dl, dp, _, _ = _agreement(_tyre(sidewall, 1000.0), d)
    assert dl <= load and dp <= pressure


@pytest.mark.parametrize("sidewall", ["linear", "string"])
def test_one_element_in_contact(sidewall):
    """d = 10 um: only the element under the centre touches (its neighbours' tips are ~40 um higher).
    IPOPT's barrier leaves its contact point ~4e-13 m off the road: measured load difference 1.3e-7 N
    of 1.7 N (linear), 9.5e-9 N (string); Newton's point satisfies the stationarity to 3.1e-17 /
    2.3e-16 (dense check), IPOPT's to 1.2e-13 / 1.5e-13."""
    tyre = _tyre(sidewall, 1000.0)
    a = tyre.solve_static(1e-5, mu=0.0, method="newton")
    b = tyre.solve_static(1e-5, mu=0.0, method="ipopt")
    assert _by_node(a).keys() == _by_node(b).keys() == {0}
    load, stationarity = {"linear": (5e-7, 3e-16), "string": (5e-8, 2e-15)}[sidewall]
    assert abs(a.vertical_load_N - b.vertical_load_N) <= load
    assert _modal_residual(tyre, a) <= stationarity < _modal_residual(tyre, b)


@pytest.mark.parametrize("sidewall", ["linear", "string"])
def test_zero_deflection_is_the_inflated_state(sidewall):
    r = _tyre(sidewall, 1000.0).solve_static(0.0, mu=0.0, method="newton")
    assert r.solver.status == "no contact" and r.solver.method == "none" and r.vertical_load_N == 0.0


@pytest.mark.parametrize("sidewall, modes", [("linear", "complete"), ("string", 1000.0)])
def test_kkt_residual_of_the_newton_point(sidewall, modes):
    """The solver's own KKT check (recorded in solver.extra) and an independent one with dense mode
    shapes: stationarity in eta, no tangential force (frictionless), feasibility, F_y >= 0.
    Measured (linear complete / string 1 kHz): dense stationarity 2.8e-13 / 3.9e-12 (the solver's own
    check the same to two digits), tangential force 1.5e-15 / 1.3e-15 of the peak normal force."""
    tyre = _tyre(sidewall, modes)
    r = tyre.solve_static(0.03, mu=0.0, method="newton")
    extra = r.solver.extra
    for key in ("kkt_stationarity", "kkt_tangential", "kkt_feasibility", "kkt_normal_sign"):
        assert 0.0 <= extra[key] <= newton.KKT_RTOL
    dense = _modal_residual(tyre, r)
    assert dense <= {"linear": 2e-12, "string": 3e-11}[sidewall]
    assert extra["kkt_stationarity"] == pytest.approx(dense, rel=0.1)
    c = r.contact
    assert np.all(c.force_y_N[c.in_contact] > 0) and np.all(c.force_y_N[~c.in_contact] == 0)
    assert np.abs(c.force_x_N).max() <= 1e-14 * c.force_y_N.max()
    assert np.all(c.gap_m >= 0) and np.all(c.gap_m[c.in_contact] <= 1e-9)


def test_string_tangent_is_the_derivative_of_the_string_force():
    """``sidewall.string_tangent`` (the Newton solvers' string kernel: the angle's derivative by the
    implicit function theorem) against ``string_node``: the same potential and force (bitwise), the
    Hessian equal to AD through the angle's Newton iterations (measured 2.5e-15 relative) and to central
    differences of -Q (measured 2e-11 .. 9e-10, step 1e-7 m); NaN outside the string's domain."""
    import casadi as ca

    from casadi_tyre.model.sidewall import string_node, string_tangent

    model = _tyre("string", 1000.0).model
    kernel, ref = string_tangent(400), string_node(400)
    u, p = ca.SX.sym("u", 2), ca.SX.sym("p", ref.size1_in(1))
    ad = ca.Function("ad", [u, p], [ca.jacobian(-ref(u, p)[1], u)])
    u0 = model.inflated.u_r0
    for x in ([u0, 0.0], [u0 - 0.03, 0.004], [u0 + 0.01, -0.01], [-0.02, 0.02]):
        x = np.array(x)
        V, g, h = (np.asarray(v).ravel() for v in kernel(x, model.p))
        out = ref(x, model.p)
        assert V[0] == float(out[0]) and np.array_equal(g, -np.asarray(out[1]).ravel())
        H = np.array([[h[0], h[1]], [h[1], h[2]]])
        assert np.abs(H - np.asarray(ad(x, model.p))).max() <= 2e-14 * np.abs(H).max()
        fd = np.column_stack([-(np.asarray(ref(x + e, model.p)[1]) - np.asarray(ref(x - e, model.p)[1])).ravel() / 2e-7
                              for e in (np.array([1e-7, 0.0]), np.array([0.0, 1e-7]))])
        assert np.abs(fd - H).max() <= 5e-9 * np.abs(H).max()
    assert np.all(np.isnan(np.asarray(kernel([0.0, 0.5], model.p)[2])))


def test_fft_maps_equal_the_dense_mode_shapes():
    """TrigMap against the dense Phi products (random amplitudes and weights); measured 4.5e-14."""
    rng = np.random.default_rng(3)
    for n_nodes, modes in ((400, "complete"), (401, "complete"), (400, 200.0), (9, "complete")):
        basis = _tyre("string", modes, n_nodes).model.basis
        trig = TrigMap(basis)
        eta, W = rng.standard_normal(basis.n_modes), rng.standard_normal((3, n_nodes))
        dense = np.array([basis.phi_r @ eta, basis.phi_t @ eta, basis.phi_beta @ eta])
        adjoint = basis.phi_r.T @ W[0] + basis.phi_t.T @ W[1] + basis.phi_beta.T @ W[2]
        assert np.abs(trig.fields(eta) - dense).max() <= 5e-13 * np.abs(dense).max()
        assert np.abs(trig.adjoint(W) - adjoint).max() <= 5e-13 * np.abs(adjoint).max()


def test_parameter_change_reuses_the_compiled_kernels(monkeypatch):
    """Parameters are runtime inputs of the Newton kernels too: a tyre with other values compiles
    nothing, and its answer is bit-identical to one from freshly built kernels."""
    from casadi_tyre.solvers import clear_caches

    params = load_parameters().with_overrides(n_nodes=160)
    changed = {"P": 2.5e5, "k_tread_r": 5.0e8, "E": 9.0e9, "l_tread": 0.012, "l_string": 0.125}
    clear_caches()
    calls = []
    real = newton.compile_functions
    monkeypatch.setattr(newton, "compile_functions", lambda *a, **kw: calls.append(a[0]) or real(*a, **kw))
    first = Tyre(params, sidewall="string").solve_static(0.02, mu=0.0, method="newton")
    assert len(calls) == 1
    second = Tyre(params.with_overrides(changed), sidewall="string").solve_static(0.02, mu=0.0, method="newton")
    assert len(calls) == 1 and abs(second.vertical_load_N / first.vertical_load_N - 1) > 0.02
    clear_caches()
    fresh = Tyre(params.with_overrides(changed), sidewall="string").solve_static(0.02, mu=0.0, method="newton")
    assert len(calls) == 2 and np.array_equal(second.eta, fresh.eta)
    clear_caches()


# --- dispatch, fallback and errors -------------------------------------------------------------------

def test_auto_uses_newton_where_it_applies_and_ipopt_elsewhere():
    tyre = _tyre("linear", 1000.0)
    assert tyre.solve_static(0.02, mu=0.0).solver.method == "newton"
    assert tyre.solve_static(0.02, mu=1.0, increments=2).solver.method == "ipopt"


def test_auto_falls_back_to_ipopt_when_newton_fails(monkeypatch):
    tyre = _tyre("linear", 1000.0)
    expected = tyre.solve_static(0.02, mu=0.0, method="ipopt")

    def fail(self, w, level):
        raise SolverError("forced", status="NewtonMaxIterations", iterations=3)

    monkeypatch.setattr(newton.NewtonSolver, "_newton", fail)
    r = tyre.solve_static(0.02, mu=0.0)
    assert r.solver.method == "ipopt"
    assert r.solver.status == "Solve_Succeeded (IPOPT after Newton failed: NewtonMaxIterations)"
    assert r.vertical_load_N == expected.vertical_load_N
    assert r.to_dict()["solver"]["method"] == "ipopt"
    with pytest.raises(SolverError, match="forced") as info:
        tyre.solve_static(0.02, mu=0.0, method="newton")
    assert info.value.status == "NewtonMaxIterations" and info.value.iterations == 3


def test_an_unconverged_point_fails_the_kkt_check(monkeypatch):
    """With a loose stopping test the iterate is returned early: the KKT check rejects it (Newton alone
    raises; auto solves with IPOPT and says so)."""
    monkeypatch.setattr(newton, "GRADIENT_RTOL", 1e-3)
    tyre = _tyre("linear", 1000.0)
    with pytest.raises(SolverError, match="KKT check") as info:
        tyre.solve_static(0.02, mu=0.0, method="newton")
    assert info.value.status == "KKTCheckFailed"
    r = tyre.solve_static(0.02, mu=0.0)
    assert r.solver.method == "ipopt" and r.solver.status.endswith("(IPOPT after Newton failed: KKTCheckFailed)")


def test_newton_where_it_does_not_apply_is_a_clear_error():
    tyre = _tyre("linear", 1000.0)
    import casadi as ca

    X = ca.SX.sym("X")
    bump = Road(ca.Function("bump", [X], [1e-3 * ca.exp(-(X / 0.05) ** 2)]))
    rough = Tyre(modes=1000.0, road=bump)
    with pytest.raises(ParameterError, match="road is not flat"):
        rough.solve_static(0.02, mu=0.0, method="newton")
    assert rough.solve_static(0.02, mu=0.0).solver.method == "ipopt"  # auto: IPOPT on a profile
    with pytest.raises(ParameterError, match=r"method must be one of \('ipopt', 'newton', 'auto'\)"):
        tyre.solve_static(0.02, mu=0.0, method="newtn")
    with pytest.raises(ParameterError, match="deflection = 0.2 m is out of range"):
        tyre.solve_static(0.2, mu=0.0, method="newton")


def test_cli_method(capsys):
    code = main(["static", "--deflection", "0.02", "--f-cut", "1000", "--mu", "0", "--method", "newton", "--json"])
    import json

    data = json.loads(capsys.readouterr().out)
    assert code in (0, None) and data["solver"]["method"] == "newton" and data["solver"]["status"] == newton.STATUS
    with pytest.raises(SystemExit) as info:
        main(["static", "--deflection", "0.02", "--method", "fast"])
    assert info.value.code == 2
    assert "invalid choice: 'fast'" in capsys.readouterr().err
    code = main(["static", "--deflection", "0.02", "--f-cut", "1000", "--mu", "1", "--method", "newton"])
    assert code in (0, None) and "exact friction path Path_Converged" in capsys.readouterr().out  # mu > 0
    code = main(["static", "--deflection", "0.02", "--f-cut", "1000", "--mu", "1", "--method", "newton",
                 "--static-correction", "--sidewall", "string"])
    # the string sidewall's corrected model on the exact friction path (solvers/friction_corrected.py)
    assert code in (0, None) and "exact friction path Path_Converged" in capsys.readouterr().out
