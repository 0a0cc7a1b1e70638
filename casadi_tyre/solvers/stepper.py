"""Event-detecting exponential stepper for the complete model (the fallback of the integrator path).

Per step of length h the modal equations are propagated exactly (4x4 matrix exponential per mode)
under a force that varies linearly over the step; the window contact forces at the step end are
implicit and found by Newton's method in window coordinates, where the belt answers a force through
the constant matrices B = T diag(G1/M) T^T; the string sidewall forces are extrapolated linearly
(explicit, second order: they are soft). Tips slide by the trapezoidal rule. Contact modes are frozen
within a step; when an indicator changes sign the step is bisected down to h / 2^BISECTIONS and the
shared element transition is applied there. The physics is the same CasADi kernels as the integrator
path (tread force, element dynamics, string), generated as C and compiled.

Cost (issue 9): the compiled kernels are called through preallocated numpy buffers (CasADi
``Function.buffer``, no numpy <-> DM conversion per call); the Newton iteration is a chord iteration
that keeps the inverse Newton matrix while the step length and the contact and slip sets are unchanged
and takes a fresh Jacobian when it contracts slowly (the convergence test is unchanged, so the
accepted steps satisfy the same tolerances); the outputs of the history (contact points, forces, tread
energy) come from the kernel evaluations at the output states, not from a second pass over them.
Per step the modal propagation runs on contiguous 2 x m arrays and the window projection is two
matrix-vector products (OpenBLAS's two-column product is 2x slower); the Newton iteration works in the
kernel's buffers; a new step level of a contact set (an event's bisection) starts on the inverse of the
nearest level with that set (docs/BENCHMARKS.md, "Leaner steps").

Steps are the levels step / 2^k of one stepper (k = 0..bisections, time in integer ticks of the finest);
the fixed step takes level 0 and bisects at events; ``step_control="adaptive"`` chooses the level per
step by a local error estimate, with dense output (solvers/adaptive.py).
"""

from __future__ import annotations

import time

from collections import OrderedDict

import casadi as ca
import numpy as np

from .. import progress
from ..buffers import Buffered, NumpyCall
from ..codegen import compile_functions
from ..errors import SolverError
from ..lru import LRUDict
from ..model.dynamics import FREE, STICK, transition_counts
from ..model.symbols import N_P
from ..results import SolverStats, TransientResult
from .propagators import foh_propagators

#: default step (s) and bisection depth of event location (event time to step / 2^BISECTIONS)
STEP = 1e-4
BISECTIONS = 10
TICKS = 2**BISECTIONS  # time is counted in integer ticks of step / 2^BISECTIONS: dyadic steps stay exact
#: Newton iterations per step (chord and fresh Jacobian together)
MAX_NEWTON = 30
#: the chord iteration takes a fresh Jacobian when the residual falls by less than this factor per iteration
#: (<= 0: a fresh Jacobian at every iteration, the full Newton iteration)
CONTRACTION = 0.1
#: a new (step level, contact set) starts its chord iteration on the inverse of the same contact set at
#: the nearest level already factorised (False: always a fresh one)
BORROW = True
#: Newton matrices (their inverses) and contact-set slices kept per stepper
NEWTON_CACHE = 16


class _Level:
    """Propagators of one step length: per mode exp(A h) and the responses to a linear force, and the
    window response matrices B_z, B_zdot to the end-of-step force."""

    def __init__(self, basis, T: np.ndarray, h: float, G_r: np.ndarray | None = None):
        self.h = h
        # state transition, responses to the start- and end-of-step accelerations
        self.Phi, self.G0, self.G1 = foh_propagators(basis, h)
        scale = self.G1 / basis.mass[:, None]  # per unit modal force
        # the same as contiguous per-mode rows (elementwise products on [eta; eta'] as a 2 x m array)
        self.P = [np.ascontiguousarray(self.Phi[:, i, j]) for i in range(2) for j in range(2)]  # P00 P01 P10 P11
        self.G0r = np.ascontiguousarray(self.G0.T)  # (2, m)
        self.G1r = np.ascontiguousarray(self.G1.T)
        self.G1m = np.ascontiguousarray(scale.T)  # (2, m): response per unit end-of-step modal force
        # relaxation of free tread elements over h (exact exponential decay; 1 without damping)
        p = basis.params
        self.decay = ((np.exp(-p.k_tread_r / p.c_tread_r * h), np.exp(-p.k_tread_t / p.c_tread_t * h))
                      if p.c_tread_r > 0 else None)
        n = T.shape[0] // 3
        self.relax_free = np.repeat(self.decay, n) if self.decay is not None else None
        self.Bz = (T * scale[:, 0]) @ T.T
        self.Bzdot = (T * scale[:, 1]) @ T.T
        if G_r is not None:
            # static correction: the cut modes without inertia, with their own stiffness-proportional damping,
            # beta z_r' + z_r = G_r f (time constant beta; quasi-static for slower loads), integrated exactly
            # for f linear over the step: z_r1 = E z_r0 + c0 G_r f0 + c1 G_r f1, z_r1' = (G_r f1 - z_r1) / beta
            tau = basis.params.beta
            self.lag = lag_coefficients(tau, h)
            if tau > 0:
                self.Bzdot = self.Bzdot + G_r * ((1.0 - self.lag[3]) / tau)
            else:  # undamped: quasi-static at once, its rate by the backward difference
                self.Bzdot = self.Bzdot + G_r / h
            self.Bz = self.Bz + self.lag[3] * G_r
        self.B = np.vstack([self.Bz, self.Bzdot])  # [z; zdot] per unit window force


def lag_coefficients(tau: float, h: float) -> tuple[float, float, float, float]:
    """(tau, E, c0, c1) of the cut modes' lag beta z' + z = g(t) over h for g linear in time:
    z(h) = E z(0) + c0 g(0) + c1 g(h) (tau = 0: quasi-static, z(h) = g(h))."""
    if not tau > 0:
        return 0.0, 0.0, 0.0, 1.0
    E = np.exp(-h / tau)
    c1 = 1.0 - tau / h * (1.0 - E) if h > 1e-3 * tau else h / (2 * tau) - h**2 / (6 * tau**2)
    return tau, E, 1.0 - E - c1, c1


#: Compiled stepper kernels by (model structure, window half width, compiled or not): parameters are
#: runtime inputs, so every tyre of the same structure shares them.
_KERNELS = LRUDict(8)

#: outputs of the step kernel, each a flat vector (field-major: all elements' first component, then
#: the second, ...; J column-major 4 x 7n as the mapped Jacobians stand side by side)
KERNEL_OUT = ("Q", "Xdot", "ind", "J", "c", "F", "E")


def _kernels(hybrid, compile: bool):
    """Element rates with their Jacobian and outputs, element transitions and the string map, compiled
    together. The step kernel and the string map take and return flat field-major vectors, so that they
    are called through numpy buffers without reshaping."""
    model = hybrid.model
    n, N = hybrid.n, model.params.n_nodes
    el = hybrid.elements.rates
    sx = [ca.SX.sym(name, el.size1_in(i), el.size2_in(i)) for i, name in enumerate(el.name_in())]
    out = dict(zip(el.name_out(), el(*sx)))
    unknown = ca.vertcat(sx[1], sx[2], sx[3])  # z, zdot, X
    J = ca.jacobian(ca.vertcat(out["Q"], out["Xdot"]), unknown)
    element = ca.Function("step_element", sx, [ca.densify(J if k == "J" else out[k]) for k in KERNEL_OUT],
                          el.name_in(), list(KERNEL_OUT))
    # level, level_rate, mu and p are shared by the elements (not repeated by the map)
    mapped = element.map(n, [False] * 6 + [True] * 4, [False] * len(KERNEL_OUT))
    theta = ca.MX.sym("theta", 1, n)
    zz = ca.MX.sym("z_zdot", 6 * n)  # [z (3n), zdot (3n)]
    xe = ca.MX.sym("elements", 4 * n)  # [X, delta_n, delta_t, mode]: contiguous in the state
    level, rate, mu, p = ca.MX.sym("level"), ca.MX.sym("level_rate"), ca.MX.sym("mu"), ca.MX.sym("p", N_P)
    res = mapped(theta, ca.reshape(zz[:3 * n], n, 3).T, ca.reshape(zz[3 * n:], n, 3).T, xe[:n].T,
                 ca.reshape(xe[n:3 * n], n, 2).T, xe[3 * n:].T, level, rate, mu, p)
    flat = [ca.vec(r.T) if k != "J" else ca.vec(r) for k, r in zip(KERNEL_OUT, res)]
    kernel = ca.Function("step_kernel", [theta, zz, xe, level, rate, mu, p], flat,
                         ["theta", "z_zdot", "elements", "level", "level_rate", "mu", "p"], list(KERNEL_OUT))
    functions = [kernel, hybrid.elements.transition.map(hybrid.n)]
    if model.string is not None:
        u, ps = ca.MX.sym("u", 2 * N), ca.MX.sym("p", N_P)
        s_out = model.string.map(N, [False, True], [False] * model.string.n_out())(ca.reshape(u, N, 2).T, ps)
        functions.append(ca.Function("string_flat", [u, ps], [ca.vec(s_out[0]), ca.vec(s_out[1].T)],
                                     ["u", "p"], ["V", "Q"]))
    return compile_functions(f"stepper_{model.sidewall}", functions, compile)


class _Contact:
    """What the Newton iteration needs of one contact set at one step length: the rows of the contact
    elements, the window responses to their forces and the chord iteration's inverse Newton matrix.
    ``like``: the same contact set at another step length, whose parts that do not depend on it (rows,
    modal and residual columns) are shared."""

    def __init__(self, lv: "_Level", hybrid_T: np.ndarray, contact: np.ndarray, slip: np.ndarray, n: int,
                 G_r: np.ndarray | None = None, like: "_Contact | None" = None):
        if like is not None:
            self.idx, self.sl, self.rows, self.sp, self.T_rows, self.G_rows = (
                like.idx, like.sl, like.rows, like.sp, like.T_rows, like.G_rows)
        else:
            self.idx = np.flatnonzero(contact)
            self.sl = np.flatnonzero(slip)
            self.rows = np.concatenate([f * n + self.idx for f in range(3)])
            pos = np.full(n, -1)
            pos[self.idx] = np.arange(len(self.idx))
            self.sp = pos[self.sl]  # positions of the slip elements among the contact elements
            self.T_rows = np.ascontiguousarray(hybrid_T[self.rows].T)  # modal force of the contact forces
            #: static correction: the residual flexibility's columns of the contact forces (None without it)
            self.G_rows = np.ascontiguousarray(G_r[:, self.rows]) if G_r is not None else None
        nc, rows = len(self.idx), self.rows
        # (np.take: gathers several times faster than fancy indexing with np.ix_; the contact block of
        # B_z and B_zdot are rows of B's contact columns, B = [B_z; B_zdot])
        self.B = np.take(lv.B, rows, axis=1)  # [z; zdot] of the window per unit contact force
        self.Bz_cc = np.take(self.B, rows, axis=0).reshape(3, nc, 3, nc)
        self.Bzd_cc = np.take(self.B, rows + 3 * n, axis=0).reshape(3, nc, 3, nc)
        # relaxation factors of [delta_n, delta_t] over the step: 1 in contact, the free decay out of it
        self.relax = (np.concatenate([np.where(contact, 1.0, lv.decay[0]), np.where(contact, 1.0, lv.decay[1])])
                      if lv.decay is not None else None)
        self.inverse = None  # inverse Newton matrix of the chord iteration


class Stepper:
    """Compiled kernels (shared by structure), this tyre's propagators on one window of a
    :class:`HybridModel` and the buffers of the kernel calls (one set per stepper)."""

    def __init__(self, hybrid, compile: bool, step: float, bisections: int = BISECTIONS,
                 newton_cache: int = NEWTON_CACHE):
        self.h = hybrid
        self.layout = hybrid.layout
        self.step = step
        #: step levels k = 0..bisections (step / 2^k); time in integer ticks of the finest level
        self.bisections = bisections
        self.ticks_per_step = 2**bisections
        self.tick = step / self.ticks_per_step
        self.newton_cache = newton_cache
        model = hybrid.model
        key = (model.structure, hybrid.half, compile)
        built = key not in _KERNELS
        self.compiled = _KERNELS.get_or_build(key, lambda: _kernels(hybrid, compile))
        self.owns_build = built  # its first run reports the compile (later runs and other tyres: 0)
        fns = list(self.compiled.functions.values())
        self.transition = NumpyCall(fns[1])  # through buffers: no DM conversion of its 11 inputs per event
        self.kernel = Buffered(fns[0])
        self.string = Buffered(fns[2]) if model.string is not None else None
        self.p = model.p
        self.levels: dict[int, _Level] = {}
        self.theta = model.theta[hybrid.nodes][None, :]
        args = self.kernel.args
        args[0][:] = self.theta.ravel()
        args[6][:] = np.asarray(self.p, dtype=float).ravel()
        if self.string is not None:
            self.string.args[1][:] = args[6]
        L = self.layout
        self.elements = slice(L.X.start, L.mode.stop)  # [X, delta_n, delta_t, mode] of the state
        # the layout's slices and the constant modal data, read once (the layout computes them per access)
        self.m = model.basis.n_modes
        self.sl_X, self.sl_dn, self.sl_dt, self.sl_mode, self.i_t = L.X, L.delta_n, L.delta_t, L.mode, L.t
        assert L.delta_t.start == L.delta_n.stop
        self.sl_delta = slice(L.delta_n.start, L.delta_t.stop)  # [delta_n, delta_t]
        self.T = np.ascontiguousarray(hybrid.T)
        self.inflation_load = np.asarray(model.inflation_load, dtype=float)
        self.inv_mass = 1.0 / model.basis.mass
        self.a_inflation = self.inflation_load * self.inv_mass
        #: flat-road height at zero deflection (the road level is this plus the scenario's ramp)
        self.road0 = float(model.road_level(0.0))
        self.contacts: OrderedDict = OrderedDict()
        self.run = None
        #: static correction (docs/MODEL.md 2.3): residual flexibility of the window and the cut modes'
        #: inflated window states; without it G_r is None and the offset zero
        self.correction = model.correction.window(hybrid.nodes) if model.correction is not None else None
        self.G_r = self.correction.G_r if self.correction is not None else None
        self.z_cut = self.correction.z_cut if self.correction is not None else np.zeros(3 * hybrid.n)
        self.complete_eta = None  # the last run's final state in the complete basis (correction only)
        self.reset_counters()

    def reset_counters(self):
        self.kernel.time = 0.0
        self.kernel.calls = 0
        if self.string is not None:
            self.string.time = 0.0
            self.string.calls = 0
        self.factorisations = 0
        self.newton_iterations = 0
        self.contacts.clear()

    def level(self, k: int) -> _Level:
        if k not in self.levels:
            self.levels[k] = _Level(self.h.model.basis, self.h.T, self.step / 2**k, self.G_r)
        return self.levels[k]

    def contact(self, k: int, mode: np.ndarray, contact: np.ndarray, slip: np.ndarray) -> _Contact:
        """The Newton data of this contact set (and slip directions) at step level k (kept for the
        NEWTON_CACHE most recent ones)."""
        key = (k, mode.tobytes())
        entry = self.contacts.get(key)
        if entry is None:
            same = [(abs(j - k), e) for (j, m), e in self.contacts.items() if m == key[1]]  # other levels
            entry = self.contacts[key] = _Contact(self.level(k), self.h.T, contact, slip, self.h.n, self.G_r,
                                                  like=same[0][1] if same else None)
            if BORROW:
                # the chord iteration starts on the inverse of the same contact set at the nearest step
                # level (an event's bisection visits ten levels with one set); the contraction test
                # replaces it by this level's own when it contracts slowly
                near = [v for v in same if v[1].inverse is not None]
                if near:
                    entry.inverse = min(near, key=lambda v: v[0])[1].inverse
            if len(self.contacts) > self.newton_cache:
                self.contacts.popitem(last=False)
        else:
            self.contacts.move_to_end(key)
        return entry


def run_stepper(solver, half: int, scenario, mu: float, run: dict) -> TransientResult:
    """One window of a run (``run``: the run options, snapshots and progress)."""
    opts = solver.options
    start = time.perf_counter()
    h = solver.hybrid(half, scenario)
    step = opts.step or STEP
    key = ("stepper", half, opts.compile, step)
    st: Stepper = solver.cached(key, lambda: Stepper(h, opts.compile, step))
    if st.h is not h:  # its hybrid model was evicted from the cache and rebuilt: follow it
        st = solver.cached(key, lambda: Stepper(h, opts.compile, step), replace=True)
    built, st.owns_build = st.owns_build, False
    par = h.parameters(mu)
    st.kernel.args[5][0] = par[0]  # mu
    st.run = tuple(float(v) for v in par[:4])  # mu and the load case (deflection, ramp time, ramp start)
    st.reset_counters()  # and a fresh Newton cache: a run does not depend on the runs before it
    t_run = time.perf_counter()
    state = _State(st, h.initial_state(), par)  # t = 0
    per_output = int(round(opts.output_dt / step))
    if abs(per_output * step - opts.output_dt) > 1e-9 * opts.output_dt or per_output < 1:
        raise SolverError(f"output_dt must be a multiple of the stepper step {step} s, got {opts.output_dt}")
    n_out = int(np.ceil(scenario.end_time / opts.output_dt - 1e-9))
    grid = opts.output_dt * np.arange(n_out + 1)
    outputs = [state.outputs()]
    shown = progress.time_bar(grid[-1], "transient (stepper)", run["progress"])
    steps = 0
    event_times = []  # times of the transitions (s), to the bisection's resolution
    for k in range(n_out):
        target = (k + 1) * per_output * st.ticks_per_step
        while state.ticks < target:
            count = state.x[st.layout.events].sum()
            state, taken = _advance(st, state, target)
            steps += taken
            if state.x[st.layout.events].sum() != count:
                event_times.append(state.t)
        outputs.append(state.outputs())
        progress.advance_to(shown, grid[k + 1])
    shown.close()
    t_post = time.perf_counter()
    extra = {
        "steps": steps, "plugin": "exponential stepper", "method": "stepper", "compiled": st.compiled.compiled,
        "compile_time_s": st.compiled.compile_time_s if built else 0.0, "compile_cached": st.compiled.cached or not built,
        "step_s": step, **accounting(st, t_post - t_run, steps), "event_times_s": event_times}
    stats = SolverStats("completed", steps, t_post - start, extra=extra)  # as the integrator: to the last step
    st.complete_eta = _complete_eta(st, state)
    result = _result(st, grid, outputs, par, stats, scenario, mu, run["snapshots"])
    extra["postprocess_time_s"] = time.perf_counter() - t_post
    return result


def accounting(st: Stepper, integration: float, steps: int) -> dict:
    """Where the stepping time goes (solver.extra): inside the (compiled) kernels, and the rest of each
    step; the Newton iterations and factorisations."""
    kernel_time = st.kernel.time + (st.string.time if st.string is not None else 0.0)
    kernel_calls = st.kernel.calls + (st.string.calls if st.string is not None else 0)
    return {"integration_time_s": integration, "kernel_calls": kernel_calls, "kernel_time_s": kernel_time,
            "step_time_s": integration, "kernel_time_per_step_s": kernel_time / max(steps, 1),
            "step_time_per_step_s": integration / max(steps, 1),
            "kernel_fraction": kernel_time / integration if integration > 0 else 0.0,
            "newton_iterations": st.newton_iterations, "newton_factorisations": st.factorisations}


def _complete_eta(st: Stepper, state: "_State") -> np.ndarray | None:
    """With the static correction: the final state in the complete basis (the cut modes' quasi-static
    response to the contact forces of the final state); None without it."""
    if st.correction is None:
        return None
    contact = np.abs(state.mode - FREE) > 0.5
    Q = state.Q * np.tile(contact, 3)
    return st.h.model.correction.complete_eta(state.x[st.layout.eta], Q, st.correction)


def _result(st: Stepper, grid, outputs, par, stats, scenario, mu, snapshot_times) -> TransientResult:
    """The result from the output states and the kernel outputs there (vectorised over time)."""
    h, L = st.h, st.layout
    model, b = h.model, h.model.basis
    n, n_t = h.n, len(grid)
    states = np.array([o[0] for o in outputs]).T
    c = np.array([o[1] for o in outputs]).reshape(n_t, 2, n).transpose(1, 0, 2)
    F = np.array([o[2] for o in outputs]).reshape(n_t, 2, n).transpose(1, 0, 2)
    level = np.array([o[4] for o in outputs])
    eta, eta_dot = states[L.eta], states[L.eta_dot]
    # the hybrid model's energy: kinetic + modal potential - inflation work + tread (+ string)
    energy = (0.5 * np.sum(b.mass[:, None] * eta_dot**2, axis=0) + 0.5 * np.sum(b.stiffness[:, None] * eta**2, axis=0)
              - model.inflation_load @ eta + np.array([o[3] for o in outputs]))
    return TransientResult.from_arrays(model, h.nodes, grid, eta, states[L.mode], states[L.X], c, F, level, energy,
                                       states[L.events, -1], stats, scenario, mu, snapshot_times, st.complete_eta)


class _State:
    """A point of the trajectory with what the next step needs (forces, tip rates, indicators)."""

    def __init__(self, st: Stepper, x: np.ndarray, par: np.ndarray, ticks: int = 0, string_prev=None,
                 dt_prev: float | None = None, kernel=None, Q_prev=None, residual=None):
        self.st, self.x, self.par, self.ticks = st, x, par, ticks
        self.dt_prev = dt_prev or st.step
        h = st.h
        x[st.i_t] = self.t = ticks * st.tick
        eta, eta_dot = x[:st.m], x[st.m:2 * st.m]
        # static correction: window states z_r of the cut modes, their rate, energy and the target G_r Q
        # (zero without it)
        self.residual = residual if residual is not None else (np.zeros(3 * h.n), np.zeros(3 * h.n), 0.0,
                                                               np.zeros(3 * h.n))
        if kernel is None:  # else: the converged Newton evaluation at this very state
            z_res, zdot_res = self.residual[:2]
            zz = np.concatenate([h.T @ eta + st.z_cut + z_res, h.T @ eta_dot + zdot_res])
            kernel = (zz, *_kernel(st, zz, x, _road(st, self.t)))
        # (J, a view of the kernel's buffer, is not kept)
        #: modal force of the contact forces, set by the step that ends here (its contact set is this
        #: state's; None: computed from Q when needed)
        self.modal_contact = None
        self.zz, self.Q, self.Xdot, self.ind, _, self.c, self.F, self.E, self.level = kernel
        self.Q_prev = self.Q if Q_prev is None else Q_prev  # forces of the state before (the predictor)
        self.string, self.string_energy = _string_force(st, eta, self.t)
        self.string_prev = self.string if string_prev is None else string_prev

    @property
    def mode(self):
        return self.x[self.st.sl_mode]

    def outputs(self):
        """(state, contact points, forces, tread + string energy, road level) for the history."""
        return self.x.copy(), self.c, self.F, float(np.sum(self.E)) + self.string_energy + self.residual[2], self.level


def _road(st: Stepper, t: float) -> tuple[float, float]:
    """Flat-road height and its rate at time t."""
    _, D, T, t0 = st.run
    if not T > 0:  # a step load: the scenario's own (numpy) evaluation
        level, rate = st.h.scenario.deflection_at(t, D, T, t0)
        return float(st.road0 + level), float(rate)
    # the scenario's quintic smoothstep ramp (model.scenario.ramp) in float arithmetic
    x = min(max((t - t0) / T, 0.0), 1.0)
    return st.road0 + D * (x**3 * (10 - 15 * x + 6 * x**2)), float(D * (30 * x**2 * (1 - x) ** 2 / T))


def _kernel(st: Stepper, zz, x, road):
    """The step kernel at ([z, zdot], element states of x, road): copies of Q, Xdot, ind, c, F, E and
    a view of J (valid until the next call), and the road level."""
    k = st.kernel
    a = k.args
    a[1][:] = zz
    a[2][:] = x[st.elements]
    a[3][0], a[4][0] = road
    k()
    r = k.res
    return r[0].copy(), r[1].copy(), r[2].copy(), r[3], r[4].copy(), r[5].copy(), r[6].copy(), road[0]


def _string_force(st: Stepper, eta, t: float):
    """Modal string force and the string energy at eta (0, 0 without the string sidewall)."""
    if st.string is None:
        return 0.0, 0.0
    b = st.h.model.basis
    s = st.string
    N = b.phi_r.shape[0]
    u = s.args[0]
    np.matmul(b.phi_r, eta, out=u[:N])
    np.matmul(b.phi_t, eta, out=u[N:])
    s()
    V, Q = s.res
    if not np.all(np.isfinite(Q)):
        st.h.model.check_string_domain(eta, where=f"at t = {t:.6g} s")
    return b.phi_r.T @ Q[:N] + b.phi_t.T @ Q[N:], float(np.sum(V))


def _advance(st: Stepper, state: _State, target_ticks: int):
    """One step towards ``target_ticks`` (the largest dyadic step that fits), or, if an indicator
    changes sign in it, the bisection to the crossing and the transition there."""
    remaining = target_ticks - state.ticks
    k = 0
    while st.ticks_per_step >> k > remaining:
        k += 1
    new = _step(st, state, k)
    if not _crossed(state, new):
        return new, 1
    taken = 1
    while k < st.bisections:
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
    level, rate = _road(st, state.t)
    X = x[L.X][None, :]
    dfree = np.vstack([x[L.delta_n], x[L.delta_t]])
    mode = x[L.mode]
    fire = (state.ind.reshape(2, n) <= 0).astype(float)
    out = st.transition(st.theta, state.zz[:3 * n].reshape(3, n), state.zz[3 * n:].reshape(3, n), X, dfree,
                        mode[None, :],
                        level, rate, state.par[0], st.p, fire)
    new_mode = out[2].ravel()
    x[L.X] = out[0].ravel()
    d = out[1]
    x[L.delta_n], x[L.delta_t] = d[0], d[1]
    x[L.events] += transition_counts(mode, new_mode)
    x[L.mode] = new_mode
    return _State(st, x, state.par, state.ticks, state.string_prev, state.dt_prev, Q_prev=state.Q_prev,
                  residual=state.residual)


def _step(st: Stepper, s: _State, k: int) -> _State:
    """One step of length step / 2^k from state s with the contact modes of s."""
    h = st.h
    lv = st.level(k)
    dt = lv.h
    x = s.x
    m = st.m
    ticks = s.ticks + (st.ticks_per_step >> k)
    t1 = ticks * st.tick
    mode = s.mode
    contact = np.abs(mode - FREE) > 0.5
    cs = st.contact(k, mode, contact, contact & (np.abs(mode - STICK) > 0.5)) if contact.any() else None
    # modal force of the contact forces at the step start (they vanish out of contact)
    force0 = st.inflation_load + s.string
    if cs is not None:
        force0 = force0 + (s.modal_contact if s.modal_contact is not None else cs.T_rows @ s.Q[cs.rows])
    a0 = force0 * st.inv_mass
    # soft string forces: linear extrapolation from the last two accepted states (explicit, 2nd order)
    if st.string is not None:
        a1_known = (st.inflation_load + s.string + (s.string - s.string_prev) * (dt / s.dt_prev)) * st.inv_mass
    else:
        a1_known = st.a_inflation
    # [eta; eta'] at the step end without the end-of-step contact forces, as a 2 x m array
    eta, eta_dot = x[:m], x[m:2 * m]
    P00, P01, P10, P11 = lv.P
    pred = np.empty((2, m))
    np.multiply(P00, eta, out=pred[0])
    pred[0] += P01 * eta_dot
    np.multiply(P10, eta, out=pred[1])
    pred[1] += P11 * eta_dot
    pred += lv.G0r * a0
    pred += lv.G1r * a1_known
    # [z; zdot] of the window (two matrix-vector products: OpenBLAS's 2-column product is 2x slower)
    n3 = 3 * h.n
    zz_pred = np.empty(2 * n3)
    np.matmul(st.T, pred[0], out=zz_pred[:n3])
    np.matmul(st.T, pred[1], out=zz_pred[n3:])
    if st.G_r is not None:  # the cut modes: inflated states and their lag without the end-of-step force
        tau, E, c0, c1 = lv.lag
        base = E * s.residual[0] + c0 * s.residual[3]
        zz_pred[:n3] += st.z_cut + base
        zz_pred[n3:] -= base / tau if tau > 0 else s.residual[0] / dt
    X0 = x[st.sl_X]
    x_new = x.copy()
    x_new[st.i_t] = t1
    # relaxation of free elements: exact exponential decay
    if lv.decay is not None:
        x_new[st.sl_delta] *= cs.relax if cs is not None else lv.relax_free
    road = _road(st, t1)
    kernel = None
    residual = None
    if cs is not None:
        kernel, Qrows, X = _newton(st, s, cs, lv, zz_pred, x_new, X0, road, t1)
        # the end-of-step contact forces' response: [eta; eta'] += G1 / M * (T_rows Q)
        modal_contact = cs.T_rows @ Qrows
        pred += lv.G1m * modal_contact
        if st.G_r is not None:
            target = cs.G_rows @ Qrows
            z_res = base + c1 * target
            rate = (target - z_res) / tau if tau > 0 else (z_res - s.residual[0]) / dt
            residual = (z_res, rate, 0.5 * float(Qrows @ z_res[cs.rows]), target)
    else:
        if st.G_r is not None:
            rate = -base / tau if tau > 0 else (base - s.residual[0]) / dt
            residual = (base, rate, 0.0, np.zeros(3 * h.n))
    x_new[:2 * m] = pred.ravel()
    new = _State(st, x_new, s.par, ticks, s.string, dt, kernel, Q_prev=s.Q, residual=residual)
    a1 = a1_known
    if cs is not None:
        new.modal_contact = modal_contact
        a1 = a1 + modal_contact * st.inv_mass
    #: the modal accelerations at the step's start and end (linear in between: the scheme's force; the
    #: error control and the dense output of solvers/adaptive.py read them)
    new.accel = (a0, a1)
    return new


def _newton(st: Stepper, s: _State, cs: _Contact, lv: _Level, zz_pred, x_new, X0, road, t1):
    """The end-of-step contact forces (and slip tip positions): chord iteration on the inverse Newton
    matrix kept for this contact set, a fresh Jacobian when it contracts by less than CONTRACTION per
    iteration (or there is none yet). Returns (kernel outputs at the solution, forces, tips)."""
    dt = lv.h
    rows = cs.rows
    # start from the forces extrapolated linearly from the last two states; if that fails, from the last
    # forces (met with the static correction around bisected transitions, where the extrapolation carries
    # a force jump across steps of different length and its quasi-static cut modes stiffen the forces)
    starts = [s.Q[rows] + (s.Q[rows] - s.Q_prev[rows]) * (dt / s.dt_prev), s.Q[rows].copy()]
    for Qc in starts:
        solved = _newton_from(st, s, cs, lv, zz_pred, x_new, X0, road, Qc)
        if solved is not None:
            return solved
    raise SolverError(f"stepper Newton did not converge at t = {t1:.6g} s", status="NewtonFailed",
                      case=f"t = {t1:.6g} s")


def _newton_from(st: Stepper, s: _State, cs: _Contact, lv: _Level, zz_pred, x_new, X0, road, Qc):
    """The Newton (chord) iteration of :func:`_newton` from the start forces Qc; None if it fails.
    Works in the kernel's buffers (inputs written in place, outputs read without copies); the outputs
    are copied once, at the solution."""
    dt = lv.h
    rows, sl = cs.rows, cs.sl
    nr, ns = len(rows), len(sl)
    k = st.kernel
    args, res = k.args, k.res
    X = X0.copy()
    Xdot0 = s.Xdot[sl]
    X[sl] = X0[sl] + dt * Xdot0
    X_base = X0[sl] + 0.5 * dt * Xdot0  # the trapezoidal rule's known part
    x_new[st.sl_X] = X
    # kernel inputs: the element states of x_new (their tips X updated in place), the road
    zz, elements = args[1], args[2]
    elements[:] = x_new[st.elements]
    tips = elements[:st.h.n]
    args[3][0], args[4][0] = road
    Qk, Xdotk = res[0], res[1]
    r = np.empty(nr + ns)
    inverse = cs.inverse
    previous = None  # residual norm of the last iteration
    for _ in range(MAX_NEWTON):
        np.matmul(cs.B, Qc, out=zz)
        zz += zz_pred
        k()
        Q = Qk[rows]
        np.subtract(Qc, Q, out=r[:nr])
        # converged: forces to 1e-11 relative or 1e-9 N (round-off level), tip positions to 1e-13 m
        # (the same test as the full Newton iteration before); `norm` is the residual in those units
        norm = np.abs(r[:nr]).max() / (1e-11 * np.abs(Q).max() + 1e-9)
        if ns:
            rX = r[nr:]
            np.subtract(X[sl], X_base, out=rX)
            rX -= 0.5 * dt * Xdotk[sl]
            norm = max(norm, np.abs(rX).max() / 1e-13)
        if norm <= 1.0:
            x_new[st.sl_X] = X
            out = (zz.copy(), Qk.copy(), Xdotk.copy(), res[2].copy(), res[3], res[4].copy(), res[5].copy(),
                   res[6].copy(), road[0])
            return out, Qc, X
        st.newton_iterations += 1
        if inverse is None or CONTRACTION <= 0 or (previous is not None and norm > CONTRACTION * previous):
            inverse = cs.inverse = np.linalg.inv(_newton_matrix(res[3], cs, lv, st.h.n, dt))
            st.factorisations += 1
        previous = norm
        delta = inverse @ r
        Qc = Qc - delta[:nr]
        if ns:
            X[sl] -= delta[nr:]
            tips[sl] = X[sl]
        if not np.isfinite(Qc).all():
            return None
    return None


def _newton_matrix(J, cs: _Contact, lv: _Level, n: int, dt: float):
    """d residual / d (Q_contact, X_slip): I - J_z B_z - J_zdot B_zdot and the tip couplings."""
    idx, sp = cs.idx, cs.sp
    nc = len(idx)
    # the kernel's J is column-major 4 x 7n (the mapped 4 x 7 Jacobians side by side): as (4, n, 7)
    Jc = J.reshape(n, 7, 4).transpose(2, 0, 1)[:, idx, :]
    # response of the node states of contact elements to their forces: (3 nc) x (3 nc)
    Bz, Bzd = cs.Bz_cc, cs.Bzd_cc
    Jz, Jzd = Jc[:3, :, 0:3], Jc[:3, :, 3:6]  # dQ_f / dz_g per element: (3, nc, 3)
    dQ = np.einsum("fag,gacb->facb", Jz, Bz) + np.einsum("fag,gacb->facb", Jzd, Bzd)
    top = np.eye(3 * nc) - dQ.reshape(3 * nc, 3 * nc)
    ns = len(sp)
    if not ns:
        return top
    right = np.zeros((3 * nc, ns))
    for f in range(3):
        right[f * nc + sp, np.arange(ns)] = -Jc[f, sp, 6]
    xz, xzd = Jc[3, sp, 0:3], Jc[3, sp, 3:6]  # dXdot / dz per slip element (ns, 3)
    dX = np.einsum("sg,gscb->scb", xz, Bz[:, sp]) + np.einsum("sg,gscb->scb", xzd, Bzd[:, sp])
    bottom_left = -0.5 * dt * dX.reshape(ns, 3 * nc)
    bottom_right = np.eye(ns) - 0.5 * dt * np.diag(Jc[3, sp, 6])
    return np.block([[top, right], [bottom_left, bottom_right]])
