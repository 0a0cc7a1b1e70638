"""Structured Newton solver of a reduced string-sidewall model with the static correction (mu = 0, flat road).

The problem is the corrected string model's own IPOPT NLP (:mod:`.static_nlp` with the residual
coordinates of :class:`~.window.Window`, docs/MODEL.md 2.3): the kept modal amplitudes eta (with the cut
modes' inflated offset in the fields) and the residual coordinates a of the window, z = T eta + z_c0 +
V_r a, G_r = V_r Lambda_r V_r^T, with the energy

    Pi(eta, a) = 1/2 sum k_j eta_j^2 - f . eta + 1/2 a^T Lambda_r^-1 a + sum_nodes S(u_k)
                 + sum_window [R(u_k + y) - R(u_k)] + sum_window e_i(z_i),

u_k the kept field, y the residual displacement (the u rows of V_r a), R = S - S_lin the strings'
remainder about the inflated state (:mod:`.residual`) and e_i the frictionless tread element minimised
over its contact point in closed form (:func:`.newton.contact_kernel`). At a window node the strings
therefore see S(u) - [S_lin(u) - S_lin(u_k)] with u = u_k + y, elsewhere S(u_k).

Newton matrix. With H(u) the string tangent (``sidewall.string_tangent``), H0 its inflated value and
D_i = H_tread,i + [H(u_i) - H0 on the u block] (3 x 3 per window node),

    H = [[K + Phi^T H~ Phi, 0], [0, Lambda_r^-1]] + B^T D B,   B = [T_w, V_r],

H~ = H(u_k) outside the window and H0 at its nodes. The kept bases of the reduced models are small (14
modes at 200 Hz, 46 at 1 kHz), so H is assembled densely (m + r rows, r <= 3n) and factorised by
Cholesky: every step is the exact Newton step (semismooth Newton with Armijo on Pi, the outer loop of
:func:`.newton.newton_iterations`). A Cholesky failure (H not positive definite) is a SolverError.

The result is reconstructed as the IPOPT solution is (:class:`.window.PathState` on the NLP's own window,
the complete-basis state with the strings' remainder force, ``StaticSolver._complete_eta``), and the KKT
conditions of the NLP are checked with the original kernels (``tread_element``, ``string_node``).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import SolverError
from ..model.tyre import TyreModel
from .newton import _Call, compiled_kernels, newton_iterations
from .newton_corrected import GRADIENT_RTOL, MAX_ITERATIONS, CorrectedNewtonSolver


class _StringWindow:
    """The corrected string NLP's window (:class:`~.window.Window` of the static solver, not condensed:
    T, z_offset, V_r, lam_r) with the strings' reference there and the mapped kernels."""

    def __init__(self, model: TyreModel, base, kernels):
        self.base = base
        self.n, self.nodes = base.n, base.nodes
        n, m = base.n, model.basis.n_modes
        self.theta = model.theta[base.nodes]
        self.m, self.r = m, base.n_residual
        self.V_r, self.lam_r = base.V_r, base.lam_r
        self.T = base.T
        # B = [T_w, V_r] node-major (n, 3, m + r): the window states' map from the NLP's belt variables
        self.B = np.concatenate([base.T, base.V_r], axis=1).reshape(3, n, m + self.r).transpose(1, 0, 2).copy()
        ref = model.correction.string_reference(base.nodes)
        self.u0, self.g0, self.h0 = ref[0:2], ref[2:4], ref[4:7]  # (2, n), (2, n), (3, n) rr, rt, tt
        self.contact = _Call(kernels["frictionless_contact"], n, (False, False, True, True))
        self.tread = _Call(kernels["tread_element"], n, (False,) * 5 + (True,))
        self.string = _Call(kernels["string_tangent"], n, (False, True))
        self.string_node = _Call(kernels["string_node"], n, (False, True))
        inside = np.zeros(model.params.n_nodes, bool)
        inside[base.nodes] = True
        self.inside = inside
        self.outside = np.flatnonzero(~inside)
        self.contact_outside = (_Call(kernels["frictionless_contact"], self.outside.size, (False, False, True, True))
                                if self.outside.size else None)


def _sym(h: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The 2 x 2 symmetric products [rr rt; rt tt] v, node by node (h: 3 x n, v: 2 x n)."""
    return np.array([h[0] * v[0] + h[1] * v[1], h[1] * v[0] + h[2] * v[1]])


class _Point:
    __slots__ = ("a", "energy", "grad", "tread", "active", "fields", "z", "h_kept", "h_window")


class StringCorrectedNewtonSolver(CorrectedNewtonSolver):
    """Semismooth Newton solver of the corrected string model's frictionless flat-road static problem."""

    def __init__(self, static):
        super().__init__(static)
        model = self.model
        self.kernels = kernels = compiled_kernels(model)
        N = model.params.n_nodes
        self.string_all = _Call(kernels["string_tangent"], N, (False, True))
        self.string_node_all = _Call(kernels["string_node"], N, (False, True))
        self.map = model.trig_map
        b = model.basis
        self.phi_r, self.phi_t = b.phi_r, b.phi_t

    def window(self, half: int) -> _StringWindow:
        return self._windows.get_or_build(half, lambda: _StringWindow(self.model, self.static.window(half),
                                                                      self.kernels))

    # --- evaluation ------------------------------------------------------------------------------
    def _fields(self, w: _StringWindow, x: np.ndarray):
        """Kept fields (3 x N, with the cut modes' inflated offset), window states z (3 x n) and the
        residual displacement (3 x n) of the belt variables x = [eta; a]."""
        fields = self.map.fields(x[:w.m]) + self.model.static_offset
        y = (w.V_r @ x[w.m:]).reshape(3, w.n)
        return fields, fields[:, w.nodes] + y, y

    def _point(self, w: _StringWindow, x: np.ndarray, level: float) -> _Point:
        model, m = self.model, w.m
        pt = _Point()
        pt.a = x
        eta, a = x[:m], x[m:]
        fields, z, y = self._fields(w, x)
        sk = self.string_all(fields[:2], model.p)  # S, dS/du, H at the kept field (every node)
        su = w.string(z[:2], model.p)  # at the window's full displacement u = u_k + y
        out = w.contact(w.theta, z, level, model.p)
        yu = y[:2]
        du = fields[:2, w.nodes] - w.u0
        # S_lin(u_k + y) - S_lin(u_k) = g0 . y + y^T H0 (u_k - u0) + 1/2 y^T H0 y
        lin = float(np.sum(w.g0 * yu + _sym(w.h0, yu) * (du + 0.5 * yu)))
        inside = w.inside
        e = (0.5 * float(np.sum(model.stiffness * eta * eta)) - float(model.inflation_load @ eta)
             + 0.5 * float(np.sum(a * a / w.lam_r)) + float(sk[0][0, ~inside].sum()) + float(su[0].sum()) - lin
             + float(out[0].sum()))
        pt.energy = e if math.isfinite(e) else math.inf
        # gradients: in u_k, S'(u_k) outside and S'(u) - H0 y at the window; in y, S'(u) - S_lin'(u)
        W = np.zeros((3, model.params.n_nodes))
        W[:2] = sk[1]
        H0y = _sym(w.h0, yu)
        W[:2, w.nodes] = su[1] - H0y
        W[:, w.nodes] += out[1]
        gy = out[1].copy()
        gy[:2] += su[1] - w.g0 - _sym(w.h0, z[:2] - w.u0)
        pt.grad = np.concatenate([model.stiffness * eta - model.inflation_load + self.map.adjoint(W),
                                  a / w.lam_r + w.V_r.T @ gy.ravel()])
        pt.tread, pt.active, pt.fields, pt.z = out, out[5].ravel() < 0, fields, z
        h = sk[2].copy()
        h[:, w.nodes] = w.h0  # H~: H(u_k) outside, H0 at the window
        pt.h_kept, pt.h_window = h, su[2] - w.h0
        return pt

    def _direction(self, w: _StringWindow, pt: _Point) -> np.ndarray:
        """The exact Newton step -H^-1 g (dense H, Cholesky)."""
        import scipy.linalg as sla

        m, n = w.m, w.n
        h, pr, pt_ = pt.h_kept, self.phi_r, self.phi_t
        K = pr.T @ (h[0][:, None] * pr + h[1][:, None] * pt_) + pt_.T @ (h[1][:, None] * pr + h[2][:, None] * pt_)
        K[np.diag_indices(m)] += self.model.stiffness
        D = pt.tread[2].reshape(3, n, 3).transpose(1, 0, 2).copy()  # (n, 3, 3)
        hw = pt.h_window
        D[:, 0, 0] += hw[0]
        D[:, 0, 1] += hw[1]
        D[:, 1, 0] += hw[1]
        D[:, 1, 1] += hw[2]
        B = w.B
        H = B.reshape(3 * n, -1).T @ np.einsum("kfg,kgj->kfj", D, B).reshape(3 * n, -1)
        H[:m, :m] += K
        H[np.arange(m, m + w.r), np.arange(m, m + w.r)] += 1.0 / w.lam_r
        H = 0.5 * (H + H.T)
        try:
            factor = sla.cho_factor(H, check_finite=False)
        except np.linalg.LinAlgError:
            raise SolverError("corrected string Newton: the Newton matrix is not positive definite",
                              status="IndefiniteHessian") from None
        return -sla.cho_solve(factor, pt.grad, check_finite=False)

    def _scale(self, w: _StringWindow, pt: _Point) -> float:
        """Force scale: the largest inflation modal force or tread force in the belt variables."""
        q = pt.tread[1].ravel()
        return max(float(np.abs(self.model.inflation_load).max()), float(np.abs(w.T.T @ q).max()),
                   float(np.abs(w.V_r.T @ q).max()), 1e-30)

    def _newton(self, w: _StringWindow, level: float):
        model = self.model
        tips = model.free_tips(model.inflated.eta)  # the geometric intersection, as the IPOPT start
        push = np.maximum(level - tips[1], 0.0) / np.maximum(np.cos(model.theta), 0.2)
        p = model.params
        eta = model.inflated.eta + p.m * p.ds * self.map.adjoint(np.array([-push, 0 * push, 0 * push])) / model.basis.mass
        x0 = np.concatenate([eta, np.zeros(w.r)])
        pt, it, _ = newton_iterations(lambda x: self._point(w, x, level), lambda q, s: (self._direction(w, q), None),
                                      self._point(w, x0, level), lambda q: q.a, lambda q: self._scale(w, q),
                                      "corrected string Newton", "newton-corrected", MAX_ITERATIONS, GRADIENT_RTOL,
                                      self.verbose)
        return pt, it

    def _kkt(self, w: _StringWindow, state) -> dict[str, float]:
        """KKT residuals of the corrected string NLP at the returned point from the original kernels (the
        PathState's tread forces, ``string_node``): stationarity in eta and a (relative to the force scale),
        |F_x| / peak F_y, feasibility and the sign of F_y."""
        model, m = self.model, w.m
        x = state.belt
        fields, z, y = self._fields(w, x)
        Qk = np.asarray(self.string_node_all(fields[:2], model.p)[1])  # string forces -dS/du at u_k
        Qu = np.asarray(w.string_node(z[:2], model.p)[1])  # at u = u_k + y
        if not (np.all(np.isfinite(Qk)) and np.all(np.isfinite(Qu))):
            model.check_string_domain(x[:m], where="at the corrected string Newton solution")
        inside = state.in_contact
        Q = np.where(inside, state.Q, 0.0)
        W = np.zeros((3, model.params.n_nodes))
        W[:2] = Qk
        W[:2, w.nodes] = Qu + _sym(w.h0, y[:2])
        W[:, w.nodes] += Q
        ga = Q.copy()
        ga[:2] += Qu + w.g0 + _sym(w.h0, z[:2] - w.u0)  # tread + remainder force -(S'(u) - S_lin'(u))
        modal = self.map.adjoint(W)
        VQ = w.V_r.T @ ga.ravel()
        scale = max(float(np.abs(model.inflation_load).max()), float(np.abs(modal).max()), float(np.abs(VQ).max()))
        residual = np.concatenate([model.stiffness * x[:m] - model.inflation_load - modal, x[m:] / w.lam_r - VQ])
        force = np.where(inside, state.force, 0.0)
        peak = max(float(force[1].max()), 1e-30)
        return {"stationarity": float(np.abs(residual).max()) / scale,
                "tangential": float(np.abs(force[0]).max()) / peak,
                "feasibility": max(0.0, -float(np.min(state.gap))),
                "normal_sign": max(0.0, -float(force[1].min())) / peak}


__all__ = ["StringCorrectedNewtonSolver"]
