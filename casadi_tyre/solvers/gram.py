"""Fast Gram matrices of the trigonometric mode shapes: sum_i h_i phi_f,j(theta_i) phi_g,k(theta_i).

Every basis column j is, for each node field f (u_r, u_theta, beta), a single harmonic
phi_f,j(theta) = alpha_fj cos(n_j theta) + gamma_fj sin(n_j theta). A product of two harmonics is a sum
of harmonics of orders n_j - n_k and n_j + n_k, so the whole matrix follows from the discrete Fourier
coefficients C(m) = sum_i h_i cos(m theta_i), S(m) = sum_i h_i sin(m theta_i), m = 0..2 n_max:

    G_jk = 1/2 [ a_j a_k (C(d) + C(s)) + g_j g_k (C(d) - C(s)) + a_j g_k (S(s) - S(d)) + g_j a_k (S(s) + S(d)) ]

with d = n_j - n_k, s = n_j + n_k (a = alpha, g = gamma). For 402 modes this costs ~1e6 operations
instead of the ~1e8 of Phi^T diag(h) Phi, which is what makes the exact Hessians of the NLPs and the
Jacobians of the transient cheap. Results are exact identities (round-off only).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..ring import ModalBasis

FIELDS = ("u_r", "u_theta", "beta")


def harmonic_coefficients(basis: ModalBasis) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(n_j, alpha (3 x n_modes), gamma (3 x n_modes)) of the fields u_r, u_theta, beta per column."""
    th = basis.theta
    n = np.array([m.n for m, _ in basis.columns])
    shapes = np.array([basis.phi_r, basis.phi_t, basis.phi_beta])  # 3 x nodes x modes
    c, s = np.cos(np.outer(th, n)), np.sin(np.outer(th, n))
    cc, ss = (c**2).sum(0), (s**2).sum(0)
    alpha = (shapes * c[None]).sum(1) / cc
    gamma = np.where(ss > 0, (shapes * s[None]).sum(1) / np.where(ss > 0, ss, 1.0), 0.0)
    return n, alpha, gamma


class TrigGram:
    """Sparse assembly operator for the upper triangle of sum_{f<=g} Gram_fg(h_fg).

    ``pairs`` lists the field pairs (f, g), f <= g, as indices into FIELDS. Weights are given per
    pair and node, as a (len(pairs) x len(nodes)) matrix, for any node set.
    """

    def __init__(self, basis: ModalBasis, pairs: list[tuple[int, int]]):
        self.basis = basis
        self.pairs = pairs
        n_modes = basis.n_modes
        n, alpha, gamma = harmonic_coefficients(basis)
        self.n_freq = M = 2 * int(n.max()) + 1 if n.size else 1
        self.sparsity = ca.Sparsity.upper(n_modes)
        rows, cols = (np.array(v) for v in self.sparsity.get_triplet())  # entry e -> (j, k), j <= k
        self.n_entries = len(rows)
        d, s = n[rows] - n[cols], n[rows] + n[cols]
        ad, sd = np.abs(d), np.sign(d)
        n_cols = 2 * M * len(pairs)
        keys, values = [], []
        entry = np.arange(self.n_entries)
        for p, (f, g) in enumerate(pairs):
            base = 2 * M * p
            for a, b in [(f, g)] if f == g else [(f, g), (g, f)]:
                aj, ak, gj, gk = alpha[a][rows], alpha[b][cols], gamma[a][rows], gamma[b][cols]
                # cosine parts C(|d|), C(s); sine parts S(d) = sign(d) S(|d|), S(s)
                for coef, column in ((0.5 * (aj * ak + gj * gk), base + ad),
                                     (0.5 * (aj * ak - gj * gk), base + s),
                                     (0.5 * (aj * gk + gj * ak), base + M + s),
                                     (0.5 * (gj * ak - aj * gk) * sd, base + M + ad)):
                    nz = coef != 0
                    keys.append(entry[nz] * n_cols + column[nz])
                    values.append(coef[nz])
        key, inverse = np.unique(np.concatenate(keys), return_inverse=True)  # sum coinciding terms
        v = np.bincount(inverse, weights=np.concatenate(values))
        r, c = np.divmod(key, n_cols)
        self.assembly = ca.DM.triplet(r.tolist(), c.tolist(), ca.DM(v), self.n_entries, n_cols)
        self._dft: dict[bytes, ca.DM] = {}

    def dft(self, nodes: np.ndarray) -> ca.DM:
        """[cos(m theta_i); sin(m theta_i)] for m = 0..2 n_max at ``nodes`` (2M x len(nodes))."""
        nodes = np.asarray(nodes)
        key = nodes.tobytes()
        if key not in self._dft:
            th = self.basis.theta[nodes]
            m = np.arange(self.n_freq)
            self._dft[key] = ca.DM(np.vstack([np.cos(np.outer(m, th)), np.sin(np.outer(m, th))]))
        return self._dft[key]

    def expr(self, contributions) -> ca.MX:
        """Upper-triangular Gram matrix; ``contributions`` = [(weights (pairs x nodes), nodes), ...]."""
        coeffs = sum(ca.mtimes(self.dft(nodes), weights.T, "classic") for weights, nodes in contributions)
        return ca.MX(self.sparsity, ca.mtimes(self.assembly, ca.vec(coeffs)))

    def numeric(self, weights: np.ndarray, nodes: np.ndarray) -> np.ndarray:
        """Dense symmetric Gram matrix for numeric weights (pairs x nodes)."""
        coeffs = np.asarray(self.dft(nodes)) @ np.atleast_2d(weights).T
        entries = np.asarray(ca.mtimes(self.assembly, ca.DM(coeffs.ravel(order="F")))).ravel()
        upper = np.asarray(ca.DM(self.sparsity, entries))
        return upper + np.triu(upper, 1).T
