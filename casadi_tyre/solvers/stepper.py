"""Event-detecting exponential stepper for the complete model (the fallback of the integrator path).

Per step of length h the modal equations are propagated exactly (4x4 matrix exponential per mode)
under a force that varies linearly over the step; the window contact forces at the step end are
implicit and found by Newton's method in window coordinates, where the belt answers a force through
the constant matrices B = T diag(G1/M) T^T; the string sidewall forces are extrapolated linearly
(explicit, second order: they are soft). Tips slide by the trapezoidal rule. Contact modes are frozen
within a step; when an indicator changes sign the step is bisected down to h / 2^BISECTIONS and the
shared element transition is applied there. The physics is the same CasADi kernels as the integrator
path (tread force, element dynamics, string), generated as C and compiled.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from .. import progress
from ..codegen import compile_functions
from ..errors import ModelDomainError, SolverError
from ..lru import LRUDict
from ..model.dynamics import FREE, STICK, transition_counts
from ..results import SolverStats, TransientResult
from .propagators import foh_propagators

#: default step (s) and bisection depth of event location (event time to step / 2^BISECTIONS)
STEP = 1e-4
BISECTIONS = 10
TICKS = 2**BISECTIONS  # time is counted in integer ticks of step / 2^BISECTIONS: dyadic steps stay exact


class _Level:
    """Propagators of one step length: per mode exp(A h) and the responses to a linear force, and the
    window response matrices B_z, B_zdot to the end-of-step force."""

    def __init__(self, basis, T: np.ndarray, h: float):
        self.h = h
        # state transition, responses to the start- and end-of-step accelerations
        self.Phi, self.G0, self.G1 = foh_propagators(basis, h)
        scale = self.G1 / basis.mass[:, None]  # per unit modal force
        self.Bz = (T * scale[:, 0]) @ T.T
        self.Bzdot = (T * scale[:, 1]) @ T.T


#: Compiled stepper kernels by (model structure, window half width, compiled or not): parameters are
#: runtime inputs, so every tyre of the same structure shares them.
_KERNELS = LRUDict(8)


def _kernels(hybrid, compile: bool):
    """Element rates with their Jacobian, element transitions and the string map, compiled together."""
    model = hybrid.model
    el = hybrid.elements.rates
    sx = [ca.SX.sym(name, el.size1_in(i), el.size2_in(i)) for i, name in enumerate(el.name_in())]
    out = dict(zip(el.name_out(), el(*sx)))
    unknown = ca.vertcat(sx[1], sx[2], sx[3])  # z, zdot, X
    J = ca.jacobian(ca.vertcat(out["Q"], out["Xdot"]), unknown)
    kernel = ca.Function("step_kernel", sx, [out["Q"], out["Xdot"], out["ind"], ca.densify(J)],
                         el.name_in(), ["Q", "Xdot", "ind", "J"]).map(hybrid.n)
    functions = [kernel, hybrid.elements.transition.map(hybrid.n)]
    if model.string is not None:
        functions.append(model.string.map(model.params.n_nodes))
    return compile_functions(f"stepper_{model.sidewall}", functions, compile)


class Stepper:
    """Compiled kernels (shared by structure) and this tyre's propagators on one window of a
    :class:`HybridModel`."""

    def __init__(self, hybrid, compile: bool, step: float):
        self.h = hybrid
        self.layout = hybrid.layout
        self.step = step
        self.tick = step / TICKS
        model = hybrid.model
        key = (model.structure, hybrid.half, compile)
        self.built = key not in _KERNELS
        self.compiled = _KERNELS.get_or_build(key, lambda: _kernels(hybrid, compile))
        fns = list(self.compiled.functions.values())
        self.kernel, self.transition = fns[0], fns[1]
        self.string = fns[2] if model.string is not None else None
        self.p = model.p
        self.levels: dict[int, _Level] = {}
        self.theta = model.theta[hybrid.nodes][None, :]

    def level(self, k: int) -> _Level:
        if k not in self.levels:
            self.levels[k] = _Level(self.h.model.basis, self.h.T, self.step / 2**k)
        return self.levels[k]


def run_stepper(solver, half: int, scenario, mu: float, run: dict) -> TransientResult:
    """One window of a run (``run``: the run options, snapshots and progress)."""
    opts = solver.options
    start = time.perf_counter()
    h = solver.hybrid(half, scenario)
    step = opts.step or STEP
    key = ("stepper", half, opts.compile, step)
    built = []  # whether this run built the stepper (and so owns its compile time)
    st: Stepper = solver.cached(key, lambda: built.append(1) or Stepper(h, opts.compile, step))
    if st.h is not h:  # its hybrid model was evicted from the cache and rebuilt: follow it
        st = solver.cached(key, lambda: built.append(1) or Stepper(h, opts.compile, step), replace=True)
    fresh = bool(built)
    model, b = h.model, h.model.basis
    n, m = h.n, h.m
    par = h.parameters(mu)
    t_run = time.perf_counter()
    state = _State(st, h.initial_state(), par)  # t = 0
    per_output = int(round(opts.output_dt / step))
    if abs(per_output * step - opts.output_dt) > 1e-9 * opts.output_dt or per_output < 1:
        raise SolverError(f"output_dt must be a multiple of the stepper step {step} s, got {opts.output_dt}")
    n_out = int(np.ceil(scenario.end_time / opts.output_dt - 1e-9))
    grid = opts.output_dt * np.arange(n_out + 1)
    states = [state.x.copy()]
    shown = progress.time_bar(grid[-1], "transient (stepper)", run["progress"])
    steps = 0
    for k in range(n_out):
        target = (k + 1) * per_output * TICKS
        while state.ticks < target:
            state, taken = _advance(st, state, target)
            steps += taken
        states.append(state.x.copy())
        progress.advance_to(shown, grid[k + 1])
    shown.close()
    stats = SolverStats("completed", steps, time.perf_counter() - start, extra={
        "steps": steps, "plugin": "exponential stepper", "method": "stepper", "compiled": st.compiled.compiled,
        "compile_time_s": st.compiled.compile_time_s if fresh and st.built else 0.0,
        "compile_cached": st.compiled.cached or not (fresh and st.built),
        "integration_time_s": time.perf_counter() - t_run, "step_s": step})
    return TransientResult.build(model, h, grid, np.array(states).T, par, stats, scenario, mu, run["snapshots"])


class _State:
    """A point of the trajectory with what the next step needs (forces, tip rates, indicators)."""

    def __init__(self, st: Stepper, x: np.ndarray, par: np.ndarray, ticks: int = 0, string_prev=None,
                 dt_prev: float | None = None, kernel=None):
        self.st, self.x, self.par, self.ticks = st, x, par, ticks
        self.dt_prev = dt_prev or st.step
        h = st.h
        x[st.layout.t] = self.t = ticks * st.tick
        eta, eta_dot = x[st.layout.eta], x[st.layout.eta_dot]
        if kernel is None:  # else: the converged Newton evaluation at this very state
            z, zdot = h.T @ eta, h.T @ eta_dot
            kernel = (z, zdot, *_kernel(st, z, zdot, x, par, self.t))
        self.z, self.zdot, self.Q, self.Xdot, self.ind, self.J = kernel
        self.string = _string_force(st, eta, self.t)
        self.string_prev = self.string if string_prev is None else string_prev

    @property
    def mode(self):
        return self.x[self.st.layout.mode]


def _kernel(st: Stepper, z, zdot, x, par, t):
    h, L = st.h, st.layout
    n = h.n
    level, rate = h.scenario.deflection_at(t, par[1], par[2], par[3])
    level = float(h.model.road_level(0.0) + level)
    X = x[L.X][None, :]
    dfree = np.vstack([x[L.delta_n], x[L.delta_t]])
    mode = x[L.mode][None, :]
    out = st.kernel(st.theta, z.reshape(3, n), zdot.reshape(3, n), X, dfree, mode, level, float(rate), par[0], st.p)
    Q = np.asarray(out[0]).ravel(order="C")  # field-major: Q_r (n), Q_theta (n), Q_beta (n)
    return Q, np.asarray(out[1]).ravel(), np.asarray(out[2]), np.asarray(out[3])


def _string_force(st: Stepper, eta, t: float):
    if st.string is None:
        return 0.0
    b = st.h.model.basis
    u = np.vstack([b.phi_r @ eta, b.phi_t @ eta])
    Q = np.asarray(st.string(u, st.p)[1])
    if not np.all(np.isfinite(Q)):
        st.h.model.check_string_domain(eta, where=f"at t = {t:.6g} s")
    return b.phi_r.T @ Q[0] + b.phi_t.T @ Q[1]


def _advance(st: Stepper, state: _State, target_ticks: int):
    """One step towards ``target_ticks`` (the largest dyadic step that fits), or, if an indicator
    changes sign in it, the bisection to the crossing and the transition there."""
    remaining = target_ticks - state.ticks
    k = 0
    while TICKS >> k > remaining:
        k += 1
    new = _step(st, state, k)
    if not _crossed(state, new):
        return new, 1
    taken = 1
    while k < BISECTIONS:
        k += 1
        first = _step(st, state, k)
        taken += 1
        if not _crossed(state, first):
            state = first  # the crossing lies in the second half
    final = _step(st, state, k)
    return (_apply_transition(st, final) if _crossed(state, final) else final), taken + 1


def _crossed(before: "_State", after: "_State") -> bool:
    return bool(np.any((before.ind > 0) & (after.ind <= 0)))


def _apply_transition(st: Stepper, state: _State) -> _State:
    h, L = st.h, st.layout
    n = h.n
    x = state.x.copy()
    level, rate = h.scenario.deflection_at(state.t, state.par[1], state.par[2], state.par[3])
    level = float(h.model.road_level(0.0) + level)
    X = x[L.X][None, :]
    dfree = np.vstack([x[L.delta_n], x[L.delta_t]])
    mode = x[L.mode]
    fire = (state.ind <= 0).astype(float)
    out = st.transition(st.theta, state.z.reshape(3, n), state.zdot.reshape(3, n), X, dfree, mode[None, :],
                        level, float(rate), state.par[0], st.p, fire)
    new_mode = np.asarray(out[2]).ravel()
    x[L.X] = np.asarray(out[0]).ravel()
    d = np.asarray(out[1])
    x[L.delta_n], x[L.delta_t] = d[0], d[1]
    x[L.events] += transition_counts(mode, new_mode)
    x[L.mode] = new_mode
    return _State(st, x, state.par, state.ticks, state.string_prev, state.dt_prev)


def _step(st: Stepper, s: _State, k: int) -> _State:
    """One step of length step / 2^k from state s with the contact modes of s."""
    h = st.h
    model, b = h.model, h.model.basis
    n = h.n
    lv = st.level(k)
    dt = lv.h
    x = s.x
    L = st.layout
    eta, eta_dot = x[L.eta], x[L.eta_dot]
    ticks = s.ticks + (TICKS >> k)
    t1 = ticks * st.tick
    a0 = (model.inflation_load + h.T.T @ s.Q + s.string) / b.mass
    # soft string forces: linear extrapolation from the last two accepted states (explicit, 2nd order)
    string_next = s.string + (s.string - s.string_prev) * (dt / s.dt_prev) if np.ndim(s.string) else 0.0
    a1_known = (model.inflation_load + string_next) / b.mass
    pred = np.einsum("jab,jb->ja", lv.Phi, np.stack([eta, eta_dot], axis=1))
    pred += lv.G0 * a0[:, None] + lv.G1 * a1_known[:, None]
    z_pred, zdot_pred = h.T @ pred[:, 0], h.T @ pred[:, 1]
    mode = s.mode
    contact = np.abs(mode - FREE) > 0.5
    slip = contact & (np.abs(mode - STICK) > 0.5)
    X0 = x[L.X]
    x_new = x.copy()
    x_new[L.t] = t1
    # relaxation of free elements: exact exponential decay
    p = model.params
    if p.c_tread_r > 0:
        d_n, d_t = x[L.delta_n], x[L.delta_t]
        x_new[L.delta_n] = np.where(contact, d_n, d_n * np.exp(-p.k_tread_r / p.c_tread_r * dt))
        x_new[L.delta_t] = np.where(contact, d_t, d_t * np.exp(-p.k_tread_t / p.c_tread_t * dt))
    Qc = np.zeros(3 * n)
    X = X0.copy()
    kernel = None
    if contact.any():
        rows = np.concatenate([f * n + np.flatnonzero(contact) for f in range(3)])
        Qc[rows] = s.Q[rows]  # start from the forces at the step start
        Bz, Bzd = lv.Bz[:, rows], lv.Bzdot[:, rows]
        sl = np.flatnonzero(slip)
        X[sl] = X0[sl] + dt * s.Xdot[sl]
        for it in range(20):
            z = z_pred + Bz @ Qc[rows]
            zd = zdot_pred + Bzd @ Qc[rows]
            x_new[L.X] = X
            Q, Xdot, ind, J = _kernel(st, z, zd, x_new, s.par, t1)
            rQ = Qc[rows] - Q[rows]
            rX = X[sl] - X0[sl] - 0.5 * dt * (s.Xdot[sl] + Xdot[sl])
            # converged: forces to 1e-11 relative or 1e-9 N (round-off level), tip positions to 1e-13 m
            if np.abs(rQ).max() <= 1e-11 * np.abs(Q[rows]).max() + 1e-9 and (not sl.size or np.abs(rX).max() <= 1e-13):
                kernel = (z, zd, Q, Xdot, ind, J)
                break
            jac = _newton_matrix(J, contact, sl, lv, rows, n, dt)
            delta = np.linalg.solve(jac, -np.concatenate([rQ, rX]))
            Qc[rows] += delta[:len(rows)]
            X[sl] += delta[len(rows):]
        else:
            raise SolverError(f"stepper Newton did not converge at t = {t1:.6g} s", status="NewtonFailed",
                              case=f"t = {t1:.6g} s")
    a1 = a1_known + (h.T.T @ Qc) / b.mass
    new_modal = pred + lv.G1 * (a1 - a1_known)[:, None]
    x_new[L.eta], x_new[L.eta_dot] = new_modal[:, 0], new_modal[:, 1]
    x_new[L.X] = np.where(contact, X, X0)
    return _State(st, x_new, s.par, ticks, s.string, dt, kernel)


def _newton_matrix(J, contact, sl, lv, rows, n, dt):
    """d residual / d (Q_contact, X_slip): I - J_z B_z - J_zdot B_zdot and the tip couplings."""
    idx = np.flatnonzero(contact)
    nc = len(idx)
    Jc = J.reshape(4, n, 7)[:, idx, :]  # the mapped kernel stacks the 4 x 7 Jacobians side by side
    # response of the node states of contact elements to their forces: (3 nc) x (3 nc)
    Bz = lv.Bz[np.ix_(rows, rows)].reshape(3, nc, 3, nc)
    Bzd = lv.Bzdot[np.ix_(rows, rows)].reshape(3, nc, 3, nc)
    Jz, Jzd = Jc[:3, :, 0:3], Jc[:3, :, 3:6]  # dQ_f / dz_g per element: (3, nc, 3)
    dQ = np.einsum("fag,gacb->facb", Jz, Bz) + np.einsum("fag,gacb->facb", Jzd, Bzd)
    top = np.eye(3 * nc) - dQ.reshape(3 * nc, 3 * nc)
    if not len(sl):
        return top
    pos = {e: a for a, e in enumerate(idx)}
    sp = np.array([pos[e] for e in sl])
    ns = len(sp)
    right = np.zeros((3 * nc, ns))
    for j, a in enumerate(sp):
        right[np.arange(3) * nc + a, j] = -Jc[:3, a, 6]
    xz, xzd = Jc[3, sp, 0:3], Jc[3, sp, 3:6]  # dXdot / dz per slip element (ns, 3)
    dX = np.einsum("sg,gscb->scb", xz, Bz[:, sp]) + np.einsum("sg,gscb->scb", xzd, Bzd[:, sp])
    bottom_left = -0.5 * dt * dX.reshape(ns, 3 * nc)
    bottom_right = np.eye(ns) - 0.5 * dt * np.diag(Jc[3, sp, 6])
    return np.block([[top, right], [bottom_left, bottom_right]])
