"""Dense Newton matrix of the exact belt on the reflection-symmetric modes, by the trigonometric Gram identity.

The frictionless flat-road problem is symmetric under theta -> -theta: a symmetric state has u_r even
and u_theta odd, its gradient is symmetric, and its Newton matrix H = sum_i F_i^T H_i F_i does not
couple the symmetric modes (u_r cos n theta, u_theta sin n theta: the "cos" columns of the basis, plus
the uniform u_r) with the antisymmetric ones. On the symmetric subspace (201 of 402 modes at 400
nodes) H is small enough to assemble and factorise at every Newton iteration (Cholesky of 201 x 201,
~0.15 ms).

Assembly. In the trigonometric basis phi_(x, n) (x = r: u_r = cos n theta; x = t: u_theta = sin n
theta) every node field a (u_r, u_theta, eps, beta, eps', beta') is a sum of terms v_k[a] n^p_k
t_k(n theta), t_k = cos or sin (six "generalised fields" k: the derivatives 0..2 of u_r and u_theta
in the strains). So

    H_trig[(x, n), (y, n')] = sum_{k in x, l in y} n^p_k n'^p_l sum_i g_kl(theta_i) t_k(n theta_i) t_l(n' theta_i),
    g_kl = v_k^T H_i v_l,

and each inner sum is 1/2 [C(n - n') +- C(n + n')] or 1/2 [S(n + n') +- S(n - n')] of the discrete
Fourier coefficients of g_kl (exact identities, as in :mod:`.gram`): one sparse product (upper
triangle, ~15 terms an entry) of the 21 g_kl's real FFTs. The modal block is Q^T H_trig Q, Q the
per-order 2 x 2 map from the symmetric columns to (phi_r, phi_t).
"""

from __future__ import annotations

import numpy as np


def _trig_fields(R: float) -> list[tuple[int, int, int, np.ndarray]]:
    """Generalised fields (x, parity, p, v): field a of phi_(x, n) = sum_k v_k[a] n^p_k t_k(n theta),
    t = cos (parity 0) or sin (1); the fields (u_r, u_theta, eps, beta, eps', beta') with
    eps = (u_r + u_theta')/R, beta = (u_theta - u_r')/R (model/kinematics.py)."""
    # phi_r: u_r = cos; eps = cos / R; beta = n sin / R; eps' = -n sin / R; beta' = n^2 cos / R
    # phi_t: u_theta = sin; eps = n cos / R; beta = sin / R; eps' = -n^2 sin / R; beta' = n cos / R
    e = np.eye(6)
    return [(0, 0, 0, e[0] + e[2] / R), (0, 1, 1, (e[3] - e[4]) / R), (0, 0, 2, e[5] / R),
            (1, 1, 0, e[1] + e[3] / R), (1, 0, 1, (e[2] + e[5]) / R), (1, 1, 2, -e[4] / R)]


class SymmetricHessian:
    """H on the symmetric columns of a complete trigonometric basis (orders 0..n_max <= n_nodes / 4).

    :attr:`sym` are the symmetric columns (basis order), :meth:`assemble` maps node Hessians
    (6 x n_nodes x 6, [a, node, b]) to the dense symmetric upper triangle in the trigonometric basis, and
    :meth:`factor` returns a solver of the modal block, or None if it is not positive definite."""

    def __init__(self, fields, R: float, n_nodes: int):
        import scipy.sparse as sp

        orders = np.asarray(fields.orders).astype(int)
        alpha, gamma = fields.alpha, fields.gamma
        nmax = int(orders.max())
        if 4 * nmax > n_nodes:  # the products' orders n + n' <= 2 n_max must not alias (Nyquist n_nodes / 2)
            raise ValueError("SymmetricHessian needs every harmonic order at most n_nodes / 4")
        self.n_nodes, self.nmax = n_nodes, nmax
        # symmetric columns: u_r = alpha_r cos, u_theta = gamma_t sin (gamma_r = alpha_t = 0; the uniform
        # rotation u_theta = const is antisymmetric)
        sym = np.flatnonzero((np.abs(gamma[0]) + np.abs(alpha[1])) == 0)
        self.sym = sym
        self.anti = np.setdiff1d(np.arange(len(orders)), sym)
        # trigonometric basis: (r, n) for n = 0..nmax, (t, n) for n = 1..nmax
        tx = np.r_[np.zeros(nmax + 1, int), np.ones(nmax, int)]
        tn = np.r_[np.arange(nmax + 1), np.arange(1, nmax + 1)]
        position = {(x, n): i for i, (x, n) in enumerate(zip(tx, tn))}
        nt = len(tx)
        if nt != len(sym):
            raise ValueError("the basis's symmetric columns do not span the trigonometric basis")
        Q = np.zeros((nt, nt))  # trig x symmetric columns
        for c, j in enumerate(sym):
            n = orders[j]
            Q[position[(0, n)], c] = alpha[0, j]
            if n > 0:
                Q[position[(1, n)], c] = gamma[1, j]
        self.Qinv = np.linalg.inv(Q)
        gf = _trig_fields(R)
        self.V = np.array([v for *_, v in gf])  # (6 generalised, 6 fields)
        pairs = [(k, l) for k in range(6) for l in range(k, 6)]
        self.pairs = np.array(pairs)
        #: g_q = W_q . vec(H_i) for the pairs q = (k, l): W_q[a, b] = V[k, a] V[l, b]
        self.W = np.array([np.outer(self.V[k], self.V[l]).ravel() for k, l in pairs])
        nf = n_nodes // 2 + 1
        # sparse assembly: upper-triangle entry (i <= j) <- sum over generalised (k in x_i, l in x_j)
        iu, ju = np.triu_indices(nt)
        rows, cols, vals = [], [], []
        entry = np.arange(len(iu))
        pair_index = {p: q for q, p in enumerate(pairs)}
        for k, (xk, pk, dk, _) in enumerate(gf):
            for l, (xl, pl, dl, _) in enumerate(gf):
                sel = (tx[iu] == xk) & (tx[ju] == xl)
                n, m = tn[iu][sel], tn[ju][sel]
                w = 0.5 * n.astype(float) ** dk * m.astype(float) ** dl
                q = pair_index[(min(k, l), max(k, l))]
                d, s = n - m, n + m
                # columns of the rfft spectrum of g_q viewed as (Re, Im) pairs: C(m) = Re, S(m) = -Im
                cd, cs = 2 * (q * nf + np.abs(d)), 2 * (q * nf + s)
                if pk == 0 and pl == 0:  # cos n cos n' = 1/2 [cos (n - n') + cos (n + n')]
                    terms = [(cd, w), (cs, w)]
                elif pk == 1 and pl == 1:  # sin sin = 1/2 [cos (n - n') - cos (n + n')]
                    terms = [(cd, w), (cs, -w)]
                elif pk == 0:  # cos n sin n' = 1/2 [sin (n + n') - sin (n - n')], S(-m) = -S(m)
                    terms = [(cs + 1, -w), (cd + 1, w * np.sign(d))]
                else:  # sin n cos n' = 1/2 [sin (n + n') + sin (n - n')]
                    terms = [(cs + 1, -w), (cd + 1, -w * np.sign(d))]
                for c, v in terms:
                    rows.append(entry[sel])
                    cols.append(c)
                    vals.append(v)
        # rows: the entries' positions in the column-major (Fortran) nt x nt matrix, the lower triangle empty
        flat = iu + nt * ju
        self.A = sp.csr_matrix((np.concatenate(vals), (flat[np.concatenate(rows)], np.concatenate(cols))),
                               shape=(nt * nt, len(pairs) * nf * 2))
        self.A.sum_duplicates()
        self.nt = nt

    def assemble(self, h: np.ndarray) -> np.ndarray:
        """Dense H_trig (upper triangle filled, Fortran order) of node Hessians h (6 x n_nodes x 6)."""
        g = self.W @ h.transpose(0, 2, 1).reshape(36, -1)  # (pairs, nodes)
        spectrum = np.fft.rfft(g, axis=1)
        return (self.A @ spectrum.view(float).ravel()).reshape(self.nt, self.nt, order="F")

    def factor(self, h: np.ndarray):
        """Solver of the symmetric modal block (Q^T H_trig Q) y = b, or None if not positive definite."""
        from scipy.linalg.lapack import dpotrf, dpotrs

        c, info = dpotrf(self.assemble(h), lower=0, clean=0, overwrite_a=1)
        if info != 0:
            return None
        Qi = self.Qinv

        def solve(b: np.ndarray) -> np.ndarray:
            return Qi @ dpotrs(c, Qi.T @ b, lower=0)[0]

        return solve


__all__ = ["SymmetricHessian"]
