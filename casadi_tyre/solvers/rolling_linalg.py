"""The step Jacobian of transient rolling, condensed onto the belt (solvers/rolling_transient.py).

The unknowns of a step are [eta (m); delta_n, delta_t (2 J); (Omega_z)]. Each tread element's two rows
(contact, Coulomb) depend on its own delta_j (a 2 x 2 block D_j) and on the belt only through its six
kinematic inputs z_j = [u_r, u_theta, beta](theta_j) and their rates, Z_j eta (Z_j = [Tz_j; Tz'_j], 6 x m);
its force on the belt is Tz_j^T Q_j. Eliminating delta slot by slot (a 2 x 2 inverse each) leaves the
belt's own Schur complement

    S = P - sum_j Tz_j^T W_j Z_j,   W_j = dQ_j/dz_j - dQ_j/ddelta_j D_j^{-1} dr_j/dz_j   (3 x 6),

with P the belt's own (linear) part. W_j vanishes for a free element (its force is identically zero),
so the sum runs over the elements in contact only; S (m x m, or m + 1 with the spin of a torque-driven
wheel) is factorised densely (LAPACK), not the sparse (m + 2 J)^2 system. The back-substitution gives
delta. Same Newton step as the full system (exact block elimination), far less work per factorisation.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

#: W_j below this x the largest |W| is dropped from the sum (free elements: their W is the complementarity
#: smoothing's residue, ~1e-15 of an element in contact); affects only the Newton matrix, not the solution
W_DROP = 1e-12


class CondensedLU:
    """Factorised step Jacobian in the condensed form. ``jl``: the element kernel's Jacobian (6, J, 9) with
    rows [contact, Coulomb, Q (3), torque] and columns [z (3), dz (3), delta (2), Omega_z]; ``Tz3``,
    ``Dz3``: (3, J, m) maps eta -> z and eta -> dz; ``P``: the belt's own Jacobian (m x m); ``wheel``:
    None, or (belt_om (m), d_out_om (6, J), w_eta (m), w_om) for the spin column and the wheel row, where
    belt_om is the spin column of the belt rows without the tread forces."""

    def __init__(self, jl, Tz3, Dz3, P, wheel=None):
        m = P.shape[0]
        J = jl.shape[1]
        Dq = np.moveaxis(jl[0:2, :, 6:8], 1, 0)  # (J, 2, 2)
        det = Dq[:, 0, 0] * Dq[:, 1, 1] - Dq[:, 0, 1] * Dq[:, 1, 0]
        if not np.all(np.isfinite(det)) or np.any(det == 0):
            raise RuntimeError("singular tread block of the step Jacobian")
        Dinv = np.empty_like(Dq)
        Dinv[:, 0, 0], Dinv[:, 1, 1] = Dq[:, 1, 1] / det, Dq[:, 0, 0] / det
        Dinv[:, 0, 1], Dinv[:, 1, 0] = -Dq[:, 0, 1] / det, -Dq[:, 1, 0] / det
        Bq = np.moveaxis(jl[2:5, :, 6:8], 1, 0)  # (J, 3, 2): dQ/ddelta
        Cq = np.moveaxis(jl[0:2, :, 0:6], 1, 0)  # (J, 2, 6): dr/dz
        BD = Bq @ Dinv  # (J, 3, 2)
        W = np.moveaxis(jl[2:5, :, 0:6], 1, 0) - BD @ Cq  # (J, 3, 6)
        scale = np.abs(W).max(axis=(1, 2))
        sel = np.flatnonzero(scale > W_DROP * (scale.max() or 1.0))
        Z = np.concatenate([Tz3[:, sel], Dz3[:, sel]])  # (6, Jc, m)
        WZ = np.einsum("jck,kjm->cjm", W[sel], Z).reshape(-1, m)
        Tc = Tz3[:, sel].reshape(-1, m)
        n = m + (wheel is not None)
        S = np.empty((n, n))
        S[:m, :m] = P - Tc.T @ WZ
        if wheel is not None:
            belt_om, d_out_om, w_eta, w_om = wheel
            Com = d_out_om[0:2].T  # (J, 2)
            w_col = d_out_om[2:5].T - np.einsum("jca,ja->jc", BD, Com)  # (J, 3)
            S[:m, m] = belt_om - np.einsum("cjm,jc->m", Tz3, w_col)
            S[m, :m], S[m, m] = w_eta, w_om
            self.Com = Com
        self.lu = sla.lu_factor(S, check_finite=False)
        self.m, self.J, self.wheel = m, J, wheel is not None
        self.shape = (m + 2 * J + self.wheel,) * 2
        self.Dinv, self.BD, self.Cq, self.Tz3, self.Dz3 = Dinv, BD, Cq, Tz3, Dz3
        self.contact_slots = len(sel)

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """x with Jac x = rhs (block elimination: delta from the belt's solution)."""
        m, J = self.m, self.J
        rb, rt = rhs[:m], rhs[m:m + 2 * J].reshape(2, J).T  # (J, 2)
        u = np.einsum("jac,jc->ja", self.Dinv, rt)  # D^-1 rt
        red = rb + np.einsum("cjm,jc->m", self.Tz3, np.einsum("jca,ja->jc", self.BD, rt))  # rb - B D^-1 rt
        if self.wheel:
            red = np.append(red, rhs[-1])
        y = sla.lu_solve(self.lu, red, check_finite=False)
        de = y[:m]
        zin = np.concatenate([self.Tz3 @ de, self.Dz3 @ de]).T  # (J, 6)
        cy = np.einsum("jak,jk->ja", self.Cq, zin)
        if self.wheel:
            cy = cy + self.Com * y[m]
        dd = u - np.einsum("jac,jc->ja", self.Dinv, cy)
        out = [de, dd.T.ravel()]
        if self.wheel:
            out.append(y[m:])
        return np.concatenate(out)


class LowRankLU:
    """A factorised step Jacobian ``base`` (:class:`CondensedLU`) plus the low-rank part sum_i u_i v_i^T of
    ``pairs`` [(u_i, v_i)] (the located stick/slip boundaries' weights: each ties the belt rows, u_i, to the
    forces of three slots, v_i = d s_i / d x), solved by the Woodbury identity: x = y - Z (I + V^T Z)^{-1} V^T y
    with y = base^{-1} rhs, Z = base^{-1} U (one back-substitution per boundary, once)."""

    def __init__(self, base, pairs):
        self.base, self.shape = base, base.shape
        self.V = np.column_stack([v for _, v in pairs])
        self.Z = np.column_stack([base.solve(u) for u, _ in pairs])
        self.small = np.eye(len(pairs)) + self.V.T @ self.Z

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        y = self.base.solve(rhs)
        return y - self.Z @ np.linalg.solve(self.small, self.V.T @ y)


__all__ = ["CondensedLU", "LowRankLU"]
