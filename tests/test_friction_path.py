"""The exact quasi-static friction path (solvers/friction_path.py), each against an independent fact:
the IPOPT incremental path (its own NLPs and Tresca fixed point) with its increments at the path's
events, the convergence of uniform IPOPT increments, the mu limits, symmetry, Coulomb's law and the
global force balance."""

import numpy as np
import pytest

from casadi_tyre import Tyre
from casadi_tyre.errors import ParameterError, SolverError
from casadi_tyre.solvers import friction_path

D = 0.03
_TYRES: dict = {}


def _tyre(sidewall="linear", modes=1000.0) -> Tyre:
    key = (sidewall, modes)
    if key not in _TYRES:
        _TYRES[key] = Tyre(sidewall=sidewall, modes=modes)
    return _TYRES[key]


def _sorted(result):
    c = result.contact
    order = np.argsort(c.node)
    return c.node[order], c.force_x_N[order], c.force_y_N[order], c.state[order]


def _difference(a, b) -> dict:
    """Relative load difference, pressure differences over a's peak vertical pressure, differing states."""
    na, fxa, fya, sa = _sorted(a)
    nb, fxb, fyb, sb = _sorted(b)
    assert np.array_equal(na, nb)
    peak = fya.max()
    return {"load": abs(a.vertical_load_N / b.vertical_load_N - 1), "p_y": np.abs(fya - fyb).max() / peak,
            "p_x": np.abs(fxa - fxb).max() / peak, "states": int((sa != sb).sum())}


def _at_breakpoints(tyre, path, mu):
    """IPOPT's incremental path with its increments ending at the exact path's events. Its friction
    fixed point stops at 1e-8 of the largest friction bound (the default 1e-10 is below IPOPT's own
    resolution at an increment that ends on the cone: measured stall at 3e-7 N of ~40 N)."""
    solver = tyre.static_solver(method="ipopt", friction_tol=1e-8)
    return solver.solve(D, mu, breakpoints=path.solver.extra["breakpoints_m"])


# --- the exact path against IPOPT at its breakpoints ----------------------------------------------------

slow = pytest.mark.slow
#: (sidewall, modes, mu): the 12-case matrix; mu = 0 compares the frictionless Newton solver and IPOPT.
MATRIX = [pytest.param(s, m, mu, marks=[slow] if (s == "string" or m == "complete") and mu > 0 else [],
                       id=f"{s}-{m}-mu{mu:g}")
          for s in ("linear", "string") for m in ("complete", 1000.0, 200.0) for mu in (0.0, 1.0)]


@pytest.mark.parametrize("sidewall, modes, mu", MATRIX)
def test_exact_path_matches_ipopt_at_its_breakpoints(sidewall, modes, mu):
    tyre = _tyre(sidewall, modes)
    a = tyre.solve_static(D, mu=mu)
    if mu == 0:
        assert a.solver.method == "newton"
        b = tyre.solve_static(D, mu=0.0, method="ipopt")
    else:
        assert (a.solver.method, a.solver.status) == ("newton-path", "Path_Converged")
        assert a.solver.extra["events"] >= a.solver.increments == len(a.solver.extra["breakpoints_m"])
        b = _at_breakpoints(tyre, a, mu)
        assert b.solver.method == "ipopt" and b.solver.increments == a.solver.increments
    diff = _difference(a, b)
    assert diff["states"] == 0
    if mu == 0:  # measured: largest load 1.1e-11, p_y 1.2e-9 of the peak (string, complete)
        assert diff["load"] <= 1e-10 and diff["p_y"] <= 1e-8 and diff["p_x"] <= 1e-12
    else:  # measured: largest load 5.1e-10, p_y 1.3e-8, p_x 6.9e-8 of the peak (string, complete)
        assert diff["load"] <= 5e-9 and diff["p_y"] <= 1e-7 and diff["p_x"] <= 5e-7


def test_slip_events_match_ipopt_at_breakpoints():
    """mu = 0.1: edges slip, and slipping elements re-stick when a neighbour touches down (the slip rate
    jumps negative): stick -> slip and slip -> stick events on the path, reproduced by IPOPT."""
    tyre = _tyre("linear", 1000.0)
    a = tyre.solve_static(D, mu=0.1)
    ex = a.solver.extra
    assert ex["stick_slip"] > 0 and ex["slip_stick"] > 0 and ex["touch_down"] > 0
    diff = _difference(a, _at_breakpoints(tyre, a, 0.1))
    # measured (1 kHz): load 1.7e-10, p_y 4.3e-9, p_x 2.2e-8 of the peak, identical states (22 stick -> slip,
    # 14 slip -> stick, 39 touch-downs); complete model: 2.0e-10, 5.4e-9, 3.4e-8
    assert diff["states"] == 0 and diff["load"] <= 2e-9 and diff["p_y"] <= 4e-8 and diff["p_x"] <= 2e-7


# --- uniform increments converge to the exact path --------------------------------------------------------

def _px_error(path, uniform) -> float:
    """Largest p_x difference over the peak |p_x| of the exact path."""
    _, fxa, _, _ = _sorted(path)
    _, fxb, _, _ = _sorted(uniform)
    return float(np.abs(fxa - fxb).max() / np.abs(fxa).max())


def test_uniform_increments_converge_to_the_exact_path():
    tyre = _tyre("linear", 1000.0)
    path = tyre.solve_static(D, mu=1.0)
    errors = [_px_error(path, tyre.solve_static(D, mu=1.0, increments=k)) for k in (12, 50)]
    # measured (1 kHz): 2.53 % (12), 0.34 % (50) of the peak |p_x|: 7.5x for 4.2x the increments
    assert errors[1] < errors[0] / 4
    assert errors[0] <= 0.05 and errors[1] <= 0.006


@slow
def test_uniform_increments_converge_to_the_exact_path_complete():
    tyre = _tyre("linear", "complete")
    path = tyre.solve_static(D, mu=1.0)
    errors = [_px_error(path, tyre.solve_static(D, mu=1.0, increments=k)) for k in (12, 50, 200, 400)]
    # measured: 2.71 %, 0.41 %, 0.118 %, 0.033 % of the peak |p_x| (12, 50, 200, 400 increments; load
    # 7.4e-6, 2.5e-6, 4.8e-7, 2.3e-7; IPOPT 2.8 s, 5.1 s, 10.9 s, 23.2 s at load average 4.6)
    assert all(b < a for a, b in zip(errors, errors[1:]))
    assert errors[0] <= 0.03 and errors[-1] <= 1e-3  # the 0.2 % of peak at the finest


# --- limits, symmetry, Coulomb's law, balance -----------------------------------------------------------

def test_large_mu_sticks_everywhere_and_does_not_depend_on_mu():
    """Without slip events the path depends only on the touch-down anchors, not on mu."""
    tyre = _tyre("linear", 1000.0)
    a, b = tyre.solve_static(D, mu=1.5), tyre.solve_static(D, mu=5.0)
    for r in (a, b):
        assert r.solver.extra["stick_slip"] == 0 and set(r.contact.state[r.contact.in_contact]) == {"stick"}
    diff = _difference(a, b)
    assert diff["load"] <= 1e-15 and diff["p_x"] <= 1e-15  # the same path (measured 0: bit-identical)


def test_small_mu_tends_to_the_frictionless_solution():
    """mu -> 0: the frictional path tends to the frictionless (Newton) equilibrium, the difference
    proportional to mu (the tangential forces are bounded by mu F_n)."""
    tyre = _tyre("linear", 1000.0)
    ref = tyre.solve_static(D, mu=0.0)
    d1, d2 = (_difference(tyre.solve_static(D, mu=m), ref) for m in (1e-2, 1e-3))
    # measured: p_y 2.37e-3 -> 2.34e-4 (10.1x), p_x 1.0e-2 -> 1.0e-3 (10.0x) of the peak, load 1.0e-4 -> 1.2e-5
    assert d2["p_y"] < d1["p_y"] / 5 and d2["p_x"] < d1["p_x"] / 5
    assert d2["p_x"] <= 1.0e-3 * (1 + 1e-9)  # |p_x| <= mu p_y (the frictionless p_x is 0)


@pytest.mark.parametrize("mu", [0.1, 1.0])
def test_symmetric_and_coulomb(mu):
    tyre = _tyre("linear", 1000.0)
    r = tyre.solve_static(D, mu=mu)
    c = r.contact
    N = r.params.n_nodes
    peak = c.force_y_N.max()
    signed = np.where(c.node > N // 2, c.node - N, c.node)
    by = {int(k): i for i, k in enumerate(signed)}
    pairs = [(by[k], by[-k]) for k in by if k > 0 and -k in by]
    assert len(pairs) >= 25
    i, j = np.array(pairs).T
    # p_y even, p_x odd about the contact centre over the whole window (36 pairs; measured 7.3e-14 / 6.7e-15
    # of the peak)
    assert np.abs(c.force_y_N[i] - c.force_y_N[j]).max() <= 7e-13 * peak
    assert np.abs(c.force_x_N[i] + c.force_x_N[j]).max() <= 7e-14 * peak
    assert np.array_equal(c.state[i], c.state[j])
    assert np.abs(c.force_x_N[i]).max() > 1e-3 * peak  # not a trivially zero p_x
    # Coulomb: inside the cone, slipping elements on it with the force opposing the slip; no penetration
    inside = c.in_contact
    assert np.all(np.abs(c.force_x_N) <= mu * c.force_y_N + 1e-14 * peak)  # measured 7.5e-16
    assert np.all(c.force_y_N[inside] > 0) and np.all(c.force_y_N[~inside] == 0) and np.all(c.gap_m >= 0)
    slip = c.state == "slip"
    if mu == 0.1:
        assert slip.sum() >= 2
    assert np.allclose(np.abs(c.force_x_N[slip]), mu * c.force_y_N[slip], rtol=0, atol=1e-14 * peak)
    assert np.all(np.sign(c.slip_m[slip]) == -np.sign(c.force_x_N[slip]))
    assert np.all(c.slip_m[c.state == "stick"] == 0)


@pytest.mark.parametrize("sidewall", ["linear", "string"])
def test_force_balance(sidewall):
    r = _tyre(sidewall, "complete").solve_static(D, mu=1.0)
    # complete model: the contact forces balance the wheel force (measured 3.1e-13 linear, 6.3e-14 string)
    assert np.abs(r.force_balance_N).max() <= 3e-12 * r.vertical_load_N
    assert r.solver.method == "newton-path" and r.solver.extra["kkt_stationarity"] <= 1e-9


# --- API ------------------------------------------------------------------------------------------------

def test_methods_and_fallback(monkeypatch):
    tyre = _tyre("linear", 200.0)
    assert tyre.solve_static(0.01, mu=1.0).solver.method == "newton-path"
    assert tyre.solve_static(0.01, mu=1.0, method="newton").solver.method == "newton-path"
    r = tyre.solve_static(0.01, mu=1.0, increments=4)
    assert r.solver.method == "ipopt" and r.solver.increments == 4
    assert tyre.solve_static(0.01, mu=1.0, method="ipopt").solver.method == "ipopt"

    def fail(*args, **kwargs):
        raise SolverError("forced", status="CorrectorNotConverged", iterations=3)

    monkeypatch.setattr(friction_path.FrictionPath, "solve", fail)
    fresh = Tyre(sidewall="linear", modes=200.0)
    with pytest.raises(SolverError, match="forced"):
        fresh.solve_static(0.01, mu=1.0, method="newton")
    r = fresh.solve_static(0.01, mu=1.0)
    assert r.solver.method == "ipopt" and r.solver.status.endswith(
        "(IPOPT after the friction path failed: CorrectorNotConverged)")


def test_bad_breakpoints_and_unsupported_cases():
    tyre = _tyre("linear", 200.0)
    solver = tyre.static_solver(method="ipopt")
    with pytest.raises(ParameterError, match="breakpoints"):
        solver.solve(0.01, 1.0, breakpoints=[0.005, 0.002])
    with pytest.raises(ParameterError, match="breakpoints"):
        solver.solve(0.01, 1.0, breakpoints=[0.02])
    # the corrected models' paths and what they reject: tests/test_correction.py, tests/test_correction_string.py


def test_string_linear_solves_agree():
    """The string's two linear solvers of the path (solvers/string_path.py) on the same Jacobian at the
    path's end point (1 kHz, 30 mm, mu = 1): the dense J (dense mode shapes, LU) against the products
    through the FFT maps (measured 1.0e-16 of |J|); GMRES with the preconditioner against the dense
    solution (measured 8.3e-12 relative in 7 iterations at rtol 1e-10, cond(J) = 100); the
    preconditioner alone within 1.1e-2 of J^-1 b (random b)."""
    tyre = _tyre("string", 1000.0)
    solver = tyre.static_solver()
    solver.solve(D, 1.0)
    path = solver._friction_path
    assert path.dense  # 46 modes
    w = next(iter(path._windows.values()))
    out = path.solve(D, 1.0, w.half)
    pt, mode = out["point"], out["mode"]
    J = path._dense_jacobian(w, pt)
    m = J.shape[0]
    products = np.column_stack([path._string_matvec(w, pt)(e) for e in np.eye(m)])
    assert np.abs(products - J).max() <= 1e-15 * np.abs(J).max()
    b = np.random.default_rng(0).standard_normal(m)
    x = np.linalg.solve(J, b)
    pre = path._string_preconditioner(w, pt, mode)
    assert np.linalg.norm(pre(b) - x) <= 5e-2 * np.linalg.norm(x)
    y, k = friction_path.gmres(path._string_matvec(w, pt), pre, b, 1e-10)
    assert 0 < k <= 12 and np.linalg.norm(y - x) <= 5e-11 * np.linalg.norm(x)


def test_string_products_and_low_block_complete():
    """The complete model's (402 modes) string products of GMRES (string_path.StringProduct: the FFT maps
    with dense per-order gathers) against the dense mode shapes, K v + Phi^T H_s Phi v (measured 2.1e-16
    of the largest entry), and the low harmonics' update D = (P_LL + C_L)^-1 - P_LL^-1 with C_L from the
    weights' spectra (newton._Low, Parseval) against D from the weighted Gram Phi_L^T dH Phi_L of the
    mode shapes (measured 1.1e-14 of the largest entry; C_L itself 1.8e-15), for random node weights."""
    tyre = _tyre("string", "complete")
    solver = tyre.static_solver()
    solver.solve(D, 1.0)
    path = solver._friction_path
    assert not path.dense
    basis, N = tyre.model.basis, tyre.model.params.n_nodes
    rng = np.random.default_rng(1)
    hs = rng.standard_normal((3, N)) * 1e5
    v = rng.standard_normal(basis.n_modes)
    ur, ut = basis.phi_r @ v, basis.phi_t @ v
    dense = tyre.model.stiffness * v + basis.phi_r.T @ (hs[0] * ur + hs[1] * ut) + basis.phi_t.T @ (hs[1] * ur + hs[2] * ut)
    assert np.abs(path.string_product(hs, v) - dense).max() <= 2e-15 * np.abs(dense).max()
    low = path.low
    pr, pt = basis.phi_r[:, low.index], basis.phi_t[:, low.index]
    gram = pr.T @ (hs[0][:, None] * pr + hs[1][:, None] * pt) + pt.T @ (hs[1][:, None] * pr + hs[2][:, None] * pt)
    D_direct = np.linalg.inv(low.P + gram) - low.Pinv
    assert np.abs(low.update(hs) - D_direct).max() <= 1e-13 * np.abs(D_direct).max()
