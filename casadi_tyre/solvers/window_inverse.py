"""Inverse of the condensed window matrix of the friction path (linear sidewall), kept up to date by
low-rank updates as the path's element set changes (:mod:`.friction_path`).

The condensed path (belt window states z = z0 + G Q(z), G the window flexibility, 3n x 3n) solves
(I + G H) x = b with H block diagonal, nonzero on the active (contact) elements A only (3 x 3 blocks
H_i = -dQ_i/dz_i). Off A the rows are explicit, x = b - G_:A H_A x_A, and on A

    S x_A = b_A,   S = I + G_AA H_A   (3|A| x 3|A|),

so only S^-1 is kept, dense, for the blocks H_f of the set at which it was built or updated. The path
changes the set one event at a time, and each change is a low-rank update of S^-1 in O(|A|^2) instead
of a new O(|A|^3) inverse:

- elements join (touch-down): S grows by their rows and columns (the bordered block inverse through the
  Schur complement of the new 3k x 3k block);
- elements leave (lift-off): S loses them (the inverse of a principal block from the whole inverse);
- an element's block changes (stick <-> slip, or the tread's geometry along the path): columns of S
  change, a rank-3k Woodbury update.

Between updates the true blocks H differ a little from H_f (the tread's geometry along the path), and
:meth:`WindowInverse.solve` refines iteratively on the exact S(H); the blocks that drifted most are
updated (Woodbury) when the refinement contracts slowly, the whole inverse rebuilt when many did.
The inverse is kept in float64: in float32 (as the refinement's preconditioner, residuals float64)
it halves the memory traffic of the O(|A|^2) updates and products at 1600 nodes (measured path
270 -> 233 ms, the same sweeps) but leaves the rounding of the linear solves unsymmetric: p_x odd
about the contact centre only to 1e-13 of the peak instead of 7e-15 (tests/test_friction_path.py).
"""

from __future__ import annotations

import numpy as np

#: Iterative-refinement sweeps before the drifted blocks are updated, and the least contraction per
#: two sweeps accepted (the residual need not fall monotonically: measured at the end of the path,
#: 1600 nodes, 2.8e-3, 9.6e-5, 5.6e-7, 3.7e-7, 1.1e-9, 1.5e-9, 4.6e-12 of b).
MAX_REFINE = 12
REFINE_CONTRACTION = 0.05
#: Blocks whose drift ||H - H_f|| exceeds this fraction of the largest drift are updated when the
#: refinement stalls; more than :data:`REBUILD_FRACTION` of the set rebuilds the inverse instead.
DRIFT_FRACTION = 0.05
REBUILD_FRACTION = 0.5


def _ie(pos: np.ndarray) -> np.ndarray:
    """State indices (3 per element, node-major) of element positions ``pos``."""
    return (3 * np.asarray(pos)[:, None] + np.arange(3)).ravel()


def _times_blocks(M: np.ndarray, H: np.ndarray) -> np.ndarray:
    """M @ blockdiag(H) for M (r x 3k) and H (k, 3, 3)."""
    k = len(H)
    return np.matmul(M.reshape(-1, k, 3).transpose(1, 0, 2), H).transpose(1, 0, 2).reshape(M.shape[0], 3 * k)


class WindowInverse:
    """S^-1 = (I + G_AA H_f)^-1 on an ordered active set ``A`` (element indices in the window, in the
    order of the inverse's blocks), with G_:A, G_AA and the blocks H_f it was built for. The dense
    arrays live in buffers of the whole window's size (views of the leading 3|A| columns)."""

    def __init__(self, G: np.ndarray):
        self.G, self.N = G, G.shape[0]
        self.stats = {"factorisations": 0, "border_updates": 0, "remove_updates": 0, "block_updates": 0,
                      "refinements": 0}
        self._Sinv = np.zeros((self.N, self.N))
        self._GAA = np.zeros((self.N, self.N))
        self._GA = np.zeros((self.N, self.N))
        self.reset()

    def reset(self) -> None:
        self.A = np.zeros(0, int)
        self.mode = np.zeros(0, int)
        self.H = np.zeros((0, 3, 3))
        self._key = None
        self._point = (None, None, None)  # the blocks of the last point solved: (H_all, set key, H_A)
        self._set(0)

    def _set(self, k: int) -> None:
        """Views of the buffers for 3|A| = k."""
        self.ie = _ie(self.A)
        self.Sinv, self.GAA, self.GA = self._Sinv[:k, :k], self._GAA[:k, :k], self._GA[:, :k]

    # --- building and updating -----------------------------------------------------------------------
    def factor(self, A: np.ndarray, mode: np.ndarray, H: np.ndarray) -> None:
        """The whole inverse for elements ``A`` (their modes and blocks H, (k, 3, 3))."""
        self.A, self.mode, self.H = np.array(A, int), np.array(mode, int), np.array(H, float)
        self._set(3 * len(self.A))
        self.GA[:] = self.G[:, self.ie]
        self.GAA[:] = self.GA[self.ie]
        S = _times_blocks(self.GAA, self.H)
        S[np.diag_indices_from(S)] += 1.0
        self.Sinv[:] = np.linalg.inv(S) if S.size else S
        self.stats["factorisations"] += 1

    def add(self, J: np.ndarray, mode: np.ndarray, HJ: np.ndarray) -> None:
        """Elements ``J`` join the set (bordered inverse: S' = [[S, B], [C, D]], Schur complement
        D - C S^-1 B of the new 3k x 3k block)."""
        ieJ = _ie(J)
        k, m = len(self.ie), len(ieJ)
        GJ = self.G[:, ieJ]
        GJA = GJ[self.ie]  # G_AJ
        B = _times_blocks(GJA, HJ)  # G_AJ H_J
        C = _times_blocks(self.GA[ieJ], self.H)  # G_JA H_A
        D = _times_blocks(GJ[ieJ], HJ)
        D[np.diag_indices_from(D)] += 1.0
        W = self.Sinv @ B
        V = C @ self.Sinv
        Sci = np.linalg.inv(D - C @ W)
        WS = W @ Sci
        self.Sinv += WS @ V
        self.A, self.mode = np.concatenate([self.A, J]), np.concatenate([self.mode, mode])
        self.H = np.concatenate([self.H, HJ])
        self._set(k + m)
        self.Sinv[:k, k:], self.Sinv[k:, :k], self.Sinv[k:, k:] = -WS, -Sci @ V, Sci
        self.GA[:, k:] = GJ
        self.GAA[:k, k:], self.GAA[k:, :k], self.GAA[k:, k:] = GJA, GJA.T, GJ[ieJ]
        self.stats["border_updates"] += 1

    def remove(self, drop: np.ndarray) -> None:
        """Elements at positions ``drop`` (of the inverse's order) leave: S_kk^-1 = E - F Hm^-1 Gm from
        the whole inverse [[E, F], [Gm, Hm]]."""
        keep = np.setdiff1d(np.arange(len(self.A)), drop)
        k, r = _ie(keep), _ie(drop)
        Si = self.Sinv
        Sinv = Si[np.ix_(k, k)] - Si[np.ix_(k, r)] @ np.linalg.solve(Si[np.ix_(r, r)], Si[np.ix_(r, k)])
        GA, GAA = self.GA[:, k], self.GAA[np.ix_(k, k)]
        self.A, self.mode, self.H = self.A[keep], self.mode[keep], self.H[keep]
        self._set(len(k))
        self.Sinv[:], self.GA[:], self.GAA[:] = Sinv, GA, GAA
        self.stats["remove_updates"] += 1

    def update(self, pos: np.ndarray, Hnew: np.ndarray, mode: np.ndarray | None = None) -> None:
        """The blocks at positions ``pos`` become ``Hnew``: S + U E_pos^T with U = G_A,pos (Hnew - H_f),
        Woodbury (rank 3k)."""
        ip = _ie(pos)
        U = _times_blocks(self.GAA[:, ip], Hnew - self.H[pos])
        Y = self.Sinv @ U
        cap = Y[ip].copy()
        cap[np.diag_indices_from(cap)] += 1.0
        self.Sinv -= Y @ np.linalg.solve(cap, self.Sinv[ip])
        self.H[pos] = Hnew
        if mode is not None:
            self.mode[pos] = mode
        self.stats["block_updates"] += 1

    def sync(self, mode: np.ndarray, H_all: np.ndarray) -> None:
        """Bring the inverse to the set of the element states ``mode`` (0 free, > 0 in contact; ``H_all``
        the current blocks of every element): drop the elements that left, update those whose mode
        changed, add the new ones with their current blocks; rebuild when most of the set is new."""
        key = mode.tobytes()
        if key == self._key:
            return
        self._key = key
        on = mode > 0
        held = np.zeros(len(mode), bool)
        held[self.A] = True
        new = np.flatnonzero(on & ~held)
        if not on.any():
            self.A, self.mode, self.H = np.zeros(0, int), np.zeros(0, int), np.zeros((0, 3, 3))
            self._set(0)
            return
        if self.A.size == 0 or 2 * new.size > on.sum():
            A = np.flatnonzero(on)
            self.factor(A, mode[A], H_all[A])
            return
        inside = on[self.A]
        if not inside.all():
            self.remove(np.flatnonzero(~inside))
        changed = np.flatnonzero(mode[self.A] != self.mode)
        if changed.size:
            self.update(changed, H_all[self.A[changed]], mode[self.A[changed]])
        if new.size:
            self.add(new, mode[new], H_all[new])

    def times_G(self, mode: np.ndarray, H_all: np.ndarray, q: np.ndarray) -> np.ndarray:
        """G q for q (3n, node-major) zero off the contact set of ``mode`` (synced first): G_:A q_A."""
        self.sync(mode, H_all)
        return self.GA @ q[self.ie]

    # --- solving -------------------------------------------------------------------------------------
    def solve(self, mode: np.ndarray, H_all: np.ndarray, b: np.ndarray, rtol: float) -> np.ndarray:
        """x = (I + G H)^-1 b for the contact set of ``mode`` with the current blocks ``H_all``
        (n, 3, 3): S^-1 on the set, refined on the exact S(H) to ``rtol`` (max norm, relative to b),
        then the explicit rows x = b - G_:A H_A x_A."""
        self.sync(mode, H_all)
        if not self.A.size:
            return b.copy()
        H = self._blocks(H_all)
        xA = self._solve_active(H, b[self.ie], rtol)
        return b - self.GA @ (H @ xA.reshape(-1, 3, 1)).ravel()

    def solve_G(self, mode: np.ndarray, H_all: np.ndarray, q: np.ndarray, rtol: float) -> np.ndarray:
        """x = (I + G H)^-1 G q for q (3n) zero off the contact set (the path tangent's system):
        x_A = S^-1 G_AA q_A, x = G_:A (q_A - H_A x_A) (one product with G_:A)."""
        self.sync(mode, H_all)
        if not self.A.size:
            return np.zeros(self.N)
        H = self._blocks(H_all)
        qA = q[self.ie]
        xA = self._solve_active(H, self.GAA @ qA, rtol)
        return self.GA @ (qA - (H @ xA.reshape(-1, 3, 1)).ravel())

    def _blocks(self, H_all: np.ndarray) -> np.ndarray:
        """H_A in the inverse's order (cached for the point whose blocks are ``H_all``)."""
        if self._point[0] is not H_all or self._point[1] != self._key:
            self._point = (H_all, self._key, H_all[self.A])
        return self._point[2]

    def _solve_active(self, H: np.ndarray, bA: np.ndarray, rtol: float) -> np.ndarray:
        """S(H) x_A = b_A: S^-1 refined on the exact S(H) (the drifted blocks updated when it stalls,
        the whole inverse rebuilt at H when that does not help)."""
        xA = self.Sinv @ bA
        limit = rtol * float(np.abs(bA).max())
        before, sweeps, refreshed, rebuilt = [np.inf, np.inf], 0, 0, False  # residuals 1 and 2 sweeps ago
        while True:
            r = bA - xA - self.GAA @ (H @ xA.reshape(-1, 3, 1)).ravel()
            rn = float(np.abs(r).max())
            if rn <= limit:
                return xA
            sweeps += 1
            if sweeps > MAX_REFINE or rn > REFINE_CONTRACTION * before[1]:
                if rebuilt:  # stalls on the inverse rebuilt at H: round-off, the best this solve reaches
                    return xA
                refreshed += 1
                rebuilt = self._refresh(H, whole=refreshed > 2)
                before, sweeps = [np.inf, np.inf], 0
            self.stats["refinements"] += 1
            before = [rn, before[0]]
            xA = xA + self.Sinv @ r

    def _refresh(self, H: np.ndarray, whole: bool = False) -> bool:
        """The refinement stalls: update the blocks that drifted most from H_f, or rebuild the inverse
        at H (``whole``, or most blocks drifted; returns True then)."""
        drift = np.abs(H - self.H).max(axis=(1, 2))
        pos = np.flatnonzero(drift > DRIFT_FRACTION * drift.max())
        if whole or pos.size > REBUILD_FRACTION * len(self.A) or drift.max() == 0:
            self.factor(self.A, self.mode, H)
            return True
        self.update(pos, H[pos])
        return False
