"""Static correction of a reduced modal model: the cut modes respond quasi-statically (docs/MODEL.md 2.3).

The complete model (every mode with n <= n_max) is the reference. Its tangent stiffness at the inflated
state, in its own modal coordinates, is K = diag(k_j) for the linear sidewall and
K = diag(k_j) + Phi^T H_s Phi for the string sidewall (H_s: the 2 x 2 stiffness of the strings at each
node, linearised about the inflated state). Split into kept (k) and cut (c) columns, the residual
flexibility of the window node states z_w = (u_r, u_theta, beta) is

    G_r = W S^-1 W^T,   W = T_c - T_k A,   A = K_kk^-1 K_kc,   S = K_cc - K_ck A   (Schur complement)

which equals T K^-1 T^T - T_k K_kk^-1 T_k^T (complete minus kept flexibility) and is positive
semi-definite by construction. For the linear sidewall K_kc = 0, so W = T_c and G_r = T_c K_cc^-1 T_c^T:
the static response of the cut modes. The reduced model with the correction solves its kept modes as
before and adds G_r f_w to its window states (f_w: the window's generalised tread forces), plus the
inflated response of the cut modes (the inflation growth when breathing is cut).

Its state is reported in the complete basis: cut amplitudes eta_c = eta_c,inflated + xi with
xi = S^-1 W^T f_w and kept amplitudes eta_k - A xi. For a linear model (linear sidewall) this is the
complete model's solution exactly; for the string sidewall it is exact for the linearised strings.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ..errors import ParameterError
from .symbols import N_P

if TYPE_CHECKING:  # pragma: no cover
    from .tyre import TyreModel


@dataclass(frozen=True)
class WindowCorrection:
    """The correction on one window of nodes: residual flexibility and the cut modes' inflated states."""

    G_r: np.ndarray  # residual flexibility of z_w (3n x 3n; m/N, m/(N m) for beta rows)
    W: np.ndarray  # 3n x n_cut, shapes of the cut modes relative to the kept ones (W = T_c - T_k A)
    z_cut: np.ndarray  # 3n, window states of the cut modes at inflation (stacked u_r; u_theta; beta)


def string_tangent(model: "TyreModel", eta_complete: np.ndarray) -> np.ndarray:
    """Stiffness -dQ/du (2 x 2 per node, shape 2 x 2 x N, N/m) of the string sidewall about the belt field
    of ``eta_complete`` (complete basis), from the model's string kernel by AD."""
    u, p = ca.SX.sym("u", 2), ca.SX.sym("p", N_P)
    jac = ca.Function("string_tangent", [u, p], [-ca.jacobian(model.string(u, p)[1], u)])
    basis = model.basis
    fields = np.vstack([basis.phi_r @ eta_complete, basis.phi_t @ eta_complete])
    out = np.asarray(jac.map(model.params.n_nodes)(fields, model.p))  # 2 x 2N
    return np.stack([out[:, 0::2], out[:, 1::2]], axis=1)


class StaticCorrection:
    """Residual flexibility of the modes that a reduced :class:`TyreModel` cuts from the complete model."""

    def __init__(self, reduced: "TyreModel", complete: "TyreModel"):
        self.reduced, self.complete = reduced, complete
        index = {(m.n, m.group, o): j for j, (m, o) in enumerate(complete.basis.columns)}
        self.kept = np.array([index[(m.n, m.group, o)] for m, o in reduced.basis.columns], dtype=int)
        self.cut = np.setdiff1d(np.arange(complete.basis.n_modes), self.kept)
        if self.cut.size == 0:
            raise ParameterError(
                "static_correction needs a reduced model: this mode selection keeps every mode of the complete "
                "model, so there are no cut modes to correct (use static_correction=False)"
            )
        K = np.diag(complete.basis.stiffness)
        if complete.string is not None:
            self.string_tangent = H = string_tangent(complete, complete.inflated.eta)
            b = complete.basis
            K = K + sum(pr.T @ (H[a, c][:, None] * pt)
                        for a, pr in enumerate((b.phi_r, b.phi_t)) for c, pt in enumerate((b.phi_r, b.phi_t)))
            K = 0.5 * (K + K.T)
        k, c = self.kept, self.cut
        K_kk, K_kc, K_cc = K[np.ix_(k, k)], K[np.ix_(k, c)], K[np.ix_(c, c)]
        if np.any(np.linalg.eigvalsh(K) <= 0):
            raise ParameterError("static_correction needs a positive definite complete stiffness at inflation "
                                 "(every mode with positive frequency: raise k_r or k_theta above 0)")
        self.A = np.linalg.solve(K_kk, K_kc)  # kept response to unit cut amplitudes
        S = K_cc - K_kc.T @ self.A
        self.S = 0.5 * (S + S.T)
        self._S_cho = None
        eta_inf = complete.inflated.eta
        self.eta_kept_inflated = eta_inf[k].copy()
        self.eta_cut_inflated = eta_inf[c].copy()

    def _solve_S(self, b: np.ndarray) -> np.ndarray:
        """S^-1 b by the Cholesky factor of S (factorised once: a dense solve per result cost ~8 ms)."""
        import scipy.linalg as sla

        if self._S_cho is None:
            self._S_cho = sla.cho_factor(self.S, check_finite=False)
        return sla.cho_solve(self._S_cho, b, check_finite=False)

    @cached_property
    def offset(self) -> np.ndarray:
        """[u_r, u_theta, beta] (3 x N) of the cut modes at inflation, at every node."""
        b, eta = self.complete.basis, self.eta_cut_inflated
        return np.array([b.phi_r[:, self.cut] @ eta, b.phi_t[:, self.cut] @ eta, b.phi_beta[:, self.cut] @ eta])

    def window(self, nodes: np.ndarray) -> WindowCorrection:
        """Residual flexibility on the window ``nodes`` (z stacked field by field, as the node operator)."""
        T = self.complete.node_operator(nodes)
        W = T[:, self.cut] - T[:, self.kept] @ self.A
        G_r = W @ self._solve_S(W.T)
        return WindowCorrection(0.5 * (G_r + G_r.T), W, T[:, self.cut] @ self.eta_cut_inflated)

    def string_reference(self, nodes: np.ndarray) -> np.ndarray:
        """The strings' linearisation point at ``nodes`` (string sidewall): rows u0 (2: inflated u_r, u_theta,
        m), g0 (2: potential gradient -Q there, N) and H0 (3: stiffness rr, rt, tt, N/m), shape 7 x n.
        The window's string remainder S - S_lin is measured from it."""
        nodes = np.asarray(nodes, dtype=int)
        full = self.complete
        u0 = full.node_states(full.inflated.eta, nodes)[:2]
        g0 = -np.asarray(full.mapped(full.string, len(nodes))(u0, full.p)[1])
        H = self.string_tangent[:, :, nodes]
        return np.vstack([u0, g0, H[0, 0], H[0, 1], H[1, 1]])

    def wheel_force(self, eta_kept: np.ndarray, eta_complete: np.ndarray, nodes: np.ndarray) -> np.ndarray:
        """Force (N, [X, Y]) that a corrected string-sidewall model passes to the wheel: the derivative of
        its sidewall energy with respect to a rigid translation of the belt (docs/MODEL.md 2.3).

        The corrected model's strings are S_lin(u) + R(u) at the window ``nodes`` (u: the belt field of
        ``eta_complete``) and S_lin(u) + R(u_k) elsewhere (u_k: the kept field of ``eta_kept``, with the cut
        modes' inflated offset; S_lin: the expansion about the inflated state, R = S - S_lin). A
        translation t moves u by t and u_k by t - w, w = (Phi_c - Phi_k A) c_c its cut part seen from the
        kept coordinates. The sum of the contact forces equals this force wherever the corrected
        equilibrium is stationary, which the field-wise sidewall reaction of the reconstructed belt does
        not (it evaluates the strings nonlinearly at u outside the window too)."""
        full, p = self.complete, self.complete.params
        N = p.n_nodes
        string = full.mapped(full.string, N)
        u = full.node_states(eta_complete)[:2]
        u_k = self.reduced.node_states(eta_kept)[:2]
        ref = self._string_reference_all

        def grad_lin(v):  # d S_lin / du at v
            d = v - ref[0:2]
            return ref[2:4] + np.array([ref[4] * d[0] + ref[5] * d[1], ref[5] * d[0] + ref[6] * d[1]])

        outside = np.ones(N, dtype=bool)
        outside[np.asarray(nodes, dtype=int) % N] = False
        grad = -np.asarray(string(u, full.p)[1])  # d S / du at u
        grad[:, outside] = grad_lin(u)[:, outside]
        grad_R_k = -np.asarray(string(u_k, full.p)[1]) - grad_lin(u_k)
        force = []
        for t, w in self._translations:  # X, Y
            dE = (grad * t).sum() + (grad_R_k * (t - w))[:, outside].sum() + p.k_theta * p.ds * (u[1] * t[1]).sum()
            force.append(dE)
        return np.array(force)

    @cached_property
    def _string_reference_all(self) -> np.ndarray:
        """:meth:`string_reference` at every node (the wheel force's; evaluated once)."""
        return self.string_reference(np.arange(self.complete.params.n_nodes))

    @cached_property
    def _translations(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The rigid translations t in X and Y ([u_r; u_theta], 2 x N) and their cut parts seen from the kept
        coordinates, w = (Phi_c - Phi_k A) c_c (c_c: the cut modes' share of t), for :meth:`wheel_force`."""
        b, th = self.complete.basis, self.complete.theta
        out = []
        for t in (np.array([np.sin(th), np.cos(th)]), np.array([-np.cos(th), np.sin(th)])):
            c_cut = b.project(t[0], t[1])[self.cut]
            a = self.A @ c_cut
            out.append((t, np.array([phi[:, self.cut] @ c_cut - phi[:, self.kept] @ a for phi in (b.phi_r, b.phi_t)])))
        return out

    def complete_eta(self, eta_kept: np.ndarray, Q: np.ndarray, window: WindowCorrection) -> np.ndarray:
        """The corrected state in the complete basis from the kept amplitudes and the window's generalised
        forces Q (3n, stacked as the node operator): eta_k - A xi and eta_c,inflated + xi, xi = S^-1 W^T Q."""
        xi = self._solve_S(window.W.T @ np.asarray(Q, dtype=float).ravel())
        eta = np.zeros(self.complete.basis.n_modes)
        eta[self.kept] = np.asarray(eta_kept, dtype=float) - self.A @ xi
        eta[self.cut] = self.eta_cut_inflated + xi
        return eta


__all__ = ["StaticCorrection", "WindowCorrection", "string_tangent"]
