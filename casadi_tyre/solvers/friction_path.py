"""Exact quasi-static friction path of the static problem with Coulomb friction (issue 9, item 2).

Coulomb friction is path dependent: the equilibrium at a deflection d depends on how the road got
there. The quasi-static path (MODEL.md 6) is followed in d with breakpoints at its *events* instead of
uniform increments. Between two events every tread element keeps its state, and the equilibrium is a
smooth function of d given by one system of equations in the modal amplitudes eta:

- free element (tip above the road): no force;
- stick: the contact point is anchored, c_i = (X_a,i, level(d)), X_a,i fixed;
- slip in a fixed direction sigma_i: c_i = (X_i, level(d)) with F_x,i = -sigma_i mu F_y,i, an equation
  for X_i that is linear for a fixed belt (the tread force is linear in c), so X_i(z_i) is eliminated
  in closed form inside the element kernel (non-symmetric Jacobian: Newton on equations, not an energy).

Residual R(eta; d) = K eta - f_inflation - sum_i T_i^T Q_i(z_i, d) - Q_string (modal), Jacobian
J = K + Phi^T H_s Phi + T_A^T H_A T_A with the element blocks H_i = -dQ_i/dz_i (3 x 3). The linear
solves reuse the structure of :mod:`.newton`: FFT maps, the block-diagonal ring (+ inflated string)
matrix P and Woodbury on the contact elements, G = T_w P^-1 T_w^T built once per window; exact for the
linear sidewall, the preconditioner of GMRES for the string (whose tangent differs from P); the string's
linear solves (GMRES, or LU of the dense Jacobian for few modes) are :mod:`.string_path`.

Linear sidewall, condensed: the ring is linear, so its window states are z = z0 + G Q(z, d)
(z0 = T_w K^-1 f_inflation) and the path is followed in the 3n window states alone: residual
z - z0 - G Q(z), Jacobian I + G H. Its solves go through the active block S = I + G_AA H_A only (the
free rows are explicit), whose inverse is kept along the whole path by low-rank updates at each
event (:class:`.window_inverse.WindowInverse`: bordered on touch-down, downdated on lift-off,
Woodbury on a change of state) with iterative refinement on the exact blocks at each point (H drifts
with the tread's geometry); no FFTs and no modal vectors inside the path, eta = K^-1 (f_inflation +
T_w^T Q) once at its end.
A step whose predicted event lies inside it goes to the event by Newton on the bordered system
[R = 0, g_i = 0] in (state, d) (:meth:`FrictionPath._to_event`): one step per event.

Events (the element's event function crosses zero; located in d by Newton/secant on the event function
with the path tangent dEta/dd = -J^-1 dR/dd, and Illinois when a step overshoots):
- touch-down (free -> stick): gap_i = tip_y,i - level; the anchor is the free tip's x there; an element
  whose friction demand at touch-down exceeds the cone (mu dF_y/dd < |dF_x/dd|) slips from the start;
- stick -> slip: mu F_y,i - |F_x,i|; sigma_i = -sign(F_x,i);
- slip -> stick: the slip rate sigma_i dX_i/dd (implicit function theorem) reaches 0; re-anchored there;
- lift-off (slip -> free): F_y,i (a sticking element whose F_y falls reaches the cone first).
Elements whose event function vanishes at the located point switch together (the symmetric pairs).

Between events the corrector is exact whatever the step (the path is smooth there); the steps only find
the events. After the path the Coulomb/KKT conditions are checked with the original tread kernel
(:func:`.friction_kernels.kkt_residuals`); an answer that fails is never returned
(:class:`SolverError`; ``method="auto"`` then solves the uniform IPOPT path).

Scope as :mod:`.newton`: flat road, linear kinematics, no static correction (:func:`unsupported`).
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from ..errors import SolverError
from ..lru import LRUDict
from ..model.tyre import TyreModel
from ..results import SolverStats, StaticResult
from . import newton
from .friction_kernels import (FREE, SLIP, STICK, PathCall, compiled_path_kernel, gmres, kkt_residuals, lu, lu_solve,
                               outputs)
from .newton import NewtonSolver
from .path_events import FORCE_RTOL, GAP_TOL, EventFunctions, locate
from .string_path import StringSolves
from .window_inverse import WindowInverse
#: Corrector converged when the largest modal residual is below this fraction of the force scale
#: (as the frictionless Newton solver, :data:`newton.GRADIENT_RTOL`).
RESIDUAL_RTOL = 1e-11
MAX_CORRECTOR = 30
#: Condensed path (linear sidewall): the displacement scale of the window residual has this floor (m)
#: (converged when |z - z0 - G Q(z)| <= RESIDUAL_RTOL * max(|z - z0|, Z_FLOOR)).
Z_FLOOR = 1e-4
#: ... and its end point is polished by at most this many Newton iterations (to round-off).
POLISH = 3
#: ... with linear solves to this relative residual (the residual is at most RESIDUAL_RTOL: a Newton
#: step this accurate leaves round-off; 1e-15 cannot be refined to and rebuilt the inverse, 10 ms at
#: 1600 nodes).
POLISH_RTOL = 1e-8
#: ... and Newton on the bordered system that lands a step on its predicted event: iteration limit.
MAX_BORDERED = 8
#: GMRES (string sidewall) relative residual of each linear solve and its iteration limit.
GMRES_RTOL = 1e-13
#: Relative residual of the tangent's linear solve (string sidewall; the linear one is solved exactly).
#: The tangent predicts the next event and gives the slip rates; an event is located on its function's
#: values, so this only moves a slip -> stick point, where the slip rate vanishes (second order).
TANGENT_RTOL = 1e-10
#: ... and of the condensed (linear sidewall) tangent while no element slips: then no event function
#: depends on the tangent (gap, cone, normal force are functions of the state), which only predicts
#: the next event and gives the bordered Newton's d-derivative (an inexact one: linear convergence
#: at this rate) and the signs of the rates at a located event. Measured (complete model, 30 mm, mu = 1):
#: 1e-6 doubles the bordered iterations at 1600 nodes (82 -> 154), 1e-8 adds 8 and saves 18 % of the
#: refinement sweeps.
TANGENT_RTOL_NO_SLIP = 1e-8
#: GMRES iterations beyond which the reused preconditioner is refactorised at the current point.
REBUILD_ITERATIONS = 6
#: Largest path step as a fraction of the target deflection (events are predicted from the tangent;
#: the bound only keeps a slip-rate sign change, predicted by secant, from hiding inside a step).
MAX_STEP_FRACTION = 0.125
MAX_STEPS = 20000
#: Accepted residuals of the returned point (relative to the force scale / peak normal force).
KKT_RTOL = 1e-9
STATUS = "Path_Converged"



def unsupported(model: TyreModel, mu: float) -> str:
    """Why the exact friction path does not apply ("" if it does)."""
    if mu <= 0:
        return "mu = 0 (frictionless: the Newton solver)"
    why = newton.unsupported(model, 0.0)
    return why


class _Win:
    """Window of the path: nodes, the element kernel mapped over them and the flexibility
    G = T_w P^-1 T_w^T of the window node states (node-major, 3n x 3n)."""

    def __init__(self, solver: NewtonSolver, half: int, low=None):
        model = solver.model
        base = solver.window(half)
        self.half, self.nodes, self.n, self.theta, self.outside = half, base.nodes, base.n, base.theta, base.outside
        self.base, self.n_nodes = base, model.params.n_nodes
        T = model.node_operator(self.nodes)  # rows f * n + a
        G = (T @ solver.blocks.solve(T.T)).reshape(3, self.n, 3, self.n)
        self.G = G.transpose(1, 0, 3, 2).reshape(3 * self.n, 3 * self.n)  # [(a, f), (b, g)]
        self.T = T
        # belt states of the window without contact (the inflated ring), node-major: the condensed
        # path's origin z0 = T_w P^-1 f_inflation (P = K for the linear sidewall)
        self.z0 = (T @ solver.blocks.solve(model.inflation_load)).reshape(3, self.n).T.ravel()
        if solver.model.string is not None:  # window states of the low harmonics (string preconditioner)
            # T_w with node-major rows (a, f) and its columns of the low harmonics (``low``: newton._Low)
            self.Tn = np.ascontiguousarray(T.reshape(3, self.n, -1).transpose(1, 0, 2).reshape(3 * self.n, -1))
            self.TL = self.Tn[:, low.index]
            # (P^-1 T_w^T)^T, node-major rows: the preconditioner's maps between the modes and the window
            self.B0T = np.ascontiguousarray(solver.blocks.solve(np.ascontiguousarray(self.Tn.T)).T)
        self.kernel = PathCall(compiled_path_kernel(model), self.n, (False, False, False, True, False, False, True))
        #: linear sidewall: the condensed path's inverse of its active block (reset at each path's start)
        self.inverse = WindowInverse(self.G) if solver.model.string is None else None


class _Point:
    """A converged (or trial) point of the path: d, eta, the element outputs and the residual."""

    __slots__ = ("d", "eta", "fields", "el", "R", "h_string", "tangent", "dz", "rate_F", "rate_X", "rate_gap",
                 "pre", "pre_exact", "version", "events", "scale", "H", "approx", "matvec", "dense")


class FrictionPath(StringSolves):
    """Exact quasi-static path solver with Coulomb friction on the flat road (one model); the string
    sidewall's linear solves are :class:`.string_path.StringSolves`'."""

    def __init__(self, newton_solver: NewtonSolver, verbose: int = 0):
        self.ns, self.verbose = newton_solver, verbose
        self.model = newton_solver.model
        self.map = newton_solver.map
        self._windows: LRUDict = LRUDict(8)
        p = self.model.params
        self.k_element = p.k_tread_r * p.b * p.ds  # radial tread stiffness of one element (N/m)
        self.event_functions = EventFunctions(self.k_element)
        self.h0 = None  # the uniform (inflated) string tangent [rr, rt, tt] that P holds
        self.low = None  # the string preconditioner's low harmonics (newton._Low)
        self.dense = False
        #: linear sidewall: the path works in the 3n window states z (belt response z = z0 + G Q(z));
        #: eta is reconstructed once at the end (:meth:`_modal`)
        self.condensed = self.ns.string is None
        self._guess = None
        if self.ns.string is not None:
            self._string_setup()

    def window(self, half: int) -> _Win:
        return self._windows.get_or_build(half, lambda: _Win(self.ns, half, self.low))

    # --- evaluation ----------------------------------------------------------------------------------
    def _eval(self, w: _Win, eta, d, mode, X, sm, jac: bool = True) -> _Point:
        if self.condensed:
            return self._eval_window(w, eta, d, mode, X, sm)
        return self._eval_modal(w, eta, d, mode, X, sm)

    def _eval_window(self, w: _Win, z, d, mode, X, sm) -> _Point:
        """Linear sidewall, condensed: ``z`` the window states (node-major, 3n); residual
        R = z - z0 - G Q(z) (m), zero at an equilibrium of the ring loaded by the tread forces."""
        pt = _Point()
        pt.d, pt.eta, pt.scale, pt.fields, pt.h_string = d, z, None, None, None
        out = w.kernel(w.theta, z.reshape(w.n, 3).T, X, self._level0 + d, mode, sm, self._p)
        pt.el = outputs(out)
        pt.H = -pt.el["dQdz"].reshape(3, w.n, 3).transpose(1, 0, 2)
        # Q vanishes off the active set: G Q = G_:A Q_A (the path's inverse synced to the set)
        pt.R = z - w.z0 - w.inverse.times_G(mode, pt.H, pt.el["Q"].T.ravel())
        return pt

    def _modal(self, w: _Win, pt: _Point, mode, X, sm) -> _Point:
        """The modal point of a converged condensed one: eta = K^-1 (f_inflation + T_w^T Q(z)), after
        Newton on the window to round-off (the corrector stops at RESIDUAL_RTOL; the result's force
        balance compares the tread forces at T_w eta with the ring's, so z and T_w eta must agree)."""
        stats = {"factorisations": 0, "refinements": 0}
        res = float(np.abs(pt.R).max())
        for _ in range(POLISH):
            trial = self._eval_window(w, pt.eta - self._solve_window(w, pt, mode, pt.R, POLISH_RTOL, stats), pt.d,
                                      mode, X, sm)
            r_new = float(np.abs(trial.R).max())
            if not r_new < 0.5 * res:
                break
            trial.pre, pt, res = pt.pre, trial, r_new
        eta = self.ns.blocks.solve(self.model.inflation_load + w.T.T @ pt.el["Q"].ravel())
        out = self._end_point(w, pt, eta, mode, X, sm)
        out.version, out.tangent = getattr(pt, "version", None), None
        return out

    def _end_point(self, w: _Win, pt: _Point, eta, mode, X, sm) -> _Point:
        """The path's end point from its polished window point ``pt`` and kept amplitudes ``eta``: the modal
        point at eta (a hook: the statically corrected model keeps the window point, friction_corrected.py)."""
        return self._eval_modal(w, eta, pt.d, mode, X, sm)

    def _eval_modal(self, w: _Win, eta, d, mode, X, sm) -> _Point:
        model = self.model
        pt = _Point()
        pt.d, pt.eta, pt.scale = d, eta, None
        f = self.map.fields(eta)
        pt.fields = f
        out = w.kernel(w.theta, f[:, w.nodes], X, model.road_level(d), mode, sm, model.p)
        pt.el = outputs(out)
        W = np.zeros_like(f)
        W[:, w.nodes] = -pt.el["Q"]
        pt.h_string = None
        if self.ns.string is not None:
            s = self.ns.string(f[:2], model.p)
            W[:2] += s[1]
            pt.h_string = s[2]
        pt.R = model.stiffness * eta - model.inflation_load + self.map.adjoint(W)
        return pt

    def _scale(self, w: _Win, pt: _Point) -> float:
        """Force scale of the modal residual: the largest inflation or tread modal force (cached).
        Condensed (the residual is a displacement, m): the largest belt displacement of the window by
        the tread forces, |z - z0|, at least :data:`Z_FLOOR`."""
        if getattr(pt, "scale", None) is None and self.condensed:
            pt.scale = max(float(np.abs(pt.eta - w.z0).max()), Z_FLOOR)
        if getattr(pt, "scale", None) is None:  # T_w^T Q by the dense window map (rows f * n + a)
            pt.scale = max(float(np.abs(self.model.inflation_load).max()), float(np.abs(w.T.T @ pt.el["Q"].ravel()).max()),
                           1e-30)
        return pt.scale

    def _preconditioner(self, w: _Win, pt: _Point, mode):
        """M^-1 for M = P + T_A^T H_A T_A at ``pt`` (Woodbury on the contact elements, H = -dQ/dz): the
        exact J^-1 for the linear sidewall at ``pt``; factorised once and reused along the path while the
        element set is unchanged (then the preconditioner of GMRES on the exact J). The string's:
        :meth:`_string_preconditioner`."""
        if pt.h_string is not None:
            return self._string_preconditioner(w, pt, mode)
        n = w.n
        A = np.flatnonzero(mode > 0)
        H = -pt.el["dQdz"].reshape(3, n, 3).transpose(1, 0, 2)[A]  # (na, 3, 3)
        na = len(A)
        nodes = w.nodes[A]
        blocks = self.ns.blocks
        if na:
            ie = (3 * A[:, None] + np.arange(3)).ravel()
            # S[(a, f), (b, l)] = sum_g G[(a, f), (b, g)] H[b, g, l]
            S = np.matmul(w.G[np.ix_(ie, ie)].reshape(3 * na, na, 3).transpose(1, 0, 2), H).transpose(1, 0, 2)
            S = S.reshape(3 * na, 3 * na)
            S[np.diag_indices(3 * na)] += 1.0
            factor = lu(S)

        def precondition(v):
            x = blocks.solve(v)
            if na:
                y = self.map.fields(x)[:, nodes].T.ravel()  # node-major (a, f)
                s = lu_solve(factor, y).reshape(na, 3)
                s = (H @ s[:, :, None])[:, :, 0]
                Wn = np.zeros((3, self.map.n_nodes))
                Wn[:, nodes] = s.T
                x = x - blocks.solve(self.map.adjoint(Wn))
            return x

        return precondition

    def _matvec(self, w: _Win, pt: _Point):
        """v -> J v at ``pt`` (ring, string tangent at every node, element blocks on the window)."""
        n, K, hs = w.n, self.model.stiffness, pt.h_string
        if hs is not None:
            return self._string_matvec(w, pt)
        He = -pt.el["dQdz"].reshape(3, n, 3).transpose(1, 0, 2)  # (n, 3, 3), zero for free elements

        def matvec(v):
            f = self.map.fields(v)
            Wn = np.zeros_like(f)
            if hs is not None:
                Wn[0] = hs[0] * f[0] + hs[1] * f[1]
                Wn[1] = hs[1] * f[0] + hs[2] * f[1]
            Wn[:, w.nodes] += (He @ f[:, w.nodes].T[:, :, None])[:, :, 0].T
            return K * v + self.map.adjoint(Wn)

        return matvec

    def _solve_window(self, w, pt, mode, b, rtol, stats):
        """x = (I + G H(pt))^-1 b on the window (condensed linear sidewall): the path's inverse of the
        active block, kept up to date by low-rank updates (:class:`.window_inverse.WindowInverse`)."""
        return w.inverse.solve(mode, pt.H, b, rtol)

    def _solve_linear(self, w, pt, mode, b, rtol, stats):
        if self.condensed:
            return self._solve_window(w, pt, mode, b, rtol, stats)
        return self._solve_modal(w, pt, mode, b, rtol, stats)

    def _solve_modal(self, w, pt, mode, b, rtol, stats):
        """x = J(pt)^-1 b: directly when ``pt.pre`` is the exact inverse (linear sidewall, built at pt),
        else GMRES on the exact J preconditioned by ``pt.pre`` (rebuilt at pt when that takes more than
        :data:`REBUILD_ITERATIONS` iterations). The string with few modes (``self.dense``): LU of the
        dense J at pt (:meth:`_dense_jacobian`), kept on the point."""
        if self.dense:
            if getattr(pt, "dense", None) is None:
                pt.dense = lu(self._dense_jacobian(w, pt))
                stats["factorisations"] += 1
            return lu_solve(pt.dense, b)
        if pt.pre is None:
            pt.pre, pt.pre_exact = self._preconditioner(w, pt, mode), pt.h_string is None
            stats["factorisations"] += 1
        if pt.pre_exact:
            return pt.pre(b)
        x, k = gmres(self._matvec(w, pt), pt.pre, b, rtol)
        stats["gmres_iterations"] += k
        if k > REBUILD_ITERATIONS and pt.h_string is None or k > 2 * REBUILD_ITERATIONS:
            pt.pre, pt.pre_exact = None, False
            pt.pre = self._preconditioner(w, pt, mode)
            pt.pre_exact = pt.h_string is None
            stats["factorisations"] += 1
        return x

    # --- one equilibrium on a fixed set ------------------------------------------------------------------
    def _correct(self, w, eta, d, mode, X, sm, stats, pre=None) -> _Point:
        """Newton on R(eta; d) = 0 for the current set from ``eta``; ``pre``: a preconditioner of a
        nearby point on the same set (the last point's), reused for GMRES on the exact Jacobian."""
        pt = self._eval(w, eta, d, mode, X, sm)
        pt.pre, pt.pre_exact = pre, False
        scale = self._scale(w, pt)
        res = float(np.abs(pt.R).max()) / scale
        for it in range(1, MAX_CORRECTOR + 1):
            if res <= RESIDUAL_RTOL:
                stats["corrector_iterations"] += it - 1
                return pt
            # inexact Newton: the linear residual only as small as the next iterate needs
            rtol = min(1e-2, max(GMRES_RTOL, 0.1 * RESIDUAL_RTOL / res))
            step = -self._solve_linear(w, pt, mode, pt.R, rtol, stats)
            alpha = 1.0
            while True:
                trial = self._eval(w, pt.eta + alpha * step, d, mode, X, sm)
                r_new = float(np.abs(trial.R).max()) / max(scale, self._scale(w, trial))
                if r_new < res or alpha < 1e-3 or r_new <= RESIDUAL_RTOL:
                    break
                alpha *= 0.5
            trial.pre, trial.pre_exact = (pt.pre if pt.h_string is not None or self.condensed else None), False
            pt, res = trial, r_new
            scale = max(scale, self._scale(w, pt))
        raise SolverError(f"friction path: corrector did not converge at d = {d:.6g} m in {MAX_CORRECTOR} "
                          f"iterations (residual {res:.2e})", status="CorrectorNotConverged",
                          iterations=MAX_CORRECTOR, case=f"d = {d:.6g} m")

    def _tangent(self, w, pt, mode, stats, reuse=None) -> None:
        """Path tangent deta/dd = J^-1 T^T dQ/dlevel and the element rates along it. ``reuse``: a point
        whose tangent stands in for this one's (``pt.approx``; see :meth:`_to_event`)."""
        n = w.n
        pt.approx = reuse is not None
        if reuse is not None:
            pt.tangent, dz = reuse.tangent, reuse.dz
        elif self.condensed:  # dz/dd = (I + G H)^-1 G dQ/dlevel on the window
            rtol = TANGENT_RTOL if (mode == SLIP).any() else TANGENT_RTOL_NO_SLIP
            t = w.inverse.solve_G(mode, pt.H, pt.el["dQdl"].T.ravel(), rtol)
            pt.tangent = t
            dz = t.reshape(n, 3).T
        else:
            # the string: T_w^T dQ/dlevel and T_w t by the dense window map (node-major rows (a, f))
            t = self._solve_tangent(w, pt, mode, w.Tn.T @ pt.el["dQdl"].T.ravel(), TANGENT_RTOL, stats)
            pt.tangent = t
            dz = (w.Tn @ t).reshape(n, 3).T  # (3, n)
        pt.dz = dz
        # rates of Y = (F, X_c, gap) along the tangent: dY/dz dz + dY/dlevel (dgap/dlevel = -1)
        dY = pt.el["dYdz"].reshape(4, n, 3)
        rates = dY[:, :, 0] * dz[0] + dY[:, :, 1] * dz[1] + dY[:, :, 2] * dz[2] + pt.el["dYdl"]
        pt.rate_F, pt.rate_X, pt.rate_gap = rates[0:2], rates[2], rates[3]

    def _to_event(self, w, base, j, kind, d, d_cap, mode, X, sigma, mu, sm, fscale, version, stats):
        """The equilibrium on the current set at which element j's event function
        (kind 1 gap, 2 cone, 4 normal force) vanishes, by Newton on the bordered system
        [R(z, d) = 0, g_j(z, d) = 0] from the tangent predictor at ``d``: per iteration one element
        evaluation and two solves with one matrix (the Newton correction a at fixed d and the path
        tangent t), then dd = -(g_j + g_j,z a) / (g_j,z t + g_j,d) (the event rate along the tangent).
        Converged to the corrector's residual and the event's tolerance (the point is an equilibrium
        as :meth:`_correct` returns it, with its tangent); None if it leaves (base.d, d_cap] or does not
        converge in :data:`MAX_BORDERED` iterations (the caller then steps as usual)."""
        n = w.n
        z = base.eta + (d - base.d) * base.tangent
        pre = base.pre if base.version == version and (self.condensed or base.h_string is not None) else None
        last, slipping = None, bool((mode == SLIP).any())
        for it in range(MAX_BORDERED):
            p = self._eval(w, z, d, mode, X, sm)
            p.pre, p.pre_exact, p.version = pre, False, version
            res = float(np.abs(p.R).max()) / self._scale(w, p)
            # no element slipping: a converged iterate is returned with the previous iterate's
            # tangent (``approx``; one Newton step away): its event values do not depend on the
            # tangent, the set switches there and the new set's point gets its own (the caller
            # computes this one's if it is not switched); its rates only give the signs at the event
            # (the string: measured 18 of 74 tangent solves saved, complete, 30 mm, mu = 1)
            reuse = last if last is not None and res <= RESIDUAL_RTOL and not slipping else None
            self._tangent(w, p, mode, stats, reuse)
            gj, grj, tolj = self.event_functions.one(p, j, kind, mode, sigma, mu, fscale)
            if reuse is not None and not (gj is not None and abs(gj) <= tolj and grj < 0):  # not returned
                self._tangent(w, p, mode, stats)
                gj, grj, tolj = self.event_functions.one(p, j, kind, mode, sigma, mu, fscale)
            if gj is None or not grj < 0:
                return None
            if res <= RESIDUAL_RTOL and abs(gj) <= tolj:
                stats["corrector_iterations"] += it
                stats["bordered"] += 1
                return p
            last = p
            rtol = min(1e-2, max(GMRES_RTOL, 0.1 * RESIDUAL_RTOL / res))  # inexact, as the corrector's
            if self.condensed:
                a = -self._solve_window(w, p, mode, p.R, rtol, stats)
                aj = a[3 * j:3 * j + 3]
            else:
                a = -self._solve_linear(w, p, mode, p.R, rtol, stats)
                aj = w.Tn[3 * j:3 * j + 3] @ a  # element j's node state (the dense window map's rows)
            if kind == 1:
                ga = float(p.el["dgdz"].reshape(n, 3)[j] @ aj)
            else:
                dF = p.el["dFdz"].reshape(2, n, 3)[:, j] @ aj
                if kind == 4:
                    ga = float(dF[1])
                else:
                    F = p.el["F"][:, j]
                    s0 = np.sign(F[0]) if F[0] != 0 else np.sign(p.rate_F[0, j])
                    ga = float(mu * dF[1] - s0 * dF[0])
            dd = -(gj + ga) / grj
            z, d, pre = z + a + dd * p.tangent, d + dd, p.pre
            if not base.d < d <= d_cap:
                return None
        return None

    # --- events --------------------------------------------------------------------------------------
    # --- the path ----------------------------------------------------------------------------------
    def solve(self, deflection: float, mu: float, half: int, breakpoints_only: bool = False):
        """The path from first touch (d = 0) to ``deflection``. Returns a dict of the final state and
        the event list; grows the window (restarting the path) when the contact reaches its edges."""
        model = self.model
        start = time.perf_counter()
        while True:
            w = self.window(half)
            self._guess = None  # the string's last tangent (:meth:`_solve_tangent`)
            out = self._path(w, deflection, mu)
            why = self._too_small(w, out)
            if not why:
                break
            if half >= (model.params.n_nodes - 1) // 2:
                raise SolverError("contact reaches round the whole belt; deflection too large for the model",
                                  status="WindowTooSmall", case=f"d = {deflection} m")
            half = min(int(math.ceil(1.5 * half / 4)) * 4, (model.params.n_nodes - 1) // 2)
        out["window"] = w
        out["time_s"] = time.perf_counter() - start
        return out

    def result(self, deflection: float, mu: float, half: int, start: float) -> StaticResult:
        """:meth:`solve` checked (:func:`.friction_kernels.kkt_residuals`) and returned as a
        :class:`StaticResult`; ``start`` is the perf_counter time at which the caller began.
        ``solver.extra``: events by type, path steps,
        corrector iterations and the event breakpoints (m), the IPOPT path's comparison points."""
        model = self.model
        out = self.solve(deflection, mu, half)
        w, pt, mode = out["window"], out["point"], out["mode"]
        level = model.road_level(pt.d)
        in_contact = mode > 0
        tip = pt.el["tip"]
        contact = np.where(in_contact, np.vstack([pt.el["Xc"].ravel(), np.full(w.n, level)]), tip)
        kkt, force = self._kkt(w, pt, contact, in_contact, mode, out["sigma"], mu, level)
        bad = {k: v for k, v in kkt.items() if not v <= KKT_RTOL}
        st = out["stats"]
        if bad:
            raise SolverError(f"friction path fails its KKT/Coulomb check at d = {deflection:.6g} m: "
                              + ", ".join(f"{k} = {v:.2e}" for k, v in bad.items()) + f" (limit {KKT_RTOL:g})",
                              status="KKTCheckFailed", iterations=st["corrector_iterations"],
                              case=f"d = {deflection:.6g} m")
        gap = np.where(in_contact, 0.0, tip[1] - level)
        states = np.where(mode == FREE, "free", np.where(mode == STICK, "stick", "slip"))
        events = sum(st[k] for k in ("touch_down", "stick_slip", "slip_stick", "lift_off"))
        extra = {**st, "events": events, "breakpoints_m": list(out["breakpoints"]),
                 **{f"kkt_{k}": v for k, v in kkt.items()}}
        solver = SolverStats(STATUS, st["corrector_iterations"], time.perf_counter() - start, nlp_solves=0,
                             fixed_point_iterations=0, increments=len(out["breakpoints"]), extra=extra,
                             method="newton-path")
        return StaticResult.build(model, pt.eta, w.nodes, contact, force, gap, in_contact, states, out["slip"],
                                  deflection, mu, solver, complete_eta=self._complete_eta(w, pt, contact, in_contact))

    def _start(self, w: _Win) -> np.ndarray:
        """The path's state at first touch (d = 0, no contact): the inflated one (a hook: the corrected
        string model adds its residual coordinates, friction_corrected.py)."""
        return w.z0.copy() if self.condensed else self.model.inflated.eta.copy()

    def _kkt(self, w: _Win, pt: _Point, contact, in_contact, mode, sigma, mu, level):
        """KKT/Coulomb residuals of the end point and its forces (a hook, as :meth:`_end_point`)."""
        return kkt_residuals(self.ns, w, pt.eta, contact, in_contact, mode, sigma, mu, level)

    def _complete_eta(self, w: _Win, pt: _Point, contact, in_contact):
        """The state in the complete basis (static correction only, a hook): None."""
        return None

    def _too_small(self, w: _Win, out) -> str:
        edge = np.r_[0:2, w.n - 2:w.n]
        if np.any(out["touched"][edge]):
            return "edge"
        if w.outside.size:
            model = self.model
            gap = w.base.contact_outside(model.theta[w.outside], out["point"].fields[:, w.outside],
                                         model.road_level(out["point"].d), model.p)[5]
            if np.any(gap < -1e-9):
                return "outside"
        return ""

    def _path(self, w: _Win, target: float, mu: float) -> dict:
        model = self.model
        n = w.n
        mode = np.zeros(n, int)
        X = np.zeros(n)
        sigma = np.zeros(n)
        x_start = np.zeros(n)  # contact point x where the current slip phase began
        touched = np.zeros(n, bool)
        version = [0]  # of the element set: bumped at every switch
        stats = {"steps": 0, "factorisations": 0, "corrector_iterations": 0, "gmres_iterations": 0, "locate_solves": 0,
                 "refinements": 0, "bordered": 0,
                 "touch_down": 0, "stick_slip": 0, "slip_stick": 0, "lift_off": 0}
        names = {1: "touch_down", 2: "stick_slip", 3: "slip_stick", 4: "lift_off"}
        breakpoints: list[float] = []
        sm = lambda: sigma * mu  # noqa: E731
        self._level0, self._p = model.road_level(0.0), model.p  # road level(d) = level(0) + d (flat road)
        if self.condensed:
            w.inverse.reset()
            w.inverse.stats = dict.fromkeys(w.inverse.stats, 0)
        pt = self._correct(w, self._start(w), 0.0, mode, X, sm(), stats)
        self._tangent(w, pt, mode, stats)
        pt.version = 0
        fscale = 1.0  # element force scale (N), updated along the path
        prev = None  # the last accepted point on the current set (secant rates of slip-rate events)
        h_max = MAX_STEP_FRACTION * target

        def evaluate(d, base):
            # the string reuses the last point's preconditioner for GMRES; the condensed (linear)
            # path's window inverse lives on the window (updated at the events, refined per point)
            pre = base.pre if base.version == version[0] and (base.h_string is not None or self.condensed) else None
            p = self._correct(w, base.eta + (d - base.d) * base.tangent, d, mode, X, sm(), stats, pre)
            self._tangent(w, p, mode, stats)
            p.version = version[0]
            return p

        def due(p, prev_p):
            g, gr, tol, kind = self.event_functions.all(p, mode, sigma, mu, fscale)
            if prev_p is not None:
                gp = self.event_functions.all(prev_p, mode, sigma, mu, fscale)[0]
                sec = (g - gp) / max(p.d - prev_p.d, 1e-300)
                gr = np.where(np.isnan(gr), sec, gr)
            flagged = (g <= tol) & ((g < -tol) | (gr < 0) | np.isnan(gr))
            return g, gr, tol, kind, flagged

        def switch(p, flagged, kind):
            changed = []
            g_now, _, tol_now, _ = self.event_functions.all(p, mode, sigma, mu, fscale)
            ftol = FORCE_RTOL * fscale + self.k_element * GAP_TOL
            F = p.el["F"]
            for i in np.flatnonzero(flagged):
                k = kind[i]
                if k == 1:  # touch-down: stick at the free tip's x
                    mode[i], X[i], touched[i] = STICK, p.el["tip"][0, i], True
                elif k == 2:  # stick -> slip opposite to the friction force (its rate's sign at touch-down)
                    s0 = np.sign(F[0, i]) if abs(F[0, i]) > ftol else np.sign(p.rate_F[0, i])
                    mode[i], sigma[i], x_start[i] = SLIP, -s0, X[i]
                elif k == 3:  # slip -> stick at the current point
                    mode[i], X[i], sigma[i] = STICK, float(p.el["Xc"][0, i]), 0.0
                elif k == 4:
                    mode[i], sigma[i] = FREE, 0.0
                stats[names[int(k)]] += 1
                version[0] += 1
                changed.append((int(i), int(k)))
                if self.verbose:
                    node = int(w.nodes[i]) - (w.n_nodes if w.nodes[i] > w.half else 0)
                    print(f"  path event at d = {p.d:.9g} m: element {node} "
                          f"{names[int(k)]}, g = {g_now[i]:.3e}, F = ({F[0, i]:.4g}, {F[1, i]:.4g}) N", file=sys.stderr)
            return changed

        def settle(p, flagged, kind):
            """Switch the flagged elements and re-solve on the new set at the same d, then switch the
            elements whose events the new set makes due there (a cascade: e.g. a slipping element whose
            slip rate turns negative when its neighbour touches down sticks at that d; a touched-down
            element whose friction demand exceeds the cone slips from the start)."""
            counts = np.zeros(n, int)
            for _ in range(4 * n + 4):
                switch(p, flagged, kind)
                counts += flagged
                if counts.max() > 6:
                    i = int(np.argmax(counts))
                    raise SolverError(f"friction path: no consistent state of element {int(w.nodes[i])} at "
                                      f"d = {p.d:.9g} m (its event switches back and forth)",
                                      status="InconsistentEvent", case=f"d = {p.d:.9g} m")
                p = evaluate(p.d, p)
                _, _, _, kind, flagged = due(p, None)
                if not flagged.any():
                    return p
            raise SolverError("friction path: event cascade did not end", status="InconsistentEvent")

        g, gr, tol, kind, flagged = due(pt, None)
        if flagged.any():
            pt = settle(pt, flagged, kind)
            breakpoints.append(pt.d)
        while pt.d < target:
            stats["steps"] += 1
            if stats["steps"] > MAX_STEPS:
                raise SolverError(f"friction path: more than {MAX_STEPS} steps", status="PathMaxSteps")
            fscale = max(fscale, float(np.abs(pt.el["F"]).max()))
            g, gr, tol, kind, _ = due(pt, prev)
            approach = (gr < 0) & np.isfinite(g) & (g > tol)
            d_cap = min(target, pt.d + h_max)
            d_next, trial = d_cap, None
            if approach.any():
                ahead = np.where(approach, -g / np.where(approach, gr, -1.0), np.inf)
                j = int(np.argmin(ahead))
                d_next = min(d_next, pt.d + float(ahead[j]))
                if d_next < d_cap and kind[j] in (1, 2, 4):
                    # the predicted event in this step: Newton on the bordered system (equilibrium and
                    # the event function of element j) lands on it (None: did not, step as usual)
                    trial = self._to_event(w, pt, j, int(kind[j]), d_next, d_cap, mode, X, sigma, mu, sm(), fscale,
                                           version[0], stats)
            d_next = max(d_next, pt.d + 1e-15)
            if trial is None:
                trial = evaluate(d_next, pt)
            g1, gr1, tol1, kind1, flagged = due(trial, pt)
            if self.verbose >= 2:
                j = int(np.argmin(np.where(approach, -g / np.where(gr < 0, gr, -1), np.inf))) if approach.any() else -1
                print(f"  path step {pt.d:.12g} -> {d_next:.12g} m: next element {j} kind {kind[j]} g {g[j]:.3e} "
                      f"-> {g1[j]:.3e} (tol {tol[j]:.1e}), rate {gr[j]:.3e}", file=sys.stderr)
            crossed = flagged & (g1 < -tol1)
            if crossed.any():  # an event inside the step: locate the earliest by Illinois
                frac = np.where(crossed, g / np.where(g - g1 != 0, g - g1, 1), np.inf)
                i = int(np.argmin(frac))
                trial, forced = locate(evaluate, i, pt, trial, lambda p: due(p, None), stats)
                g1, gr1, tol1, kind1, flagged = due(trial, pt)
                if forced >= 0:
                    flagged[forced] = True
            if flagged.any():
                fscale = max(fscale, float(np.abs(trial.el["F"]).max()))
                pt = settle(trial, flagged, kind1)
                breakpoints.append(pt.d)
                prev = None
            else:
                if getattr(trial, "approx", False):  # a bordered end point that stays on the set
                    self._tangent(w, trial, mode, stats)
                    trial.events = None
                prev, pt = pt, trial
        if self.condensed:
            pt = self._modal(w, pt, mode, X, sm())
            for k, v in w.inverse.stats.items():
                stats[k] = stats.get(k, 0) + v
        in_contact = mode > 0
        slip = np.where(mode == SLIP, pt.el["Xc"].ravel() - x_start, 0.0)
        return {"point": pt, "mode": mode.copy(), "sigma": sigma.copy(), "slip": slip, "touched": touched | in_contact,
                "breakpoints": breakpoints, "stats": stats, "in_contact": in_contact}
