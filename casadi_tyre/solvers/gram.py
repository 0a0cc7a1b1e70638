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
    """(n_j, alpha (3 x n_modes), gamma (3 x n_modes)) of the fields u_r, u_theta, beta per column
    (:attr:`ModalBasis.harmonics`, read off the mode shapes' amplitudes)."""
    return basis.harmonics


class TrigGram:
    """Sparse assembly operator for the upper triangle of sum_{f<=g} Gram_fg(h_fg).

    ``pairs`` lists the field pairs (f, g), f <= g, as indices into FIELDS. Weights are given per
    pair and node, as a (len(pairs) x len(nodes)) matrix, for any node set.

    The sparsity of the assembly matrix and the layout of its terms depend only on the harmonic order
    of each basis column (structure); its values, products of the coefficients alpha and gamma, on
    the parameters (:meth:`values`), so one NLP built with a symbolic assembly matrix serves every
    parameter set.
    """

    def __init__(self, orders: np.ndarray, theta: np.ndarray, pairs: list[tuple[int, int]]):
        self.theta = theta
        self.pairs = pairs
        n = self.orders = np.asarray(orders)
        self.n_freq = M = 2 * int(n.max()) + 1 if n.size else 1
        self.sparsity = ca.Sparsity.upper(len(n))
        rows, cols = (np.array(v) for v in self.sparsity.get_triplet())  # entry e -> (j, k), j <= k
        self._rows, self._cols = rows, cols
        self.n_entries = len(rows)
        d, s = n[rows] - n[cols], n[rows] + n[cols]
        self._sign = np.sign(d)
        n_cols = 2 * M * len(pairs)
        entry = np.arange(self.n_entries)
        keys = []
        for p, (f, g) in enumerate(pairs):
            base = 2 * M * p
            for _ in [(f, g)] if f == g else [(f, g), (g, f)]:
                # cosine parts C(|d|), C(s); sine parts S(d) = sign(d) S(|d|), S(s)
                keys += [entry * n_cols + column for column in (base + np.abs(d), base + s, base + M + s,
                                                                base + M + np.abs(d))]
        key, self._inverse = np.unique(np.concatenate(keys), return_inverse=True)  # sum coinciding terms
        r, c = np.divmod(key, n_cols)
        self.assembly_sparsity = ca.Sparsity.triplet(self.n_entries, n_cols, r.tolist(), c.tolist())
        self._ccs = np.lexsort((r, c))  # unique-key order -> CasADi's column-major nonzero order
        self._dft: dict[bytes, ca.DM] = {}

    @classmethod
    def of(cls, basis: ModalBasis, pairs: list[tuple[int, int]]) -> "TrigGram":
        return cls(np.array([m.n for m, _ in basis.columns]), basis.theta, pairs)

    def values(self, basis: ModalBasis, coefficients: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """Nonzeros (CasADi order) of the assembly matrix of ``basis`` (whose columns have this structure).
        ``coefficients``: (alpha, gamma) of other node fields than FIELDS (e.g. the exact-kinematics
        fields, model/kinematics.py); the pairs index into their rows."""
        _, alpha, gamma = harmonic_coefficients(basis) if coefficients is None else (None, *coefficients)
        rows, cols, sd = self._rows, self._cols, self._sign
        values = []
        for f, g in self.pairs:
            for a, b in [(f, g)] if f == g else [(f, g), (g, f)]:
                aj, ak, gj, gk = alpha[a][rows], alpha[b][cols], gamma[a][rows], gamma[b][cols]
                values += [0.5 * (aj * ak + gj * gk), 0.5 * (aj * ak - gj * gk), 0.5 * (aj * gk + gj * ak),
                           0.5 * (gj * ak - aj * gk) * sd]
        return np.bincount(self._inverse, weights=np.concatenate(values))[self._ccs]

    def dft(self, nodes: np.ndarray) -> ca.DM:
        """[cos(m theta_i); sin(m theta_i)] for m = 0..2 n_max at ``nodes`` (2M x len(nodes))."""
        nodes = np.asarray(nodes)
        key = nodes.tobytes()
        if key not in self._dft:
            th = self.theta[nodes]
            m = np.arange(self.n_freq)
            self._dft[key] = ca.DM(np.vstack([np.cos(np.outer(m, th)), np.sin(np.outer(m, th))]))
        return self._dft[key]

    def expr(self, contributions, assembly) -> ca.MX:
        """Upper-triangular Gram matrix; ``contributions`` = [(weights (pairs x nodes), nodes), ...],
        ``assembly`` the assembly matrix (symbolic with :attr:`assembly_sparsity`, or numeric)."""
        coeffs = sum(ca.mtimes(self.dft(nodes), weights.T, "classic") for weights, nodes in contributions)
        return ca.MX(self.sparsity, ca.mtimes(assembly, ca.vec(coeffs)))

    def numeric(self, basis: ModalBasis, weights: np.ndarray, nodes: np.ndarray) -> np.ndarray:
        """Dense symmetric Gram matrix of ``basis`` for numeric weights (pairs x nodes)."""
        assembly = ca.DM(self.assembly_sparsity, self.values(basis))
        coeffs = np.asarray(self.dft(nodes)) @ np.atleast_2d(weights).T
        entries = np.asarray(ca.mtimes(assembly, ca.DM(coeffs.ravel(order="F")))).ravel()
        upper = np.asarray(ca.DM(self.sparsity, entries))
        return upper + np.triu(upper, 1).T


class TrigMap:
    """Mode <-> node maps of a trigonometric basis by real FFTs instead of dense products.

    ``fields(eta)`` = [Phi_r; Phi_t; Phi_beta] eta at every node (3 x n_nodes) and ``adjoint(W)`` =
    sum_f Phi_f^T W_f (n_modes), both exact identities of the single-harmonic columns
    (:func:`harmonic_coefficients`): O(N log N) instead of O(N n_modes) per product.
    """

    def __init__(self, basis: ModalBasis, coefficients: tuple[np.ndarray, np.ndarray] | None = None):
        """``coefficients``: (alpha, gamma) of other node fields than FIELDS (k x n_modes each, e.g. the
        six exact-kinematics fields of :class:`~casadi_tyre.model.kinematics.FieldBasis`)."""
        self.n_nodes = N = basis.params.n_nodes
        self.orders, self.alpha, self.gamma = harmonic_coefficients(basis)
        if coefficients is not None:
            self.alpha, self.gamma = (np.asarray(c, dtype=float) for c in coefficients)
        self.n_freq = N // 2 + 1
        if self.orders.size and 2 * int(self.orders.max()) >= N:
            raise ValueError("TrigMap needs every harmonic order below n_nodes / 2")
        # real-FFT scale of order n: irfft gives (2/N) Re(X e^{i n theta}) for 0 < n < N/2, X/N for n = 0
        self._scale = np.where(self.orders == 0, float(N), N / 2.0)
        # columns are grouped by order (any order): sums over each group by one reduceat
        self._sort = np.argsort(self.orders, kind="stable")
        ordered = self.orders[self._sort]
        self._starts = np.flatnonzero(np.r_[True, np.diff(ordered) != 0])
        self._present = ordered[self._starts]
        self._coef = (np.vstack([self.alpha, -self.gamma]) * self._scale)[:, self._sort]  # (6, m)

    def fields(self, eta: np.ndarray) -> np.ndarray:
        """Node fields (3 x n_nodes: u_r m, u_theta m, beta rad; or the rows of ``coefficients``) of
        modal amplitudes eta (m)."""
        k = self.alpha.shape[0]
        if self.orders.size == 0:
            return np.zeros((k, self.n_nodes))
        sums = np.add.reduceat(self._coef * np.asarray(eta, dtype=float)[self._sort], self._starts, axis=1)
        X = np.zeros((k, self.n_freq), dtype=complex)
        X[:, self._present] = sums[:k] + 1j * sums[k:]
        return np.fft.irfft(X, self.n_nodes, axis=1)

    def adjoint(self, weights: np.ndarray) -> np.ndarray:
        """sum_f Phi_f^T weights_f (n_modes) for node weights (3 x n_nodes, or 2 rows: u_r, u_theta; or
        the first rows of ``coefficients``)."""
        W = np.fft.rfft(np.asarray(weights, dtype=float), axis=1)[:, self.orders]
        k = W.shape[0]
        return (self.alpha[:k] * W.real - self.gamma[:k] * W.imag).sum(axis=0)


class SparseTrigMap(TrigMap):
    """:class:`TrigMap` with the spectral gathers and scatters as sparse matrix products (scipy): the same
    sums in the same order (identical results), measured 35 / 23 us instead of 55 / 36 us for the six exact
    fields at 400 nodes. For solvers that call the maps many times per solve (conjugate gradients); scipy
    is imported here, not by :class:`TrigMap` (a fresh process's first linear solve stays scipy-free)."""

    def __init__(self, basis: ModalBasis, coefficients: tuple[np.ndarray, np.ndarray] | None = None):
        import scipy.sparse as sp

        super().__init__(basis, coefficients)
        k, m, nf, o = self.alpha.shape[0], self.alpha.shape[1], self.n_freq, self.orders
        self._k = k
        scale = np.where(o == 0, float(self.n_nodes), self.n_nodes / 2.0)
        coef = np.vstack([self.alpha, -self.gamma]) * scale  # rows: Re of field f, then Im of field f
        self._to_spectrum = sp.csr_matrix((coef.ravel(), ((np.arange(2 * k)[:, None] * nf + o).ravel(),
                                                          np.tile(np.arange(m), 2 * k))), shape=(2 * k * nf, m))
        # rfft output viewed as interleaved (Re, Im) floats: entry (f, order, part) at f * 2 nf + 2 order + part
        cols = np.concatenate([f * 2 * nf + 2 * o + part for f in range(k) for part in (0, 1)])
        vals = np.concatenate([self.alpha[f] if part == 0 else -self.gamma[f] for f in range(k) for part in (0, 1)])
        full = sp.csr_matrix((vals, (np.tile(np.arange(m), 2 * k), cols)), shape=(m, 2 * k * nf))
        self._from_spectrum = {j: full[:, :2 * j * nf].tocsr() for j in range(1, k + 1)}  # the first j fields

    def fields(self, eta: np.ndarray) -> np.ndarray:
        k, nf = self._k, self.n_freq
        x = self._to_spectrum @ np.asarray(eta, dtype=float)
        return np.fft.irfft((x[:k * nf] + 1j * x[k * nf:]).reshape(k, nf), self.n_nodes, axis=1)

    def adjoint(self, weights: np.ndarray) -> np.ndarray:
        W = np.fft.rfft(np.asarray(weights, dtype=float), axis=1)
        return self._from_spectrum[W.shape[0]] @ W.view(float).ravel()
