"""Static contact equilibrium (MODEL.md section 6): the solver of one :class:`TyreModel` that picks
the method, grows the contact window and returns a :class:`StaticResult`.

The statement is one: minimum potential energy with contact complementarity (and, with friction, the
quasi-static path of Coulomb's law). Its solvers:
- the structured Newton solvers (:mod:`.newton`, :mod:`.newton_exact`) and the exact friction path
  (:mod:`.friction_path`) where they apply (``method`` "auto" or "newton");
- IPOPT on the NLPs of :mod:`.static_nlp`, along the path of :mod:`.ipopt_path` (``method="ipopt"``,
  uniform ``increments=``, and the automatic fallback when a structured solver fails).

No contact (d = 0 on a flat road: the inflated tyre just touches; or any road that no free tread tip
of the inflated tyre reaches): the inflated state is the equilibrium and is returned without an NLP,
with zero contact force, every element free and status "no contact" (0 increments, 0 iterations).

Only the nodes of a candidate window around the contact carry tread variables; the window grows
until its edges are out of contact and no node outside it penetrates the road.
"""

from __future__ import annotations

import importlib
import math
import sys
import time
from functools import cached_property

import casadi as ca
import numpy as np

from ..errors import ParameterError, SolverError
from ..lru import LRUDict
from ..model.tread import CONTACT_GAP
from ..model.tyre import TyreModel
from ..results import SolverStats, StaticResult
from . import exact
from .blas import single_threaded_blas
from .ipopt_path import STICK_SLIP, IpoptPath, Stats, check_breakpoints, default_increments
from .load_control import check_load, find_deflection
from .options import StaticOptions
from .residual import remainder_force
from .static_nlp import IpoptNLP, gram
from .window import PathState, Window, grown_half

__all__ = ["StaticOptions", "StaticSolver", "default_increments"]
#: windows kept per solver
CACHE_SIZE = 16

#: The inflated state is the equilibrium (no NLP) when no free tip is more than this below the road (m):
#: d = 0 puts the tip of the lowest element on the road up to round-off (~1e-17 m).
NO_CONTACT_TOL = 1e-12
#: Solver status of a load case without contact (the inflated state, e.g. d = 0).
NO_CONTACT = "no contact"


class StaticSolver:
    """Solves the static problem of one :class:`TyreModel` (see the module docstring)."""

    def __init__(self, model: TyreModel, options: StaticOptions | None = None):
        self.model = model
        self.options = options if options is not None else StaticOptions()
        if not isinstance(self.options, StaticOptions):
            raise ParameterError(f"options must be StaticOptions, got {type(self.options).__name__}")
        self._windows: LRUDict = LRUDict(CACHE_SIZE)
        self.nlps = IpoptNLP(model, self.options)  # the IPOPT NLPs of its windows (solvers/static_nlp.py)
        self._ipopt = IpoptPath(model, self.options, self.nlps)
        self._newton = None  # the structured Newton solver (solvers/newton.py), built on first use
        self._friction_path = None  # the exact friction path (solvers/friction_path.py), built on first use

    # --- building ----------------------------------------------------------------------------
    def window(self, half: int) -> Window:
        if half not in self._windows:
            self._windows[half] = Window(self.model, half, self.options.condense, self._gram_values)
        return self._windows[half]

    @cached_property
    def _gram_values(self) -> np.ndarray | None:
        """The parameter-dependent values of the Gram assembly (all-mode NLPs only)."""
        if self.model.exact:
            return exact.gram_values(self.model)
        if self.options.condense and self.model.string is None:
            return None  # the condensed NLP needs no Gram matrix
        return gram(self.model.basis).values(self.model.basis)

    @cached_property
    def _inflated_tips(self) -> np.ndarray:
        return self.model.free_tips(self.model.inflated.eta)

    def initial_half_width(self, deflection: float) -> int:
        return self.model.window_half_width(deflection, self.options.window_margin)

    # --- solving -------------------------------------------------------------------------------
    def solve(self, deflection: float, mu: float | None = None, increments: int | None = None,
              breakpoints=None) -> StaticResult:
        """Static equilibrium at road deflection ``deflection`` (m); see the module docstring.

        With friction (mu > 0), ``increments=None`` and ``method`` "auto" or "newton" follow the exact
        event-driven path (:mod:`.friction_path`) where it applies; ``increments=k`` takes k uniform
        IPOPT increments. ``breakpoints`` (internal, for comparisons): the IPOPT path's increments end
        at these deflections (m, sorted, in (0, deflection]; ``deflection`` is appended if missing)."""
        with single_threaded_blas():
            return self._solve(deflection, mu, increments, breakpoints)

    def solve_load(self, load: float, mu: float | None = None, increments: int | None = None,
                   rtol: float = 1e-8) -> StaticResult:
        """Static equilibrium at the vertical load ``load`` (N): the deflection is found by a secant on
        log F_z(log d) (:mod:`.load_control`) to ``rtol``, on the frictionless curve first; with friction the
        load path to each trial deflection is then solved. ``result.solver.extra["deflection_solves"]``."""
        F = check_load(load)
        model, mu = self.model, self.model.params.mu if mu is None else mu

        def solve(m):
            def evaluate(d):
                r = self.solve(d, m, increments)
                return r.vertical_load_N, r
            return evaluate

        text = model.max_deflection_text
        d, result, k = find_deflection(solve(0.0), F, 0.02, model.max_deflection, rtol if mu == 0 else 1e-3, text)
        if mu != 0:
            d, result, k2 = find_deflection(solve(mu), F, d, model.max_deflection, rtol, text, "frictional path solves")
            k += k2
        result.solver.extra["deflection_solves"] = k
        return result

    def _solve(self, deflection: float, mu: float | None, increments: int | None, breakpoints=None) -> StaticResult:
        model = self.model
        d = model.check_deflection(deflection)
        mu = model.params.mu if mu is None else float(mu)
        if not math.isfinite(mu) or mu < 0 or mu > 5:
            raise ParameterError(f"mu = {mu!r} is out of range; valid range is [0, 5]")
        uniform = increments is not None or breakpoints is not None
        if breakpoints is not None:
            breakpoints = check_breakpoints(breakpoints, d)
            increments = len(breakpoints)
        if increments is None:
            increments = 1 if mu == 0 else default_increments(d)
        if int(increments) != increments or increments < 1 or increments > 1000:
            raise ParameterError(f"increments = {increments!r} is out of range; valid range is integers [1, 1000]")
        increments = int(increments)
        start = time.perf_counter()
        half = self.initial_half_width(d)
        if self._no_contact(d):
            return self._inflated_result(half, d, mu, start)
        fallback = ""
        structured = (("the friction path", self._path_result) if mu > 0 and not uniform and self._use_path(mu)
                      else ("Newton", self._newton_result) if mu == 0 and self._use_newton(mu) else None)
        if structured is not None:
            name, run = structured
            try:
                return run(half, d, mu, start)
            except SolverError as exc:
                if self.options.method == "newton":
                    raise
                fallback = f" (IPOPT after {name} failed: {exc.status})"
                if self.options.verbose:
                    print(f"  {name} failed ({exc}); solving with IPOPT", file=sys.stderr)
        while True:
            stats = Stats()
            state = self._ipopt.path(self.window(half), d, mu, increments, stats, breakpoints)
            grow = self._window_too_small(state)
            if not grow:
                break
            half = grown_half(half, model.params.n_nodes, f"d = {d} m")
            if self.options.verbose:
                print(f"  window too small ({grow}); growing to +-{half} nodes", file=sys.stderr)
        stats.time_s = time.perf_counter() - start
        moved = np.abs(state.slip) > STICK_SLIP
        states = np.where(~state.in_contact, "free", np.where(moved | (mu == 0), "slip", "stick"))
        solver = SolverStats(stats.status + fallback, stats.iterations, stats.time_s, stats.nlp_solves,
                             stats.fixed_point_iterations, increments if mu > 0 else 1, method="ipopt")
        return StaticResult.build(model, state.eta, state.window.nodes, state.contact, state.force, state.gap,
                                  state.in_contact, states, state.slip, d, mu, solver,
                                  complete_eta=self._complete_eta(state.window, state.eta, state.Q, state.belt))

    def _use_newton(self, mu: float) -> bool:
        """Whether this solve goes to the structured Newton solver (:mod:`.newton`): ``method="newton"``
        where it applies (else a ParameterError naming why), ``"auto"`` where it applies."""
        if self.options.method == "ipopt":
            return False
        model = self.model
        why = self._structured("newton_exact" if model.exact else "newton_corrected" if model.static_correction
                               else "newton").unsupported(model, mu)
        if why and self.options.method == "newton":
            raise ParameterError(f"method = 'newton' does not apply: {why}; use method = 'ipopt' or 'auto'")
        return not why

    def _use_path(self, mu: float) -> bool:
        """Whether a frictional solve follows the exact event-driven path (:mod:`.friction_path`):
        ``method="newton"`` where it applies (else a ParameterError naming why), ``"auto"`` where it applies."""
        if self.options.method == "ipopt":
            return False
        why = self._structured("friction_corrected" if self.model.static_correction else "friction_path").unsupported(
            self.model, mu)
        if why and self.options.method == "newton":
            raise ParameterError(f"method = 'newton' (the exact friction path) does not apply: {why}; "
                                 "use method = 'ipopt' or 'auto'")
        return not why

    def _path_result(self, half: int, d: float, mu: float, start: float) -> StaticResult:
        if self._friction_path is None and self.model.static_correction:
            from .friction_corrected import CorrectedFrictionPath
            from .newton import NewtonSolver

            ns = NewtonSolver(self.model, self.options.window_margin, self.options.verbose)
            self._friction_path = CorrectedFrictionPath(ns, self, self.options.verbose)
        if self._friction_path is None:
            from .friction_path import FrictionPath

            self._newton_solver()
            self._friction_path = FrictionPath(self._newton, self.options.verbose)
        return self._friction_path.result(d, mu, half, start)

    def _newton_solver(self):
        if self._newton is None and self.model.static_correction:
            from .newton_corrected import CorrectedNewtonSolver

            self._newton = CorrectedNewtonSolver(self)
        if self._newton is None:
            solver = (self._structured("newton_exact").ExactNewtonSolver if self.model.exact
                      else self._structured("newton").NewtonSolver)
            self._newton = solver(self.model, self.options.window_margin, self.options.verbose)
        return self._newton

    @staticmethod
    def _structured(name: str):
        """The structured solver module ``name`` of this package, imported on first use (a fresh process
        imports only the one it runs)."""
        return importlib.import_module(f"{__package__}.{name}")

    def _newton_result(self, half: int, d: float, mu: float, start: float) -> StaticResult:
        return self._newton_solver().result(d, mu, half, start)

    def _no_contact(self, d: float) -> bool:
        """True when no free tread tip of the inflated tyre reaches below the road at deflection d
        (d = 0 on a flat road: the first touch, MODEL.md 4)."""
        model = self.model
        tips = self._inflated_tips
        road = np.asarray(model.road.height(ca.DM(tips[0]), model.road_level(d))).ravel()
        return bool(np.all(tips[1] - road >= -NO_CONTACT_TOL))

    def _inflated_result(self, half: int, d: float, mu: float, start: float) -> StaticResult:
        """The equilibrium without contact is the inflated state itself: no NLP, zero contact force,
        every element free, status "no contact" with zero increments and iterations."""
        model = self.model
        nodes = np.arange(-half, half + 1) % model.params.n_nodes
        eta = model.inflated.eta.copy()
        tips = model.free_tips(eta, nodes)
        road = np.asarray(model.road.height(ca.DM(tips[0]), model.road_level(d))).ravel()
        n = len(nodes)
        solver = SolverStats(NO_CONTACT, 0, time.perf_counter() - start, nlp_solves=0, fixed_point_iterations=0,
                             increments=0, method="none")
        return StaticResult.build(model, eta, nodes, tips, np.zeros((2, n)), np.maximum(tips[1] - road, 0.0),
                                  np.zeros(n, bool), np.full(n, "free"), np.zeros(n), d, mu, solver,
                                  complete_eta=self._complete_eta(self.window(half), eta, np.zeros(3 * n)))

    def _complete_eta(self, w: Window, eta: np.ndarray, Q: np.ndarray, belt: np.ndarray | None = None
                      ) -> np.ndarray | None:
        """With the static correction: the state in the complete basis (kept amplitudes and the cut
        modes' quasi-static response to the window's generalised forces Q, with the string sidewall
        plus the strings' remainder force at the window nodes); None without it."""
        if w.correction is None:
            return None
        Q = np.asarray(Q, dtype=float).reshape(3, -1).copy()
        if self.model.string is not None and belt is not None and w.n_residual:
            Q[:2] += remainder_force(self.model, w, belt)
        return self.model.correction.complete_eta(eta, Q.ravel(), w.correction)

    def _window_too_small(self, state: PathState) -> str:
        w = state.window
        edge = np.r_[0:2, w.n - 2:w.n]
        if np.any(state.in_contact[edge]):
            return "an edge element of the window is in contact"
        outside = np.setdiff1d(np.arange(self.model.params.n_nodes), w.nodes)
        if outside.size == 0:  # the window covers the whole belt (small odd n_nodes)
            return ""
        if w.correction is None:
            tips = self.model.free_tips(state.eta, outside)
        else:  # the corrected belt outside the window: kept modes and the cut modes' quasi-static response
            eta = self._complete_eta(w, state.eta, state.Q, state.belt)
            tips = self.model.correction.complete.free_tips(eta, outside)
        level = self.model.road_level(state.deflection)
        if np.any(tips[1] < np.asarray(self.model.road.height(ca.DM(tips[0]), level)).ravel() - CONTACT_GAP):
            return "a tread tip outside the window penetrates the road"
        return ""

