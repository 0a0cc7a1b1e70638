"""What the structured static Newton solvers share (:mod:`.newton`, :mod:`.newton_exact`,
:mod:`.newton_corrected`): the semismooth Newton outer loop with its Armijo line search, the window's
mapped contact kernels, the window growth, the start's geometric push, the KKT check and the converged
solver statistics. :class:`StructuredNewton` is the part of the complete-basis solvers (linear and exact
kinematics) that is the same: window cache, force scale, window test, solve loop and result.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..buffers import MappedCall
from ..errors import SolverError, guarded
from ..lru import LRUDict
from ..model.tread import CONTACT_GAP
from ..model.tyre import TyreModel
from ..results import SolverStats, StaticResult
from .window import grown_half

#: Armijo constant and smallest step of the backtracking line search.
ARMIJO = 1e-4
MIN_STEP = 1e-10
#: Relative size of the potential energy's round-off: smaller predicted decreases are not measurable.
ENERGY_ROUNDOFF = 1e-11
STATUS = "Newton_Converged"


def road_and_harmonics_unsupported(model: TyreModel, harmonics: bool = True) -> str:
    """Why the structured solvers' closed forms do not apply to this road or basis ("" if they do): the
    contact point has a closed form on a flat road only; the FFT maps need every kept harmonic order below
    n_nodes / 2 (if ``harmonics``)."""
    if not model.road.is_flat:
        return "the road is not flat (no closed-form contact point on a profile)"
    orders = [m.n for m, _ in model.basis.columns]
    if harmonics and orders and 2 * max(orders) >= model.params.n_nodes:
        return "a kept harmonic order reaches n_nodes / 2"
    return ""


def check_kkt(kkt: dict, rtol: float, name: str, case: str, iterations: int) -> None:
    """Raise SolverError (status KKTCheckFailed) naming every residual of ``kkt`` above ``rtol``."""
    bad = {k: v for k, v in kkt.items() if not v <= rtol}
    if bad:
        raise SolverError(f"{name} solution fails its KKT check at {case}: "
                          + ", ".join(f"{k} = {v:.2e}" for k, v in bad.items()) + f" (limit {rtol:g})",
                          status="KKTCheckFailed", iterations=iterations, case=case)


def contact_residuals(force: np.ndarray, gap: np.ndarray, free_gap: np.ndarray | None = None) -> dict[str, float]:
    """The contact part of the KKT residuals: stationarity in X (|F_x| / peak F_y), feasibility
    (penetration of the contact points ``gap`` and of the free tips ``free_gap``, m) and the sign of the
    normal force (-min F_y / peak F_y)."""
    peak = max(float(force[1].max()), 1e-30)
    gaps = (-float(np.min(gap)),) if free_gap is None else (-float(np.min(gap)), -float(np.min(free_gap)))
    return {"tangential": float(np.abs(force[0]).max()) / peak,
            "feasibility": max(0.0, *gaps),
            "normal_sign": max(0.0, -float(force[1].min())) / peak}


def converged_stats(iterations: int, start: float, kkt: dict[str, float], method: str, **extra) -> SolverStats:
    """SolverStats of a converged structured solve begun at perf_counter time ``start``: ``extra`` and the
    KKT residuals (as kkt_<name>) in its extra fields."""
    return SolverStats(STATUS, iterations, time.perf_counter() - start, nlp_solves=1, fixed_point_iterations=0,
                       increments=1, extra={**extra, **{f"kkt_{k}": v for k, v in kkt.items()}}, method=method)


def radial_push(depth: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """The start's geometric intersection: the radial push (m) that puts the tips ``depth`` below the road
    on it (zero where they are above), along the radius at angle ``theta``."""
    return np.maximum(depth, 0.0) / np.maximum(np.cos(theta), 0.2)


def projected_start(model: TyreModel, W: np.ndarray) -> np.ndarray:
    """The inflated amplitudes plus the node displacements ``W`` = [u_r, u_theta] (2 x n_nodes) projected
    on the kept modes (mass-weighted, ``ModalBasis.project``, by the FFT map)."""
    p = model.params
    return model.inflated.eta + p.m * p.ds * model.trig_map.adjoint(W) / model.basis.mass


def scatter(values, shape, nodes) -> np.ndarray:
    """Zeros of ``shape`` with ``values`` in the columns ``nodes``."""
    W = np.zeros(shape)
    W[:, nodes] = np.asarray(values)
    return W


def factor(S: np.ndarray, once: bool):
    """A solver of S y = b: numpy's solve when applied ``once`` (linear sidewall), else LAPACK's LU
    through scipy (imported only then: it costs ~0.3 s of a fresh process's first solve, measured).
    BLAS is single-threaded inside solvers/blas.py's context, which covers scipy's own OpenBLAS."""
    if once:
        return lambda b: np.linalg.solve(S, b)
    from scipy.linalg.lapack import dgetrf, dgetrs  # LAPACK directly: the wrappers cost more than the
    # solves at these sizes (measured, 80 x 80: getrf 65 us + getrs 6 us a solve against inv 245 us)

    lu, piv, info = dgetrf(S)
    if info > 0:
        raise np.linalg.LinAlgError("singular capacitance matrix")
    return lambda b: dgetrs(lu, piv, b)[0]


class HarmonicBlocks:
    """A modal matrix that is block diagonal per harmonic order (discrete orthogonality, orders < N/2):
    the index ``idx`` of each order's columns (groups x width, padded with the index m of a zero row) and
    its products block by block. A subclass sets the blocks ``inv`` (groups x width x width)."""

    def __init__(self, model: TyreModel):
        orders = np.array([m.n for m, _ in model.basis.columns])
        starts = np.flatnonzero(np.r_[True, np.diff(orders) != 0])
        sizes = np.diff(np.r_[starts, len(orders)])
        self.width = width = int(sizes.max())
        m = len(orders)
        idx = np.full((len(starts), width), m)  # index m is a zero pad
        for g, (s, k) in enumerate(zip(starts, sizes)):
            idx[g, :k] = np.arange(s, s + k)
        self.idx, self.valid, self.m = idx, idx < m, m

    def solve(self, x: np.ndarray) -> np.ndarray:
        """P^-1 x for x of shape (m,) or (m, k)."""
        return self._apply(self.inv, x)

    def _apply(self, blocks: np.ndarray, x: np.ndarray) -> np.ndarray:
        xp = np.concatenate([x, np.zeros((1,) + x.shape[1:])])[self.idx]
        y = (blocks @ xp) if x.ndim == 2 else (blocks @ xp[..., None])[..., 0]
        out = np.empty_like(x)
        out[self.idx[self.valid]] = y[self.valid]
        return out


class ContactWindow:
    """A tread window's nodes, their angles, the nodes outside it, and the frictionless contact kernel
    (``contact``: theta, node state, level, p) and original tread kernel mapped over them."""

    def __init__(self, model: TyreModel, nodes: np.ndarray, contact, tread):
        self.nodes, self.n = nodes, len(nodes)
        self.theta = model.theta[nodes]
        self.inside = inside = np.zeros(model.params.n_nodes, bool)
        inside[nodes] = True
        self.outside = np.flatnonzero(~inside)  # (not setdiff1d: its first call imports numpy.ma, ~70 ms)
        self.contact = MappedCall(contact, self.n, (False, False, True, True))
        self.contact_outside = (MappedCall(contact, self.outside.size, (False, False, True, True))
                                if self.outside.size else None)
        self.tread = MappedCall(tread, self.n, (False,) * 5 + (True,))


def window_too_small(w: ContactWindow, active: np.ndarray, outside_gap) -> str:
    """Why the window must grow ("" if not): contact at its two edge elements either side, or a free tip
    outside it below the road (``outside_gap()``: the gaps of the nodes outside, called only if any)."""
    if np.any(active[np.r_[0:2, w.n - 2:w.n]]):
        return "an edge element of the window is in contact"
    if w.outside.size and np.any(outside_gap() < -CONTACT_GAP):
        return "a tread tip outside the window penetrates the road"
    return ""


def grow_window(window, iterate, too_small, half: int, n_nodes: int, name: str, case: str):
    """Converge ``iterate(w) -> (point, iterations, ...)`` on ``window(half)``, growing the window
    (:func:`.window.grown_half`) while ``too_small(w, that tuple)``; a singular system is a SolverError
    naming ``name`` (:func:`.errors.guarded`). Returns (window, the tuple)."""
    while True:
        w = window(half)
        out = guarded(lambda: iterate(w), name, case)
        if not too_small(w, out):
            return w, out
        half = grown_half(half, n_nodes, case, status="WindowTooSmall", iterations=out[1])


def line_search(point, eta: np.ndarray, step: np.ndarray, pt, slope: float, it: int, name: str):
    """Backtracking Armijo search on the energy along ``step`` from ``pt`` (``point(x)`` evaluates a
    point with ``energy`` and ``grad``); returns (step length, point). Near the solution the predicted
    decrease falls below the round-off of the energy (a sum of terms ~1e2 J): there the residual decides
    (measured: 9 nodes, string, |g|/scale 1e-9)."""
    alpha = 1.0
    while True:
        trial = point(eta + alpha * step)
        if trial.energy <= pt.energy + ARMIJO * alpha * slope:
            return alpha, trial
        if (-alpha * slope <= ENERGY_ROUNDOFF * abs(pt.energy) and math.isfinite(trial.energy)
                and np.abs(trial.grad).max() < np.abs(pt.grad).max()):
            return alpha, trial
        alpha *= 0.5
        if alpha < MIN_STEP:
            raise SolverError(f"{name} line search failed", status="LineSearchFailed", iterations=it)


def newton_iterations(point, direction, pt, state, scale_of, name: str, tag: str, max_iterations: int,
                      rtol: float, verbose: int, running_scale: bool = True):
    """The semismooth Newton outer loop shared by the structured static solvers: from ``pt``, a
    descent ``direction(pt, scale) -> (step, cg)`` and an Armijo :func:`line_search` on ``point(x)``
    (x = ``state(pt)``) until the active set stops changing and the largest modal residual is below
    ``rtol`` of the force scale (``scale_of(pt)``; its running maximum if ``running_scale``). Returns
    (point, iterations, CG iterations); a non-descent direction or no convergence is a SolverError."""
    scale = scale_of(pt)
    cg_total, residual = 0, math.inf
    for it in range(1, max_iterations + 1):
        step, cg = direction(pt, scale)
        cg_total += cg or 0
        slope = float(pt.grad @ step)
        if not slope < 0:
            raise SolverError(f"{name} direction is not a descent direction (slope {slope:.3e})",
                              status="NotDescent", iterations=it)
        alpha, trial = line_search(point, state(pt), step, pt, slope, it, name)
        same = np.array_equal(trial.active, pt.active)
        pt = trial
        scale = max(scale, scale_of(pt)) if running_scale else scale_of(pt)
        residual = float(np.abs(pt.grad).max()) / scale
        if verbose:
            import sys

            print(f"  {tag} {it}: step {alpha:g}, |g|/scale {residual:.3e}, {int(pt.active.sum())} active"
                  + ("" if cg is None else f", cg {cg}"), file=sys.stderr)
        if same and residual <= rtol:
            return pt, it, cg_total
    raise SolverError(f"{name} did not converge in {max_iterations} iterations (|g|/scale {residual:.3e})",
                      status="NewtonMaxIterations", iterations=max_iterations)


class StructuredNewton:
    """The common part of the complete-basis structured solvers (:class:`.newton.NewtonSolver`,
    :class:`.newton_exact.ExactNewtonSolver`). A subclass sets ``map`` (modes -> node fields),
    ``tread_map`` (modes -> the tread's node fields), ``kernels`` and ``blocks``, and defines
    ``_newton(w, level) -> (point, iterations, CG iterations)`` and ``_checked`` (the KKT check of the
    converged point, returning :meth:`solve`'s tuple)."""

    Window: type  # the window class, Window(model, half, blocks, kernels)
    CONTACT: str  # the name of the frictionless contact kernel in ``kernels``
    TREAD_ROWS: int  # the node fields (rows of ``map``) the tread element reads
    NAME: str  # the solver's name in messages
    string_Q: np.ndarray | None = None  # the string's node forces of the last KKT check (linear kinematics)

    def __init__(self, model: TyreModel, window_margin: float, verbose: int):
        self.model, self.margin, self.verbose = model, window_margin, verbose
        self.n_nodes = model.params.n_nodes  # (Parameters' attribute look-up costs ~1 us: not per iteration)
        self._windows: LRUDict = LRUDict(8)
        self._tips: np.ndarray | None = None  # free-tip heights of the inflated tyre (the start's reference)

    def window(self, half: int):
        return self._windows.get_or_build(half, lambda: self.Window(self.model, half, self.blocks, self.kernels))

    def result(self, deflection: float, mu: float, half: int, start: float) -> StaticResult:
        """:meth:`solve` as a :class:`StaticResult` (elements in contact slip: mu = 0); ``start`` is
        the perf_counter time at which the caller began (the reported solver time counts from it)."""
        eta, nodes, contact, force, gap, in_contact, solver = self.solve(deflection, mu, half)
        solver.time_s = time.perf_counter() - start
        states = np.where(in_contact, "slip", "free")
        return StaticResult.build(self.model, eta, nodes, contact, force, gap, in_contact, states,
                                  np.zeros(len(nodes)), deflection, mu, solver, string_Q=self.string_Q)

    def solve(self, deflection: float, mu: float, half: int) -> tuple:
        """Equilibrium at ``deflection`` (m) on a window of half width ``half`` (grown when the contact
        reaches its edges). Returns (eta, window nodes, contact, force, gap, in contact, SolverStats)."""
        return self._solve(deflection, mu, half, self._newton)

    def _solve(self, deflection: float, mu: float, half: int, newton) -> tuple:
        if mu != 0:
            raise SolverError(f"{self.NAME} needs mu = 0 (got {mu:g})", status="Unsupported")
        start = time.perf_counter()
        level = self.model.road_level(deflection)
        w, (pt, its, cg) = grow_window(self.window, lambda w: newton(w, level),
                                       lambda w, out: self._too_small(w, out[0], level), half,
                                       self.n_nodes, self.NAME, f"d = {deflection:.6g} m")
        return self._checked(w, pt, level, deflection, its, cg, start)

    def _tips_below(self, level: float) -> np.ndarray:
        """How far the inflated free tips of every node reach below the road at ``level`` (m)."""
        if self._tips is None:  # inflated free-tip heights of every node (the kernel's gap to level 0)
            model = self.model
            every = MappedCall(self.kernels[self.CONTACT], self.n_nodes, (False, False, True, True))
            f = self.map.fields(model.inflated.eta)[:self.TREAD_ROWS]
            self._tips = every(model.theta, f, 0.0, model.p)[5].ravel()
        return level - self._tips

    def _scale(self, w, pt) -> float:
        """Force scale of the modal residual: largest inflation modal force or tread modal force."""
        q = pt.tread[1]
        tread = self.tread_map.adjoint(scatter(q, (len(q), self.n_nodes), w.nodes))
        return max(float(np.abs(self.model.inflation_load).max()), float(np.abs(tread).max()), 1e-30)

    def _too_small(self, w, pt, level: float) -> str:
        """Contact at the window's edges, or a free tip outside it below the road: grow the window."""
        model = self.model
        return window_too_small(w, pt.active, lambda: w.contact_outside(
            model.theta[w.outside], pt.fields[:self.TREAD_ROWS, w.outside], level, model.p)[5])
