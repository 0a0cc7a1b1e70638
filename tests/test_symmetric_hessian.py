"""The dense Newton matrix on the reflection-symmetric modes (solvers/symmetric_hessian.py), the exact
Newton solver's preconditioner and direct step, against independent facts: CasADi AD of the belt energy
through the dense field operator, and preconditioned CG with the window Woodbury preconditioner (the
solver's other preconditioner, its own code) on the same Newton system."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from casadi_tyre import Tyre, load_parameters
from casadi_tyre.solvers import newton_exact
from casadi_tyre.solvers.blas import single_threaded_blas
from casadi_tyre.solvers.exact import node_hessian, node_potential
from casadi_tyre.solvers.symmetric_hessian import SymmetricHessian


def _tyre(sidewall: str, n_nodes: int) -> Tyre:
    return Tyre(load_parameters().with_overrides(n_nodes=n_nodes), sidewall=sidewall, kinematics="nonlinear")


@pytest.mark.parametrize("sidewall", ["linear", "string"])
def test_matches_casadi_ad_of_the_belt_energy(sidewall):
    """Q^T H_trig Q of the node Hessians at the 30 mm solution equals the Hessian of sum_i E_node(F_i eta)
    by CasADi AD through the dense field operator (no harmonic structure), on the symmetric columns; the
    coupling of the symmetric to the antisymmetric columns vanishes there. 100 nodes. Measured: 1.3e-15 /
    1.6e-15 (linear / string) of the largest entry, coupling 1.3e-15 / 1.3e-15; limits 1e-14."""
    tyre = _tyre(sidewall, 100)
    model = tyre.model
    r = tyre.solve_static(0.03, mu=0.0)
    assert r.solver.method == newton_exact.METHOD
    eta = r.eta
    S = SymmetricHessian(model.fields, model.params.R, model.params.n_nodes)
    F = model.fields.shapes  # fields x nodes x modes
    x = ca.MX.sym("eta", len(eta))
    E = node_potential(model).map(model.params.n_nodes)(ca.mtimes(ca.DM(F.reshape(-1, F.shape[2])), x)
                                                       .reshape((F.shape[1], F.shape[0])).T, model.p)
    hess = ca.Function("h", [x], [ca.hessian(ca.sum2(E), x)[0]])
    ad = np.asarray(hess(eta))
    fields = F @ eta
    kernel = node_hessian(model)
    h = np.stack([np.asarray(kernel(fields[:, i], model.p)) for i in range(model.params.n_nodes)], axis=1)
    Ht = S.assemble(h)
    Ht = np.triu(Ht) + np.triu(Ht, 1).T
    Q = np.linalg.inv(S.Qinv)
    dense = Q.T @ Ht @ Q
    block = ad[np.ix_(S.sym, S.sym)]
    scale = np.abs(block).max()
    assert np.abs(dense - block).max() / scale < 1e-14
    assert np.abs(ad[np.ix_(S.sym, S.anti)]).max() / scale < 1e-14


@pytest.fixture(scope="module")
def start_system():
    """The first Newton system of the 30 mm solve (400 nodes, linear sidewall): at the linearised start."""
    tyre = _tyre("linear", 400)
    model = tyre.model
    solver = newton_exact.ExactNewtonSolver(model)
    half = model.window_half_width(0.03)
    w, level = solver.window(half), model.road_level(0.03)
    with single_threaded_blas():
        solver._pre, solver._last_cg = None, 0
        eta = solver._linearised_start(w, level)
        pt = solver._point(w, eta, level)
    return solver, w, pt


def test_direct_step_is_the_newton_step_and_cuts_cg(start_system):
    """On the first Newton system, H d = -g: the dense solve on the symmetric modes (the direct step, zero
    antisymmetric part: g_anti is round-off here) against PCG with the window Woodbury preconditioner
    to 1e-10. Measured: the steps agree to 6.5e-11 of the step; |g_anti| / |g| = 2.4e-14; PCG with the
    dense preconditioner needs 1 iteration, with the Woodbury one 14. Limits 5e-10, 2e-13, 1 and >= 10."""
    solver, w, pt = start_system
    sym, anti = solver.symmetric.sym, solver.symmetric.anti
    assert np.linalg.norm(pt.grad[anti]) / np.linalg.norm(pt.grad) < 2e-13
    with single_threaded_blas():
        nt, n = newton_exact.TREAD_FIELDS, w.n
        A = np.flatnonzero(pt.active)
        He = pt.tread[2].reshape(nt, n, nt)[:, A, :].transpose(1, 0, 2)
        out = solver._dense(pt.node_h, He, w.nodes[A])
        assert out is not None  # H_ss positive definite at the start
        solve_sym, dense = out
        direct = np.zeros_like(pt.grad)
        direct[sym] = solve_sym(-pt.grad[sym])
        matvec = solver.hessian_product(w, pt)
        woodbury = solver._woodbury(w, pt, A, He, True)
        step_w, cg_w = newton_exact._pcg(matvec, woodbury, -pt.grad, 1e-10)
        step_d, cg_d = newton_exact._pcg(matvec, dense, -pt.grad, 1e-10)
    assert np.abs(direct - step_w).max() / np.abs(step_w).max() < 5e-10
    assert np.abs(step_d - step_w).max() / np.abs(step_w).max() < 5e-10
    assert cg_d == 1 and cg_w >= 10, (cg_d, cg_w)


def test_not_positive_definite_is_reported():
    """A negative definite node Hessian (every node -I): Cholesky fails and factor says so (None)."""
    model = _tyre("linear", 100).model
    S = SymmetricHessian(model.fields, model.params.R, model.params.n_nodes)
    h = -np.repeat(np.eye(6)[:, None, :], model.params.n_nodes, axis=1)
    assert S.factor(h) is None
    assert S.factor(-h) is not None


@pytest.mark.parametrize("sidewall", ["linear", "string"])
def test_same_answer_as_the_cg_solver(sidewall, monkeypatch):
    """The dense direct steps and the CG steps with the window Woodbury preconditioner (DENSE_SYMMETRIC
    off: the solver before 2026-12-18) converge to the same load, 100 nodes, 1 / 10 / 30 / 50 mm; the dense
    solver takes no CG step. Measured: <= 8.9e-11 relative (linear, 10 mm: both stop below the 1e-10
    residual tolerance, the dense one after 3 iterations at 3.7e-11, the CG one after 4 at 2.3e-12),
    <= 1.3e-12 elsewhere; limit 3e-10 (the 100-node IPOPT tolerance of tests/test_newton_exact.py)."""
    loads = {}
    for dense in (True, False):
        monkeypatch.setattr(newton_exact, "DENSE_SYMMETRIC", dense)
        tyre = _tyre(sidewall, 100)
        for d in (0.001, 0.01, 0.03, 0.05):
            r = tyre.solve_static(d, mu=0.0)
            assert r.solver.method == newton_exact.METHOD
            assert (r.solver.extra["cg_iterations"] == 0) == dense and (r.solver.extra["direct_steps"] > 0) == dense
            loads[dense, d] = r.vertical_load_N
    for d in (0.001, 0.01, 0.03, 0.05):
        assert abs(loads[True, d] / loads[False, d] - 1) < 3e-10, d
