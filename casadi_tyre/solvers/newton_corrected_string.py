"""The equations of a reduced string-sidewall model with the static correction for the structured solvers.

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
:func:`.newton_common.newton_iterations`). A Cholesky failure (H not positive definite) is a SolverError.

Here: the window data (:func:`window_data`, :class:`StringWindow`), the energy gradient (:func:`gradient`),
the dense Newton matrix (:func:`dense_matrix`) and the KKT stationarity with the original kernels
(:func:`stationarity`). The frictionless solver is :class:`.newton_corrected.StringCorrectedNewtonSolver`
(the result reconstructed as the IPOPT solution is: :class:`.window.PathState` on the NLP's own window,
the complete-basis state with the strings' remainder force), the friction path
:class:`.friction_corrected.CorrectedStringFrictionPath`.
"""

from __future__ import annotations

import numpy as np

from ..buffers import MappedCall
from ..model.tyre import TyreModel
from .newton_common import ContactWindow


class StringWindow(ContactWindow):
    """The corrected string NLP's window (:class:`~.window.Window` of the static solver, not condensed:
    T, z_offset, V_r, lam_r) with the strings' reference there (:func:`window_data`) and the mapped kernels."""

    def __init__(self, model: TyreModel, base, kernels):
        super().__init__(model, base.nodes, kernels["frictionless_contact"], kernels["tread_element"])
        self.base = base
        self.T = base.T
        window_data(self, model, base)
        self.strings = string_kernels(self, kernels, model.params.n_nodes)


def sym_product(h: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The 2 x 2 symmetric products [rr rt; rt tt] v, node by node (h: 3 x n, v: 2 x n)."""
    return np.array([h[0] * v[0] + h[1] * v[1], h[1] * v[0] + h[2] * v[1]])


def belt_states(model: TyreModel, w, tmap, x: np.ndarray):
    """Kept fields (3 x N, with the cut modes' inflated offset), window states z (3 x n) and the residual
    displacement y (3 x n) of the NLP's belt variables x = [eta; a] (``tmap``: the mode -> node map)."""
    fields = tmap.fields(x[:w.m]) + model.static_offset
    y = (w.V_r @ x[w.m:]).reshape(3, w.n)
    return fields, fields[:, w.nodes] + y, y


def gradient(model: TyreModel, w, tmap, x, fields, z, y, g_kept, g_full, g_tread):
    """The corrected string NLP's energy gradient in x = [eta; a] and its force scale, from dS/du at the
    kept field (``g_kept``, 2 x N), at the window's u = u_k + y (``g_full``, 2 x n) and the tread energy's
    gradient in z (``g_tread``, 3 x n): in u_k, S'(u_k) outside the window and S'(u) - H0 y on it; in y,
    the remainder S'(u) - S_lin'(u) (with the tread, carried by V_r)."""
    m = w.m
    W = np.zeros((3, model.params.n_nodes))
    W[:2] = g_kept
    W[:2, w.nodes] = g_full - sym_product(w.h0, y[:2])
    W[:, w.nodes] += g_tread
    gy = np.array(g_tread, dtype=float)
    gy[:2] += g_full - w.g0 - sym_product(w.h0, z[:2] - w.u0)
    modal, res = tmap.adjoint(W), w.V_r.T @ gy.ravel()
    scale = max(float(np.abs(model.inflation_load).max()), float(np.abs(modal).max()), float(np.abs(res).max()))
    return np.concatenate([model.stiffness * x[:m] - model.inflation_load + modal, x[m:] / w.lam_r + res]), scale


def dense_matrix(model: TyreModel, w, h_kept: np.ndarray, h_window: np.ndarray, D: np.ndarray) -> np.ndarray:
    """[[K + Phi^T H~ Phi, 0], [0, Lambda_r^-1]] + B^T D' B (m + r square), H~ = ``h_kept`` (3 x N: rr, rt,
    tt), D' = ``D`` (n x 3 x 3: the tread's blocks in z) plus ``h_window`` (3 x n, H(u) - H0) on the u block."""
    m, n, b = w.m, w.n, model.basis
    pr, pt = b.phi_r, b.phi_t
    h = h_kept
    K = pr.T @ (h[0][:, None] * pr + h[1][:, None] * pt) + pt.T @ (h[1][:, None] * pr + h[2][:, None] * pt)
    K[np.diag_indices(m)] += model.stiffness
    D = D.copy()
    D[:, 0, 0] += h_window[0]
    D[:, 0, 1] += h_window[1]
    D[:, 1, 0] += h_window[1]
    D[:, 1, 1] += h_window[2]
    B = w.B
    H = B.reshape(3 * n, -1).T @ np.einsum("kfg,kgj->kfj", D, B).reshape(3 * n, -1)
    H[:m, :m] += K
    H[np.arange(m, m + w.r), np.arange(m, m + w.r)] += 1.0 / w.lam_r
    return H


def string_kernels(w, kernels, n_nodes: int):
    """The string kernels ``name`` mapped over every node and over the window (numpy buffer calls)."""
    return {name: (MappedCall(kernels[name], n_nodes, (False, True)), MappedCall(kernels[name], w.n, (False, True)))
            for name in ("string_tangent", "string_node")}


def window_data(w, model: TyreModel, static_window) -> None:
    """Adds the corrected string NLP's window data to ``w``: m, r, V_r, lam_r, B = [T_w, V_r] node-major
    (n, 3, m + r), the strings' reference u0, g0, h0 (:meth:`StaticCorrection.string_reference`)."""
    n, m = static_window.n, model.basis.n_modes
    w.m, w.r = m, static_window.n_residual
    w.V_r, w.lam_r = static_window.V_r, static_window.lam_r
    w.B = np.concatenate([static_window.T, static_window.V_r], axis=1).reshape(3, n, m + w.r).transpose(1, 0, 2).copy()
    ref = model.correction.string_reference(static_window.nodes)
    w.u0, w.g0, w.h0 = ref[0:2], ref[2:4], ref[4:7]  # (2, n), (2, n), (3, n) rr, rt, tt


def stationarity(model: TyreModel, w, tmap, x, Q_tread, kernels) -> float:
    """Largest residual of the NLP's stationarity in x over its force scale, from the original kernels:
    the tread's generalised forces ``Q_tread`` (3 x n, zero off contact) and ``string_node`` (``kernels``:
    :func:`string_kernels`). A string outside its domain is a ModelDomainError."""
    fields, z, y = belt_states(model, w, tmap, x)
    every, window = kernels["string_node"]
    Qk, Qu = np.asarray(every(fields[:2], model.p)[1]), np.asarray(window(z[:2], model.p)[1])
    if not (np.all(np.isfinite(Qk)) and np.all(np.isfinite(Qu))):
        model.check_string_domain(x[:w.m], where="at the corrected string solution")
    residual, scale = gradient(model, w, tmap, x, fields, z, y, -Qk, -Qu, -np.asarray(Q_tread))
    return float(np.abs(residual).max()) / scale


__all__ = ["StringWindow", "belt_states", "dense_matrix", "gradient", "stationarity", "string_kernels", "sym_product",
           "window_data"]
