"""The structured Newton solver with exact kinematics (solvers/newton_exact.py) against the IPOPT exact
NLP on the same static problem (mu = 0, flat road, complete model), the independent numpy solution of
the shared KINEMATICS.md section 4, and its own KKT check.

Agreement measured on 2026-12-18 (2-core machine, shared), Newton against method="ipopt":
- 100 nodes, 1/10/30/50 mm: relative load <= 4.2e-11 (string, 1 mm, where IPOPT stops at
  "Solved_To_Acceptable_Level"), largest vertical force difference / peak <= 9.3e-11 (linear, 30 mm);
- 400 nodes: relative load <= 2.3e-10 (linear) / 3.5e-10 (string), force difference / peak <= 1.3e-9
  / 2.5e-9 (largest at 1 mm / 10 mm; IPOPT ends every 400-node case "Solved_To_Acceptable_Level").
The limit is IPOPT's accuracy: the Newton points' KKT stationarity is 7e-13 .. 4.2e-11 of the force scale.
Tolerances are at most 10x the measured agreement.
"""

from __future__ import annotations

import numpy as np
import pytest

from casadi_tyre import Tyre, load_parameters
from casadi_tyre.errors import ParameterError, SolverError
from casadi_tyre.solvers import newton_exact
from casadi_tyre.solvers.blas import single_threaded_blas

DEFLECTIONS = [0.001, 0.01, 0.03, 0.05]
#: (relative load, force difference / peak): 10x the largest measured (module docstring)
TOL_100 = (3e-10, 9e-10)
TOL_400 = (3.5e-9, 2.5e-8)


def _tyre(sidewall: str, n_nodes: int) -> Tyre:
    return Tyre(load_parameters().with_overrides(n_nodes=n_nodes), sidewall=sidewall, kinematics="nonlinear")


@pytest.fixture(scope="module")
def tyres():
    return {(sw, n): _tyre(sw, n) for sw in ("linear", "string") for n in (100, 400)}


def _by_node(result) -> dict[int, float]:
    c = result.contact
    return {int(k): float(f) for k, f, on in zip(c.node, c.force_y_N, c.in_contact) if on}


def _agreement(tyre: Tyre, d: float) -> tuple[float, float]:
    a = tyre.solve_static(d, mu=0.0, method="newton")
    b = tyre.solve_static(d, mu=0.0, method="ipopt")
    assert (a.solver.method, a.solver.status) == (newton_exact.METHOD, newton_exact.STATUS)
    assert b.solver.method == "ipopt"
    assert a.kinematics == b.kinematics == "nonlinear"
    pa, pb = _by_node(a), _by_node(b)
    assert set(pa) == set(pb)  # the same contact set
    peak = max(pb.values())
    return abs(a.vertical_load_N / b.vertical_load_N - 1), max(abs(pa[k] - pb[k]) for k in pa) / peak


@pytest.mark.parametrize("sidewall", ["linear", "string"])
@pytest.mark.parametrize("d", DEFLECTIONS)
def test_agrees_with_ipopt_100_nodes(tyres, sidewall, d):
    load, pressure = _agreement(tyres[sidewall, 100], d)
    assert load < TOL_100[0] and pressure < TOL_100[1], (load, pressure)


@pytest.mark.slow
@pytest.mark.parametrize("sidewall", ["linear", "string"])
@pytest.mark.parametrize("d", DEFLECTIONS)
def test_agrees_with_ipopt_400_nodes(tyres, sidewall, d):
    load, pressure = _agreement(tyres[sidewall, 400], d)
    assert load < TOL_400[0] and pressure < TOL_400[1], (load, pressure)


# KINEMATICS.md 4 (independent numpy solution, vertical Winkler tread, 400 nodes, linear sidewall):
# 13 287 N at 30 mm and 25 714 N at 50 mm. Measured: 13 287.77 N (+5.8e-5) and 25 711.92 N (-8.1e-5);
# the reference tread is vertical-only (this one also has a tangential stiffness, zero force at mu = 0
# but a different tip geometry), and its values are printed to 5 digits. Limit 3e-4.
@pytest.mark.parametrize("d, reference", [(0.03, 13287.0), (0.05, 25714.0)])
def test_load_matches_independent_solution(tyres, d, reference):
    r = tyres["linear", 400].solve_static(d, mu=0.0)
    assert r.solver.method == newton_exact.METHOD
    assert abs(r.vertical_load_N / reference - 1) < 3e-4


@pytest.mark.parametrize("sidewall", ["linear", "string"])
def test_wheel_force_balances_contact(tyres, sidewall):
    """Newton's third law: the summed contact forces equal the force passed to the wheel through the
    sidewall (computed from the sidewall springs / strings, not from the tread). Measured at 100 nodes,
    30 mm: 5e-15 (linear) / 1.1e-12 (string) of the load; limit 1e-11."""
    r = tyres[sidewall, 100].solve_static(0.03, mu=0.0)
    assert r.solver.method == newton_exact.METHOD
    wheel = tyres[sidewall, 100].model.wheel_force(r.eta)
    assert abs(wheel[1] - r.vertical_load_N) / r.vertical_load_N < 1e-11
    assert abs(wheel[0]) / r.vertical_load_N < 1e-11


def _solver_and_solution(tyre: Tyre, d: float):
    model = tyre.model
    solver = newton_exact.ExactNewtonSolver(model)
    half = model.window_half_width(d)
    with single_threaded_blas():
        eta, nodes, contact, *_ = solver.solve(d, 0.0, half)
    return solver, solver.window(half), eta, contact, model.road_level(d)


@pytest.mark.parametrize("sidewall", ["linear", "string"])
def test_kkt_check_rejects_a_wrong_answer(tyres, sidewall):
    """The converged point passes (measured stationarity 6e-12 / 9e-12 of the force scale, limit 1e-9);
    the same point with eta perturbed by 1e-10 m in one n = 3 mode (1e-7 m gave stationarity 3.3e-5 /
    4.6e-5, so ~4e-8 here), or with the contact points moved by 0.1 mm along the road (tangential
    force 2.6e-2 / 4.4e-2 of the peak), fails."""
    solver, w, eta, contact, level = _solver_and_solution(tyres[sidewall, 100], 0.03)
    solver.checked(w, eta, contact, level, 0.03, 0, 0, 0.0)  # passes
    j = next(k for k, (m, _) in enumerate(tyres[sidewall, 100].model.basis.columns) if m.n == 3)
    bad = eta.copy()
    bad[j] += 1e-10
    with pytest.raises(SolverError) as info:
        solver.checked(w, bad, contact, level, 0.03, 0, 0, 0.0)
    assert info.value.status == "KKTCheckFailed" and "stationarity" in str(info.value)
    moved = contact.copy()
    moved[0] += 1e-4
    with pytest.raises(SolverError) as info:
        solver.checked(w, eta, moved, level, 0.03, 0, 0, 0.0)
    assert "tangential" in str(info.value)


def test_hessian_vector_product_matches_finite_differences(tyres):
    """The CG operator (per-node 6x6 Hessians through the FFT field maps) against central differences
    of the reduced gradient, at the 30 mm solution (fixed active set). Measured 4.7e-11 relative at
    h = 1e-8 m (3.7e-10 at 1e-9 m: round-off of the differences); limit 5e-10."""
    solver, w, eta, contact, level = _solver_and_solution(tyres["string", 100], 0.03)
    pt = solver._point(w, eta, level)
    rng = np.random.default_rng(0)
    v = rng.standard_normal(len(eta)) * 1e-4
    h = 1e-8 / np.abs(v).max()
    plus, minus = solver._point(w, eta + h * v, level), solver._point(w, eta - h * v, level)
    assert np.array_equal(plus.active, pt.active) and np.array_equal(minus.active, pt.active)
    fd = (plus.grad - minus.grad) / (2 * h)
    Hv = solver.hessian_product(w, pt)(v)
    assert np.abs(Hv - fd).max() / np.abs(fd).max() < 5e-10


def test_inflated_tangent_is_block_diagonal(tyres):
    """P0 (the preconditioner's belt part) equals the dense sum_i F_i^T H0 F_i over the nodes (dense
    field operator, no harmonic structure assumed): measured 4.9e-15 of its largest entry; limit 5e-14."""
    model = tyres["linear", 100].model
    solver = newton_exact.ExactNewtonSolver(model)
    F = model.fields.shapes  # fields x nodes x modes
    dense = np.einsum("ab,anj,bnk->jk", solver.H0, F, F)
    blocks = np.zeros_like(dense)
    for g in range(solver.blocks.idx.shape[0]):
        ok = solver.blocks.valid[g]
        idx = solver.blocks.idx[g, ok]
        blocks[np.ix_(idx, idx)] = solver.blocks.P[g][np.ix_(ok, ok)]
    assert np.abs(blocks - dense).max() / np.abs(dense).max() < 5e-14


def test_auto_picks_it_and_falls_back(tyres, monkeypatch):
    tyre = _tyre("linear", 100)
    r = tyre.solve_static(0.02, mu=0.0)
    assert (r.solver.method, r.solver.status) == (newton_exact.METHOD, newton_exact.STATUS)
    assert r.solver.extra["factorisations"] > 0 and r.solver.extra["direct_steps"] > 0
    # a Newton failure: auto solves with IPOPT and says so; method="newton" raises
    monkeypatch.setattr(newton_exact, "MAX_ITERATIONS", 1)
    tyre = _tyre("linear", 100)
    r = tyre.solve_static(0.02, mu=0.0)
    assert r.solver.method == "ipopt"
    assert "IPOPT after Newton failed: NewtonMaxIterations" in r.solver.status
    reference = tyres["linear", 100].solve_static(0.02, mu=0.0)
    assert abs(r.vertical_load_N / reference.vertical_load_N - 1) < 3e-10  # TOL_100
    with pytest.raises(SolverError) as info:
        _tyre("linear", 100).solve_static(0.02, mu=0.0, method="newton")
    assert info.value.status == "NewtonMaxIterations"


def test_where_it_does_not_apply(tyres):
    tyre = tyres["linear", 100]
    # mu > 0 belongs to the exact friction path, which has linear kinematics only: the error says both
    with pytest.raises(ParameterError, match=r"exact friction path\) does not apply: exact \(nonlinear\)"):
        tyre.solve_static(0.01, mu=0.5, method="newton")
    assert newton_exact.unsupported(_tyre_linear_kinematics(), 0.0)
    assert tyre.solve_static(0.01, mu=0.5, increments=1).solver.method == "ipopt"


def _tyre_linear_kinematics():
    return Tyre(load_parameters().with_overrides(n_nodes=100)).model
