"""Time-stepped reference: the paper's algorithm (MODEL.md section 5) as a plain fixed-step numpy scheme.

Deliberately independent of the CasADi model expressions (the tread force law, the sidewall string
and the friction law are written out again here in numpy), so that benchmarks compare two
implementations. Per step, in the paper's order: tips from the belt response; contact onset where a
free tip is below the road (X_c at the tip's x); delta and its rate for elements in contact; the
friction law decides stick or slip (slip: F_t = -s mu F_n solved for dX_c/dt, explicit Euler);
contact loss where F_n <= 0; exact exponential relaxation out of contact; nodal -> modal forces;
the modal equations advance exactly for a force held constant over the step (zero-order hold, per
mode 4x4 exponential: unconditionally stable for the modes themselves). The forces are explicit,
so the step is limited by the contact coupling: automatic choice = the largest step at which the
linearised force-to-force map of a fully loaded window has spectral radius 0.5, and at most 1/20 of
the period of the fastest underdamped kept mode.
"""

from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np

from .. import progress
from ..errors import ModelDomainError, ParameterError
from ..parameters import N_SIDEWALLS
from ..results import SolverStats, TransientResult
from .propagators import zoh_propagators

FREE, STICK, SLIP_FWD, SLIP_BWD = 0, 1, 2, 3


def automatic_step(model, T: np.ndarray, n: int) -> float:
    """Largest stable step of the explicit contact coupling (window fully in contact), capped by the
    accuracy of the fastest underdamped mode; bisection in log(h)."""
    p, b = model.params, model.basis
    area = p.b * p.ds
    k = np.concatenate([np.full(n, p.k_tread_r * area), np.full(n, p.k_tread_t * area)])
    c = np.concatenate([np.full(n, p.c_tread_r * area), np.full(n, p.c_tread_t * area)])
    under = b.omega[b.zeta < 1]
    h_acc = 2 * math.pi / under.max() / 20 if under.size else 1e-4
    rows = np.r_[0:2 * n]  # radial and tangential node displacements

    def radius(h):
        _, G = zoh_propagators(b, h)
        Tz = T[rows]
        Bz = (Tz * (G[:, 0] / b.mass)) @ Tz.T
        Bv = (Tz * (G[:, 1] / b.mass)) @ Tz.T
        return float(np.max(np.abs(np.linalg.eigvals(k[:, None] * Bz + c[:, None] * Bv))))

    lo, hi = 1e-8, h_acc
    if radius(hi) <= 0.5:
        return hi
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if radius(mid) <= 0.5 else (lo, mid)
    return lo


def _unit(a):
    return np.array([np.sin(a), -np.cos(a)]), np.array([np.cos(a), np.sin(a)])


class _Road:
    def __init__(self, road):
        self.road = road
        if not road.is_flat:
            X = ca.SX.sym("X")
            h = road.profile(X)
            self.f = ca.Function("h", [X], [h, ca.gradient(h, X)])

    def __call__(self, X):
        """Profile height and slope (m, -) at X."""
        if self.road.is_flat:
            return np.zeros_like(X), np.zeros_like(X)
        out = self.f.map(X.size)(X[None, :])
        return np.asarray(out[0]).ravel(), np.asarray(out[1]).ravel()


def string_forces(params, u_r, u_t):
    """Generalised string forces (radial, tangential) at every node, numpy (MODEL.md 3)."""
    radius = np.hypot(params.R + u_r, u_t)
    ratio = (radius - params.R_w) / params.l_string
    if np.any((ratio <= 0) | (ratio >= 1)):
        i = int(np.flatnonzero((ratio <= 0) | (ratio >= 1))[0])
        raise ModelDomainError(f"string sidewall left its domain at node {i}: L / l_string = {ratio[i]:.6g}")
    x = 1 - ratio
    alpha = np.sqrt(6 * x) * (1 - x) + np.pi * x * x
    for _ in range(8):
        alpha = np.clip(alpha - (np.sin(alpha) - ratio * alpha) / (np.cos(alpha) - ratio), 1e-12, np.pi)
    pull = N_SIDEWALLS * params.P * params.ds * params.l_string * np.cos(alpha) / (2 * alpha)
    return -pull * (params.R + u_r) / radius, -pull * u_t / radius


def run_timestep(solver, half: int, scenario, mu: float, step: float | None = None, run: dict | None = None
                 ) -> TransientResult:
    """One window of a run (``run``: the run options, snapshots and progress; default the solver's)."""
    opts = solver.options
    run = opts.run_options() if run is None else run
    start = time.perf_counter()
    model = solver.model
    p, b = model.params, model.basis
    if p.c_tread_r == 0 or p.c_tread_t == 0:
        raise ParameterError("the time-stepped reference needs a damped tread (c_tread_r > 0, c_tread_t > 0)")
    N = p.n_nodes
    nodes = np.arange(-half, half + 1) % N
    n, m = len(nodes), b.n_modes
    T = model.node_operator(nodes)
    h = step or automatic_step(model, T, n)
    per_output = max(1, int(round(opts.output_dt / h)))
    h = opts.output_dt / per_output  # outputs fall on steps
    Phi, G = zoh_propagators(b, h)
    area = p.b * p.ds
    Kr, Kt, Cr, Ct = (p.k_tread_r * area, p.k_tread_t * area, p.c_tread_r * area, p.c_tread_t * area)
    decay = np.array([math.exp(-h * Kr / Cr) if Cr > 0 else 0.0, math.exp(-h * Kt / Ct) if Ct > 0 else 0.0])
    road = _Road(model.road)
    theta = model.theta[nodes]
    e_r, e_t = _unit(theta)
    base = model.road_level(0.0)

    eta = np.zeros(m) if scenario.inflation == "step" else model.inflated.eta.copy()
    eta_dot = np.zeros(m)
    if scenario.drop_velocity:
        eta_dot = b.project(scenario.drop_velocity * np.cos(model.theta), -scenario.drop_velocity * np.sin(model.theta))
    X = np.zeros(n)
    dfree = np.zeros((2, n))
    mode = np.full(n, FREE)
    counts = np.zeros(4)
    n_out = int(np.ceil(scenario.end_time / opts.output_dt - 1e-9))
    grid = opts.output_dt * np.arange(n_out + 1)
    hist = {k: [] for k in ("eta", "mode", "X", "cx", "cy", "Fx", "Fy", "level", "energy")}
    shown = progress.time_bar(grid[-1], "transient (time-stepped)", run["progress"])
    t = 0.0
    total = n_out * per_output
    for step_index in range(total + 1):
        d, d_rate = scenario.deflection_at(t)
        level = base + float(d)
        z = (T @ eta).reshape(3, n)
        zd = (T @ eta_dot).reshape(3, n)
        normal, tangent = _unit(theta + z[2])
        r = (p.R + z[0]) * e_r + z[1] * e_t
        tip = r + p.l_tread * normal
        tip_rate = zd[0] * e_r + zd[1] * e_t + p.l_tread * zd[2] * tangent
        # contact onset: a free tip (with its relaxing deformation) below the road
        c_free = tip + dfree[0] * normal + dfree[1] * tangent
        h_free, _ = road(c_free[0])
        onset = (mode == FREE) & (c_free[1] < level + h_free)
        X = np.where(onset, c_free[0], X)
        contact = (mode != FREE) | onset
        hX, slope = road(X)
        c = np.array([X, level + hX])
        w = np.sqrt(1 + slope**2)
        nu, tau = np.array([-slope, np.ones(n)]) / w, np.array([np.ones(n), slope]) / w
        delta = c - tip
        dn, dt_ = (delta * normal).sum(0), (delta * tangent).sum(0)

        def force(Xdot):
            rate = np.array([Xdot, slope * Xdot + d_rate]) - tip_rate
            return ((Kr * dn + Cr * (rate * normal).sum(0)) * normal
                    + (Kt * dt_ + Ct * (rate * tangent).sum(0)) * tangent)

        F0 = force(np.zeros(n))
        G1 = force(np.ones(n)) - F0  # F is affine in dX_c/dt
        Fn0, Ft0 = (F0 * nu).sum(0), (F0 * tau).sum(0)
        sliding = (mu == 0) | (np.abs(Ft0) > mu * Fn0)
        s = np.where(Ft0 > 0, -1.0, 1.0)
        direction = tau + s * mu * nu
        Xdot = np.where(contact & sliding, -(F0 * direction).sum(0) / np.where(contact, (G1 * direction).sum(0), 1.0), 0.0)
        F = F0 + Xdot * G1
        Fn = (F * nu).sum(0)
        lift = contact & (Fn <= 0)
        new_mode = np.where(~contact | lift, FREE, np.where(sliding, np.where(s > 0, SLIP_FWD, SLIP_BWD), STICK))
        counts += [np.sum(onset & ~lift), np.sum((mode != FREE) & lift),
                   np.sum((mode == STICK) & (new_mode >= SLIP_FWD)), np.sum((mode >= SLIP_FWD) & (new_mode == STICK))]
        dfree = np.where(lift, np.array([dn, dt_]), dfree)
        F = np.where(contact & ~lift, F, 0.0)
        point = np.where(contact & ~lift, c, c_free)
        mode = new_mode
        if step_index % per_output == 0:
            energy = (0.5 * np.sum(b.mass * eta_dot**2) + 0.5 * np.sum(b.stiffness * eta**2)
                      - model.inflation_load @ eta
                      + np.sum(np.where(mode != FREE, 0.5 * (Kr * dn**2 + Kt * dt_**2),
                                        0.5 * (Kr * dfree[0] ** 2 + Kt * dfree[1] ** 2))))
            for key, value in (("eta", eta.copy()), ("mode", mode.copy()), ("X", X.copy()), ("cx", point[0]),
                               ("cy", point[1]), ("Fx", F[0]), ("Fy", F[1]), ("level", level), ("energy", energy)):
                hist[key].append(value)
            progress.advance_to(shown, t)
        if step_index == total:
            break
        # advance: tips, relaxation, belt (zero-order hold on the forces)
        X = X + h * np.where(mode >= SLIP_FWD, Xdot, 0.0)
        dfree = np.where(mode == FREE, dfree * decay[:, None], dfree)
        Q = np.concatenate([(F * e_r).sum(0), (F * e_t).sum(0), (point - r)[0] * F[1] - (point - r)[1] * F[0]])
        force_modal = model.inflation_load + T.T @ Q
        if model.string is not None:
            try:
                Qr, Qt = string_forces(p, b.phi_r @ eta, b.phi_t @ eta)
            except ModelDomainError as exc:
                raise ModelDomainError(f"{exc} at t = {t:.6g} s") from None
            force_modal = force_modal + b.phi_r.T @ Qr + b.phi_t.T @ Qt
        state = np.einsum("jab,jb->ja", Phi, np.stack([eta, eta_dot], axis=1)) + G * (force_modal / b.mass)[:, None]
        eta, eta_dot = state[:, 0], state[:, 1]
        t = (step_index + 1) * h
    shown.close()
    stats = SolverStats("completed", total, time.perf_counter() - start, extra={
        "steps": total, "plugin": "time-stepped (zero-order hold)", "method": "timestep", "compiled": False,
        "compile_time_s": 0.0, "compile_cached": False, "step_s": h})
    arr = {k: np.array(v) for k, v in hist.items()}
    return TransientResult.from_arrays(
        model, nodes, grid, arr["eta"].T, arr["mode"].T.astype(float), arr["X"].T,
        np.array([arr["cx"], arr["cy"]]), np.array([arr["Fx"], arr["Fy"]]), arr["level"], arr["energy"], counts,
        stats, scenario, mu, run["snapshots"])
