"""The string sidewall's linear solves on the exact friction path (:mod:`.friction_path`).

The path's Jacobian J = K + Phi^T H_s Phi + T_A^T H_A T_A holds the string tangent H_s at every node,
so the condensation of the linear sidewall does not apply. Two ways to solve with it:

- few modes (at most :data:`DENSE_MODES`: the reduced 200 Hz, 1 kHz bases): J as a dense m x m matrix
  at each point, LU-factorised once per point (:meth:`StringSolves._dense_jacobian`);
- otherwise GMRES on the exact J (its products through the two-row FFT maps of u_r, u_theta and the
  dense window map, :meth:`StringSolves._string_matvec`), preconditioned by the ring, the uniform
  inflated string tangent (block diagonal per harmonic), the contact elements' blocks with the
  string tangent's deviation there (Woodbury) and the deviation's Galerkin block on the low
  harmonics elsewhere (:meth:`StringSolves._string_preconditioner`), built once per element set;
  the tangent solves start from the last tangent (:meth:`StringSolves._solve_tangent`); the string
  tangent's products of GMRES by :class:`StringProduct` and the point evaluations' maps by
  :class:`SpectralMap` (the FFT maps' spectral gathers and scatters as dense per-order arrays).
"""

from __future__ import annotations

import numpy as np

from .friction_kernels import SLIP, lu, lu_solve

#: Harmonic orders whose Galerkin block of the string tangent's deviation (off the contact elements)
#: enters the GMRES preconditioner (measured at 30 mm, complete model, with the preconditioner before
#: 2026-12-18 (deviation on the whole window): GMRES iterations of the path 691 without it, 617 with
#: orders <= 4, 548 with orders <= 8; now 260 / 239 / 222 / 214 with orders <= 4 / 8 / 12 / 16, the
#: CPU time the same within the noise).
LOW_ORDER = 8
#: At most this many modes: LU of the dense Jacobian at each point instead of GMRES (measured, 30 mm,
#: mu = 1, CPU of the path: 14 modes (200 Hz) 54 against 86 ms, 46 (1 kHz) 81 against 135 ms, 70 (2 kHz)
#: 133 against 225 ms, 106 (4 kHz) 150 against 147 ms).
DENSE_MODES = 96
#: Relative residual of the tangent's GMRES solve while no element slips (with slip: the path's
#: TANGENT_RTOL, 1e-10): the tangent then only predicts the steps and events, whose points are located
#: on the event functions' values (measured, complete, 30 mm, mu = 1: GMRES iterations 364 (1e-10) ->
#: 297 (1e-8) -> 239 (1e-6); complete, d = 10 / 30 / 50 mm x mu = 0.1 / 1: the same events and element
#: states as with 1e-10 everywhere, pressures within 8e-13 of the peak).
TANGENT_RTOL_STICK = 1e-6


class SpectralMap:
    """The mode <-> node maps of a :class:`.gram.TrigMap` (its first ``rows`` fields) with the spectral
    gathers and scatters as products of dense (columns per order) x (orders) arrays instead of reduceat
    and complex scatters (the same FFTs; results identical to the TrigMap's, measured): for the many
    calls of the string's friction path."""

    def __init__(self, tmap, rows: int):
        """``tmap``: a :class:`.gram.TrigMap` (every order below n_nodes / 2)."""
        o, N = tmap.orders, tmap.n_nodes
        m = o.size
        sort = np.argsort(o, kind="stable")
        ordered = o[sort]
        starts = np.flatnonzero(np.r_[True, np.diff(ordered) != 0])
        sizes = np.diff(np.r_[starts, m])
        idx = np.full((int(sizes.max()), len(starts)), m)  # (column within its order, order); m: a zero pad
        for g, (s, k) in enumerate(zip(starts, sizes)):
            idx[:k, g] = sort[s:s + k]
        valid = idx < m
        self.pos = np.empty(m, dtype=int)  # mode j -> its entry of idx.ravel()
        self.pos[idx[valid]] = np.flatnonzero(valid.ravel())
        self.idx, self.m, self.rows, self.n_nodes, self.n_freq = idx, m, rows, N, N // 2 + 1
        present = ordered[starts]
        self.present = slice(0, len(starts)) if np.array_equal(present, np.arange(len(starts))) else present
        scale = np.r_[np.where(o == 0, float(N), N / 2.0), 0.0][idx]  # irfft's scale per order
        a = np.c_[tmap.alpha[:rows], np.zeros(rows)][:, idx]  # (field, column, order)
        g = np.c_[tmap.gamma[:rows], np.zeros(rows)][:, idx]
        # rows (field, Re | Im) of the spectrum: Re = alpha eta, Im = -gamma eta; as (column, row, order)
        shape = (2 * rows,) + idx.shape
        self.to_spectrum = np.ascontiguousarray(np.stack([a * scale, -g * scale], 1).reshape(shape).transpose(1, 0, 2))
        self.from_spectrum = np.ascontiguousarray(np.stack([a, -g], 1).reshape(shape).transpose(1, 0, 2))
        self._X = np.zeros((rows, self.n_freq), dtype=complex)
        self._Y = np.empty((rows, self.n_freq), dtype=complex)
        self._padded = np.zeros(m + 1)

    def fields(self, eta: np.ndarray) -> np.ndarray:
        """The node fields (rows x n_nodes) of modal amplitudes eta (m)."""
        G, k = self.idx.shape[1], self.rows
        self._padded[:self.m] = eta
        S = np.einsum("kfg,kg->fg", self.to_spectrum, self._padded[self.idx])
        self._X.view(float).reshape(k, self.n_freq, 2)[:, self.present, :] = S.reshape(k, 2, G).transpose(0, 2, 1)
        return np.fft.irfft(self._X, self.n_nodes, axis=1)

    def adjoint(self, W: np.ndarray) -> np.ndarray:
        """sum_f Phi_f^T W_f (m) for node weights W (rows x n_nodes)."""
        G, k = self.idx.shape[1], self.rows
        Y = np.fft.rfft(W, axis=1, out=self._Y).view(float).reshape(k, self.n_freq, 2)[:, self.present, :]
        return np.einsum("kfg,fg->kg", self.from_spectrum, Y.transpose(0, 2, 1).reshape(2 * k, G)).ravel()[self.pos]


class StringProduct:
    """v -> (K + Phi^T H_s Phi) v for the string tangent H_s = [rr, rt, tt] (3 x n_nodes): the products of
    :meth:`.newton.NewtonSolver.string_product` through the two-row :class:`SpectralMap` of u_r, u_theta
    (identical results, measured; 54 against 76 us per product at 400 nodes, 402 modes: it is GMRES's
    matvec, ~310 per friction path)."""

    def __init__(self, tmap, stiffness: np.ndarray):
        """``tmap``: the :class:`.gram.TrigMap` of u_r, u_theta."""
        self.map, self.stiffness = SpectralMap(tmap, 2), stiffness

    def __call__(self, hs: np.ndarray, v: np.ndarray) -> np.ndarray:
        f = self.map.fields(v)
        W = hs[:2] * f[0] + hs[1:] * f[1]  # [rr u_r + rt u_theta, rt u_r + tt u_theta]
        return self.stiffness * v + self.map.adjoint(W)


class StringSolves:
    """Mixin of :class:`.friction_path.FrictionPath`: the string sidewall's Jacobian products,
    preconditioner, dense Jacobian and tangent solves (``self`` is the path solver)."""

    def _string_setup(self) -> None:
        model = self.model
        u0 = np.array([[model.inflated.u_r0], [0.0]])
        self.h0 = np.asarray(self.ns.kernels["string_tangent"](u0, model.p)[2]).ravel()
        self.low = self.ns.blocks.low(model, LOW_ORDER)
        L = self.low.index  # the low harmonics' columns: a slice when contiguous (cheaper gathers)
        self._L = slice(int(L[0]), int(L[-1]) + 1) if L.size and np.array_equal(L, np.arange(L[0], L[-1] + 1)) else L
        #: few modes: the linear solves by LU of the dense Jacobian (:meth:`_dense_jacobian`)
        self.dense = model.basis.n_modes <= DENSE_MODES
        self.string_product = StringProduct(self.ns.map2, model.stiffness)
        self.map = SpectralMap(self.ns.map, 3)  # the point evaluations' maps (identical results, faster)
        if self.dense:
            b = model.basis
            self.phi2 = np.concatenate([b.phi_r, b.phi_t])  # (2 n_nodes, m)

    def _string_matvec(self, w, pt):
        """v -> J v at ``pt``: the ring and the string tangent through the two-row FFT maps of u_r,
        u_theta, the elements in contact through the dense window map (rows (a, f) of T_w); kept on
        the point."""
        if getattr(pt, "matvec", None) is not None:
            return pt.matvec
        n, hs = w.n, pt.h_string
        He = -pt.el["dQdz"].reshape(3, n, 3).transpose(1, 0, 2)  # (n, 3, 3), zero for free elements
        A = np.flatnonzero(np.abs(He).reshape(n, 9).max(axis=1) > 0)
        TA = w.Tn[(3 * A[:, None] + np.arange(3)).ravel()]
        HA, na = He[A], len(A)

        def matvec(v):
            out = self.string_product(hs, v)
            if na:
                out += TA.T @ np.einsum("aij,aj->ai", HA, (TA @ v).reshape(na, 3)).ravel()
            return out

        pt.matvec = matvec
        return matvec

    def _string_preconditioner(self, w, pt, mode):
        """M^-1 of the string sidewall at ``pt``: M = P + E_L C_L E_L^T + T_D^T (H_D + dH_s,D) T_D. On the
        elements D in contact the string tangent's deviation dH_s from P's uniform one joins the element
        blocks (3 x 3 per node, Woodbury of rank 3|D|); on every other node its Galerkin block C_L on the
        low harmonics (orders <= :data:`LOW_ORDER`, where the belt's global motion puts it) replaces P's
        block there (:class:`.newton._Low`). Measured (complete, 30 mm, mu = 1; GMRES iterations / CPU
        of the path): deviation on the whole window (rank 3n) 338 / 226 ms, on the contact elements
        only 364 / 175 ms (a smaller capacitance matrix and maps); orders <= 4 / 8 / 12: 400 / 364 / 344."""
        n = w.n
        D = np.flatnonzero(mode > 0)
        H = -pt.el["dQdz"].reshape(3, n, 3).transpose(1, 0, 2)[D]  # (nd, 3, 3)
        dh_all = pt.h_string - self.h0[:, None]
        dh = dh_all[:, w.nodes[D]]
        H[:, 0, 0] += dh[0]
        H[:, 0, 1] += dh[1]
        H[:, 1, 0] += dh[1]
        H[:, 1, 1] += dh[2]
        nd = len(D)
        L = self._L
        dh_all[:, w.nodes[D]] = 0.0
        Dinv = self.low.update(dh_all)
        # the elements in contact are usually contiguous on the window: their rows as a slice
        ie = slice(3 * D[0], 3 * D[-1] + 3) if nd and D[-1] - D[0] + 1 == nd else (3 * D[:, None] + np.arange(3)).ravel()
        TL = w.TL[ie]
        G = (w.G[ie, ie] if isinstance(ie, slice) else w.G[np.ix_(ie, ie)]) + TL @ Dinv @ TL.T
        BT = w.B0T[ie].copy()  # (P'^-1 T_D^T)^T, node-major rows
        BT[:, L] += TL @ Dinv.T
        B = BT.T
        # S[(a, f), (b, l)] = sum_g G[(a, f), (b, g)] H[b, g, l]
        S = np.matmul(G.reshape(3 * nd, nd, 3).transpose(1, 0, 2), H).transpose(1, 0, 2).reshape(3 * nd, 3 * nd)
        S[np.diag_indices(3 * nd)] += 1.0
        factor = lu(S)
        base_solve = self.ns.blocks.solve

        def precondition(v):
            s = lu_solve(factor, BT @ v).reshape(nd, 3)
            x = base_solve(v) - B @ (H @ s[:, :, None]).ravel()
            x[L] += Dinv @ v[L]
            return x

        return precondition

    def _dense_jacobian(self, w, pt) -> np.ndarray:
        """J at ``pt`` as a dense m x m matrix (string, few modes): K + [Phi_r; Phi_t]^T (H_s [Phi_r;
        Phi_t]) + T_A^T H_A T_A over the elements in contact."""
        n, hs, phi = w.n, pt.h_string, self.phi2
        N = self.map.n_nodes
        weighted = np.concatenate([hs[0][:, None] * phi[:N] + hs[1][:, None] * phi[N:],
                                   hs[1][:, None] * phi[:N] + hs[2][:, None] * phi[N:]])
        J = phi.T @ weighted
        J[np.diag_indices_from(J)] += self.model.stiffness
        He = -pt.el["dQdz"].reshape(3, n, 3).transpose(1, 0, 2)  # (n, 3, 3), zero for free elements
        A = np.flatnonzero(np.abs(He).reshape(n, 9).max(axis=1) > 0)
        if A.size:
            TA = w.Tn[(3 * A[:, None] + np.arange(3)).ravel()]
            J += TA.T @ (He[A] @ TA.reshape(A.size, 3, -1)).reshape(3 * A.size, -1)
        return J

    def _solve_tangent(self, w, pt, mode, b, rtol_slip, stats):
        """The string's tangent solve J t = b, from the last tangent solved as the initial guess (the
        previous point of the path or of the bordered iteration: its residual is ~1e-3 of b, measured,
        which saves 1-2 GMRES iterations of ~5); the guess is dropped when it does not reduce the residual.
        Relative residual ``rtol_slip`` while an element slips, else :data:`TANGENT_RTOL_STICK`."""
        if self.dense:
            return self._solve_modal(w, pt, mode, b, rtol_slip, stats)
        rtol = rtol_slip if np.any(mode == SLIP) else TANGENT_RTOL_STICK
        guess = self._guess
        self._guess = None
        if guess is not None:
            r0 = b - self._matvec(w, pt)(guess)
            bn, rn = float(np.linalg.norm(b)), float(np.linalg.norm(r0))
            if rn < bn:
                t = guess if rn <= rtol * bn else guess + self._solve_modal(w, pt, mode, r0, rtol * bn / rn, stats)
                self._guess = t
                return t
        t = self._solve_modal(w, pt, mode, b, rtol, stats)
        self._guess = t
        return t
