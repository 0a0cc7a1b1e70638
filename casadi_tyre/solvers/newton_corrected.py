"""Structured Newton solver of a reduced model with the static correction (mu = 0, flat road).

The problem is the corrected model's own IPOPT NLP (:mod:`casadi_tyre.solvers.static` on the condensed
:class:`~casadi_tyre.solvers.window.Window`, docs/MODEL.md 2.3): the linear ring of the kept modes plus the
cut modes' residual flexibility, condensed exactly onto the window node states

    z = z0 + V a,   V diag(lam) V^T = T_w K^-1 T_w^T + G_r   (kept + residual flexibility),

z0 the inflated window states (kept modes and the cut modes' inflated offset), with the energy

    Pi(a) = 1/2 sum_j a_j^2 / lam_j + sum_window e_i(z_i),

e_i the frictionless tread element minimised over its contact point on the flat road in closed form
(:func:`.newton.contact_kernel`, the same reduction as :mod:`.newton`). Pi is C^1 and piecewise C^2;
semismooth Newton on it with an Armijo search on Pi is the primal-dual active-set method. Newton matrix
Lambda^-1 + V_A^T H_A V_A: applied exactly by Woodbury on the active elements with the window flexibility
G = V Lambda V^T (built once per window), a capacitance matrix of 3|A| rows. No modal vectors inside the
iterations; the kept amplitudes and the complete-basis state follow from the converged window forces by the
same reconstruction as the IPOPT solution (:class:`~casadi_tyre.solvers.window.PathState`,
``StaticSolver._complete_eta``).

After convergence the KKT conditions of the condensed NLP are checked with the original tread kernel
(stationarity in a, in X, feasibility, sign of the normal force); a failing answer raises
:class:`SolverError` (``method="auto"`` then solves with IPOPT).

Where it applies (:func:`unsupported`): static correction, linear kinematics, mu = 0, flat road. Friction:
the exact friction path on the same window equations (:mod:`.friction_corrected`, linear sidewall). The
string sidewall's corrected model (strings nonlinear outside the window, docs/MODEL.md 2.3) has its own
solver on the NLP's kept and residual coordinates (:class:`StringCorrectedNewtonSolver`, its equations in
:mod:`.newton_corrected_string`).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import SolverError
from ..lru import LRUDict
from ..model.tyre import TyreModel
from ..results import StaticResult
from . import newton_corrected_string as cs
from .newton import compiled_kernels
from .newton_common import (STATUS, ContactWindow, check_kkt, contact_residuals, converged_stats, grow_window,
                            newton_iterations, projected_start, radial_push, road_and_harmonics_unsupported,
                            window_too_small)
from .window import PathState, Window

#: Newton iterations before giving up.
MAX_ITERATIONS = 60
#: Converged when the largest residual of Pi's gradient is below this fraction of the tread force scale
#: (max |V^T grad e|). Measured round-off floor: ~1e-15..1e-14 (400 nodes, 10-50 mm).
GRADIENT_RTOL = 1e-11
#: Accepted KKT residuals of the returned point (relative to the force scale / peak normal force).
KKT_RTOL = 1e-9
METHOD = "newton-corrected"


def unsupported(model: TyreModel, mu: float) -> str:
    """Why this solver does not apply ("" if it does)."""
    if not model.static_correction:
        return "no static correction (solvers/newton.py)"
    if model.exact:
        return "exact kinematics (complete model only)"
    if mu != 0:
        return f"mu = {mu:g} > 0 (friction: the exact friction path, solvers/friction_corrected.py)"
    return road_and_harmonics_unsupported(model, harmonics=model.string is not None)


class _Window(ContactWindow):
    """The condensed window (:class:`Window`, condensed) with its flexibility G = V Lambda V^T and the
    mapped frictionless contact kernel."""

    def __init__(self, model: TyreModel, half: int, kernel, tread):
        self.base = base = Window(model, half, condense=True)
        super().__init__(model, base.nodes, kernel, tread)
        self.lam, self.V, self.z0 = base.lam, base.V, base.z0
        self.G = (base.V * base.lam) @ base.V.T  # field-major (f * n + a), as T_w
        scale = np.concatenate([np.ones(2 * base.n), np.full(base.n, model.params.R)])
        self.project = (base.V * (scale**2)[:, None]).T  # a of a window displacement (V's scaled columns are orthonormal)


class _State(PathState):
    """The IPOPT path's state of a condensed window (reconstruction of eta, forces, contact flags), with the
    original tread kernel compiled (:func:`.newton.compiled_kernels`) instead of CasADi's VM."""

    def __init__(self, model, w: _Window, belt, contact, deflection):
        self._w = w
        super().__init__(model, w.base, belt, contact, deflection)

    def _tread(self, belt, contact):
        w = self._w
        return w.tread(w.theta, self.window.states(belt), np.zeros((3, w.n)), contact, np.zeros((2, w.n)),
                       self.model.p)


class _Point:
    __slots__ = ("a", "energy", "grad", "tread", "active")


class CorrectedNewtonSolver:
    """Semismooth Newton solver of the corrected reduced model's frictionless flat-road static problem.
    Constructed for a string-sidewall model it is the :class:`StringCorrectedNewtonSolver` (the corrected
    string NLP: kept modes and residual coordinates)."""

    def __new__(cls, static):
        if cls is CorrectedNewtonSolver and static.model.string is not None:
            return super().__new__(StringCorrectedNewtonSolver)
        return super().__new__(cls)

    def __init__(self, static):
        """``static``: the model's :class:`~casadi_tyre.solvers.static.StaticSolver` (its window checks and
        the reconstruction of the complete-basis state are the IPOPT path's)."""
        self.static, self.model = static, static.model
        why = unsupported(self.model, 0.0)
        if why:
            raise SolverError(f"corrected Newton does not apply: {why}", status="Unsupported")
        self.verbose = static.options.verbose
        kernels = compiled_kernels(self.model)
        self.kernel, self.tread = kernels["frictionless_contact"], kernels["tread_element"]
        self._windows: LRUDict = LRUDict(8)

    def window(self, half: int) -> _Window:
        return self._windows.get_or_build(half, lambda: _Window(self.model, half, self.kernel, self.tread))

    def _point(self, w: _Window, a: np.ndarray, level: float) -> _Point:
        pt = _Point()
        pt.a = a
        out = w.contact(w.theta, (w.z0 + w.V @ a).reshape(3, w.n), level, self.model.p)
        e = 0.5 * float(np.sum(a * a / w.lam)) + float(out[0].sum())
        pt.energy = e if math.isfinite(e) else math.inf
        pt.grad = a / w.lam + w.V.T @ out[1].ravel()
        pt.tread, pt.active = out, out[5].ravel() < 0
        return pt

    def _direction(self, w: _Window, pt: _Point) -> np.ndarray:
        """-(Lambda^-1 + V_A^T H_A V_A)^-1 g = -(Lambda g - Lambda V_A^T (I + H_A G_AA)^-1 H_A V_A Lambda g)."""
        Lg = w.lam * pt.grad
        A = np.flatnonzero(pt.active)
        na = len(A)
        if not na:
            return -Lg
        n = w.n
        rows = (np.arange(3)[:, None] * n + A).ravel()  # field-major: f * na + k
        He = pt.tread[2].reshape(3, n, 3)[:, A, :]  # [f, k, g]
        H = np.zeros((3, na, 3, na))
        k = np.arange(na)
        H[:, k, :, k] = He.transpose(1, 0, 2)
        H = H.reshape(3 * na, 3 * na)
        C = H @ w.G[np.ix_(rows, rows)]
        C[np.diag_indices(3 * na)] += 1.0
        VA = w.V[rows]
        return -(Lg - w.lam * (VA.T @ np.linalg.solve(C, H @ (VA @ Lg))))

    def _newton(self, w: _Window, level: float) -> tuple[_Point, int]:
        gap0 = w.contact(w.theta, w.z0.reshape(3, w.n), level, self.model.p)[5].ravel()
        push = radial_push(-gap0, w.theta)  # the geometric intersection
        dz = np.concatenate([-push, np.zeros(2 * w.n)])
        pt, it, _ = newton_iterations(lambda x: self._point(w, x, level), lambda q, s: (self._direction(w, q), None),
                                      self._point(w, w.project @ dz, level), lambda q: q.a,
                                      lambda q: max(float(np.abs(w.V.T @ q.tread[1].ravel()).max()), 1e-30),
                                      "corrected Newton", "newton-corrected", MAX_ITERATIONS, GRADIENT_RTOL,
                                      self.verbose, running_scale=False)
        return pt, it

    def result(self, deflection: float, mu: float, half: int, start: float) -> StaticResult:
        """Equilibrium at ``deflection`` (m) as a :class:`StaticResult` (window grown while the contact
        reaches its edges or a tip outside it penetrates); ``start``: the caller's perf_counter start."""
        if mu != 0:
            raise SolverError(f"corrected Newton needs mu = 0 (got {mu:g})", status="Unsupported")
        model, static = self.model, self.static
        level = model.road_level(deflection)
        case = f"d = {deflection:.6g} m"

        def iterate(w: _Window):
            pt, its = self._newton(w, level)
            state = _State(model, w, pt.a, np.asarray(pt.tread[4]), deflection)
            return pt, its, state, static._complete_eta(w.base, state.eta, state.Q, state.belt)

        w, (pt, its, state, complete_eta) = grow_window(self.window, iterate,
                                                        lambda w, out: self._too_small(w, out[2], out[3], level), half,
                                                        model.params.n_nodes, "corrected Newton", case)
        kkt = self._kkt(w, state)
        check_kkt(kkt, KKT_RTOL, "corrected Newton", case, its)
        solver = converged_stats(its, start, kkt, METHOD)
        states = np.where(state.in_contact, "slip", "free")
        force = np.where(state.in_contact, state.force, 0.0)
        return StaticResult.build(model, state.eta, w.nodes, state.contact, force, state.gap, state.in_contact,
                                  states, np.zeros(w.n), deflection, mu, solver,
                                  complete_eta=complete_eta)

    def _too_small(self, w: _Window, state: PathState, complete_eta: np.ndarray, level: float) -> str:
        """Contact at the window's edges, or a free tip outside it below the road: the corrected belt outside
        the window is the complete basis's state (kept modes and the cut modes' quasi-static response)."""
        model = self.model
        return window_too_small(w, state.in_contact, lambda: w.contact_outside(
            model.theta[w.outside], model.correction.complete.node_states(complete_eta, w.outside), level, model.p)[5])

    @staticmethod
    def _kkt(w: _Window, state: PathState) -> dict[str, float]:
        """KKT residuals of the condensed NLP at the returned point from the original tread kernel (the
        PathState's forces): stationarity a / lam - V^T Q (relative to max |V^T Q|), |F_x| / peak F_y,
        feasibility (penetration, m) and the sign of F_y."""
        inside = state.in_contact
        Q = np.where(inside, state.Q, 0.0)
        VQ = w.V.T @ Q.ravel()
        scale = max(float(np.abs(VQ).max()), 1e-30)
        force = np.where(inside, state.force, 0.0)
        return {"stationarity": float(np.abs(state.belt / w.lam - VQ).max()) / scale,
                **contact_residuals(force, state.gap)}


class _StringPoint:
    __slots__ = ("a", "energy", "grad", "tread", "active", "h_kept", "h_window")


class StringCorrectedNewtonSolver(CorrectedNewtonSolver):
    """Semismooth Newton solver of the corrected string model's frictionless flat-road static problem."""

    def __init__(self, static):
        super().__init__(static)
        self.kernels = compiled_kernels(self.model)
        self.map = self.model.trig_map
        self._tips: np.ndarray | None = None  # free-tip heights of the inflated tyre (the start's reference)

    def window(self, half: int) -> cs.StringWindow:
        return self._windows.get_or_build(half, lambda: cs.StringWindow(self.model, self.static.window(half),
                                                                      self.kernels))

    def _point(self, w: cs.StringWindow, x: np.ndarray, level: float) -> _StringPoint:
        model, m = self.model, w.m
        pt = _StringPoint()
        pt.a = x
        eta, a = x[:m], x[m:]
        fields, z, y = cs.belt_states(model, w, self.map, x)
        every, window = w.strings["string_tangent"]
        sk = every(fields[:2], model.p)  # S, dS/du, H at the kept field (every node)
        su = window(z[:2], model.p)  # at the window's full displacement u = u_k + y
        out = w.contact(w.theta, z, level, model.p)
        yu = y[:2]
        # S_lin(u_k + y) - S_lin(u_k) = g0 . y + y^T H0 (u_k - u0) + 1/2 y^T H0 y
        lin = float(np.sum(w.g0 * yu + cs.sym_product(w.h0, yu) * (fields[:2, w.nodes] - w.u0 + 0.5 * yu)))
        e = (0.5 * float(np.sum(model.stiffness * eta * eta)) - float(model.inflation_load @ eta)
             + 0.5 * float(np.sum(a * a / w.lam_r)) + float(sk[0][0, w.outside].sum()) + float(su[0].sum()) - lin
             + float(out[0].sum()))
        pt.energy = e if math.isfinite(e) else math.inf
        pt.grad = cs.gradient(model, w, self.map, x, fields, z, y, sk[1], su[1], out[1])[0]
        pt.tread, pt.active = out, out[5].ravel() < 0
        h = sk[2].copy()
        h[:, w.nodes] = w.h0  # H~: H(u_k) outside, H0 at the window
        pt.h_kept, pt.h_window = h, su[2] - w.h0
        return pt

    def _direction(self, w: cs.StringWindow, pt: _StringPoint) -> np.ndarray:
        """The exact Newton step -H^-1 g (dense H, :func:`.newton_corrected_string.dense_matrix`; Cholesky)."""
        import scipy.linalg as sla

        D = pt.tread[2].reshape(3, w.n, 3).transpose(1, 0, 2)  # (n, 3, 3)
        H = cs.dense_matrix(self.model, w, pt.h_kept, pt.h_window, D)
        try:
            factor = sla.cho_factor(0.5 * (H + H.T), check_finite=False)
        except np.linalg.LinAlgError:
            raise SolverError("corrected string Newton: the Newton matrix is not positive definite",
                              status="IndefiniteHessian") from None
        return -sla.cho_solve(factor, pt.grad, check_finite=False)

    def _scale(self, w: cs.StringWindow, pt: _StringPoint) -> float:
        """Force scale: the largest inflation modal force or tread force in the belt variables."""
        q = pt.tread[1].ravel()
        return max(float(np.abs(self.model.inflation_load).max()), float(np.abs(w.T.T @ q).max()),
                   float(np.abs(w.V_r.T @ q).max()), 1e-30)

    def _newton(self, w: cs.StringWindow, level: float):
        model = self.model
        if self._tips is None:  # the geometric intersection, as the IPOPT start
            self._tips = model.free_tips(model.inflated.eta)[1]
        push = radial_push(level - self._tips, model.theta)
        eta = projected_start(model, np.array([-push, 0 * push]))
        x0 = np.concatenate([eta, np.zeros(w.r)])
        pt, it, _ = newton_iterations(lambda x: self._point(w, x, level), lambda q, s: (self._direction(w, q), None),
                                      self._point(w, x0, level), lambda q: q.a, lambda q: self._scale(w, q),
                                      "corrected string Newton", "newton-corrected", MAX_ITERATIONS, GRADIENT_RTOL,
                                      self.verbose)
        return pt, it

    def _kkt(self, w: cs.StringWindow, state) -> dict[str, float]:
        """KKT residuals of the corrected string NLP at the returned point from the original kernels (the
        PathState's tread forces, ``string_node``): stationarity in eta and a
        (:func:`.newton_corrected_string.stationarity`),
        |F_x| / peak F_y, feasibility and the sign of F_y."""
        inside = state.in_contact
        force = np.where(inside, state.force, 0.0)
        return {"stationarity": cs.stationarity(self.model, w, self.map, state.belt, np.where(inside, state.Q, 0.0),
                                             w.strings),
                **contact_residuals(force, state.gap)}


__all__ = ["CorrectedNewtonSolver", "StringCorrectedNewtonSolver", "unsupported", "STATUS", "METHOD"]
