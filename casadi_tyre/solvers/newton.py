"""Structured semismooth Newton solver of the frictionless static problem on a flat road (MODEL.md 6).

The problem is the IPOPT NLP's (:mod:`casadi_tyre.solvers.static`): minimum potential energy of belt,
sidewall and tread over the modal amplitudes eta and the contact points c, subject to Y_c,i >= road level.

Reduction (flat road, mu = 0). For a fixed belt the tread energy E_i of element i is a convex quadratic
in c_i (``tread_element``). If its free tip lies above the road the minimum over c_i is E_i = 0 at
c_i = tip. Otherwise the minimiser lies on the road, Y = level, and the frictionless X follows in
closed form: E is quadratic in X, so one Newton step from X = tip_x is exact. That leaves the
unconstrained minimisation of the C^1, piecewise C^2 reduced energy

    Pi(eta) = 1/2 sum_j k_j eta_j^2 - f_inflation . eta + sum_nodes V_string(u_i) + sum_window e_i(z_i),

e_i = min_{c_i} E_i (zero off the active set A: elements whose free tip is below the road). Its
gradient is semismooth, so Newton's method on it with an Armijo line search on Pi is the primal-dual
active-set method: the active set is re-read from the tips at every iterate. Complementarity
0 <= gap _|_ F_y >= 0 holds by construction (on A: gap = 0, F_y = k_eff (level - tip_y) > 0; off A:
c = tip, F = 0). Every energy, gradient and Hessian is the AD of the existing kernels (``tread_element``,
``string_node``, ``belt.ring_potential``): one copy of the physics.

Structure of the Newton matrix H = K + Phi^T H_s Phi + T_A^T H_A T_A:
- the mode <-> node maps are real FFTs (:class:`~casadi_tyre.solvers.gram.TrigMap`);
- P = K + Phi^T H_s(inflated) Phi (the ring and the *uniform* inflated string tangent) is block
  diagonal in the harmonics (one block of at most 4 columns per order n); with the linear sidewall
  P = K (diagonal);
- the tread acts on the active elements only (rank 3|A|): M = P + T_A^T H_A T_A is inverted by
  Woodbury with the window flexibility T_w P^-1 T_w^T (built once per window);
- linear sidewall: M = H, the step is exact; string sidewall: M preconditions conjugate gradients on
  the exact H (the deviation of the string tangent from its inflated value is what CG resolves), with
  dense maps between the modes and the active elements' reduced coordinates (P^-1 T_w^T J once per
  window) and the string's products through two-row FFTs (:meth:`NewtonSolver._string_direction`);
  the string's tangent kernel takes the string angle's derivative by the implicit function theorem
  (``sidewall.string_tangent``).

After convergence the KKT conditions of the NLP (stationarity in eta and X, feasibility, sign of the
normal force) are checked with the original kernels; an answer that fails them is never returned
(:class:`SolverError`, which ``method="auto"`` turns into an IPOPT solve).

Where it applies: mu = 0 and a flat road (non-flat roads: the contact point on a profile has no closed
form; they use IPOPT), a basis whose harmonic orders stay below n_nodes / 2 and positive modal
stiffness (else IPOPT reports the problem).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ..buffers import MappedCall
from ..codegen import compile_functions
from ..errors import SolverError
from ..lru import LRUDict
from ..model.belt import ring_potential
from ..model.sidewall import string_tangent
from ..model.symbols import N_P
from ..model.tread import CONTACT_GAP
from ..model.tyre import TyreModel
from .gram import TrigMap
from .newton_common import (STATUS, ContactWindow, HarmonicBlocks, StructuredNewton, check_kkt, contact_residuals,
                            converged_stats, factor, newton_iterations, projected_start, radial_push,
                            road_and_harmonics_unsupported, scatter)

#: Newton iterations before giving up (measured: 6-12 on the benchmark matrix).
MAX_ITERATIONS = 60
#: Converged when the largest modal force residual is below this fraction of the force scale
#: (largest of the inflation modal force and T^T Q of the tread). Measured floors of round-off:
#: 1e-15 .. 3e-14 (linear), up to 1e-13 (string); 1e-11 leaves two decades of margin.
GRADIENT_RTOL = 1e-11
#: Accepted KKT residuals of the returned point (relative to the force scale / peak normal force).
KKT_RTOL = 1e-9
#: CG stopping: relative residual min(CG_RTOL_MAX, ||g|| / scale) (inexact Newton, exact at the end).
CG_RTOL_MAX = 1e-2
CG_MAX_ITERATIONS = 200

_KERNELS = LRUDict(16)


def unsupported(model: TyreModel, mu: float) -> str:
    """Why the Newton solver does not apply to this load case ("" if it does)."""
    if mu != 0:
        return f"mu = {mu:g} > 0 (friction is path-dependent: the frictional path uses IPOPT)"
    if model.exact:
        return "exact (nonlinear) belt kinematics: the ring is no longer quadratic (solvers/newton_exact.py)"
    if model.static_correction:
        return "the static correction (its own solver: solvers/newton_corrected.py)"
    why = road_and_harmonics_unsupported(model)
    if why:
        return why
    if np.any(model.stiffness <= 0):
        return "a kept mode has zero stiffness"
    return ""



def contact_kernel(model: TyreModel) -> ca.Function:
    """Map-ready kernel of one frictionless element on the flat road, from ``tread_element``.

    Inputs theta (rad), z = [u_r, u_theta, beta], level (m), p. Outputs: e = min over the contact
    point of the tread energy (J), its gradient (3) and Hessian (3 x 3) in z, the force F (N) and
    contact point c (m) at the minimiser, and the free tip's gap to the road tip_y - level (m)."""
    key = ("contact", model.params.n_nodes)

    def build() -> ca.Function:
        tread = model.tread
        theta, z, level, p = ca.SX.sym("theta"), ca.SX.sym("z", 3), ca.SX.sym("level"), ca.SX.sym("p", N_P)
        X = ca.SX.sym("X")
        z3, z2 = ca.SX.zeros(3), ca.SX.zeros(2)
        tip = tread(theta, z, z3, z2, z2, p)[3]
        E = tread(theta, z, z3, ca.vertcat(X, level), z2, p)[2]
        dE = ca.gradient(E, X)
        d2E = ca.gradient(dE, X)  # E is quadratic in X: one Newton step from any X is exact
        X_star = tip[0] - ca.substitute(dE, X, tip[0]) / ca.substitute(d2E, X, tip[0])
        c = ca.vertcat(X_star, level)
        out = tread(theta, z, z3, c, z2, p)
        active = tip[1] < level
        e = ca.if_else(active, out[2], 0)
        grad, H = ca.gradient(e, z), ca.hessian(e, z)[0]
        F = ca.if_else(active, out[0], ca.SX.zeros(2))
        return ca.Function("frictionless_contact", [theta, z, level, p],
                           [e, grad, ca.densify(H), F, ca.if_else(active, c, tip), tip[1] - level],
                           ["theta", "z", "level", "p"], ["e", "grad", "H", "F", "c", "gap"])

    return _KERNELS.get_or_build(key, build)


def string_kernel(model: TyreModel) -> ca.Function:
    """Potential (J), gradient (2) and Hessian entries [rr, rt, tt] of the string at one node
    (``sidewall.string_tangent``: the expressions of ``string_node``, the gradient its generalised
    force, -Q = dV/du, the Hessian -dQ/du with the angle's derivative by the implicit function theorem)."""

    def build() -> ca.Function:
        return string_tangent(model.params.n_nodes)

    return _KERNELS.get_or_build(("string", model.params.n_nodes), build)


def ring_kernel(n_modes: int) -> ca.Function:
    """Ring potential and its gradient (``belt.ring_potential``) for ``n_modes`` modes, as a Function."""

    def build() -> ca.Function:
        eta, k, f = (ca.SX.sym(name, n_modes) for name in ("eta", "k", "f"))
        V = ring_potential(eta, k, f)
        return ca.Function("ring", [eta, k, f], [V, ca.gradient(V, eta)])

    return _KERNELS.get_or_build(("ring", n_modes), build)


def compiled_kernels(model: TyreModel) -> dict[str, ca.Function]:
    """The element kernels as compiled C (built once per node count and kept on disk by
    :mod:`casadi_tyre.codegen`; measured 0.2-0.3 s to compile each, 30-60x faster than CasADi's VM
    per call); the VM when there is no compiler."""
    kinds = ("contact", "string") if model.string is not None else ("contact",)

    def build() -> dict[str, ca.Function]:
        fns = [contact_kernel(model), model.tread]  # the original tread kernel: the KKT check's
        if model.string is not None:
            fns += [string_kernel(model), model.string]
        return compile_functions(f"newton_{model.params.n_nodes}_{len(kinds)}", fns).functions

    return _KERNELS.get_or_build(("compiled", model.params.n_nodes, kinds), build)


class _Blocks(HarmonicBlocks):
    """P = K + Phi^T H0 Phi for a node-uniform string tangent H0, exactly block diagonal per harmonic
    order (discrete orthogonality, orders < N/2): inverted block by block."""

    def __init__(self, model: TyreModel, h0: np.ndarray | None):
        super().__init__(model)
        b, idx, width = model.basis, self.idx, self.width
        P = np.zeros(idx.shape + (width,))
        P[:, np.arange(width), np.arange(width)] = np.r_[model.stiffness, 1.0][idx]
        if h0 is not None:
            pr = np.c_[b.phi_r, np.zeros(b.params.n_nodes)][:, idx]  # nodes x groups x width
            pt = np.c_[b.phi_t, np.zeros(b.params.n_nodes)][:, idx]
            P += h0[0] * np.einsum("ngi,ngj->gij", pr, pr) + h0[2] * np.einsum("ngi,ngj->gij", pt, pt) \
                + h0[1] * (np.einsum("ngi,ngj->gij", pr, pt) + np.einsum("ngi,ngj->gij", pt, pr))
        self.inv = np.linalg.inv(P)

    def low(self, model: TyreModel, max_order: int) -> "_Low":
        """The harmonics of orders <= ``max_order`` (a union of P's blocks) and their block of P."""
        return _Low(model, self, max_order)


class _Low:
    """The low harmonics L (orders <= max_order) of P: the string tangent's deviation from P's uniform
    one, H_s - H0, lies almost entirely in them where the belt moves globally (issue 9: 99.7 % in
    orders 0-4 at 30 mm). :meth:`update` turns its Galerkin block C_L = Phi_L^T (H_s - H0) Phi_L into
    D = (P_LL + C_L)^-1 - P_LL^-1, so that (P + E_L C_L E_L^T)^-1 = P^-1 + E_L D E_L^T."""

    def __init__(self, model: TyreModel, blocks: _Blocks, max_order: int):
        b = model.basis
        self.index = L = np.flatnonzero(np.array([m.n for m, _ in b.columns]) <= max_order)
        self.phi = np.concatenate([b.phi_r[:, L], b.phi_t[:, L]])  # [Phi_r,L; Phi_t,L] (2 n_nodes x |L|)
        self.n_nodes = b.params.n_nodes
        E = np.zeros((b.n_modes, len(L)))
        E[L, np.arange(len(L))] = 1.0
        self.Pinv = blocks.solve(E)[L]  # P is block diagonal per order: L is closed
        self.P = np.linalg.inv(self.Pinv)
        # C_L by the weights' spectra: the node products q of two columns of L are trigonometric
        # polynomials of orders <= 2 max_order (< N / 2), so sum_i dh_i q_i = sum_m w_m Re(Q_m conj(X_m))
        # over m <= 2 max_order (Parseval; Q, X the real FFTs of q and dh, w_m = 1/N at m = 0, else 2/N):
        # one (|L|^2 x 6 (2 max_order + 1)) product instead of the weighted 2N x |L| Gram (measured 25
        # against 140 us at 400 nodes, |L| = 34)
        N, k, pr, pt = self.n_nodes, len(L), self.phi[:self.n_nodes], self.phi[self.n_nodes:]
        self._n_freq = M = 2 * max_order + 1
        self._spectral = None
        if 2 * max_order < N / 2:
            q = np.stack([pr[:, :, None] * pr[:, None, :], pr[:, :, None] * pt[:, None, :] + pt[:, :, None] * pr[:, None, :],
                          pt[:, :, None] * pt[:, None, :]])  # (rr, rt, tt) x nodes x |L| x |L|
            Q = np.fft.rfft(q.reshape(3, N, k * k), axis=1)[:, :M] * np.where(np.arange(M) == 0, 1.0, 2.0)[:, None] / N
            self._spectral = np.ascontiguousarray(np.concatenate([Q.real.reshape(3 * M, k * k),
                                                                  Q.imag.reshape(3 * M, k * k)]).T)

    def update(self, dh: np.ndarray) -> np.ndarray:
        """D of the deviation ``dh`` = [rr, rt, tt] (3 x n_nodes) of the string tangent from P's."""
        k = self.P.shape[0]
        if self._spectral is not None:
            X = np.fft.rfft(dh, axis=1)[:, :self._n_freq]
            C = (self._spectral @ np.concatenate([X.real.ravel(), X.imag.ravel()])).reshape(k, k)
        else:
            N, phi = self.n_nodes, self.phi
            pr, pt = phi[:N], phi[N:]
            C = phi.T @ np.concatenate([dh[0][:, None] * pr + dh[1][:, None] * pt, dh[1][:, None] * pr + dh[2][:, None] * pt])
        return np.linalg.inv(self.P + C) - self.Pinv


class _Window(ContactWindow):
    """Tread window: nodes and the flexibility G = T_w P^-1 T_w^T of its node states (once per window)."""

    def __init__(self, model: TyreModel, half: int, blocks: _Blocks, kernels: dict[str, ca.Function]):
        super().__init__(model, np.arange(-half, half + 1) % model.params.n_nodes, kernels["frictionless_contact"],
                         kernels["tread_element"])
        self.half = half
        self.T = T = model.node_operator(self.nodes)  # rows f * n + a: restricted to the active nodes, the
        # dense products T_A x and T_A^T w beat the full FFT maps (measured 48 / 37 us against 183 / 93 us)
        G = (T @ blocks.solve(T.T)).reshape(3, self.n, 3, self.n)
        # in the coordinates the reduced tread energy depends on (see _range_basis): [j1 . z, beta]
        J = _range_basis(model.theta[self.nodes])  # (n, 3, 2)
        self.Gj = np.einsum("afk,fagb,bgl->akbl", J, G, J, optimize=True).reshape(2 * self.n, 2 * self.n)
        self.J = J
        if kernels.get("string_tangent") is not None:  # the string's dense maps (2n x m, m x 2n):
            # J^T T_w and P^-1 T_w^T J, rows / columns (a, k) as Gj's
            self.TJ = TJ = np.einsum("afk,fam->akm", J, T.reshape(3, self.n, -1)).reshape(2 * self.n, -1)
            self.BJ = blocks.solve(np.ascontiguousarray(TJ.T))


def _range_basis(theta: np.ndarray) -> np.ndarray:
    """Per node (n x 3 x 2): an orthonormal basis of the node states z = [u_r, u_theta, beta] that the
    frictionless flat-road tread energy depends on. Its free tip's height is the node height
    r_y = -(R + u_r) cos(theta) + u_theta sin(theta) plus a function of beta, and the minimum over
    X removes the tip's x, so the energy is a function of (r_y, beta): its Hessian vanishes along
    (sin theta, cos theta, 0) (checked per iterate: :data:`RANK_TOL`)."""
    J = np.zeros((len(theta), 3, 2))
    J[:, 0, 0], J[:, 1, 0], J[:, 2, 1] = -np.cos(theta), np.sin(theta), 1.0
    return J


#: Largest accepted |H_i n_i| / |H_i| of an element Hessian along its null direction n_i (measured
#: 1e-16 .. 1e-15): a tread model that breaks the rank-2 structure fails the Newton solve (-> IPOPT).
RANK_TOL = 1e-9


class _Point:
    """Reduced energy, gradient and the pieces of the Newton matrix at one eta."""

    __slots__ = ("eta", "energy", "grad", "fields", "tread", "h_string", "active")


class NewtonSolver(StructuredNewton):
    """Semismooth Newton solver of the frictionless flat-road static problem of one model."""

    Window, CONTACT, TREAD_ROWS, NAME = _Window, "frictionless_contact", 3, "Newton"

    def __init__(self, model: TyreModel, window_margin: float = 1.0, verbose: int = 0):
        super().__init__(model, window_margin, verbose)
        self.map: TrigMap = model.trig_map
        self.tread_map = self.map
        self.kernels = kernels = compiled_kernels(model)
        self.ring = MappedCall(ring_kernel(model.basis.n_modes), 1, (False, False, False))
        self.string = None
        h0 = None
        if model.string is not None:
            self.string = MappedCall(kernels["string_tangent"], model.params.n_nodes, (False, True))
            self.string_node = MappedCall(kernels["string_node"], model.params.n_nodes, (False, True))
            u0 = np.array([[model.inflated.u_r0], [0.0]])
            h0 = np.asarray(kernels["string_tangent"](u0, model.p)[2]).ravel()
        self.blocks = _Blocks(model, h0)
        self.h0 = h0
        # the string's maps of u_r, u_theta alone (its tangent's products: 2 of the 3 rows' FFTs)
        self.map2 = TrigMap(model.basis, (self.map.alpha[:2], self.map.gamma[:2])) if h0 is not None else None

    # --- evaluation ------------------------------------------------------------------------------
    def _point(self, w: _Window, eta: np.ndarray, level: float, hessian: bool) -> _Point:
        model = self.model
        pt = _Point()
        pt.eta = eta
        fields = self.map.fields(eta)
        V, g = self.ring(eta, model.stiffness, model.inflation_load)
        energy = float(V[0, 0])
        W = np.zeros_like(fields)
        out = w.contact(w.theta, fields[:, w.nodes], level, model.p)
        energy += out[0].sum()
        W[:, w.nodes] += out[1]
        pt.h_string = None
        if self.string is not None:
            s = self.string(fields[:2], model.p)
            energy += float(np.sum(s[0]))
            W[:2] += s[1]
            pt.h_string = s[2] if hessian else None
        pt.energy = energy if math.isfinite(energy) else math.inf
        pt.grad = g.ravel() + self.map.adjoint(W)
        pt.fields = fields
        pt.tread = out
        pt.active = out[5].ravel() < 0
        return pt

    def _direction(self, w: _Window, pt: _Point, scale: float) -> tuple[np.ndarray, int]:
        """Newton direction -H^-1 g: Woodbury on the active elements (exact for the linear sidewall),
        the preconditioner of CG on the exact H with the string (:meth:`_string_direction`). Returns
        (direction, CG iterations).

        The reduced tread energy of an element depends on its node state only through the node height
        and the normal's rotation, so its 3 x 3 Hessian is H_i = J_i h_i J_i^T with the fixed basis J_i
        of :func:`_range_basis` and a 2 x 2 h_i: the update is of rank 2|A|, its capacitance matrix
        I + (J^T G J)_AA h is gathered from the window's J^T G J, and the products with T_A are FFT
        maps restricted to the active nodes."""
        if pt.h_string is not None:
            return self._string_direction(w, pt, scale)
        A, J, h, S, He = self._active_blocks(w, pt)
        na = len(A)
        if na:
            solve_S = factor(S, once=True)
            T_A = w.T[(np.arange(3)[:, None] * w.n + A).ravel()]  # (3 na, m): rows f * na + a

        def precondition(v: np.ndarray) -> np.ndarray:
            x = self.blocks.solve(v)
            if na:
                z = (T_A @ x).reshape(3, na)  # the active node states
                y = np.einsum("afk,fa->ak", J, z).ravel()
                s = solve_S(y).reshape(na, 2)
                s = (h @ s[:, :, None])[:, :, 0]
                x -= self.blocks.solve(T_A.T @ np.einsum("afk,ak->fa", J, s).ravel())
            return x

        return precondition(-pt.grad), 0

    def _active_blocks(self, w: _Window, pt: _Point):
        """The active elements A, their range bases J (na, 3, 2), reduced Hessians h (na, 2, 2), 3 x 3
        Hessians He and the capacitance matrix S = I + (J^T G J)_AA h of the Woodbury update (J^T G J:
        the window's ``Gj``). Checks the rank-2 structure."""
        A = np.flatnonzero(pt.active)
        n, na = w.n, len(A)
        He = pt.tread[2].reshape(3, n, 3)[:, A, :].transpose(1, 0, 2)  # (na, 3, 3): the map stacks the blocks
        if not na:
            return A, None, None, None, He
        th = w.theta[A]
        null = np.stack([np.sin(th), np.cos(th), 0 * th], axis=1)
        leak = np.abs((He @ null[:, :, None])[:, :, 0]).max(axis=1) / np.abs(He.reshape(na, 9)).max(axis=1)
        if not np.all(leak <= RANK_TOL):
            raise SolverError(f"element Hessian is not of rank 2 (|H n| / |H| = {leak.max():.2e})",
                              status="StructureMismatch")
        J = w.J[A]
        h = J.transpose(0, 2, 1) @ He @ J  # (na, 2, 2)
        ie = (2 * A[:, None] + np.arange(2)).ravel()
        GAA = w.Gj[np.ix_(ie, ie)].reshape(2 * na, na, 2).transpose(1, 0, 2)  # [b, q, k]
        S = (GAA @ h).transpose(1, 0, 2).reshape(2 * na, 2 * na)  # (G_AA h)[q, (b, l)]
        S[np.diag_indices(2 * na)] += 1.0
        return A, J, h, S, He

    def _string_direction(self, w: _Window, pt: _Point, scale: float) -> tuple[np.ndarray, int]:
        """Newton direction of the string sidewall: CG on the exact H, preconditioned by M = P +
        T_A^T H_A T_A (Woodbury). The maps between the modes and the active elements' reduced
        coordinates are dense: BJ = P^-1 (J^T T_A)^T (m x 2|A|, columns of the window's P^-1 T_w^T J),
        so a preconditioning is P^-1 v - BJ h S^-1 BJ^T v, and the tread's part of a product with H is
        TJ^T h TJ v. (The string tangent's deviation on the low harmonics, :class:`_Low`, as the friction
        path's preconditioner holds it, saves 1 / 4 / 8 of 17 CG iterations with orders <= 4 / 8 / 16
        and costs more than that at every Newton iteration: not used here, measured.)"""
        A, J, h, S, _ = self._active_blocks(w, pt)
        na = len(A)
        if na:
            solve_S = factor(S, once=False)
            ie = (2 * A[:, None] + np.arange(2)).ravel()
            BJ = w.BJ[:, ie]
            BJT = np.ascontiguousarray(BJ.T)

        def precondition(v: np.ndarray) -> np.ndarray:
            x = self.blocks.solve(v)
            if na:
                s = solve_S(BJT @ v).reshape(na, 2)
                x -= BJ @ (h @ s[:, :, None]).ravel()
            return x

        hs = pt.h_string
        if na:
            TJ = w.TJ[ie]  # J^T T_A (2 na x m): the tread's Hessian is TJ^T h TJ (rank 2 per element)

        def matvec(v: np.ndarray) -> np.ndarray:
            out = self.string_product(hs, v)
            if na:
                out += TJ.T @ (h @ (TJ @ v).reshape(na, 2, 1)).ravel()
            return out

        rtol = min(CG_RTOL_MAX, float(np.abs(pt.grad).max()) / scale)
        return _pcg(matvec, precondition, -pt.grad, rtol)

    def string_product(self, hs: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(K + Phi^T H_s Phi) v: the ring and the string tangent ``hs`` = [rr, rt, tt] (3 x n_nodes)
        through the two-row FFT maps of u_r, u_theta."""
        f = self.map2.fields(v)
        W = np.empty_like(f)
        W[0] = hs[0] * f[0] + hs[1] * f[1]
        W[1] = hs[1] * f[0] + hs[2] * f[1]
        return self.model.stiffness * v + self.map2.adjoint(W)

    # --- solving ---------------------------------------------------------------------------------
    def _checked(self, w: _Window, pt: _Point, level: float, deflection: float, its: int, cg: int, start: float):
        """KKT check of the converged point with the original kernels; raises SolverError if it fails."""
        model = self.model
        contact = np.asarray(pt.tread[4])
        gap = contact[1] - level
        in_contact = gap < CONTACT_GAP
        # the original tread kernel at the solution (force, generalised force, free tip)
        out = w.tread(w.theta, pt.fields[:, w.nodes], np.zeros((3, w.n)), contact, np.zeros((2, w.n)), model.p)
        tread = {"F": out[0], "Q": out[1], "tip": out[3]}
        force = np.where(in_contact, tread["F"], 0.0)
        kkt = self._kkt(w, pt, tread, force, in_contact, gap, level)
        check_kkt(kkt, KKT_RTOL, "Newton", f"d = {deflection:.6g} m", its)
        stats = converged_stats(its, start, kkt, "newton", cg_iterations=cg)
        return pt.eta, w.nodes, contact, force, gap, in_contact, stats

    def _newton(self, w: _Window, level: float):
        eta = self._start(level)
        pt, it, cg = newton_iterations(lambda x: self._point(w, x, level, True), lambda q, s: self._direction(w, q, s),
                                       self._point(w, eta, level, True), lambda q: q.eta, lambda q: self._scale(w, q),
                                       "Newton", "newton", MAX_ITERATIONS, GRADIENT_RTOL, self.verbose)
        return pt, it, cg

    def _start(self, level: float) -> np.ndarray:
        """Start point: the inflated belt pushed radially so that the inflated tips that would penetrate
        the road sit on it (the geometric intersection), projected onto the kept modes (as IPOPT's)."""
        push = radial_push(self._tips_below(level), self.model.theta)
        return projected_start(self.model, np.array([-push, 0.0 * push]))

    def stationarity(self, eta: np.ndarray, fields: np.ndarray, W: np.ndarray, where: str) -> float:
        """Largest modal residual K eta - f_inflation - Phi^T (W + string forces) over its force scale, from
        the original kernels; ``W`` (3 x n_nodes) holds the tread's node forces (the string's are added to
        it). A string outside its domain is a ModelDomainError naming ``where``."""
        model = self.model
        self.string_Q = None
        if self.string is not None:
            Qs = self.string_node(fields[:2], model.p)[1]
            self.string_Q = Qs  # the string's node forces (2 x n_nodes, N) at the checked point
            if not np.all(np.isfinite(Qs)):
                model.check_string_domain(eta, where=where)
            W[:2] += Qs
        modal = self.map.adjoint(W)
        residual = model.stiffness * eta - model.inflation_load - modal
        scale = max(float(np.abs(model.inflation_load).max()), float(np.abs(modal).max()))
        return float(np.abs(residual).max()) / scale

    def _kkt(self, w, pt, tread, force, in_contact, gap, level) -> dict[str, float]:
        """KKT residuals of the NLP at the returned point, from the original kernels: stationarity in
        eta (relative to the force scale) and in X (|F_x| / peak F_y), feasibility (penetration / 1 m)
        and the sign of the normal force (-min F_y / peak F_y)."""
        model = self.model
        Q = np.where(in_contact, tread["Q"], 0.0)
        W = scatter(Q, (3, model.params.n_nodes), w.nodes)
        stationarity = self.stationarity(pt.eta, pt.fields, W, "at the Newton solution")
        free_gap = np.where(in_contact, 0.0, tread["tip"][1] - level)
        return {"stationarity": stationarity, **contact_residuals(force, gap, free_gap)}


def _pcg(matvec, precondition, b: np.ndarray, rtol: float) -> tuple[np.ndarray, int]:
    """Preconditioned conjugate gradients for H x = b (H symmetric positive definite)."""
    x = precondition(b)
    r = b - matvec(x)
    target = rtol * float(np.linalg.norm(b))
    z = precondition(r)
    d = z.copy()
    rz = float(r @ z)
    for k in range(1, CG_MAX_ITERATIONS + 1):
        if float(np.linalg.norm(r)) <= target:
            return x, k
        Hd = matvec(d)
        curvature = float(d @ Hd)
        if not curvature > 0:
            raise SolverError(f"Newton matrix not positive definite in CG (curvature {curvature:.3e})",
                              status="IndefiniteHessian")
        a = rz / curvature
        x += a * d
        r -= a * Hd
        z = precondition(r)
        rz, rz_old = float(r @ z), rz
        d = z + (rz / rz_old) * d
    raise SolverError(f"CG did not converge in {CG_MAX_ITERATIONS} iterations", status="CGNotConverged")


__all__ = ["NewtonSolver", "unsupported", "contact_kernel", "string_kernel", "ring_kernel", "compiled_kernels",
           "STATUS"]
