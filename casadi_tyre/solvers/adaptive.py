"""Error-controlled steps for the event stepper (issue 10, item 2): ``step_control="adaptive"``.

The steps of :mod:`casadi_tyre.solvers.stepper` (exact modal propagation under a force linear over the
step, implicit contact forces, trapezoidal slip tips, exact relaxation) are taken on dyadic levels
h_max / 2^k, k = 0..LEVELS, so that the propagators and the chord iteration's inverse Newton matrices of
each level are built once and reused. The local error of a step is estimated from what the scheme
neglects, as a circuit simulator's divided-difference estimate:

* modal states: the acceleration is held linear over the step; its second derivative a'' (the divided
  difference of the accelerations at the start of the previous step, at the start and at the end of
  this one) drives the error a'' R(h), where R is the exact response of each mode to a'' s (s - h) / 2
  (solvers/propagators.py ``quadratic_response``: -h^3/12 a'' in the rate of a slow mode; a fast mode
  filters it). The scheme is second order: local error O(h^3).
* slip tips (trapezoidal rule): h^3 / 12 X''' with X''' the divided difference of the tip rates.
* string sidewall forces (extrapolated linearly from the last two states, explicit): their defect at the
  step end, the string force there less the extrapolated one, through the end-of-step response G1 / M.

The error in units of ``step_atol + step_rtol * |state|`` (per state, the larger of the two ends), its
largest component, decides: above 1 the step is rejected and retried 2^ceil(log2(err) / 3) times
shorter; below GROW the next step doubles. Three points of one contact set are needed: the first step
after an event (and the first of the run) is accepted at the level the control had reached. Events are
located on the step's dense output by regula falsi (Illinois) to one tick (h_max / 2^LEVELS), the state
there is the interpolated one and the steps after it start at any tick (EVENT_LOCATION = "bisection":
steps of the finer levels, as with the fixed step). The history is dense output: at every
output time inside a step the state is the scheme's own solution there (the modal propagators over the
part of the step with the same linear force, the tips by the trapezoidal rate, the free treads'
relaxation and the cut modes' lag), and the contact points, forces and energy are the kernel's at that
state, so the history does not depend on where the steps fall. The outputs inside one step are evaluated
together (their modal states by the exponentials of their lengths, kept as those lengths repeat; one
window projection for all; the kernel at each).
"""

from __future__ import annotations

import math
import time

import numpy as np

from .. import progress
from ..errors import SolverError
from ..lru import LRUDict
from ..model.dynamics import FREE, STICK
from ..results import SolverStats
from .propagators import _augmented, expm_batch, foh_propagators, quadratic_response
from .stepper import (Stepper, _apply_transition, _complete_eta, _crossed, _kernel, _result, _road, _State,
                      _step, _string_force, accounting, lag_coefficients)

#: step levels k = 0..LEVELS (h_max / 2^k); events are located to h_max / 2^LEVELS
LEVELS = 14
#: largest step (s) when the step option is not given
MAX_STEP = 2e-3
#: level of the first step (h_max / 2^START_LEVEL)
START_LEVEL = 6
#: an accepted step whose error is below this lets the next one double (2^-3: its error would be ~1)
GROW = 0.5**3 * 0.5
#: the first step after an event (no error estimate yet) is 2^AFTER_EVENT times shorter than the last
AFTER_EVENT = 4
#: inverse Newton matrices kept (several levels share each contact set)
NEWTON_CACHE = 48
#: event location: "illinois" (regula falsi with the Illinois modification on the step's dense output, to
#: one tick, h_max / 2^LEVELS) or "bisection" (steps of the levels below the step's, as the fixed step)
EVENT_LOCATION = "illinois"
#: Illinois iterations per event before it falls back to bisection of the bracket (on the dense output)
MAX_LOCATE = 60


class _Control:
    """Per stepper: the error responses of the levels and the dense-output propagators by length."""

    def __init__(self, st: Stepper):
        self.st = st
        self.R: dict[int, np.ndarray] = {}
        self.dense = LRUDict(256)
        self.E: list[np.ndarray] = []  # per bit j: the rows of eta, eta' in exp(A 2^j tick) (2, 4, m)
        self.powers = LRUDict(256)  # the same rows of exp(A ticks tick) by ticks
        p = st.h.model.params  # (read once: a parameter lookup costs more than the arithmetic on it)
        #: the free treads' relaxation rates k / c (1/s) of delta_n and delta_t (None without damping)
        self.relax_rates = (p.k_tread_r / p.c_tread_r, p.k_tread_t / p.c_tread_t) if p.c_tread_r > 0 else None
        self.beta = p.beta

    def exponential(self, ticks: int) -> np.ndarray:
        """The two state rows of exp(A ticks tick) per mode, (2, 4, m) (of [eta, eta', a, a']): the product of
        the exponentials of the dyadic levels over the set bits of ``ticks`` (exact, the generator being the
        same; any length on the tick grid for at most LEVELS + 1 products, not a new exponential), kept by
        length (the outputs inside steps repeat a few lengths)."""
        return self.powers.get_or_build(ticks, lambda: self._product(ticks))

    def advance(self, v: np.ndarray, ticks: int) -> np.ndarray:
        """The modal states [eta; eta'] (2, m) ``ticks`` ticks after v = [eta, eta', a, a'] (4, m): by the
        kept exponential of that length, else applying the dyadic levels' rows to v (one event location
        visits lengths that do not repeat: cheaper than forming their product)."""
        if ticks in self.powers:
            return np.einsum("ijm,jm->im", self.powers[ticks], v)
        v = v.copy()
        j = 0
        while ticks:
            self._level_rows(j)
            if ticks & 1:
                v[:2] = np.einsum("ijm,jm->im", self.E[j], v)
                v[2] += v[3] * (self.st.tick * 2**j)
            ticks >>= 1
            j += 1
        return v[:2]

    def _level_rows(self, j: int):
        while j >= len(self.E):  # the two state rows of exp(A 2^j tick), as (2, 4, m) contiguous rows
            i = len(self.E)
            E = expm_batch(_augmented(self.st.h.model.basis, 1) * (self.st.tick * 2**i))
            self.E.append(np.ascontiguousarray(E[:, :2, :].transpose(1, 2, 0)))

    def _product(self, ticks: int) -> np.ndarray:
        m = self.st.m
        P = np.zeros((4, 4, m))  # the running product, as full 4 x 4 per mode
        P[[0, 1, 2, 3], [0, 1, 2, 3]] = 1.0
        j = 0
        while ticks:
            self._level_rows(j)
            if ticks & 1:  # the acceleration rows advance in closed form: a += a' 2^j tick
                top = np.einsum("ijm,jkm->ikm", self.E[j], P)
                P[2] += P[3] * (self.st.tick * 2**j)
                P[:2] = top
            ticks >>= 1
            j += 1
        return np.ascontiguousarray(P[:2])

    def response(self, k: int) -> np.ndarray:
        if k not in self.R:
            self.R[k] = np.ascontiguousarray(quadratic_response(self.st.h.model.basis, self.st.level(k).h).T)
        return self.R[k]

    def propagators(self, dt: float):
        key = round(dt / self.st.tick, 6)
        return self.dense.get_or_build(key, lambda: foh_propagators(self.st.h.model.basis, dt))


def _slip(mode: np.ndarray) -> np.ndarray:
    return (np.abs(mode - FREE) > 0.5) & (np.abs(mode - STICK) > 0.5)


def local_error(st: Stepper, ctl: _Control, before: _State, s: _State, new: _State, k: int, rtol: float,
                atol: float) -> float:
    """Largest local error of the step s -> new (level k) in units of atol + rtol |state|; ``before`` is
    the state before s (the same contact set)."""
    h, hp, m = st.level(k).h, s.dt_prev, st.m
    ap = s.accel[0]
    a0, a1 = new.accel
    a2 = 2.0 * ((a1 - a0) / h - (a0 - ap) / hp) / (h + hp)
    e = ctl.response(k) * a2  # (2, m): eta, eta'
    if st.string is not None:  # the string forces' linear extrapolation (explicit): its defect at the step end
        extrapolated = s.string + (s.string - s.string_prev) * (h / hp)
        e = e + st.level(k).G1r * ((new.string - extrapolated) * st.inv_mass)
    y0, y1 = s.x[:2 * m], new.x[:2 * m]
    err = float(np.max(np.abs(e.ravel()) / (atol + rtol * np.maximum(np.abs(y0), np.abs(y1)))))
    if st.G_r is not None:  # the cut modes' lag under the linear target g = G_r Q: e = r(h) g''
        tau = ctl.beta
        if tau > 0:
            E = math.exp(-h / tau)
            r = 0.5 * tau * ((1.0 - E) * (2.0 * tau + h) - 2.0 * h)  # -h^3 / (12 tau) for h << tau, 0 for h >> tau
            gp, g0, g1 = before.residual[3], s.residual[3], new.residual[3]
            g2 = 2.0 * ((g1 - g0) / h - (g0 - gp) / hp) / (h + hp)
            z0, z1 = s.residual[0], new.residual[0]
            err = max(err, float(np.max(np.abs(r * g2) / (atol + rtol * np.maximum(np.abs(z0), np.abs(z1))))))
    sl = np.flatnonzero(_slip(new.mode))
    if sl.size:
        d0, d1, dp = s.Xdot[sl], new.Xdot[sl], before.Xdot[sl]
        X3 = 2.0 * ((d1 - d0) / h - (d0 - dp) / hp) / (h + hp)
        X0, X1 = s.x[st.sl_X][sl], new.x[st.sl_X][sl]
        scale = atol + rtol * np.maximum(np.abs(X0), np.abs(X1))
        err = max(err, float(np.max(np.abs(h**3 / 12.0 * X3) / scale)))
    return err


def _interpolate(st: Stepper, ctl: _Control, s: _State, new: _State, k: int, t: float):
    """The scheme's solution at time t inside the step s -> new (level k) and the kernel there:
    (state vector, kernel tuple as _State takes it, cut modes' (z_r, z_r', energy, target) or None
    without the static correction)."""
    return _interpolate_many(st, ctl, s, new, k, [t], keep=False)[0]


def _interpolate_many(st: Stepper, ctl: _Control, s: _State, new: _State, k: int, times, keep: bool = True) -> list:
    """:func:`_interpolate` at several times inside one step: the modal, tip, relaxation and lag states
    of all of them at once (the window projection one matrix product), then the kernel at each. ``keep``:
    the exponentials of these lengths are kept (the outputs' lengths repeat; an event location's do not)."""
    h, m = st.level(k).h, st.m
    dt = np.asarray(times, dtype=float) - s.t  # (K,)
    theta = dt / h
    a0, a1 = new.accel
    K = len(dt)
    x = np.repeat(new.x[None, :], K, axis=0)  # modes and event counts of the step (its transitions come after it)
    eta0, rate0 = s.x[:m], s.x[m:2 * m]
    v = np.array([eta0, rate0, a0, (a1 - a0) / h])
    for i, d in enumerate(dt):
        ticks = round(d / st.tick)
        if abs(d / st.tick - ticks) <= 1e-6:  # on the tick grid: the exponentials of the dyadic levels
            x[i, :2 * m] = (np.einsum("ijm,jm->im", ctl.exponential(ticks), v) if keep else ctl.advance(v, ticks)).ravel()
        else:  # the modal propagators over the part of the step under the same linear force
            Phi, G0, G1 = ctl.propagators(d)
            at = a0 + theta[i] * (a1 - a0)  # the step's linear acceleration at t
            x[i, :m] = Phi[:, 0, 0] * eta0 + Phi[:, 0, 1] * rate0 + G0[:, 0] * a0 + G1[:, 0] * at
            x[i, m:2 * m] = Phi[:, 1, 0] * eta0 + Phi[:, 1, 1] * rate0 + G0[:, 1] * a0 + G1[:, 1] * at
    x[:, st.i_t] = np.asarray(times, dtype=float)
    mode = s.mode
    contact = np.abs(mode - FREE) > 0.5
    sl = _slip(mode)
    # slip tips: the integral of the trapezoidal rule's linear rate; stuck tips stay
    d_ = dt[:, None]
    x[:, st.sl_X] = s.x[st.sl_X] + np.where(sl, d_ * s.Xdot + d_**2 / (2 * h) * (new.Xdot - s.Xdot), 0.0)
    if ctl.relax_rates is not None:  # free treads relax exactly
        k_n, k_t = ctl.relax_rates
        relax = np.concatenate([np.where(contact, 1.0, np.exp(-k_n * d_)), np.where(contact, 1.0, np.exp(-k_t * d_))],
                               axis=1)
        x[:, st.sl_delta] = s.x[st.sl_delta] * relax
    zz = np.concatenate([st.z_cut + (st.T @ x[:, :m].T).T, (st.T @ x[:, m:2 * m].T).T], axis=1)
    if st.G_r is not None:  # the cut modes' lag under the step's linear target G_r Q
        n3 = 3 * st.h.n
        g0, g1, z0 = s.residual[3], new.residual[3], s.residual[0]
        tau, E, c0, c1 = np.array([lag_coefficients(ctl.beta, d) for d in dt]).T[:, :, None]
        g = g0 + theta[:, None] * (g1 - g0)
        z_res = E * z0 + c0 * g0 + c1 * g
        zdot_res = (g - z_res) / tau if ctl.beta > 0 else (z_res - z0) / d_
        zz[:, :n3] += z_res
        zz[:, n3:] += zdot_res
        weight = np.tile(contact, 3)
    out = []
    for i in range(K):
        kernel = (zz[i], *_kernel(st, zz[i], x[i], _road(st, float(times[i]))))
        if st.G_r is not None:
            residual = (z_res[i], zdot_res[i], 0.5 * float((kernel[1] * weight) @ z_res[i]), g[i])
        else:
            residual = None
        out.append((x[i], kernel, residual))
    return out


def dense_outputs(st: Stepper, ctl: _Control, s: _State, new: _State, k: int, times) -> list:
    """The history's outputs (as :meth:`_State.outputs`) at the times inside the step s -> new (level k):
    the scheme's solution there and the kernel's outputs at it (one batch of :func:`_interpolate_many`)."""
    out = []
    for t, (x, (_, Q, _, _, _, c, F, E_tread, level), residual) in zip(
            times, _interpolate_many(st, ctl, s, new, k, times)):
        residual_energy = residual[2] if residual is not None else 0.0
        out.append((x, c, F, float(np.sum(E_tread)) + _string_force(st, x[:st.m], t)[1] + residual_energy, level))
    return out


def _locate(st: Stepper, state: _State, k: int):
    """Bisection of a step of level k in which an indicator changes sign (as the fixed-step stepper's):
    the accepted pieces (start, end, level, end time), the state after the transition and the steps taken."""
    pieces, taken = [], 0
    while k < st.bisections:
        k += 1
        first = _step(st, state, k)
        taken += 1
        if not _crossed(state, first):
            pieces.append((state, first, k, first.t))
            state = first  # the crossing lies in the second half
    final = _step(st, state, k)
    pieces.append((state, final, k, final.t))
    return pieces, (_apply_transition(st, final) if _crossed(state, final) else final), taken + 1


def _locate_dense(st: Stepper, ctl: _Control, state: _State, new: _State, k: int):
    """The first tick at which an indicator positive at the step's start is <= 0 on the step's dense
    output (regula falsi with the Illinois modification on f = the smallest of those indicators, integer
    ticks, bisection when it stalls): the piece (start, end, level, event time), the state after the
    transition there (its kernel at the interpolated state) and the interpolations evaluated."""
    watch = state.ind > 0

    def f(ticks):
        x, kernel, residual = _interpolate(st, ctl, state, new, k, (state.ticks + ticks) * st.tick)
        return float(kernel[3][watch].min()), (x, kernel, residual)

    a, b = 0, st.ticks_per_step >> k
    fa, fb = float(state.ind[watch].min()), float(new.ind[watch].min())
    at_b, side, evaluations = None, 0, 0
    while b - a > 1 and evaluations < MAX_LOCATE:
        c = a + (b - a) * fa / (fa - fb) if evaluations % 4 != 3 else 0.5 * (a + b)  # every 4th: bisection
        c = min(max(int(round(c)), a + 1), b - 1)
        fc, at_c = f(c)
        evaluations += 1
        if fc <= 0:
            b, fb, at_b = c, fc, at_c
            if side == -1:
                fa *= 0.5  # Illinois: the retained end's value halved
            side = -1
        else:
            a, fa = c, fc
            if side == 1:
                fb *= 0.5
            side = 1
    if b - a > 1:
        raise SolverError(f"event location did not converge in {MAX_LOCATE} iterations at t = {state.t:.6g} s",
                          status="EventLocationFailed", case=f"t = {state.t:.6g} s")
    if at_b is None:  # the crossing lies in the last tick of the step: the step's own end
        return (state, new, k, new.t), _apply_transition(st, new), evaluations
    x, kernel, residual = at_b
    located = _State(st, x, state.par, state.ticks + b, state.string, b * st.tick, kernel, Q_prev=state.Q,
                     residual=residual)
    return (state, new, k, located.t), _apply_transition(st, located), evaluations


def run_adaptive(solver, half: int, scenario, mu: float, run: dict):
    """One window of a run with error-controlled steps (``run``: snapshots and progress)."""
    opts = solver.options
    rtol, atol = opts.step_rtol, opts.step_atol
    start = time.perf_counter()
    h = solver.hybrid(half, scenario)
    h_max = opts.step or MAX_STEP
    key = ("stepper-adaptive", half, opts.compile, h_max)

    def build():
        st = Stepper(h, opts.compile, h_max, LEVELS, NEWTON_CACHE)
        st.control = _Control(st)
        return st

    st: Stepper = solver.cached(key, build)
    if st.h is not h:
        st = solver.cached(key, build, replace=True)
    built, st.owns_build = st.owns_build, False
    par = h.parameters(mu)
    st.kernel.args[5][0] = par[0]
    st.run = tuple(float(v) for v in par[:4])
    st.reset_counters()
    ctl = st.control
    t_run = time.perf_counter()
    state = _State(st, h.initial_state(), par)
    n_out = int(np.ceil(scenario.end_time / opts.output_dt - 1e-9))
    grid = opts.output_dt * np.arange(n_out + 1)
    end = int(math.ceil(grid[-1] / st.tick - 1e-6))
    outputs = [state.outputs()]
    shown = progress.time_bar(grid[-1], "transient (adaptive stepper)", run["progress"])
    k, steps, accepted, rejected, levels = START_LEVEL, 0, 0, 0, np.zeros(LEVELS + 1, dtype=int)
    dense = 0  # outputs inside a step
    located = 0  # dense-output evaluations of the event location
    event_times = []  # times of the transitions (s), to one tick
    floor_steps, floor_error = 0, 0.0  # steps accepted at the smallest step above the tolerance
    before = None  # the state before `state` when both have the same contact set (the error estimate)
    while state.ticks < end:
        kk = k
        while st.ticks_per_step >> kk > end - state.ticks:
            kk += 1
        try:
            new = _step(st, state, kk)
        except SolverError:
            if kk >= LEVELS:
                raise
            k, rejected = kk + 1, rejected + 1
            continue
        steps += 1
        err = None
        if before is not None and hasattr(state, "accel") and np.array_equal(before.mode, state.mode):
            err = local_error(st, ctl, before, state, new, kk, rtol, atol)
            if err > 1.0 and kk < LEVELS:
                k, rejected = min(LEVELS, kk + max(1, math.ceil(math.log2(err) / 3))), rejected + 1
                continue
            if err > 1.0:  # at the smallest step (next to a kink of the forces): accepted, and reported
                floor_steps, floor_error = floor_steps + 1, max(floor_error, err)
        accepted += 1
        levels[kk] += 1
        if _crossed(state, new):
            if EVENT_LOCATION == "bisection":
                pieces, after, taken = _locate(st, state, kk)
                steps += taken
            else:
                piece, after, taken = _locate_dense(st, ctl, state, new, kk)
                pieces, located = [piece], located + taken
            before = None
            if after.x[st.layout.events].sum() != state.x[st.layout.events].sum():
                event_times.append(after.t)
            k = min(LEVELS, kk + AFTER_EVENT)  # the next step has no estimate: shorter
        else:
            pieces, after = [(state, new, kk, new.t)], new
            before = state
            if err is not None and err < GROW and kk == k:
                k = max(0, k - 1)
        for s0, s1, lv, t_end in pieces:
            inside = []  # the output times inside this piece, evaluated together
            while len(outputs) + len(inside) <= n_out and grid[len(outputs) + len(inside)] <= t_end + 1e-12 * st.step:
                inside.append(grid[len(outputs) + len(inside)])
            on_step = bool(inside) and abs(inside[-1] - s1.t) <= 1e-12 * st.step  # only the last can be the end
            dense_times = inside[:-1] if on_step else inside
            if dense_times:
                outputs.extend(dense_outputs(st, ctl, s0, s1, lv, dense_times))
                dense += len(dense_times)
            if on_step:
                outputs.append(s1.outputs())
            if inside:
                progress.advance_to(shown, inside[-1])
        state = after
    shown.close()
    t_post = time.perf_counter()
    used = np.flatnonzero(levels)
    extra = {
        "steps": steps, "plugin": "exponential stepper (adaptive)", "method": "stepper", "step_control": "adaptive",
        "compiled": st.compiled.compiled, "compile_time_s": st.compiled.compile_time_s if built else 0.0,
        "compile_cached": st.compiled.cached or not built, "step_s": h_max,
        "accepted_steps": accepted, "rejected_steps": rejected, "step_rtol": rtol, "step_atol": atol,
        "steps_per_level": levels.tolist(), "floor_steps": floor_steps, "floor_error": floor_error,
        "dense_outputs": dense, "event_location": EVENT_LOCATION, "location_evaluations": located,
        "event_times_s": event_times,
        "min_step_s": h_max / 2.0**used.max() if used.size else h_max,
        "max_step_s": h_max / 2.0**used.min() if used.size else h_max, **accounting(st, t_post - t_run, steps)}
    stats = SolverStats("completed", steps, t_post - start, extra=extra)
    st.complete_eta = _complete_eta(st, state)
    result = _result(st, grid, outputs, par, stats, scenario, mu, run["snapshots"])
    extra["postprocess_time_s"] = time.perf_counter() - t_post
    return result
