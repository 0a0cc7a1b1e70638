"""Transient runs (MODEL.md section 5) with event-style contact switching.

Two integrators share one hybrid model (the modal belt, the sidewall and the per-element kernels of
:mod:`casadi_tyre.model.dynamics`):

* ``method="integrator"``: a CasADi integrator (``rosenbrock`` by default) with zero-crossing events
  and a transition Function; the right-hand side, its derivatives and the indicators are generated C
  code, compiled and cached (:mod:`casadi_tyre.codegen`).
* ``method="stepper"`` (:mod:`casadi_tyre.solvers.stepper`): an event-detecting exponential stepper
  for the complete model, where the rosenbrock linear algebra on ~1000 coupled states is too slow.

State layout: [eta (m), eta_dot (m), X (n), delta_n (n), delta_t (n), mode (n), events (4)], for the
n candidate elements of a window around the contact; elements outside it stay free (checked).
"""

from __future__ import annotations

import contextlib
import io
import math
import sys
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .. import progress
from ..codegen import compile_functions
from ..errors import ModelDomainError, ParameterError, SolverError
from ..model.dynamics import FREE, SLIP_BWD, SLIP_FWD, STICK, ElementDynamics, is_mode
from ..model.scenario import Scenario
from ..model.tyre import TyreModel
from ..results import SolverStats, StaticResult, TransientResult
from .blas import single_threaded_blas

EVENT_TYPES = ("touch_down", "lift_off", "stick_to_slip", "slip_to_stick")
#: output steps per integrator call (the unit of progress reporting and of the compiled integrator)
CHUNK = 20
PLUGINS = ("rosenbrock", "erk", "auto")
#: fastest modal eigenvalue (1/s) up to which the explicit erk is cheaper than the alternatives; measured
#: (30 mm, mu = 1, compiled): f_cut 200 Hz erk 0.25 s / rosenbrock 2.7 s / stepper 3.4 s; 1 kHz erk 0.7 s /
#: rosenbrock 13.4 s / stepper 5.6 s; the complete model (1.4e7 1/s) needs the stepper.
ERK_MAX_RATE = 2e4


@dataclass
class TransientOptions:
    """Integrator settings; tolerances are rosenbrock's (absolute on states in SI units)."""

    method: str = "auto"  # "integrator" | "stepper" | "timestep" | "auto" (integrator unless stiff)
    plugin: str = "auto"  # "erk" | "rosenbrock" | "auto" (erk unless the modes are stiff)
    abstol: float = 1e-8
    reltol: float = 1e-6
    output_dt: float = 5e-4  # s between stored outputs
    max_step: float = 5e-4  # s; bounds the step so that no two crossings hide in one step
    max_events: int = 200_000
    window_margin: float = 1.3
    compile: bool = True
    snapshots: tuple = ()  # times (s) of stored pressure distributions
    progress: bool | None = None  # progress bar on stderr; None: as casadi_tyre.progress.reporting says (off)
    step: float | None = None  # s: stepper (default 1e-4) and time-stepped reference (default automatic)
    extra: dict = field(default_factory=dict)  # further CasADi integrator options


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


class HybridModel:
    """The transient model of one window: DAE right-hand side, indicators and transition as CasADi
    Functions of (t, x, p) with p = [mu, deflection, ramp_time, ramp_start]."""

    def __init__(self, model: TyreModel, half: int, scenario: Scenario):
        self.model, self.half = model, half
        p = model.params
        N = p.n_nodes
        self.nodes = np.arange(-half, half + 1) % N
        n = self.n = len(self.nodes)
        b = model.basis
        m = self.m = b.n_modes
        self.T = model.node_operator(self.nodes)  # z = T eta, stacked by field
        self.elements = ElementDynamics(p, model.road)
        self.n_x = 2 * m + 4 * n + len(EVENT_TYPES) + 1  # the last state is time: the DAE is autonomous
        self.scenario = scenario

        tau, x, par = ca.MX.sym("tau"), ca.MX.sym("x", self.n_x), ca.MX.sym("p", 4)
        t = x[-1]
        eta, eta_dot, X, dn, dt_, mode = self.split(x)
        level, level_rate = self.road_level(t, par)
        out = self._rates(eta, eta_dot, X, dn, dt_, mode, level, level_rate, par[0])
        Q = ca.vec(out["Q"].T)  # [Q_r (n); Q_theta (n); Q_beta (n)] matches the rows of T
        force = ca.DM(model.inflation_load) + ca.mtimes(ca.DM(self.T.T), Q)
        if model.string is not None:
            u_all = ca.vertcat(ca.mtimes(ca.DM(b.phi_r), eta).T, ca.mtimes(ca.DM(b.phi_t), eta).T)
            Qs = model.mapped(model.string, N)(u_all)[1]
            force += ca.mtimes(ca.DM(b.phi_r.T), Qs[0, :].T) + ca.mtimes(ca.DM(b.phi_t.T), Qs[1, :].T)
        damping = p.beta * b.stiffness  # 2 zeta omega M = beta k
        accel = (force - damping * eta_dot - b.stiffness * eta) / b.mass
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
        new = self._element_map("transition")(*self._element_args(eta, eta_dot, X, dn, dt_, mode, level,
                                                                  level_rate, par[0]), fire)
        new_X, new_d, new_mode = new[0], new[1], new[2]
        was_free, now_free = is_mode(mode.T, FREE), is_mode(new_mode, FREE)
        was_stick, now_stick = is_mode(mode.T, STICK), is_mode(new_mode, STICK)
        counts = ca.vertcat(
            ca.sum2(ca.logic_and(was_free, ca.logic_not(now_free))),
            ca.sum2(ca.logic_and(ca.logic_not(was_free), now_free)),
            ca.sum2(ca.logic_and(was_stick, ca.logic_and(ca.logic_not(now_free), ca.logic_not(now_stick)))),
            ca.sum2(ca.logic_and(ca.logic_not(was_free), ca.logic_and(ca.logic_not(was_stick), now_stick))),
        )
        post = ca.vertcat(eta, eta_dot, new_X.T, new_d[0, :].T, new_d[1, :].T, new_mode.T,
                          x[-1 - len(EVENT_TYPES):-1] + counts, t)
        self.transition = ca.Function("transition", [idx, tau, x, ca.MX(0, 1), par, ca.MX(0, 1)],
                                      [post, ca.MX(0, 1)], ca.event_in(), ca.event_out())
        energy = (0.5 * ca.sum1(b.mass * eta_dot**2) + 0.5 * ca.sum1(b.stiffness * eta**2)
                  - ca.dot(ca.DM(model.inflation_load), eta) + ca.sum2(out["E"]))
        if model.string is not None:
            energy += ca.sum2(model.mapped(model.string, N)(u_all)[0])
        self.energy = ca.Function("energy", [x, par], [energy])

    # --- layout --------------------------------------------------------------------------------
    def split(self, x):
        m, n = self.m, self.n
        return (x[:m], x[m:2 * m], x[2 * m:2 * m + n], x[2 * m + n:2 * m + 2 * n],
                x[2 * m + 2 * n:2 * m + 3 * n], x[2 * m + 3 * n:2 * m + 4 * n])

    def initial_state(self) -> np.ndarray:
        model, s = self.model, self.scenario
        eta = np.zeros(self.m) if s.inflation == "step" else model.inflated.eta.copy()
        tips = model.free_tips(eta, self.nodes)
        x0 = np.zeros(self.n_x)
        x0[:self.m] = eta
        if s.drop_velocity:  # rigid downward velocity: u_r' = V cos(theta), u_theta' = -V sin(theta)
            th = model.theta
            x0[self.m:2 * self.m] = model.basis.project(s.drop_velocity * np.cos(th), -s.drop_velocity * np.sin(th))
        x0[2 * self.m:2 * self.m + self.n] = tips[0]
        x0[2 * self.m + 3 * self.n:2 * self.m + 4 * self.n] = FREE
        return x0

    def parameters(self, mu: float) -> np.ndarray:
        s = self.scenario
        return np.array([mu, s.deflection, s.ramp_time, s.ramp_start])

    def road_level(self, t, par):
        d, rate = self.scenario.deflection_at(t, par[1], par[2], par[3])
        return self.model.road_level(0.0) + d, rate

    def _element_map(self, which: str) -> ca.Function:
        kernel = self.elements.rates if which == "rates" else self.elements.transition
        return self.model.mapped(kernel, self.n)

    def _element_args(self, eta, eta_dot, X, dn, dt_, mode, level, level_rate, mu):
        z = ca.reshape(ca.mtimes(ca.DM(self.T), eta), self.n, 3).T
        zdot = ca.reshape(ca.mtimes(ca.DM(self.T), eta_dot), self.n, 3).T
        return (ca.DM(self.model.theta[self.nodes]).T, z, zdot, X.T, ca.vertcat(dn.T, dt_.T), mode.T,
                level, level_rate, mu)

    def _rates(self, *args):
        out = self._element_map("rates")(*self._element_args(*args))
        return dict(zip(self.elements.rates.name_out(), out))


class TransientSolver:
    """Runs :class:`Scenario` load cases on one :class:`TyreModel`; builds and compiles once per window."""

    def __init__(self, model: TyreModel, options: TransientOptions | None = None):
        self.model = model
        self.options = options or TransientOptions()
        if self.options.method not in ("integrator", "stepper", "timestep", "auto"):
            raise ParameterError(f"method must be 'integrator', 'stepper', 'timestep' or 'auto', "
                                 f"got {self.options.method!r}")
        if self.options.plugin not in PLUGINS:
            raise ParameterError(f"plugin must be one of {PLUGINS}, got {self.options.plugin!r}")
        stiff = fastest_modal_rate(model) > ERK_MAX_RATE
        self.method = ("stepper" if stiff else "integrator") if self.options.method == "auto" else self.options.method
        self.plugin = ("rosenbrock" if stiff else "erk") if self.options.plugin == "auto" else self.options.plugin
        self._hybrid: dict = {}

    def hybrid(self, half: int, scenario: Scenario) -> HybridModel:
        key = (half, scenario.ramp_start > 0)
        if key not in self._hybrid:
            self._hybrid[key] = HybridModel(self.model, half, scenario)
        h = self._hybrid[key]
        h.scenario = scenario
        return h

    def integrator(self, h: HybridModel):
        """The CasADi integrator over one chunk of ``CHUNK`` output steps (relative time: the DAE is
        autonomous), generated as C, compiled and cached; returns (Function, codegen info)."""
        opts = self.options
        key = ("integrator", h.half, h.scenario.ramp_start > 0, self.plugin, opts.abstol, opts.reltol,
               opts.output_dt, opts.max_step, opts.max_events, opts.compile, tuple(sorted(opts.extra.items())))
        if key not in self._hybrid:
            # MX, not expanded to SX: the expanded integrator took 122 s to compile against 1.7 s, at
            # the same run time (f_cut = 200 Hz, measured)
            dae = h.dae
            grid = (opts.output_dt * np.arange(1, CHUNK + 1)).tolist()
            with quiet_event_warning():
                integ = ca.integrator("transient", self.plugin, dae, 0.0, grid, {
                    "transition": h.transition, "max_events": opts.max_events, "abstol": opts.abstol,
                    "reltol": opts.reltol, "max_step_size": opts.max_step, **opts.extra})
            compiled = compile_functions(f"transient_{self.model.sidewall}", [integ], opts.compile)
            self._hybrid[key] = (compiled.functions["transient"], compiled, integ)
        return self._hybrid[key]

    def run(self, scenario: Scenario, mu: float | None = None) -> "TransientResult":
        """Integrate the load case; see the module docstring. Raises on bad input or solver failure."""
        with single_threaded_blas():
            return self._run(scenario, mu)

    def _run(self, scenario: Scenario, mu: float | None) -> "TransientResult":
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
            result = self._run_window(half, scenario, mu)
            problem = result.window_problem
            if not problem:
                return result
            if half >= (model.params.n_nodes - 1) // 2:
                raise SolverError("the contact reaches round the whole belt", case=f"d = {scenario.deflection} m")
            half = min(4 * int(math.ceil(1.5 * half / 4)), (model.params.n_nodes - 1) // 2)

    def _run_window(self, half: int, scenario: Scenario, mu: float) -> "TransientResult":
        if self.method == "stepper":
            from .stepper import run_stepper

            return run_stepper(self, half, scenario, mu)
        if self.method == "timestep":
            from .timestep import run_timestep

            return run_timestep(self, half, scenario, mu, self.options.step)
        return self._integrate(half, scenario, mu)

    def _integrate(self, half: int, scenario: Scenario, mu: float) -> "TransientResult":
        opts = self.options
        start = time.perf_counter()
        h = self.hybrid(half, scenario)
        integ, compiled, plain = self.integrator(h)
        n_chunks = int(math.ceil(scenario.end_time / (opts.output_dt * CHUNK) - 1e-9))
        grid = opts.output_dt * np.arange(n_chunks * CHUNK + 1)
        x = h.initial_state()
        par = h.parameters(mu)
        states = [x]
        shown = progress.time_bar(grid[-1], "transient (integrator)", opts.progress)
        t_run = time.perf_counter()
        steps = 0
        for k in range(n_chunks):
            try:
                xf = np.asarray(integ(x0=x, p=par)["xf"])
            except RuntimeError as exc:
                self._explain_failure(h, states[-1], float(x[-1]), par, exc)
            if not compiled.compiled:
                steps += int(integ.stats().get("n_steps", 0))
            if not np.all(np.isfinite(xf)):
                good = [c for c in xf.T if np.all(np.isfinite(c))]
                last = good[-1] if good else states[-1]
                self._explain_failure(h, last, float(last[-1]), par, RuntimeError("NaN in the state"))
            states.extend(xf.T)
            x = xf[:, -1]
            progress.advance_to(shown, float(x[-1]))
        shown.close()
        wall = time.perf_counter() - start
        stats = SolverStats("completed", steps, wall, extra={
            "steps": None if compiled.compiled else steps,  # generated code keeps no statistics
            "plugin": self.plugin, "method": "integrator", "compiled": compiled.compiled,
            "compile_time_s": compiled.compile_time_s, "compile_cached": compiled.cached,
            "integration_time_s": time.perf_counter() - t_run})
        return TransientResult.build(self.model, h, grid, np.array(states).T, par, stats, scenario, mu,
                                     self.options.snapshots)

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
                return self._locate_failure(h, x, par, dt, depth - 1) if depth > 1 else (x, float(x[-1]) + dt)
            x = nxt
        return x, float(x[-1])

    def _explain_failure(self, h: HybridModel, x, t0: float, par, exc: Exception):
        """Turn an integrator failure into a clear error (string out of its domain, too many events)."""
        message = str(exc).strip().splitlines()[-1][:300] if str(exc).strip() else type(exc).__name__
        if self.model.string is not None:
            x, t1 = self._locate_failure(h, x, par)
            eta = x[:h.m]
            t0 = float(x[-1])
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
