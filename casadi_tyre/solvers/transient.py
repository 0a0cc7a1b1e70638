"""Transient runs (MODEL.md section 5) with event-style contact switching.

Two integrators share one hybrid model (the modal belt, the sidewall and the per-element kernels of
:mod:`casadi_tyre.model.dynamics`):

* ``method="integrator"``: a CasADi integrator (``rosenbrock`` by default) with zero-crossing events
  and a transition Function; the right-hand side, its derivatives and the indicators are generated C
  code, compiled and cached (:mod:`casadi_tyre.codegen`).
* ``method="stepper"`` (:mod:`casadi_tyre.solvers.stepper`): an event-detecting exponential stepper
  for the complete model, where the rosenbrock linear algebra on ~1000 coupled states is too slow.

State layout (:class:`casadi_tyre.model.dynamics.StateLayout`): [eta (m), eta_dot (m), X (n),
delta_n (n), delta_t (n), mode (n), events (4), t], for the n candidate elements of a window around
the contact; elements outside it stay free (checked after each run: the window grows if not).
"""

from __future__ import annotations

import contextlib
import copy
import io
import math
import sys
import time
from typing import Any, Callable

import casadi as ca
import numpy as np

from .. import progress
from ..buffers import Buffered
from ..codegen import compile_functions
from ..errors import ModelDomainError, ParameterError, SolverError
from ..lru import LRUDict, freeze
from ..model.belt import (kinetic_energy, modal_acceleration, modal_force, node_displacements, ring_potential,
                          string_modal_force)
from ..model.dynamics import EVENT_TYPES, FREE, ElementDynamics, StateLayout, transition_counts, tread_is_undamped
from ..model.scenario import Scenario, ramp
from ..model.symbols import N_P, ParameterView
from ..model.tread import free_tips_function
from ..model.tyre import TyreModel
from ..results import SolverStats, TransientResult
from . import exact_transient
from .blas import single_threaded_blas
from .options import PLUGINS, TransientOptions
from .window import grown_half

__all__ = ["EVENT_TYPES", "PLUGINS", "HybridModel", "TransientOptions", "TransientSolver"]
#: hybrid models, steppers and integrators kept per solver (each window size and ramp kind has its own)
CACHE_SIZE = 16
#: output steps per integrator call (the unit of progress reporting and of the compiled integrator)
CHUNK = 20
#: fastest modal eigenvalue (1/s) up to which the explicit erk is cheaper than the alternatives; measured
#: (30 mm, mu = 1, compiled): f_cut 200 Hz erk 0.25 s / rosenbrock 2.7 s / stepper 3.4 s; 1 kHz erk 0.7 s /
#: rosenbrock 13.4 s / stepper 5.6 s; the complete model (1.4e7 1/s) needs the stepper.
ERK_MAX_RATE = 2e4


@contextlib.contextmanager
def quiet_event_warning():
    """Drop CasADi's 'Event support is experimental' notice (events are tested here); keep the rest."""
    buffer = io.StringIO()
    with contextlib.redirect_stderr(buffer):
        yield
    rest = "".join(line for line in buffer.getvalue().splitlines(True) if "Event support is experimental" not in line)
    if rest:
        sys.stderr.write(rest)


def fastest_modal_rate(model: TyreModel) -> float:
    """Largest |eigenvalue| (1/s) of the kept modal oscillators (overdamped: zeta w + w sqrt(zeta^2 - 1))."""
    w, z = model.basis.omega, model.basis.zeta
    return float(np.max(np.where(z > 1, w * (z + np.sqrt(np.maximum(z**2 - 1, 0))), w)))


#: Scalar run inputs at the head of the hybrid model's parameter vector: friction, the load case and
#: the inflated road level -(R + u_r0 + l_tread) of MODEL.md 4.
RUN_INPUTS = ("mu", "deflection", "ramp_time", "ramp_start", "level0")
#: Built hybrid Functions by (model structure, window half width): shared by every parameter set.
_FUNCTIONS = LRUDict(8)
#: Compiled integrators by (model structure, window, plugin, build options).
_INTEGRATORS = LRUDict(8)
#: The window check's free tips of the whole belt through buffers, by (n_nodes, compiled); parameters are
#: runtime inputs (each call sets them).
_FREE_TIPS = LRUDict(8)


class HybridFunctions:
    """The CasADi Functions of the transient model on one window for one model *structure*.

    Nothing numeric of a particular tyre is baked in: the parameter vector ``par`` of every Function
    is [RUN_INPUTS, p (model/symbols.py), the window node operator T (3n x m), modal masses, modal
    stiffnesses, modal inflation load and, for the string sidewall, the mode shapes phi_r and phi_t at
    every node]. One build (and one compiled integrator) serves every parameter value.
    """

    def __init__(self, model: TyreModel, half: int):
        N = model.params.n_nodes
        self.half = half
        self.nodes = np.arange(-half, half + 1) % N
        n = self.n = len(self.nodes)
        m = self.m = model.basis.n_modes
        self.n_nodes = N
        self.string = model.string is not None
        #: exact belt kinematics (solvers/exact_transient.py): T is the window's tread-field operator
        #: (4n x m) and the basis data the node-field operator at every node (6N x m)
        self.exact = model.exact
        self.elements = ElementDynamics(N, model.road, tread_is_undamped(model.params))
        self.sizes = self._parameter_sizes(model)
        self.n_par = sum(self.sizes)
        L = self.layout = StateLayout(m, n)
        self.n_x = L.size  # the last state is time: the DAE is autonomous

        tau, x, par = ca.MX.sym("tau"), ca.MX.sym("x", self.n_x), ca.MX.sym("p", self.n_par)
        run, p, T, mass, stiffness, inflation, phi_r, phi_t = self.split_parameters(par)
        self._theta = ca.DM(model.theta[self.nodes]).T
        self._T = T
        t = x[L.t]
        eta, eta_dot, X, dn, dt_, mode = self.split(x)
        level, level_rate = self._road_level(t, run)

        out = self._rates(eta, eta_dot, X, dn, dt_, mode, level, level_rate, run[0], p)
        damping = ParameterView(p, N).beta
        if self.exact:  # the exact belt's nonlinear modal force; phi_r holds the node-field operator
            force, belt_energy = exact_transient.belt(model, phi_r, eta, p)
            force += exact_transient.tread_modal_force(T, out["Q"], self._window_states(eta, eta_dot)[2])
            accel = exact_transient.modal_acceleration(force, eta_dot, mass, stiffness, damping)
        else:
            Q = ca.vec(out["Q"].T)  # [Q_r (n); Q_theta (n); Q_beta (n)] matches the rows of T
            force = modal_force(T, Q, inflation)
            if self.string:
                u_all = node_displacements(phi_r, phi_t, eta)
                string_out = model.string.map(N)(u_all, p)
                force += string_modal_force(phi_r, phi_t, string_out[1])
            accel = modal_acceleration(force, eta, eta_dot, mass, stiffness, damping)
        ode = ca.vertcat(eta_dot, accel, out["Xdot"].T, out["dfree_dot"][0, :].T, out["dfree_dot"][1, :].T,
                         ca.MX.zeros(n + len(EVENT_TYPES)), 1)
        zero = ca.vec(out["ind"].T)
        self.dae = ca.Function("dae", [tau, x, ca.MX(0, 1), par, ca.MX(0, 1)],
                               [ode, ca.MX(0, 1), ca.MX(0, 1), zero], ca.dyn_in(), ca.dyn_out())
        self.outputs = ca.Function("outputs", [x, par],
                                   [out["c"], out["F"], out["Fn"], out["Ft"], out["E"], level],
                                   ["x", "p"], ["c", "F", "Fn", "Ft", "E", "level"])
        # transition: every element whose indicators are <= 0 switches (simultaneous crossings included)
        # the indicator that fired (by index) switches even if the root finder stopped a hair above zero
        idx = ca.MX.sym("index")
        ind = out["ind"]  # 2 x n
        # Crossings at the same instant (mirror-symmetric elements!) reach the transition together but
        # the integrator reports one index: switch every indicator within a tenth of its offset of zero.
        which = ca.DM(np.arange(2 * n).reshape(2, n))
        fire = ca.logic_or(ind <= out["ind_tol"], ca.fabs(which - idx) < 0.5)
        new = self.elements.transition.map(n)(*self._element_args(eta, eta_dot, X, dn, dt_, mode, level,
                                                                         level_rate, run[0], p), fire)
        new_X, new_d, new_mode = new[0], new[1], new[2]
        post = ca.vertcat(eta, eta_dot, new_X.T, new_d[0, :].T, new_d[1, :].T, new_mode.T,
                          x[L.events] + transition_counts(mode.T, new_mode), t)
        self.transition = ca.Function("transition", [idx, tau, x, ca.MX(0, 1), par, ca.MX(0, 1)],
                                      [post, ca.MX(0, 1)], ca.event_in(), ca.event_out())
        if self.exact:  # belt (membrane, bending, foundation, string) minus the follower pressure's work
            energy = kinetic_energy(eta_dot, mass) + belt_energy + ca.sum2(out["E"])
        else:
            energy = (kinetic_energy(eta_dot, mass) + ring_potential(eta, stiffness, inflation)
                      + ca.sum2(out["E"]))
            if self.string:
                energy += ca.sum2(string_out[0])
        self.energy = ca.Function("energy", [x, par], [energy])

    # --- layout --------------------------------------------------------------------------------
    def split(self, x):
        """(eta, eta_dot, X, delta_n, delta_t, mode) of a state (see :class:`StateLayout`)."""
        return self.layout.split(x)

    def _parameter_sizes(self, model: TyreModel) -> list[int]:
        m, n, N = self.m, self.n, self.n_nodes
        if self.exact:
            Tw, Phi = exact_transient.parameter_sizes(model, n)
            return [len(RUN_INPUTS), N_P, Tw, m, m, m, Phi]
        return [len(RUN_INPUTS), N_P, 3 * n * m, m, m, m] + ([N * m, N * m] if self.string else [])

    def split_parameters(self, par):
        """(run inputs, p, T, masses, stiffnesses, inflation load, phi_r, phi_t) of ``par`` (the last
        two None without the string sidewall). Exact kinematics: T is the window's tread-field operator
        (4n x m), phi_r the node-field operator at every node (6N x m), phi_t None."""
        m, N = self.m, self.n_nodes
        parts = ca.vertsplit(par, np.cumsum([0] + self.sizes).tolist())
        run, p, T, mass, stiffness, inflation = parts[:6]
        T = ca.reshape(T, self.sizes[2] // m, m)
        if self.exact:
            return (run, p, T, mass, stiffness, inflation, ca.reshape(parts[6], self.sizes[6] // m, m), None)
        shapes = [ca.reshape(v, N, m) for v in parts[6:]] if self.string else [None, None]
        return (run, p, T, mass, stiffness, inflation, *shapes)

    def parameters(self, model: TyreModel, scenario: Scenario, mu: float) -> np.ndarray:
        """The runtime parameter vector ``par`` of ``model`` for a load case and friction coefficient."""
        b = model.basis
        run = [mu, scenario.deflection, scenario.ramp_time, scenario.ramp_start, model.road_level(0.0)]
        if self.exact:
            Tw, Phi = exact_transient.parameter_values(model, self.nodes)
            return np.concatenate([run, model.p, Tw, b.mass, b.stiffness, model.inflation_load, Phi])
        parts = [run, model.p, model.node_operator(self.nodes).ravel(order="F"), b.mass, b.stiffness,
                 model.inflation_load]
        if self.string:
            parts += [b.phi_r.ravel(order="F"), b.phi_t.ravel(order="F")]
        return np.concatenate(parts)

    def _road_level(self, t, run):
        d, rate = ramp(t, run[1], run[2], run[3])
        return run[4] + d, rate

    def _window_states(self, eta, eta_dot):
        """The tread states z = [u_r, u_theta, tread angle] and zdot (3 x n) of the window (exact
        kinematics: the angle psi, and dpsi/d(eps, beta) as a third output; linear: beta, and None)."""
        if self.exact:
            return exact_transient.window_states(self._T, eta, eta_dot, self.n)
        return (ca.reshape(ca.mtimes(self._T, eta), self.n, 3).T, ca.reshape(ca.mtimes(self._T, eta_dot), self.n, 3).T,
                None)

    def _element_args(self, eta, eta_dot, X, dn, dt_, mode, level, level_rate, mu, p):
        z, zdot, _ = self._window_states(eta, eta_dot)
        return (self._theta, z, zdot, X.T, ca.vertcat(dn.T, dt_.T), mode.T, level, level_rate, mu, p)

    def _rates(self, *args):
        out = self.elements.rates.map(self.n)(*self._element_args(*args))
        return dict(zip(self.elements.rates.name_out(), out))


class HybridModel:
    """The transient model of one window of one :class:`TyreModel`: the structural Functions
    (:class:`HybridFunctions`, built once per structure) and this tyre's runtime inputs."""

    def __init__(self, model: TyreModel, half: int, scenario: Scenario):
        self.model, self.half, self.scenario = model, half, scenario
        self.functions = _FUNCTIONS.get_or_build((model.structure, half), lambda: HybridFunctions(model, half))
        fn = self.functions
        self.nodes, self.n, self.m, self.n_x, self.elements = fn.nodes, fn.n, fn.m, fn.n_x, fn.elements
        self.layout = fn.layout
        self.dae, self.transition, self.outputs, self.energy = fn.dae, fn.transition, fn.outputs, fn.energy
        self.split = fn.split
        self.T = model.node_operator(self.nodes)  # numeric z = T eta of this tyre

    def initial_state(self) -> np.ndarray:
        model, s = self.model, self.scenario
        eta = np.zeros(self.m) if s.inflation == "step" else model.inflated.eta.copy()
        tips = model.free_tips(eta, self.nodes)
        L = self.layout
        x0 = np.zeros(L.size)
        x0[L.eta] = eta
        if s.drop_velocity:  # rigid downward velocity: u_r' = V cos(theta), u_theta' = -V sin(theta)
            th = model.theta
            x0[L.eta_dot] = model.basis.project(s.drop_velocity * np.cos(th), -s.drop_velocity * np.sin(th))
        x0[L.X] = tips[0]
        x0[L.mode] = FREE
        return x0

    def parameters(self, mu: float) -> np.ndarray:
        return self.functions.parameters(self.model, self.scenario, mu)

    def road_level(self, t, par):
        """Flat-road height (m) and its rate (m/s) at time t for the parameter vector ``par``."""
        return self.functions._road_level(t, par)


class TransientSolver:
    """Runs :class:`Scenario` load cases on one :class:`TyreModel`; builds and compiles once per window.

    Built pieces (hybrid models, integrators, the stepper's kernels) are kept in a bounded cache,
    shared by the copies :meth:`with_options` makes for other run options.
    """

    def __init__(self, model: TyreModel, options: TransientOptions | None = None):
        self.model = model
        self.options = options if options is not None else TransientOptions()
        if not isinstance(self.options, TransientOptions):
            raise ParameterError(f"options must be TransientOptions, got {type(self.options).__name__}")
        stiff = fastest_modal_rate(model) > ERK_MAX_RATE
        self.method = ("stepper" if stiff else "integrator") if self.options.method == "auto" else self.options.method
        if getattr(model, "exact", False):  # the nonlinear belt needs the integrator (exact_transient.py says why)
            if self.options.method not in exact_transient.EXACT_METHODS:
                raise ParameterError(exact_transient.EXACT_TRANSIENT_METHOD.format(method=self.options.method))
            self.method = "integrator"
        if model.correction is not None:
            # the quasi-static cut modes make the window coupling implicit: the stepper solves it (its
            # Newton iteration in window coordinates takes the residual flexibility, docs/MODEL.md 2.3)
            if model.string is not None:
                raise ParameterError("static_correction in transients is implemented for the linear sidewall only "
                                     "(the string forces act at every node); use it in static solves")
            if self.options.method not in ("auto", "stepper"):
                raise ParameterError(f"static_correction in transients needs method 'stepper' (or 'auto'), "
                                     f"got {self.options.method!r}")
            self.method = "stepper"
        self.plugin = ("rosenbrock" if stiff else "erk") if self.options.plugin == "auto" else self.options.plugin
        self._cache = LRUDict(CACHE_SIZE)

    def with_options(self, options: TransientOptions) -> "TransientSolver":
        """This solver with other run options (same build options), sharing its cache."""
        if options.build_key() != self.options.build_key():
            raise ParameterError("with_options changes run options only (snapshots, progress); "
                                 "build options need a new TransientSolver")
        other = copy.copy(self)
        other.options = options
        return other

    def cached(self, key: tuple, build: Callable[[], Any], replace: bool = False) -> Any:
        """The cache entry ``key`` of this solver, built by ``build()`` when missing (or when ``replace``).
        Other transient paths (the stepper) keep their built pieces here."""
        if replace:
            self._cache.pop(key, None)
        return self._cache.get_or_build(key, build)

    def hybrid(self, half: int, scenario: Scenario) -> HybridModel:
        h = self.cached(("hybrid", half), lambda: HybridModel(self.model, half, scenario))
        h.scenario = scenario
        return h

    def integrator(self, h: HybridModel):
        """The CasADi integrator over one chunk of ``CHUNK`` output steps (relative time: the DAE is
        autonomous), generated as C, compiled and cached; shared by every tyre of the same structure
        (parameters are runtime inputs). Returns (Function, codegen info, built by this call)."""
        opts = self.options
        key = (self.model.structure, h.half, self.plugin, opts.abstol, opts.reltol, opts.output_dt, opts.max_step,
               opts.max_events, opts.compile, freeze(opts.extra))
        built = key not in _INTEGRATORS

        def build():
            # MX, not expanded to SX: the expanded integrator took 122 s to compile against 1.7 s, at
            # the same run time (f_cut = 200 Hz, measured)
            grid = (opts.output_dt * np.arange(1, CHUNK + 1)).tolist()
            with quiet_event_warning():
                integ = ca.integrator("transient", self.plugin, h.dae, 0.0, grid, {
                    "transition": h.transition, "max_events": opts.max_events, "abstol": opts.abstol,
                    "reltol": opts.reltol, "max_step_size": opts.max_step, **opts.extra})
            compiled = compile_functions(f"transient_{self.model.sidewall}", [integ], opts.compile)
            return compiled.functions["transient"], compiled

        return (*_INTEGRATORS.get_or_build(key, build), built)

    def run(self, scenario: Scenario, mu: float | None = None, snapshots=None, progress: bool | None = None
            ) -> "TransientResult":
        """Integrate the load case; see the module docstring. Raises on bad input or solver failure.

        ``snapshots`` (times, s) and ``progress`` override this solver's run options for this run.
        """
        run = dict(self.options.run_options(), **TransientOptions.check_run(snapshots, progress))
        with single_threaded_blas():
            return self._run(scenario, mu, run)

    def _run(self, scenario: Scenario, mu: float | None, run: dict) -> "TransientResult":
        model, opts = self.model, self.options
        model.check_deflection(scenario.deflection)
        mu = model.params.mu if mu is None else float(mu)
        if not math.isfinite(mu) or mu < 0 or mu > 5:
            raise ParameterError(f"mu = {mu!r} is out of range; valid range is [0, 5]")
        if model.params.c_tread_r * model.params.c_tread_t == 0 and (
                model.params.c_tread_r + model.params.c_tread_t > 0 or mu > 0):
            raise ParameterError(
                "the transient needs c_tread_r > 0 and c_tread_t > 0 (a massless tip slides by its damping); "
                "an undamped tread (both 0) is supported for mu = 0 only")
        half = model.window_half_width(scenario.deflection, opts.window_margin)
        while True:
            result = self._run_window(half, scenario, mu, run)
            if not self.window_problem(result):
                return result
            half = grown_half(half, model.params.n_nodes, f"d = {scenario.deflection} m")

    def window_problem(self, result: TransientResult) -> str:
        """Why the run's window was too small ("" if it was not): an edge element touched the road, or
        a tread tip outside the window penetrated it (checked at about 50 output times)."""
        model, grid, modes, eta = self.model, result.t_s, result.element_mode, result.eta
        ever = np.any(np.abs(modes - FREE) > 0.5, axis=1)
        if ever[[0, 1, -2, -1]].any():
            return "an edge element of the window touched the road"
        outside = np.setdiff1d(np.arange(model.params.n_nodes), result.window_nodes)
        n_t = len(grid)
        tips_of = self._free_tips()
        checked = np.arange(0, n_t, max(1, n_t // 50))
        tips = np.array([tips_of(eta[:, k])[:, outside] for k in checked])  # (times, 2, outside)
        # the road under them: the profile in one call, its level per time (level + h(X), as Road.height)
        profile = np.asarray(model.road.height(ca.DM(tips[:, 0].ravel()), 0.0)).reshape(len(checked), -1)
        below = np.any(tips[:, 1] < result.road_level_m[checked][:, None] + profile, axis=1)
        if below.any():
            return f"a tread tip outside the window penetrated the road at t = {grid[checked[np.argmax(below)]]:.4g} s"
        return ""

    def _free_tips(self) -> Callable[[np.ndarray], np.ndarray]:
        """eta -> the free tread tips (2 x n_nodes, m) of every node: the tread kernel mapped over the belt,
        compiled (with the compile option; shared by every tyre of n_nodes nodes) and called through buffers (the model's own
        :meth:`TyreModel.free_tips` converts to and from DM per call: 1.3 ms against ~0.05 ms)."""
        model = self.model
        N = model.params.n_nodes
        call = _FREE_TIPS.get_or_build((N, self.options.compile), lambda: Buffered(compile_functions(
            f"free_tips_{N}", [free_tips_function(N, N)], self.options.compile).functions["free_tips"]))
        call.args[0][:] = model.theta
        call.args[2][:] = np.asarray(model.p, dtype=float).ravel()

        def tips(eta: np.ndarray) -> np.ndarray:
            call.args[1][:] = model.node_states(eta).ravel(order="F")
            call()
            return call.res[0].reshape(2, N, order="F").copy()

        return tips

    def _run_window(self, half: int, scenario: Scenario, mu: float, run: dict) -> "TransientResult":
        if self.method == "stepper" and self.options.step_control == "adaptive":
            from .adaptive import run_adaptive

            return run_adaptive(self, half, scenario, mu, run)
        if self.method == "stepper":
            from .stepper import run_stepper

            return run_stepper(self, half, scenario, mu, run)
        if self.method == "timestep":
            from .timestep import run_timestep

            return run_timestep(self, half, scenario, mu, self.options.step, run)
        return self._integrate(half, scenario, mu, run)

    def _integrate(self, half: int, scenario: Scenario, mu: float, run: dict) -> "TransientResult":
        opts = self.options
        start = time.perf_counter()
        h = self.hybrid(half, scenario)
        integ, compiled, built = self.integrator(h)
        n_chunks = int(math.ceil(scenario.end_time / (opts.output_dt * CHUNK) - 1e-9))
        grid = opts.output_dt * np.arange(n_chunks * CHUNK + 1)
        x = h.initial_state()
        par = h.parameters(mu)
        states = [x]
        shown = progress.time_bar(grid[-1], "transient (integrator)", run["progress"])
        t_run = time.perf_counter()
        steps = 0
        for k in range(n_chunks):
            try:
                xf = np.asarray(integ(x0=x, p=par)["xf"])
            except RuntimeError as exc:
                self._explain_failure(h, states[-1], float(x[h.layout.t]), par, exc)
            if not compiled.compiled:
                steps += int(integ.stats().get("n_steps", 0))
            if not np.all(np.isfinite(xf)):
                good = [c for c in xf.T if np.all(np.isfinite(c))]
                last = good[-1] if good else states[-1]
                self._explain_failure(h, last, float(last[h.layout.t]), par, RuntimeError("NaN in the state"))
            states.extend(xf.T)
            x = xf[:, -1]
            progress.advance_to(shown, float(x[-1]))
        shown.close()
        wall = time.perf_counter() - start
        stats = SolverStats("completed", steps, wall, extra={
            "steps": None if compiled.compiled else steps,  # generated code keeps no statistics
            "plugin": self.plugin, "method": "integrator", "compiled": compiled.compiled,
            "compile_time_s": compiled.compile_time_s if built else 0.0,
            "compile_cached": compiled.cached or not built,
            "integration_time_s": time.perf_counter() - t_run})
        return TransientResult.build(self.model, h, grid, np.array(states).T, par, stats, scenario, mu,
                                     run["snapshots"])

    def _locate_failure(self, h: HybridModel, x, par, span: float | None = None, depth: int = 3):
        """Re-run from the last good state on finer sub-intervals (virtual machine) to find the last
        state before the failure; returns (state, time of the first failing sub-interval end)."""
        span = span or self.options.output_dt * CHUNK
        dt = span / 10
        for _ in range(10):
            with quiet_event_warning():
                integ = ca.integrator("locate", self.plugin, h.dae, 0.0, [dt], {
                    "transition": h.transition, "max_events": self.options.max_events,
                    "abstol": self.options.abstol, "reltol": self.options.reltol, "max_step_size": self.options.max_step})
            try:
                nxt = np.asarray(integ(x0=x, p=par)["xf"]).ravel()
            except RuntimeError:
                nxt = None
            if nxt is None or not np.all(np.isfinite(nxt)):
                return self._locate_failure(h, x, par, dt, depth - 1) if depth > 1 else (x, float(x[h.layout.t]) + dt)
            x = nxt
        return x, float(x[h.layout.t])

    def _explain_failure(self, h: HybridModel, x, t0: float, par, exc: Exception):
        """Turn an integrator failure into a clear error (string out of its domain, too many events)."""
        message = str(exc).strip().splitlines()[-1][:300] if str(exc).strip() else type(exc).__name__
        if self.model.string is not None:
            x, t1 = self._locate_failure(h, x, par)
            eta = x[h.layout.eta]
            t0 = float(x[h.layout.t])
            self.model.check_string_domain(eta, where=f"at t = {t0:.6g} s")
            # the last good state is still inside: the next step left the domain
            L = self.model.string_chords(eta)
            i = int(np.argmin(np.minimum(L, self.model.params.l_string - L)))
            raise ModelDomainError(
                f"string sidewall left its domain 0 < L < l_string = {self.model.params.l_string:g} m between "
                f"t = {t0:.6g} s and {t1:.6g} s, at node {i} (theta = {self.model.theta[i]:.4f} rad, "
                f"L = {L[i]:.6g} m at t = {t0:.6g} s); integrator: {message}") from None
        if "max_events" in message:
            raise SolverError(f"more events than max_events = {self.options.max_events} after t = {t0:.6g} s "
                              f"(chattering contact?): {message}", status="MaxEvents", case=f"t = {t0:.6g} s") from None
        raise SolverError(f"integrator {self.plugin} failed after t = {t0:.6g} s: {message}",
                          status="IntegratorFailed", case=f"t = {t0:.6g} s") from None
