"""Exact friction path of a reduced model with the static correction (flat road, mu > 0).

The linear sidewall's branch of :mod:`.friction_path` follows the quasi-static path in the window states z
alone: residual z - z0 - G Q(z, d), G the window flexibility, z0 the inflated window states. For the
corrected model (docs/MODEL.md 2.3) the window equation is z = T_k eta_k + z_c0 + G_r f_w with
K_kk eta_k = f_inflation + T_k^T f_w, i.e. the same residual with

    G = T_w K_kk^-1 T_w^T + G_r   (kept + residual flexibility),   z0 = T_w eta_k,inflated + z_c0

(z_c0: the cut modes' inflated window states). With these two (:meth:`CorrectedFrictionPath.window`) the
path, its events and its corrector are the corrected model's own equations, unchanged code. What differs
is the end: the corrected window states are not the kept field T_w eta_k, so the end point keeps the
window point (:meth:`_end_point`), the KKT/Coulomb check is that of the condensed equations with the
original tread kernel at z (:meth:`_kkt`), the state is reported in the complete basis as the IPOPT path
reports it (``StaticSolver._complete_eta``), and the window test looks at the complete-basis belt outside
the window (:meth:`_too_small`).

String sidewall (:class:`CorrectedStringFrictionPath`): the path in the corrected string NLP's belt
variables x = [eta; a] (kept amplitudes and residual coordinates, docs/MODEL.md 2.3), residual and dense
Jacobian from :mod:`.newton_corrected_string` (the frictionless solver's energy gradient and Hessian with
the path kernel's tread forces and blocks), LU per point; the same hooks at the end.
"""

from __future__ import annotations

import numpy as np

from ..model.tyre import TyreModel
from . import newton, newton_corrected
from . import newton_corrected_string as cs
from .friction_kernels import coulomb_residuals, outputs
from .friction_path import Z_FLOOR, FrictionPath, _Point, _Win
from .window_inverse import WindowInverse


def unsupported(model: TyreModel, mu: float) -> str:
    """Why the corrected model's exact friction path does not apply ("" if it does)."""
    if mu <= 0:
        return "mu = 0 (frictionless: the corrected Newton solver)"
    why = newton_corrected.unsupported(model, 0.0)
    if why:
        return why
    orders = np.array([m.n for m, _ in model.basis.columns] or [0])
    if 2 * orders.max() >= model.params.n_nodes or np.any(model.stiffness <= 0):  # newton.NewtonSolver's maps
        return "a kept harmonic order reaches n_nodes / 2, or a kept mode has zero stiffness"
    return ""


class CorrectedFrictionPath(FrictionPath):
    """:class:`FrictionPath` on the corrected window equations (linear sidewall). Constructed for a
    string-sidewall model it is the :class:`CorrectedStringFrictionPath`."""

    def __new__(cls, newton_solver, static, verbose: int = 0):
        if cls is CorrectedFrictionPath and newton_solver.model.string is not None:
            return super().__new__(CorrectedStringFrictionPath)
        return super().__new__(cls)

    def __init__(self, newton_solver: newton.NewtonSolver, static, verbose: int = 0):
        """``newton_solver``: the reduced model's :class:`~.newton.NewtonSolver` (its kept-mode maps and
        window kernels); ``static``: its :class:`~.static.StaticSolver` (the complete-basis reconstruction)."""
        super().__init__(newton_solver, verbose)
        self.static, self.correction = static, self.model.correction

    def window(self, half: int) -> _Win:
        return self._windows.get_or_build(half, lambda: self._corrected_window(half))

    def _corrected_window(self, half: int) -> _Win:
        w = _Win(self.ns, half)
        n = w.n
        w.correction = c = self.correction.window(w.nodes)  # field-major (f * n + a), as the node operator
        w.n_residual = 0
        w.G = w.G + c.G_r.reshape(3, n, 3, n).transpose(1, 0, 3, 2).reshape(3 * n, 3 * n)  # node-major
        w.z0 = w.z0 + c.z_cut.reshape(3, n).T.ravel()
        w.inverse = WindowInverse(w.G)  # the active-block inverse of the corrected flexibility
        return w

    def _end_point(self, w: _Win, pt: _Point, eta, mode, X, sm) -> _Point:
        """The polished window point, with ``eta`` the kept amplitudes and ``fields`` its window states z
        (3 x n): the corrected belt at the window nodes."""
        pt.fields = pt.eta.reshape(w.n, 3).T.copy()
        pt.eta = eta
        return pt

    def _tread(self, w: _Win, pt: _Point, contact):
        """The original tread kernel (compiled) at the end point's window states and ``contact``."""
        return self.ns.window(w.half).tread(w.theta, pt.fields, np.zeros((3, w.n)), contact, np.zeros((2, w.n)),
                                            self.model.p)

    def _kkt(self, w: _Win, pt: _Point, contact, in_contact, mode, sigma, mu, level):
        """Stationarity of the condensed equations z - z0 - G Q(z, c) from the original kernel's Q
        (relative to the window displacement max |z - z0|, at least Z_FLOOR, as the path's corrector) and
        the Coulomb residuals; returns them and the forces F (zero off contact)."""
        out = self._tread(w, pt, contact)
        F = np.where(in_contact, out[0], 0.0)
        Q = np.where(in_contact, out[1], 0.0)
        z = pt.fields.T.ravel()
        R = z - w.z0 - w.G @ Q.T.ravel()
        scale = max(float(np.abs(z - w.z0).max()), Z_FLOOR)
        kkt = {"stationarity": float(np.abs(R).max()) / scale,
               **coulomb_residuals(F, out[3], contact, in_contact, mode, sigma, mu, level)}
        return kkt, F

    def _complete_eta(self, w: _Win, pt: _Point, contact, in_contact):
        Q = np.where(in_contact, self._tread(w, pt, contact)[1], 0.0)
        return self.static._complete_eta(w, pt.eta, Q)

    def _too_small(self, w: _Win, out) -> str:
        """Contact reaching the window's edges, or a free tip of the corrected belt (complete basis) outside
        it below the road."""
        edge = np.r_[0:2, w.n - 2:w.n]
        if np.any(out["touched"][edge]):
            return "edge"
        if w.outside.size:
            pt, model = out["point"], self.model
            level = model.road_level(pt.d)
            contact = np.where(out["in_contact"], np.vstack([pt.el["Xc"].ravel(), np.full(w.n, level)]),
                               pt.el["tip"])
            complete = self.correction.complete
            z = complete.node_states(self._complete_eta(w, pt, contact, out["in_contact"]), w.outside)
            gap = w.base.contact_outside(model.theta[w.outside], z, level, model.p)[5]
            if np.any(gap < -1e-9):
                return "outside"
        return ""


class _XPoint(_Point):
    """A path point of the corrected string model: ``eta`` is the path's state x = [eta; a] (the kept
    amplitudes only after the path, :meth:`CorrectedStringFrictionPath.solve`), ``x`` the state."""

    __slots__ = ("x",)


class CorrectedStringFrictionPath(CorrectedFrictionPath):
    """:class:`FrictionPath` on the corrected string NLP's equations (docs/MODEL.md 2.3): the state is the
    NLP's x = [eta; a] (kept amplitudes, residual coordinates), the residual its energy gradient with the
    path kernel's tread forces (:func:`.newton_corrected_string.gradient`), the Jacobian dense
    (:func:`.newton_corrected_string.dense_matrix` with the element blocks -dQ/dz, LU as the string path's
    few-mode solves), the window map from x to the window states B = [T_w, V_r] (``w.Tn``: the path's
    tangent and event maps)."""

    def __init__(self, newton_solver: newton.NewtonSolver, static, verbose: int = 0):
        super().__init__(newton_solver, static, verbose)
        self.dense = True  # the NLP's kept + residual coordinates (14 + 3n at 200 Hz): LU of the dense Jacobian

    def _corrected_window(self, half: int) -> _Win:
        w = _Win(self.ns, half, self.low)
        sw = self.static.window(half)
        cs.window_data(w, self.model, sw)
        w.static_window = sw
        w.Tn = w.B.reshape(3 * w.n, -1)  # node-major rows (a, f), as the string path's T_w
        w.strings = cs.string_kernels(w, self.ns.kernels, self.model.params.n_nodes)
        return w

    def _start(self, w: _Win) -> np.ndarray:
        return np.concatenate([self.model.inflated.eta, np.zeros(w.r)])

    def _eval_modal(self, w: _Win, x, d, mode, X, sm) -> _Point:
        model = self.model
        pt = _XPoint()
        pt.d, pt.eta, pt.x, pt.scale = d, x, x, None
        fields, z, y = cs.belt_states(model, w, self.map, x)
        pt.fields = fields
        out = w.kernel(w.theta, z, X, model.road_level(d), mode, sm, model.p)
        pt.el = outputs(out)
        every, window = w.strings["string_tangent"]
        sk, su = every(fields[:2], model.p), window(z[:2], model.p)
        pt.R = cs.gradient(model, w, self.map, x, fields, z, y, sk[1], su[1], -pt.el["Q"])[0]
        h = sk[2].copy()
        h[:, w.nodes] = w.h0
        pt.h_string = (h, su[2] - w.h0)  # H~ and H(u) - H0 on the window (:meth:`_dense_jacobian`)
        return pt

    def _dense_jacobian(self, w: _Win, pt: _Point) -> np.ndarray:
        He = -pt.el["dQdz"].reshape(3, w.n, 3).transpose(1, 0, 2)
        return cs.dense_matrix(self.model, w, pt.h_string[0], pt.h_string[1], He)

    def _scale(self, w: _Win, pt: _Point) -> float:
        if pt.scale is None:
            q = pt.el["Q"].ravel()
            pt.scale = max(float(np.abs(self.model.inflation_load).max()), float(np.abs(w.static_window.T.T @ q).max()),
                           float(np.abs(w.V_r.T @ q).max()), 1e-30)
        return pt.scale

    def solve(self, deflection: float, mu: float, half: int, breakpoints_only: bool = False):
        out = super().solve(deflection, mu, half, breakpoints_only)
        pt = out["point"]
        pt.eta = pt.x[:out["window"].m]  # the kept amplitudes (the result's eta)
        return out

    def _tread(self, w: _Win, pt: _Point, contact):
        z = cs.belt_states(self.model, w, self.map, pt.x)[1]
        return self.ns.window(w.half).tread(w.theta, z, np.zeros((3, w.n)), contact, np.zeros((2, w.n)), self.model.p)

    def _kkt(self, w: _Win, pt: _Point, contact, in_contact, mode, sigma, mu, level):
        """Stationarity of the corrected string NLP from the original kernels (tread at the window states and
        ``contact``, strings: :func:`.newton_corrected_string.stationarity`) and the Coulomb residuals."""
        out = self._tread(w, pt, contact)
        F = np.where(in_contact, out[0], 0.0)
        Q = np.where(in_contact, out[1], 0.0)
        kkt = {"stationarity": cs.stationarity(self.model, w, self.map, pt.x, Q, w.strings),
               **coulomb_residuals(F, out[3], contact, in_contact, mode, sigma, mu, level)}
        return kkt, F

    def _complete_eta(self, w: _Win, pt: _Point, contact, in_contact):
        Q = np.where(in_contact, self._tread(w, pt, contact)[1], 0.0)
        return self.static._complete_eta(w.static_window, pt.x[:w.m], Q, pt.x)


__all__ = ["CorrectedFrictionPath", "CorrectedStringFrictionPath", "unsupported"]
