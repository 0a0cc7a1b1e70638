"""Structured Newton solver of the frictionless flat-road static problem with exact belt kinematics.

The problem is the IPOPT NLP of :mod:`casadi_tyre.solvers.exact` (``kinematics="nonlinear"``, complete
model): minimum over the modal amplitudes eta and the contact points c of

    Pi(eta, c) = sum_{all nodes} E_node(F_i eta) + sum_{window} E_tread(theta_i, F4_i eta, c_i),

E_node the exact belt kernel (``exact_belt_node``, plus the string sidewall's potential), F_i eta the six
node fields (u_r, u_theta, eps, beta, eps', beta'), linear in eta, and E_tread the tread element on the
exact normal e_r(theta + psi), psi = atan2(beta, 1 + eps) (``exact_tread_element``).

Reduction, as in :mod:`.newton`: for fixed fields the tread energy is the linear-kinematics element's at
the node state z = [u_r, u_theta, psi], so its minimum over the contact point on the flat road is
newton.py's closed form (:func:`newton.contact_kernel`), composed with psi(eps, beta) (gradient and
Hessian by AD through the composition, i.e. the chain rule through psi). That leaves the unconstrained
minimisation of a C^1, piecewise C^2 energy of eta alone.

Newton matrix H = sum_i F_i^T H_i F_i (6 x 6 node Hessians) + sum_A F4_i^T h_i F4_i (4 x 4 tread
Hessians of the active elements). The problem is symmetric under theta -> -theta, and at a symmetric
state H does not couple the symmetric modes (cos columns) with the antisymmetric ones: H_ss, H on the
201 symmetric modes, is assembled densely by the trigonometric Gram identity and Cholesky-factorised at
every iteration (:mod:`.symmetric_hessian`), and the step is the exact Newton step -H_ss^-1 g there (zero
on the antisymmetric modes, whose residual is round-off), with no CG. Otherwise the step is inexact
Newton: conjugate gradients on the exact H, with products by FFT field maps
(:class:`~casadi_tyre.solvers.gram.TrigMap` on the six exact fields), preconditioned by
H_ss^-1 + (P0^-1)_aa, or, where H_ss is not positive definite, by

    M = P0 + F4_A^T h_A F4_A,

P0 the exact belt Hessian at the inflated (uniform) state (block diagonal per harmonic order: the
linear ring of MODEL.md 2.1 to O(u_r0/R), docs/MODEL.md 10) and the exact tread Hessians of the
active elements by Woodbury on the window flexibility F4_w P0^-1 F4_w^T (built once per window). CG
stops at negative curvature (truncated Newton: the exact energy is not convex away from the solution,
the start compresses the hoop). Start: the contact problem linearised about inflation (belt energy
1/2 d^T P0 d) condensed on the window and solved until its active set settles (:meth:`_linearised_start`),
so that the exact iterations need not move the active set. Armijo on Pi; converged when the active set is unchanged and the
modal residual is below :data:`GRADIENT_RTOL` of the force scale; then the KKT conditions of the NLP
are checked with the original kernels (``exact_belt_node``, ``string_node``, ``exact_tread_element``,
``tread_element``) and a failing answer raises :class:`SolverError` (``method="auto"`` -> IPOPT).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ..buffers import MappedCall
from ..codegen import compile_functions
from ..errors import SolverError
from ..lru import LRUDict
from ..model.kinematics import FIELDS, TREAD_FIELDS, tangent_rotation
from ..model.symbols import N_P
from ..model.tread import CONTACT_GAP
from ..model.tyre import TyreModel
from . import newton
from .exact import inextensible_u_theta, node_potential
from .gram import SparseTrigMap
from .newton_common import (STATUS, ContactWindow, HarmonicBlocks, StructuredNewton, check_kkt, contact_residuals,
                            converged_stats, factor, newton_iterations, projected_start, radial_push,
                            road_and_harmonics_unsupported, scatter)
from .symmetric_hessian import SymmetricHessian

NF = len(FIELDS)
#: Newton iterations before giving up.
MAX_ITERATIONS = 80
#: Converged when the largest modal residual is below this fraction of the force scale (see
#: docs/MODEL.md 10: measured round-off floors).
GRADIENT_RTOL = 1e-10
#: Accepted KKT residuals of the returned point (relative to the force scale / peak normal force).
KKT_RTOL = 1e-9
#: Loosest relative CG tolerance (far from the solution). Measured, 400 nodes, 30 / 50 mm: 1e-2 took
#: 31 / 37 (linear sidewall) and 32 / 57 (string) CG iterations, 0.1 took 25 / 36 and 26 / 41, with
#: the same Newton iterations.
CG_RTOL_MAX = 0.1
#: CG tolerance min(CG_RTOL_MAX, (|g| / scale)^FORCING): 1 gives quadratic convergence
FORCING = 1.0
#: The preconditioner's factorisation is kept while the active set is unchanged and the last CG
#: solve took at most this many iterations (chord preconditioner); else refactorised.
REFACTOR_CG = 8
CG_MAX_ITERATIONS = 400
#: Precondition by the exact Newton matrix on the reflection-symmetric modes (dense Cholesky per Newton
#: iteration, :mod:`.symmetric_hessian`); False: the window Woodbury preconditioner only.
DENSE_SYMMETRIC = True
#: A state whose antisymmetric amplitudes are at most this fraction of the symmetric ones is symmetric:
#: the Newton step is then the dense solve alone (the neglected sym-antisym coupling of H is of that
#: relative size). Measured, 400 nodes, 30 mm: 1e-15 (the start and every iterate).
SYMMETRY_RTOL = 1e-10
METHOD = "newton-exact"

_KERNELS = LRUDict(16)


def unsupported(model: TyreModel, mu: float) -> str:
    """Why this solver does not apply ("" if it does): exact kinematics, mu = 0, flat road, complete
    model (the only basis exact kinematics accept), no static correction, orders below n_nodes / 2."""
    if not model.exact:
        return "linear kinematics (solvers/newton.py)"
    if mu != 0:
        return f"mu = {mu:g} > 0 (friction is path-dependent: the frictional path uses IPOPT)"
    if model.static_correction:
        return "the static correction with exact kinematics is built into the IPOPT NLP only"
    return road_and_harmonics_unsupported(model)


def _kernels(model: TyreModel) -> dict[str, ca.Function]:
    """Compiled kernels (per node count and sidewall): node energy/gradient/Hessian, the frictionless
    exact contact, and for the KKT check the original belt, string and tread kernels' derivatives."""

    def build() -> dict[str, ca.Function]:
        f, p = ca.SX.sym("f", NF), ca.SX.sym("p", N_P)
        E = node_potential(model)(f, p)
        g = ca.gradient(E, f)
        node = ca.Function("exact_node_newton", [f, p], [E, g, ca.densify(ca.jacobian(g, f))])
        # contact: newton.py's closed-form frictionless element on the node state z = [u_r, u_theta, psi]
        theta, f4, level = ca.SX.sym("theta"), ca.SX.sym("f4", TREAD_FIELDS), ca.SX.sym("level")
        z = ca.vertcat(f4[0], f4[1], tangent_rotation(f4[2], f4[3]))
        out = newton.contact_kernel(model)(theta, z, level, p)
        e = out[0]
        ge = ca.gradient(e, f4)
        contact = ca.Function("exact_contact_newton", [theta, f4, level, p],
                              [e, ge, ca.densify(ca.jacobian(ge, f4)), out[3], out[4], out[5]],
                              ["theta", "f", "level", "p"], ["e", "grad", "H", "F", "c", "gap"])
        # KKT check: derivatives of the original kernels (no shared code with the reduced energy)
        Eb = model.exact_belt(f, p)[0]
        gb = ca.gradient(Eb, f)
        if model.string is not None:
            gb[:2] -= model.string(f[:2], p)[1]  # the string's generalised force Q = -dV/du
        belt = ca.Function("exact_belt_gradient", [f, p], [gb])
        c = ca.SX.sym("c", 2)
        Et, zt = model.exact_tread(theta, f4, c, p)
        tread = ca.Function("exact_tread_gradient", [theta, f4, c, p], [ca.gradient(Et, f4), zt])
        fns = [node, contact, belt, tread, model.tread]
        return compile_functions(f"newton_exact_{model.params.n_nodes}_{model.sidewall}", fns).functions

    return _KERNELS.get_or_build(("exact", model.params.n_nodes, model.sidewall), build)


def _symmetric_hessian(model: TyreModel) -> SymmetricHessian | None:
    """The dense symmetric-mode Newton matrix of the model's basis, or None where it does not apply
    (harmonic orders above n_nodes / 4, columns that are not cos / sin oriented)."""
    try:
        return SymmetricHessian(model.fields, model.params.R, model.params.n_nodes)
    except ValueError:
        return None


class _Blocks(HarmonicBlocks):
    """P0 = sum_i F_i^T H0 F_i for the node-uniform inflated Hessian H0 (6 x 6): block diagonal per
    harmonic order (discrete orthogonality, orders < N/2), inverted block by block."""

    def __init__(self, model: TyreModel, H0: np.ndarray):
        super().__init__(model)
        idx = self.idx
        shapes = np.concatenate([model.fields.shapes, np.zeros(model.fields.shapes.shape[:2] + (1,))], axis=2)
        S = shapes[:, :, idx]  # fields x nodes x groups x width
        P = np.einsum("ab,angi,bngj->gij", H0, S, S, optimize=True)
        pad = ~self.valid
        P[np.nonzero(pad)[0], np.nonzero(pad)[1], np.nonzero(pad)[1]] = 1.0
        self.P = P
        self.inv = np.linalg.inv(P)

    def product(self, x: np.ndarray) -> np.ndarray:
        """P0 x."""
        return self._apply(self.P, x)


class _Window(ContactWindow):
    """Tread window: nodes, the flexibility F4_w P0^-1 F4_w^T of its tread fields, mapped kernels."""

    def __init__(self, model: TyreModel, half: int, blocks: _Blocks, kernels: dict[str, ca.Function]):
        super().__init__(model, np.arange(-half, half + 1) % model.params.n_nodes, kernels["exact_contact_newton"],
                         kernels["tread_element"])
        self.half, n = half, self.n
        self.T = T = model.fields.operator(self.nodes, TREAD_FIELDS)  # (4 n) x m, field by field
        order = np.arange(TREAD_FIELDS * n).reshape(TREAD_FIELDS, n).T.ravel()  # node-major (a, f)
        #: Z = P0^-1 F4_w^T (m x 4n, node-major columns): the Woodbury products without field maps
        self.Z = np.ascontiguousarray(blocks.solve(T[order].T))
        self.G = T[order] @ self.Z  # F4_w P0^-1 F4_w^T, node-major
        self.tread_gradient = MappedCall(kernels["exact_tread_gradient"], n, (False, False, False, True))


class _Point:
    __slots__ = ("eta", "energy", "grad", "fields", "tread", "node_h", "active")


class ExactNewtonSolver(StructuredNewton):
    """Inexact (CG) Newton solver of the frictionless flat-road static problem, exact kinematics."""

    Window, CONTACT, TREAD_ROWS, NAME = _Window, "exact_contact_newton", TREAD_FIELDS, "exact Newton"

    def __init__(self, model: TyreModel, window_margin: float = 1.0, verbose: int = 0):
        why = unsupported(model, 0.0)
        if why:
            raise SolverError(f"exact Newton does not apply: {why}", status="Unsupported")
        super().__init__(model, window_margin, verbose)
        fb = model.fields
        self.map = SparseTrigMap(model.basis, (fb.alpha, fb.gamma))  # the six exact fields
        self.tread_map = SparseTrigMap(model.basis, (fb.alpha[:TREAD_FIELDS], fb.gamma[:TREAD_FIELDS]))
        self.kernels = kernels = _kernels(model)
        N = model.params.n_nodes
        self.node = MappedCall(kernels["exact_node_newton"], N, (False, True))
        self.belt_gradient = MappedCall(kernels["exact_belt_gradient"], N, (False, True))
        f0 = self.map.fields(model.inflated.eta)[:, :1]
        H0 = np.asarray(kernels["exact_node_newton"](f0, model.p)[2])
        self.H0 = H0
        self.blocks = _Blocks(model, H0)
        self.symmetric = _symmetric_hessian(model) if DENSE_SYMMETRIC else None
        self.cg_history: list[int] = []
        self.factorisations = self.fallbacks = self.direct_steps = 0

    # --- evaluation ------------------------------------------------------------------------------
    def _point(self, w: _Window, eta: np.ndarray, level: float) -> _Point:
        model = self.model
        pt = _Point()
        pt.eta = eta
        F = self.map.fields(eta)
        E, G, H = self.node(F, model.p)
        energy = float(E.sum())
        out = w.contact(w.theta, F[:TREAD_FIELDS, w.nodes], level, model.p)
        energy += float(out[0].sum())
        G[:TREAD_FIELDS, w.nodes] += out[1]
        pt.energy = energy if math.isfinite(energy) else math.inf
        pt.grad = self.map.adjoint(G)
        pt.fields, pt.tread = F, out
        pt.node_h = H.reshape(NF, -1, NF)  # [a, node, b]
        pt.active = out[5].ravel() < 0
        return pt

    def _direction(self, w: _Window, pt: _Point, scale: float, full: bool = True) -> tuple[np.ndarray, int]:
        """Newton direction on the exact H: the dense solve on the symmetric modes (:meth:`_dense`) at a
        symmetric state, else PCG preconditioned by it, or (``full`` False, or H_ss not positive
        definite) by the window Woodbury M of :meth:`_woodbury`."""
        A = np.flatnonzero(pt.active)
        n, nt = w.n, TREAD_FIELDS
        He = pt.tread[2].reshape(nt, n, nt)[:, A, :].transpose(1, 0, 2)  # (na, 4, 4)
        Hn = pt.node_h
        nodes_A = w.nodes[A]
        # inexact Newton: relative CG tolerance ~ the residual (quadratic convergence), but no tighter
        # than what takes the next residual a decade below GRADIENT_RTOL (the last step)
        res = float(np.abs(pt.grad).max()) / scale
        rtol = min(CG_RTOL_MAX, max(res**FORCING, 0.1 * GRADIENT_RTOL / max(res, 1e-300)))
        dense = self._dense(Hn, He, nodes_A) if full and self.symmetric is not None else None
        direct = dense is not None and self._symmetric_state(pt, scale)
        precondition = self._woodbury(w, pt, A, He, full) if dense is None else dense[1]

        if direct:
            # H does not couple the symmetric and antisymmetric modes here (to SYMMETRY_RTOL) and the
            # antisymmetric residual is converged: the exact Newton step on the symmetric modes, no CG
            step, its = np.zeros_like(pt.grad), 0
            step[self.symmetric.sym] = dense[0](-pt.grad[self.symmetric.sym])
            self.direct_steps += 1
        else:
            step, its = _pcg(self.hessian_product(w, pt), precondition, -pt.grad, rtol)
        self._last_cg = its
        return step, its

    def hessian_product(self, w: _Window, pt: _Point):
        """v -> H v at ``pt``: the node Hessians and the active tread Hessians through the FFT field maps."""
        nt = TREAD_FIELDS
        A = np.flatnonzero(pt.active)
        He = pt.tread[2].reshape(nt, w.n, nt)[:, A, :].transpose(1, 0, 2)  # (na, 4, 4)
        Hn, nodes_A = pt.node_h, w.nodes[A]

        def matvec(v: np.ndarray) -> np.ndarray:
            f = self.map.fields(v)
            W = np.einsum("anb,bn->an", Hn, f)
            W[:nt, nodes_A] += np.einsum("afg,ga->fa", He, f[:nt, nodes_A])
            return self.map.adjoint(W)

        return matvec

    def _dense(self, Hn: np.ndarray, He: np.ndarray, nodes_A: np.ndarray):
        """(H_ss^-1, M^-1) with M^-1 = H_ss^-1 + (P0^-1)_aa: H_ss the exact Newton matrix (node Hessians
        Hn plus the active tread Hessians He) on the symmetric modes, dense Cholesky
        (:mod:`.symmetric_hessian`), and P0 on the antisymmetric ones; None if H_ss is not positive
        definite."""
        nt = TREAD_FIELDS
        h = Hn.copy()
        h[:nt, nodes_A, :nt] += He.transpose(1, 0, 2)
        solve_sym = self.symmetric.factor(h)
        if solve_sym is None:
            return None
        self.factorisations += 1
        sym = self.symmetric.sym

        def precondition(v: np.ndarray) -> np.ndarray:
            va = v.copy()
            va[sym] = 0.0
            out = self.blocks.solve(va)  # P0 does not couple the symmetric and antisymmetric modes
            out[sym] = solve_sym(v[sym])
            return out

        return solve_sym, precondition

    def _woodbury(self, w: _Window, pt: _Point, A: np.ndarray, He: np.ndarray, full: bool):
        """M^-1 for M = P0 + F4_W^T D F4_W over the window nodes W, D_i = (H_i - H0) on the tread
        fields (u_r, u_theta, eps, beta) plus the active element's tread Hessian (``full``; else the
        active tread only): exact Woodbury with the window flexibility F4_W P0^-1 F4_W^T, the
        factorisation kept while the active set is unchanged and CG takes at most REFACTOR_CG."""
        nt = TREAD_FIELDS
        key = (pt.active.tobytes(), full)
        if self._pre is None or self._pre[0] != key or self._last_cg > REFACTOR_CG:
            # full: the window's belt deviation and the active tread; else (fallback when that M is not
            # positive definite, e.g. far from the solution) the active tread only
            B = np.arange(w.n) if full else A  # window indices of the Woodbury update
            nb = len(B)
            if full:
                D = pt.node_h[:nt, w.nodes[B], :nt].transpose(1, 0, 2) - self.H0[:nt, :nt]  # (nb, 4, 4)
                D[A] += He
            else:
                D = He.copy()
            ie = (nt * B[:, None] + np.arange(nt)).ravel()
            G, Z = (w.G, w.Z) if full else (w.G[np.ix_(ie, ie)], np.ascontiguousarray(w.Z[:, ie]))
            S = (G.reshape(nt * nb, nb, nt).transpose(1, 0, 2) @ D).transpose(1, 0, 2).reshape(nt * nb, nt * nb)
            S[np.diag_indices(nt * nb)] += 1.0  # I + G D: [q, (b, l)] = delta + sum_k G[q, (b, k)] D_b[k, l]
            self._pre = (key, D, factor(S, once=False), Z)
            self.factorisations += 1
        _, D, solve_S, Z = self._pre

        def precondition(v: np.ndarray) -> np.ndarray:
            # M^-1 v = P0^-1 v - Z D (I + G D)^-1 Z^T v  (Z^T v = F4_B P0^-1 v: P0 is symmetric)
            t = solve_S(Z.T @ v).reshape(-1, nt)
            t = (D @ t[:, :, None])[:, :, 0]
            return self.blocks.solve(v) - Z @ t.ravel()

        return precondition

    def _symmetric_state(self, pt: _Point, scale: float) -> bool:
        """Whether the state is reflection-symmetric to SYMMETRY_RTOL (antisymmetric amplitudes against
        the symmetric ones) with its antisymmetric residual converged (below a tenth of GRADIENT_RTOL of
        the force scale: round-off; the symmetric solution has eta_anti = 0)."""
        sym, anti = self.symmetric.sym, self.symmetric.anti
        eta, g = pt.eta, pt.grad
        return (float(np.abs(eta[anti]).max()) <= SYMMETRY_RTOL * float(np.abs(eta[sym]).max())
                and float(np.abs(g[anti]).max()) <= 0.1 * GRADIENT_RTOL * scale)

    # --- solving ---------------------------------------------------------------------------------
    def solve(self, deflection: float, mu: float, half: int, eta0: np.ndarray | None = None) -> tuple:
        """Equilibrium at ``deflection`` (m); ``eta0`` overrides the start (tests). Returns (eta,
        window nodes, contact, force, gap, in contact, SolverStats)."""
        return self._solve(deflection, mu, half, lambda w, level: self._newton(w, level, eta0))

    def _checked(self, w: _Window, pt: _Point, level: float, deflection: float, its: int, cg: int, start: float):
        return self.checked(w, pt.eta, np.asarray(pt.tread[4]), level, deflection, its, cg, start)

    def checked(self, w: _Window, eta: np.ndarray, contact: np.ndarray, level: float, deflection: float,
                its: int, cg: int, start: float) -> tuple:
        """KKT check of (eta, contact points) with the original kernels; raises SolverError if it fails."""
        model = self.model
        gap = contact[1] - level
        in_contact = gap < CONTACT_GAP
        F = model.fields.fields(eta)  # dense field operator: independent of the FFT maps
        kkt, force = self._kkt(w, F, eta, contact, in_contact, gap, level)
        check_kkt(kkt, KKT_RTOL, "exact Newton", f"d = {deflection:.6g} m", its)
        stats = converged_stats(its, start, kkt, METHOD, cg_iterations=cg, factorisations=self.factorisations,
                                direct_steps=self.direct_steps)
        return eta, w.nodes, contact, force, gap, in_contact, stats

    def _newton(self, w: _Window, level: float, eta0: np.ndarray | None):
        eta = self._linearised_start(w, level) if eta0 is None else np.asarray(eta0, dtype=float)
        pt = self._point(w, eta, level)
        if not math.isfinite(pt.energy):
            raise SolverError("exact Newton: the start point is outside the model's domain", status="BadStart")
        self.cg_history = []
        self._pre, self._last_cg, self.factorisations, self.fallbacks, self.direct_steps = None, 0, 0, 0, 0

        def direction(q, scale):
            step, cg = self._direction(w, q, scale)
            if not float(q.grad @ step) < 0:  # the window's M was not positive definite: the tread-only one
                self.fallbacks += 1
                step, cg2 = self._direction(w, q, scale, full=False)
                cg += cg2
                if not float(q.grad @ step) < 0:  # P0 (inflated tangent, positive definite): preconditioned gradient
                    step = -self.blocks.solve(q.grad)
            self.cg_history.append(cg)
            return step, cg

        pt, it, cg = newton_iterations(lambda x: self._point(w, x, level), direction, pt, lambda q: q.eta,
                                       lambda q: self._scale(w, q), "exact Newton", "newton-exact", MAX_ITERATIONS,
                                       GRADIENT_RTOL, self.verbose)
        return pt, it, cg

    def _start(self, level: float) -> np.ndarray:
        """The inflated belt pushed so that the penetrating inflated tips sit on the road, the push made
        inextensible to second order (u_theta' = -u_r - R beta^2/2: a purely radial push compresses the
        hoop) with the circumference kept by a uniform growth, projected on the modes."""
        model = self.model
        p = model.params
        u_r = -radial_push(self._tips_below(level), model.theta)
        u_t = inextensible_u_theta(u_r)
        for _ in range(START_ORDER):  # second order: u_theta' = -u_r - R beta^2 / 2 (lambda = 1)
            beta = (u_t - _derivative(u_r)) / p.R
            if START_CIRCUMFERENCE:  # the uniform part cannot be inextensible: grow uniformly instead
                u_r = u_r - START_CIRCUMFERENCE * np.mean(u_r + 0.5 * p.R * beta**2)
            u_t = inextensible_u_theta(u_r + 0.5 * p.R * beta**2)
        return projected_start(model, np.array([u_r, u_t]))

    def _linearised_start(self, w: _Window, level: float) -> np.ndarray:
        """The start: the contact problem of the belt linearised about inflation (belt energy
        1/2 d^T P0 d, d = eta - eta_inflated, and the exact tread), condensed on the window's tread
        fields y = F4_w eta: y - y_inflated + G grad_y e(y) = 0, G = F4_w P0^-1 F4_w^T (built once per
        window), by semismooth Newton from the geometric start :meth:`_start` until its active set
        settles; then eta = eta_inflated - Z grad_y e. Its contact set is the exact one's to within the
        linearisation (measured, 400 nodes, 30 mm: the same 39 elements), so the exact Newton iterations
        from it only resolve the belt's nonlinearity instead of also moving the active set."""
        model, n, nt = self.model, w.n, TREAD_FIELDS
        eta_inf = model.inflated.eta
        geometric = self._start(level)
        if not START_LINEARISED:
            return geometric
        y_inf = (w.T @ eta_inf).reshape(nt, n).T.ravel()  # node-major (a, f), as w.G and w.Z
        y = (w.T @ geometric).reshape(nt, n).T.ravel()
        active = None
        for _ in range(START_LINEARISED):
            out = w.contact(w.theta, y.reshape(n, nt).T, level, model.p)
            g = out[1].T.ravel()
            if not np.all(np.isfinite(g)):
                return geometric
            A = np.flatnonzero(out[5].ravel() < 0)
            if active is not None and np.array_equal(A, active):
                break
            active = A
            D = out[2].reshape(nt, n, nt)[:, A, :].transpose(1, 0, 2)  # (na, 4, 4)
            r = y - y_inf + w.G @ g
            if START_RANK_ONE:
                # Jacobian I + G U U^T with U_i U_i^T the rank-one part of D_i (the normal tread stiffness;
                # its other eigenvalues are ~1e-6 of it, measured at 30 mm): U_i = D_i e_j / sqrt(D_i,jj),
                # j its largest diagonal entry (exact for a rank-one D_i). Woodbury on an na x na SPD
                # matrix; the residual r is exact, so only the start's convergence rate changes.
                j = np.argmax(np.diagonal(D, axis1=1, axis2=2), axis=1)
                col = D[np.arange(len(A)), :, j]  # (na, 4)
                pivot = col[np.arange(len(A)), j]
                U = np.zeros((n, nt))
                U[A] = np.where(pivot > 0, 1.0 / np.sqrt(np.abs(pivot)), 0.0)[:, None] * col
                GU = np.einsum("qbk,bk->qb", w.G.reshape(nt * n, n, nt), U)[:, A]  # G U (4n x na)
                U = U[A]
                K = np.einsum("bk,bkc->bc", U, GU.reshape(n, nt, -1)[A])  # U^T G U
                K[np.diag_indices(len(A))] += 1.0
                y = y - r + GU @ np.linalg.solve(K, np.einsum("bk,bk->b", U, r.reshape(n, nt)[A]))
                continue
            ie = (nt * A[:, None] + np.arange(nt)).ravel()
            GA = w.G[:, ie]
            na = len(A)
            S = (GA[ie].reshape(nt * na, na, nt).transpose(1, 0, 2) @ D).transpose(1, 0, 2).reshape(nt * na, nt * na)
            S[np.diag_indices(nt * na)] += 1.0  # I + G_AA D
            dA = np.linalg.solve(S, -r[ie]).reshape(na, nt)
            y = y - r - GA @ (D @ dA[:, :, None])[:, :, 0].ravel()
        return eta_inf - w.Z @ g

    def _kkt(self, w, F, eta, contact, in_contact, gap, level) -> tuple[dict[str, float], np.ndarray]:
        """KKT residuals of the NLP at (eta, contact points) from the original kernels: stationarity in
        eta (exact belt + string + exact tread gradients through dense field operators, relative to the
        force scale), in X (|F_x| / peak F_y), feasibility (penetration, m) and the sign of F_y."""
        model = self.model
        n = w.n
        Gb = self.belt_gradient(F, model.p)[0]
        if not np.all(np.isfinite(Gb)):
            model.check_string_domain(eta, where="at the exact Newton solution")
        f4 = F[:TREAD_FIELDS, w.nodes]
        gt, z = w.tread_gradient(w.theta, f4, contact, model.p)
        gt = np.where(in_contact, gt, 0.0)
        out = w.tread(w.theta, z, np.zeros((3, n)), contact, np.zeros((2, n)), model.p)
        force = np.where(in_contact, out[0], 0.0)
        tip = out[3]
        Gb[:TREAD_FIELDS, w.nodes] += gt
        ops = model.fields.shapes  # fields x nodes x modes
        m = ops.shape[2]
        residual = ops.reshape(-1, m).T @ Gb.ravel()  # sum_{f, n} ops[f, n, :] Gb[f, n]
        tread_modal = ops[:TREAD_FIELDS].reshape(-1, m).T @ scatter(gt, (TREAD_FIELDS, ops.shape[1]), w.nodes).ravel()
        scale = max(float(np.abs(model.inflation_load).max()), float(np.abs(tread_modal).max()))
        free_gap = np.where(in_contact, 0.0, tip[1] - level)
        return {"stationarity": float(np.abs(residual).max()) / scale, **contact_residuals(force, gap, free_gap)}, force


#: Fraction of the start's circumference change undone by a uniform radial growth: the push's uniform
#: part cannot be made inextensible, and a compressed hoop makes the exact Hessian indefinite (CG met
#: negative curvature in the first two iterations). Measured, 400 nodes, 30 / 50 mm, linear sidewall:
#: 8 / 11 Newton iterations without, 7 / 8 with.
START_CIRCUMFERENCE = 1.0
#: Newton iterations of the linearised start problem (at most; it stops when its active set settles).
START_LINEARISED = 8
#: The start's semismooth Newton with the rank-one (normal stiffness) part of each tread Hessian.
START_RANK_ONE = True
#: Fixed-point passes of the start's second-order inextensibility (0: first order only).
START_ORDER = 2


def _derivative(x: np.ndarray) -> np.ndarray:
    """d/dtheta of a periodic node field (spectral)."""
    n = len(x)
    k = np.fft.rfftfreq(n, 1.0 / n)
    X = np.fft.rfft(x) * 1j * k
    if n % 2 == 0:
        X[-1] = 0.0
    return np.fft.irfft(X, n)


def _pcg(matvec, precondition, b: np.ndarray, rtol: float) -> tuple[np.ndarray, int]:
    """Preconditioned CG for H x = b, truncated at negative curvature (Steihaug): every iterate is a
    descent direction when M is positive definite; the first is M^-1 b."""
    x = np.zeros_like(b)
    r = b.copy()
    target = rtol * float(np.linalg.norm(b))
    z = precondition(r)
    d = z.copy()
    rz = float(r @ z)
    if not rz > 0:  # not a positive definite preconditioner: the caller falls back
        return z, 0
    for k in range(1, CG_MAX_ITERATIONS + 1):
        Hd = matvec(d)
        curvature = float(d @ Hd)
        if not curvature > 0:
            return (x if k > 1 else d), k
        a = rz / curvature
        x += a * d
        r -= a * Hd
        if float(np.linalg.norm(r)) <= target:
            return x, k
        z = precondition(r)
        rz, rz_old = float(r @ z), rz
        if not rz > 0:  # the preconditioner is not positive definite here: stop with the iterate
            return x, k
        d = z + (rz / rz_old) * d
    raise SolverError(f"CG did not converge in {CG_MAX_ITERATIONS} iterations", status="CGNotConverged")


__all__ = ["ExactNewtonSolver", "unsupported", "STATUS", "METHOD"]
