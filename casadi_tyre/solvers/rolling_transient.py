"""Transient rolling on a flat track or a road profile h(X - V t), or on a drum (docs/MODEL.md 9.5, 9.6; ROLLING.md 2, 3, 6).

Fixed-frame belt, material tread elements on a conveyor of slots:

- belt: M eta'' + (Omega_z G_1 + C) eta' + (K + Omega_z C D_theta - (1 - alpha) m Omega^2 L) eta
  = f_inflation + Omega^2 f_Omega - Omega_z' f_Euler + T^T Q(eta, eta', delta), the modal operators of
  model/rolling.py (f_Euler = m R int Phi_theta ds: the rim's angular acceleration);
- tread: the window slots theta_j (front to rear, spacing dtheta_w) of the steady solver's grid. The time
  step is scheduled on the rotation angle, dt_n = dtheta_w / |Omega_z|: in one step every element moves
  one slot rearwards (the conveyor shift), a relaxed element enters the front slot and the rear one
  leaves. The element now in slot j was in slot j - 1, so its objective (co-rotational) rate is
  D delta/Dt = (delta_j^{n+1} - delta_{j-1}^n) / dt (implicit Euler along its own path, BDF2 below; the element axes
  rotate with the belt, so the difference of the components in own axes is the objective rate). The tip
  velocity is the analytic Dp/Dt of the kernel of model/rolling.py with the belt's time rate included:
  the steady kernel takes dz = dz/dtheta and forms Omega_z dz, so passing dz + z'/Omega_z gives
  Dz/Dt = z' + Omega_z dz/dtheta exactly (one copy of the physics);
- contact on the road y = level + h(xi), xi = q_x + s(t) the road-material coordinate of the tip
  (s = int V dt the road travel): with the road normal nu = (-h', 1)/N and tangent tau = (1, h')/N,
  N = sqrt(1 + h'^2), and the tip velocity relative to the road v = Dq/Dt + V e_x,
  min(F.nu, k_e g) = 0 (g = (q_y - level - h)/N) and F.tau = clip(F.tau - r v.tau, -mu F.nu, mu F.nu):
  stick is v.tau = 0 (the tip stays at its road point, d xi/dt = 0), slip F.tau = -mu F.nu sign(v.tau).
  On a drum (``drum_radius``) the same in the rig's road coordinates (s, n) and (tangent, normal) components
  (solvers/rolling_rig.py, the steady kernel's): xi = s + travel, q_y - level -> n, v = (ds/dt + V, Dq/Dt.nu),
  the profile's slope h' R_d / (R_d + h) (a cleat fixed on the drum surface; docs/MODEL.md 9.6);
- time integration (``scheme``): variable-step BDF2 (default; second order, L-stable), eta' =
  (a0 eta^{n+1} + a1 eta^n + a2 eta^{n-1})/dt, eta'' likewise from eta', and the tread's rate along its own
  path (slots j, j-1, j-2) with the same weights (:func:`bdf_weights`); or implicit Euler (a = 1, -1, 0);
- drive torque (``torque``): the spin is an unknown of each step with the wheel row
  I_wheel Omega_z' = -M + 2 pi R^2 k_theta (eta_rot + beta eta_rot') (docs/MODEL.md 9.5).

Each step is one semismooth (chord) Newton solve of [belt; contact; Coulomb] in [eta; delta_n; delta_t] (the
complementarity functions smoothed by eps = 1e-9 N, started from the extrapolation of the two previous
steps; its Jacobian condensed onto the belt, solvers/rolling_linalg.py), so contact and
stick/slip transitions are captured inside the step ("event capturing", the time-stepping form of the
complementarity problem): the element states (free/stick/slip) are recorded per step and the number of
transitions is counted; [decision] their instants are not located below one step (one slot passage). In
space, at a step's end, the located touch-down (``edge``) and stick/slip boundaries (``stick_slip="located"``:
the steady solver's kink weights on the contact integrals, held at their cells in the step's Newton solve,
their derivatives a low-rank part of the step Jacobian; solvers/rolling_edge.py) cut the contact cells as the
steady solver does.

With a constant Omega_z the settled transient is the steady problem of solvers/rolling.py (the implicit
step with delta^{n+1} = delta^n and eta' = 0 is its upwind discretisation), which the tests check.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import ParameterError, SolverError
from ..model.rolling import centrifugal_load, centrifugal_matrix, d_theta, damping_matrix, gyroscopic_matrix
from ..buffers import NumpyCall
from ..codegen import compile_functions
from ..model.road import cleat_position, cleat_profile
from ..model.tyre import TyreModel
from .blas import single_threaded_blas
from .rolling import CONTACT_GAP, SLIP_SPEED, RollingOptions, SteadyRollingSolver, StringBelt, _Grid, check_scheme
from .rolling_edge import EDGE_EPS, conveyor_edge, conveyor_kink_pairs, kink_keys, kinks, weigh_kinks
from .rolling_linalg import CondensedLU, LowRankLU
from .rolling_system import road_contact
from .rolling_steps import HISTORY, bdf_weights, chord_newton, predict, record, remember, schedule, settling, speed_ramp

#: complementarity smoothing of the time steps (N)
EPS = 1e-9
#: columns of the element kernel's local Jacobian: z (3), dz (3), delta (2), Omega_z, a (3), w
N_LOCAL = 13
#: Newton solves per step that move the frozen located edges to the solution's slots
EDGE_PASSES = 4
#: marks a step that had to be solved with the touch-down at one slot (its located solve failed)
NODE_STEP = "node"


class NotSettledWarning(UserWarning):
    """A transient rolling run whose axle forces still change over its last window transit."""


@dataclass(frozen=True)
class TransientRollingOptions:
    """Options of the transient rolling solver."""

    refine: int = 4  # window slots per node spacing (the step is one slot passage)
    window_margin: float = 1.6  # window half width / geometric contact half width
    ramp_time: float = 0.02  # s, speed ramp from ramp_start V to V (smoothstep)
    ramp_start: float = 0.2  # V(0) / V
    settle_tol: float = 1e-4  # settled: F_x, F_z vary by less than this x F_z over the last window transit
    tol: float = 1e-6  # N, Newton residual per step
    max_iter: int = 30  # Newton iterations per step
    verbose: int = 0
    scheme: str = "bdf2"  # time integration: "bdf2" (second order, A-stable) or "euler" (implicit Euler)
    # touch-down: "located" (below one step, the steady solver's, 9.5) or "node" (one slot); None: the steady
    # solver's default for the scheme ("located" with "bdf2", "node" with "euler")
    edge: str | None = None
    # stick/slip boundary: "located" (between two slots at a step's end, the steady solver's kink weights on the
    # contact integrals; with edge "located" only, 9.5) or "node" (one slot); None: the steady solver's default
    # ("located" with the located edge)
    stick_slip: str | None = None
    # lift-off: "located" (between two slots at a step's end, the steady solver's weights; with edge "located"
    # only, 9.4) or "node" (one slot; default)
    lift_off: str = "node"
    # the rig: None, the flat track; a number, the radius (m) of a drum the tyre rolls on (solvers/rolling_rig.py,
    # docs/MODEL.md 9.6; a cleat then sits on the drum surface)
    drum_radius: float | None = None

    def __post_init__(self):
        steady = RollingOptions(refine=self.refine, window_margin=self.window_margin, scheme=self.scheme, edge=self.edge,
                                stick_slip=self.stick_slip, lift_off=self.lift_off, drum_radius=self.drum_radius)
        for name in ("edge", "stick_slip", "drum_radius"):  # same ranges and defaults
            object.__setattr__(self, name, getattr(steady, name))
        check_scheme(self.scheme)
        if not (0 <= self.ramp_time <= 10):
            raise ParameterError(f"ramp_time = {self.ramp_time!r} s is out of range; valid range is [0, 10] s")
        if not (0 < self.ramp_start <= 1):
            raise ParameterError(f"ramp_start = {self.ramp_start!r} is out of range; valid range is (0, 1]")
        if not (0 < self.settle_tol < 1):
            raise ParameterError(f"settle_tol = {self.settle_tol!r} is out of range; valid range is (0, 1)")


class TransientRollingSolver:
    """Time marching of rolling at imposed spin (the slip ratio from the steady free-rolling R_e)."""

    def __init__(self, model: TyreModel, options: TransientRollingOptions | None = None,
                 steady: SteadyRollingSolver | None = None):
        self.model = model
        self.options = options or TransientRollingOptions()
        o = self.options
        self.steady = steady or SteadyRollingSolver(model, RollingOptions(refine=o.refine, window_margin=o.window_margin,
                                                                         scheme=o.scheme, edge=o.edge,
                                                                         stick_slip=o.stick_slip, lift_off=o.lift_off,
                                                                         drum_radius=o.drum_radius))
        for name in ("scheme", "edge", "stick_slip", "lift_off", "drum_radius"):
            if getattr(self.steady.options, name) != getattr(o, name):
                raise ParameterError(f"the steady solver's {name} {getattr(self.steady.options, name)!r} differs from "
                                     f"the transient's {getattr(o, name)!r}: the settled transient must be the steady "
                                     "discrete problem")
        b = model.basis
        p = model.params
        self._D = d_theta(b)
        self._C = damping_matrix(b)
        self._CD = self._C @ self._D
        self._G1 = gyroscopic_matrix(b)
        self._L = centrifugal_matrix(b) if p.alpha < 1 else None
        self._f_omega = centrifugal_load(b, 1.0)
        self._f_euler = p.m * p.R * p.ds * b.phi_t.sum(0)
        self.rig = self.steady.rig  # the road: flat track or drum (solvers/rolling_rig.py), the steady kernel's
        self._string = StringBelt(model) if model.string is not None else None  # steady in space, as in steady rolling
        self._locals: dict = {}
        self._lu = None
        self._step_edges = None  # the located edges' slots of the last step's solve
        self._located = (o.stick_slip == "located", o.lift_off == "located")  # kinks(): slip, lift
        self._kinked = o.edge == "located" and any(self._located)
        self._step_kinks = None  # the stick/slip boundaries held in the last step's solve
        # the last few free-gap and located-edge evaluations [(key, value)]: a step evaluates both repeatedly at
        # the same eta (the Jacobian at x after a rejected chord trial, the edges' search at the solution, the
        # recorded fields)
        self._gap_memo: list = []
        self._edge_memo: list = []

    # --- building ---------------------------------------------------------------------------------------
    def _local(self, half: int, profile: ca.Function | None):
        key = (half, None if profile is None else profile.serialize())
        if key not in self._locals:
            self._locals[key] = self._build(half, profile)
        return self._locals[key]

    def _build(self, half, profile):
        model, p = self.model, self.model.params
        g = _Grid(model, half, self.options.refine)
        area = p.b * p.ds / self.options.refine
        k_e, k_t = p.k_tread_r * area, p.k_tread_t * area
        theta, z, dz = ca.SX.sym("theta"), ca.SX.sym("z", 3), ca.SX.sym("dz", 3)
        d, dp, om = ca.SX.sym("delta", 2), ca.SX.sym("delta_up", 2), ca.SX.sym("omega_z")
        dpp = ca.SX.sym("delta_up2", 2)
        # s = [V, level, eps, mu, road travel, a0, a1, a2, dt]: the backward-difference weights of the step
        s, pp = ca.SX.sym("s", 9), ca.SX.sym("p", model.p.size)
        V, level, eps, mu, travel = s[0], s[1], s[2], s[3], s[4]
        dt = s[8]
        a, wgt = ca.SX.sym("a", 3), ca.SX.sym("w")  # per slot: the step's weights s[5:8], w = 1, but at the edge
        rate = (a[0] * d + a[1] * dp + a[2] * dpp) / dt  # along the element's own path (slots j-2, j-1, j)
        F, Q, q, q_rate, power, E = self.steady.kernel(theta, z, dz, d, rate, om, pp)
        # the road in the rig's coordinates (s, n) (flat track: (x, y - level); drum: arc and height over its
        # surface) as the steady kernel sees it, with the profile n = h(xi) on it, xi = s + travel the road-material
        # coordinate; the force and the tip's velocity relative to the road (the rig's ds/dt + V, its normal rate)
        # in the rig's (tangent, normal) components
        rig = self.rig
        s_road, n_road = rig.coordinates(q, level)
        xi = s_road + travel
        if profile is None:
            h, dh = 0 * xi, 0 * xi
        else:
            X = ca.SX.sym("X")
            slope = ca.Function("slope", [X], [ca.gradient(profile(X), X)])
            h, dh = profile(xi), rig.profile_slope(profile(xi), slope(xi))
        N = ca.sqrt(1 + dh**2)
        nu, tau = ca.vertcat(-dh, 1) / N, ca.vertcat(1, dh) / N
        v = ca.vertcat(rig.surface_rate(q, q_rate, level) + V, rig.components(q_rate, q, level)[1])
        F_road = ca.vertcat(*rig.components(F, q, level))
        F_nu, F_tau, v_tau = ca.dot(F_road, nu), ca.dot(F_road, tau), ca.dot(v, tau)
        gap = (n_road - h) / N
        normal, friction = road_contact(F_tau, F_nu, gap, F_tau - k_t * dt * v_tau, k_e, mu, eps)
        # F_tau, F_nu (unweighted): the located stick/slip boundaries' forces
        out = ca.vertcat(normal, friction, wgt * Q, wgt * (q[0] * F[1] - q[1] * F[0]), F_tau, F_nu)
        inputs = ca.vertcat(z, dz, d, om, a, wgt)  # columns N_LOCAL: CondensedLU reads the first 9
        args = [theta, z, dz, d, dp, dpp, om, a, wgt, s, pp]
        local = ca.Function("rolling_step_local", args, [out, ca.densify(ca.jacobian(out, inputs))])
        local_r = ca.Function("rolling_step_residual", args, [out])
        fields = ca.Function("rolling_step_fields", args, [wgt * F, q, q_rate, wgt * power, E, rate, v_tau, gap])
        # the free tip's (delta = 0) gap on the road and its z-derivative: the located touch-down's path
        free = ca.substitute(gap, d, ca.SX.zeros(2))
        free_gap = ca.Function("rolling_free_gap", [theta, z, s, pp], [free, ca.densify(ca.jacobian(free, z))])
        # the step kernels as generated C (compiled once per window and road profile, cached on disk)
        # (the free gaps, called in every residual of the located edge, with s and p shared, not repeated per slot)
        maps = [f.map(g.J) for f in (local, local_r, fields)] + [free_gap.map("rolling_free_gap_map", "serial", g.J,
                                                                              [2, 3], [])]
        built = compile_functions(f"rolling_step_{g.J}", maps).functions
        # called through preallocated numpy buffers (no DM conversion: 0.45 -> 0.06-0.09 ms per call, 1 kHz)
        local, local_r, fields, free_gap = (NumpyCall(built[f.name()]) for f in maps)
        return g, (local, local_r, free_gap), fields

    # --- running ----------------------------------------------------------------------------------------
    def minimum_duration(self, half: int, speed: float, R_e: float, slip: float) -> float:
        """Shortest accepted duration (s): the ramp plus three passages of material through the window
        (one to exchange every element that was there at the start, two to settle)."""
        g_theta = 2 * half * 2 * math.pi / self.model.params.n_nodes
        omega = speed * (1 + slip) / R_e
        return self.options.ramp_time + 3 * g_theta / omega

    def run(self, deflection: float, speed: float, slip: float | None = 0.0, duration: float | None = None,
            mu: float | None = None, cleat: tuple[float, float] | None = None, cleat_at: float | None = None,
            snapshot_times=(), start: str | None = None, torque: float | None = None, record_modal: bool = False):
        """Transient rolling at axle deflection ``deflection`` (m), road speed ``speed`` (m/s) and imposed
        spin Omega = V (1 + K) / R_e (K = ``slip``, R_e from steady free rolling at the same deflection and
        speed), for ``duration`` s, on the flat road or over a rounded cleat ``cleat`` = (height, length) (m)
        whose centre reaches the contact centre when the road has travelled ``cleat_at`` m (default: the
        travel at the minimum duration plus the window's half length, so the flat-road run has settled
        before the cleat enters the window). ``duration`` None: 4 x the minimum duration (flat road), or
        until the cleat has passed and the window's length more (cleat). Starts from the static (mu = 0)
        solution with the speed ramped up (``start="static"``, the default on the flat road), or from the
        steady flat-road solution at the same spin, at full speed (``start="steady"``, the default over a
        cleat: the run begins settled, and the cleat default position is then just ahead of the window's
        front). ``snapshot_times``: times (s) at which the contact fields are
        stored in ``snapshots``. ``torque`` (N*m, positive in the spin direction): the drive torque, applied
        as a step at t = 0, with the spin a state (the rim's inertia ``I_wheel``; the belt's is in the ring
        model) and ``slip`` the initial slip ratio. ``record_modal``: also store eta and eta' per step
        (history "eta", "eta_rate"). Returns a RollingResult with ``history`` (arrays per step)."""
        with single_threaded_blas():  # small dense algebra: BLAS threads only contend
            return self._run(deflection, speed, slip, duration, mu, cleat, cleat_at, snapshot_times, start, torque,
                             record_modal)

    def _run(self, deflection, speed, slip, duration, mu, cleat, cleat_at, snapshot_times, start, torque=None,
             record_modal=False):
        from ..results import RollingResult

        model, o = self.model, self.options
        d = model.check_deflection(deflection)
        V = self.steady.check_speed(speed)
        K = self.steady.check_slip(0.0 if slip is None else slip)
        mu = model.params.mu if mu is None else float(mu)
        if d == 0:
            raise ParameterError("deflection = 0 m: the tyre only touches the road; valid range for rolling is "
                                 f"(0, {model.max_deflection_text}] m")
        if cleat is not None:  # bad cleats fail before any solve
            if len(cleat) != 2:
                raise ParameterError(f"cleat = {cleat!r}: give (height, length) in m")
            cleat_profile(cleat[0], cleat[1], 0.0, edge=abs(float(cleat[1])) / 2 or 1.0,
                          max_height=model.max_deflection - d)
            if self.rig.radius is not None and float(cleat[1]) > math.pi * self.rig.radius:
                raise ParameterError(f"cleat length = {cleat[1]!r} m is out of range on the drum of radius "
                                     f"{self.rig.radius:g} m; valid range is (0, {math.pi * self.rig.radius:.6g}] m "
                                     "(half the drum's circumference)")
        start_all = time.perf_counter()
        free = self.steady.solve(d, V, mu=mu)  # R_e (and the window size it needed)
        R_e, half = free.effective_rolling_radius_m, int(free.solver["window_half_nodes"])
        profile = None
        start = ("static" if cleat is None else "steady") if start is None else start
        if start not in ("static", "steady"):
            raise ParameterError(f"start = {start!r} is not valid; choose 'static' or 'steady'")
        if cleat is not None:
            H = float(cleat[0])
            if math.isfinite(H) and 0 < H < model.max_deflection - d:
                reach = model.window_half_width(d + H, 1.3)  # first touch ~ sqrt(2 R_t (d + H)) ahead
                half = min(max(half, reach), (model.params.n_nodes - 1) // 2)
        window_length = 2 * half * 2 * math.pi * model.params.R / model.params.n_nodes
        t_min = self.minimum_duration(half, V, R_e, K)
        if cleat is not None:
            lead = window_length / 2 + float(cleat[1])
            at = (lead if start == "steady" else V * t_min + lead) if cleat_at is None else cleat_position(cleat_at)
            turn = None if self.rig.radius is None else 2 * math.pi * self.rig.radius - lead
            if turn is not None and at > turn:
                raise ParameterError(f"cleat_at = {cleat_at!r} m is out of range on the drum of radius "
                                     f"{self.rig.radius:g} m; valid range is [0, {turn:.6g}] m (one turn less the "
                                     "window half and the cleat: further on, the cleat has already met the tyre)")
            profile = cleat_profile(cleat[0], cleat[1], at, edge=float(cleat[1]) / 2,
                                    max_height=model.max_deflection - d)
            if duration is None:
                duration = o.ramp_time / 2 + (at + window_length / 2 + float(cleat[1])) / V
            t_min = 1e-3  # over a profile the run need not settle: any duration that takes a few steps
        if duration is None:
            duration = 4 * t_min
        try:
            T = float(duration)
        except (TypeError, ValueError):
            T = math.nan
        if not math.isfinite(T) or T < t_min or T > 100.0:
            raise ParameterError(f"duration = {duration!r} s is out of range; valid range is [{t_min:.4g}, 100] s "
                                 + ("(the speed ramp plus three passages of the tread through the window: "
                                    "shorter runs cannot settle)" if profile is None else ""))
        if profile is not None and self.rig.radius is not None:  # the cleat passes once: it is not periodic
            lap = (at + 2 * math.pi * self.rig.radius - window_length / 2 - float(cleat[1])) / V
            if T > lap:
                raise ParameterError(f"duration = {duration!r} s is out of range on the drum; valid range is "
                                     f"[{t_min:.4g}, {lap:.6g}] s (the cleat on the drum of radius "
                                     f"{self.rig.radius:g} m would come round to the tyre again)")
        t_start = time.perf_counter()
        g, local, fields_fn = self._local(half, profile)
        self._lu = None  # the chord Newton's factorised Jacobian (kept across steps)
        self._step_kinks = None  # the stick/slip boundaries: searched at the first step
        m, J = model.basis.n_modes, g.J
        if start == "static":
            x0, ramp = self.steady._initial_guess(half, d, V), lambda t: speed_ramp(t, o.ramp_time, o.ramp_start)
        else:
            st = {"iterations": 0, "stages": 0}
            x0, _ = self.steady._free_rolling(half, d, V, mu, st)
            if K != 0:
                x0, _ = self.steady._imposed_spin(half, x0, d, V, mu, R_e, K, st)
            ramp = lambda t: 1.0  # noqa: E731
        eta, delta = x0[:m].copy(), np.vstack([x0[m:m + J], x0[m + J:m + 2 * J]])
        vel = np.zeros(m)
        prev = None  # (eta, vel, delta, om, dt) one step back: the BDF2 history
        level = model.road_level(d)
        spin_of = lambda t: V * (1 + K) / R_e * ramp(t)  # noqa: E731
        wheel = None
        if torque is not None:  # the spin is a state: I_wheel Omega_z' = -M + belt torque on the rim
            try:
                M = float(torque)
            except (TypeError, ValueError):
                M = math.nan
            F_z = free.vertical_load_N
            limit = mu * F_z * (model.params.R + model.inflated.u_r0 + model.params.l_tread)
            if not math.isfinite(M) or abs(M) > limit:
                raise ParameterError(f"torque = {M:g} N*m is out of range; valid range at this load is "
                                     f"[-{limit:.6g}, {limit:.6g}] N*m (mu F_z R_t, F_z of free rolling)")
            wheel = (model.params.I_wheel, M)
        t, travel, om_n = 0.0, 0.0, -spin_of(0.0)
        hist = {k: [] for k in HISTORY}
        state_prev = None
        snaps, pending = [], sorted(float(s) for s in snapshot_times)
        stats = {"steps": 0, "iterations": 0, "factorisations": 0}
        bdf2 = o.scheme == "bdf2"
        path = None  # the located touch-down's: (free gaps now, (j, sigma) of the last step's touch-down)
        if o.edge == "located":
            path = (self._free_gaps(g, local[2], eta, np.array([V * ramp(0.0), level, EPS, mu, 0.0, 1, -1, 0, 1]))[0],
                    None)
        while t < T - 1e-12:
            if wheel is None:
                dt, om = schedule(g.dtheta, t, spin_of)
            else:  # the spin is solved in the step; the step from its extrapolation (one slot of rotation)
                om = om_n if prev is None else 2 * om_n - prev[3]
                dt = 2 * g.dtheta / -(om_n + om)
            a = bdf_weights(dt, prev[4] if (bdf2 and prev is not None) else None)
            om_hist = a[1] * om_n + (a[2] * prev[3] if a[2] else 0.0)
            om_dot = (a[0] * om + om_hist) / dt if stats["steps"] else 0.0
            travel += 0.5 * V * (ramp(t) + ramp(t + dt)) * dt
            Vn = V * ramp(t + dt)
            up = np.hstack([np.zeros((2, 1)), delta[:, :-1]])  # conveyor: slot j receives slot j - 1
            up2 = (np.hstack([np.zeros((2, 2)), prev[2][:, :-2]]) if a[2] else np.zeros_like(delta))
            hist_eta = (eta, vel, None if not a[2] else prev[0], None if not a[2] else prev[1])
            s = np.array([Vn, level, EPS, mu, travel, *a, dt])
            guess = predict(eta, vel, delta, prev, dt)
            if wheel is None:
                eta_new, delta_new, vel_new = self._step(g, local, hist_eta, delta, up, up2, om, om_dot, s, stats, t,
                                                         guess=guess, path=path)
            else:
                eta_new, delta_new, vel_new, om = self._step(g, local, hist_eta, delta, up, up2, om, om_dot, s,
                                                             stats, t, wheel=(*wheel, om_hist), guess=guess, path=path)
            prev = (eta, vel, delta, om_n, dt)
            eta, vel, delta, om_n = eta_new, vel_new, delta_new, om
            t += dt
            stats["steps"] += 1
            if self._step_edges is NODE_STEP:  # this step was solved with the touch-down at one slot
                (a_w, w_w), edge = self._edge(g, local[2], eta, s, None)[:2], None
                gap = self._free_gaps(g, local[2], eta, s)[0]
            else:  # the step's weights at its solution
                a_w, w_w, edge, gap = self._edge(g, local[2], eta, s, path, self._step_edges)
            if path is not None:
                path = (gap, None if edge is None or edge[0] is None else edge[0][:2])
            fl = self._fields(fields_fn, g, eta, vel, delta, up, up2, om, s, (a_w, w_w))
            weight = None
            if self._kinked and path is not None and self._step_edges is not NODE_STEP:  # the step's boundaries
                out, = local[1](*self._args(g, eta, vel, delta, up, up2, om, s, (a_w, w_w)))
                dw = kinks(out[6], out[7], mu, s[2], self._step_kinks, *self._located)[0]
                if np.any(dw):  # F: point values; the integrals (and the power, linear in w) with the kink weights
                    weight = (w_w + dw) / w_w
                    fl[3] = fl[3] * weight
            F, q = fl[0], fl[1]
            Fw = F if weight is None else F * weight
            contact = fl[7].ravel() < CONTACT_GAP
            if contact[0] or contact[-1]:
                raise SolverError(f"transient rolling: an end slot of the window is in contact at t = {t:.6g} s "
                                  "(the window is too small; raise window_margin)", status="WindowTooSmall",
                                  case=f"t = {t:.6g} s")
            state = np.where(~contact, 0, np.where(np.abs(fl[6].ravel()) > SLIP_SPEED, 2, 1))
            changes = 0 if state_prev is None else int(np.sum(state[1:] != state_prev[:-1]))
            state_prev = state
            record(hist, model, g, t, eta, vel, Fw, q, contact, state, changes, Vn, om, travel)
            if record_modal:
                hist.setdefault("eta", []).append(eta.copy())
                hist.setdefault("eta_rate", []).append(vel.copy())
            while pending and t >= pending[0]:
                snaps.append({"t_s": t, "x_m": q[0].tolist(), "pressure_vertical_Pa": (F[1] / self._area).tolist(),
                              "pressure_horizontal_Pa": (F[0] / self._area).tolist(),
                              "state": [("free", "stick", "slip")[i] for i in state]})
                pending.pop(0)
        elapsed = time.perf_counter() - t_start
        hist = {k: np.asarray(v) for k, v in hist.items()}
        settled, variation = settling(hist, 2 * half * 2 * math.pi / model.params.n_nodes / -om, o.settle_tol)
        status = "settled" if settled else "not settled"
        if profile is not None:
            status = f"road profile ({status} at the end)"
        if not settled and profile is None:
            warnings.warn(f"transient rolling has not settled by t = {T:.4g} s: the axle forces still vary by "
                          f"{variation:.3g} x F_z over the last window transit (tolerance {o.settle_tol:g}); "
                          "run longer", NotSettledWarning, stacklevel=2)
        fields = [np.asarray(f) for f in fl]  # the last step's fields
        method = "BDF2 (variable step)" if bdf2 else "implicit Euler"
        solver = {"method": f"{method}, conveyor step = one slot passage, semismooth chord Newton per step",
                  "scheme": o.scheme,
                  "status": status, "time_s": elapsed, "total_time_s": time.perf_counter() - start_all,
                  "steps": stats["steps"], "iterations": stats["iterations"],
                  "settle_variation": variation, "minimum_duration_s": t_min, "duration_s": t,
                  "window_points": J, "window_half_nodes": half, "refine": o.refine, "start": start,
                  "transitions": int(hist["transitions"].sum()), "smoothing_fallbacks": stats.get("fallbacks", 0),
                  "node_steps": stats.get("node_steps", 0),
                  "chord_iterations": stats.get("chord", 0), "edge_moves": stats.get("edge_moves", 0),
                  "kink_moves": stats.get("kink_moves", 0), "stick_slip": o.stick_slip, "lift_off": o.lift_off}
        if cleat is not None:
            solver.update(cleat_height_m=float(cleat[0]), cleat_length_m=float(cleat[1]), cleat_at_m=at)
        if wheel is not None:
            solver.update(drive_torque_Nm=wheel[1], I_wheel_kg_m2=wheel[0])
        r = RollingResult.build(model, g, eta, fields, d, V, float(-om), R_e, None if wheel else K, mu, self._D,
                                solver, o.refine, free_rolling=False, contact_gap=CONTACT_GAP, slip_speed=SLIP_SPEED,
                                weight=weight, rig=(self.rig, level))
        r.history = hist
        r.snapshots = snaps
        return r

    @property
    def _area(self) -> float:
        p = self.model.params
        return p.b * p.ds / self.options.refine

    def _args(self, g, eta, vel, delta, up, up2, om, s, coef=None):
        """The element kernels' arguments; ``coef`` = (a (3 x J), w (1 x J)) of :meth:`_edge`, else the step's
        weights s[5:8] at every slot and w = 1."""
        J = g.J
        z = (g.Tz @ eta).reshape(3, J)
        dz = ((g.Tdz @ eta) + (g.Tz @ vel) / om).reshape(3, J)  # Omega_z dz = Omega_z z_theta + z_t
        a, w = coef if coef is not None else (np.repeat(s[5:8, None], J, axis=1), np.ones((1, J)))
        return (g.theta[None, :], z, dz, delta, up, up2, np.full((1, J), om), a, w, s, self.model.p)

    def _fields(self, fields_fn, g, eta, vel, delta, up, up2, om, s, coef=None):
        return [np.asarray(a) for a in fields_fn(*self._args(g, eta, vel, delta, up, up2, om, s, coef))]

    def _free_gaps(self, g, free_gap, eta, s):
        """The free tips' (delta = 0) gaps on the road (J) and their z-derivatives (1 x 3 J); a function of eta
        and s only, so the last evaluation is reused at the same (eta, s) (exact: the same call)."""
        key = (eta.tobytes(), s.tobytes(), free_gap)
        for k, value in self._gap_memo:
            if k[0] == key[0] and k[1] == key[1] and k[2] is free_gap:
                return value
        gap, dgap = free_gap(g.theta, (g.Tz @ eta).reshape(3, g.J), s, self.model.p)
        return remember(self._gap_memo, key, (np.asarray(gap).ravel(), np.asarray(dgap)))

    def _edge(self, g, free_gap, eta, s, path, frozen=None):
        """Per-slot rate weights a (3 x J) and force weights w (1 x J) of the step, the located edge for the
        Jacobian (:func:`~.rolling_edge.conveyor_edge`) and the free tips' gaps at the step's end (the next
        step's path start). ``path`` None (``edge="node"``): the step's weights s[5:8] everywhere, w = 1;
        otherwise (free gaps at the step's start, (j, sigma) of the previous step's touch-down or None). The
        located edge below the smoothing EDGE_EPS only (as in the steady solver); ``frozen``: the edges' slots
        held (the step's Newton solve)."""
        J = g.J
        if path is None:
            return np.repeat(s[5:8, None], J, axis=1), np.ones((1, J)), None, None
        key = (eta.tobytes(), s.tobytes(), frozen)
        for k, value in self._edge_memo:
            if k[0] == key and k[1] is path and k[2] is free_gap:
                return value  # the same evaluation (its arrays are only read)
        a, w = np.repeat(s[5:8, None], J, axis=1), np.ones((1, J))
        gap, dgap = self._free_gaps(g, free_gap, eta, s)
        if s[2] > EDGE_EPS:
            out = a, w, None, gap
        else:
            out = (*conveyor_edge(a, w, gap, dgap.reshape(J, 3), g.Tz.reshape(3, J, -1), s[5:8], path, frozen), gap)
        return remember(self._edge_memo, (key, path, free_gap), out)  # compared by identity: held, not reused


    def _step(self, g, local, hist_eta, delta0, up, up2, om0, om_dot0, s, stats, t, wheel=None, guess=None,
              path=None):
        """One implicit step: Newton on [belt; normal; Coulomb (; wheel)] in [eta; delta_n; delta_t (; Omega_z)].
        ``hist_eta`` = (eta^n, eta'^n, eta^{n-1}, eta'^{n-1}) (the last two None for a one-step weight set);
        the weights a = s[5:8] give eta' = (a0 eta + a1 eta^n + a2 eta^{n-1}) / dt and eta'' likewise from
        eta'. ``wheel`` = (I_wheel, M, a1 Omega^n + a2 Omega^{n-1}): the spin is unknown and the wheel row
        I_wheel Omega_z' = -M + 2 pi R^2 k_theta (eta_rot + beta eta_rot') (drive torque M in the spin
        direction, forward rolling; the rim reaction of the sidewall's spring and damper) closes the system;
        otherwise Omega_z = ``om0`` and Omega_z' = ``om_dot0`` are given. ``guess``: the Newton start (eta,
        delta), else (eta^n + dt eta'^n, ``delta0``). ``path``: the located touch-down's (:meth:`_edge`).
        Returns eta, delta, eta' (and Omega_z with ``wheel``) at the end of the step."""
        model, o = self.model, self.options
        b, p = model.basis, model.params
        m, J = b.n_modes, g.J
        Mass = b.mass
        a0, a1, a2, dt = s[5], s[6], s[7], s[8]
        eta_n, vel_n, eta_m, vel_m = hist_eta
        eta_hist = a1 * eta_n + (a2 * eta_m if a2 else 0.0)
        vel_hist = a1 * vel_n + (a2 * vel_m if a2 else 0.0)
        Tz3, Tdz3 = g.Tz.reshape(3, J, m), g.Tdz.reshape(3, J, m)
        K_diag = np.diag(b.stiffness)
        n_x = m + 2 * J + (wheel is not None)
        if wheel is not None:
            I_w, M_drive, om_hist = wheel
            k_rim = 2 * math.pi * p.R**2 * p.k_theta
            rot = int(np.flatnonzero([mode.key == (0, "rotation") for mode, _ in b.columns])[0])

        def split(x):
            om = x[-1] if wheel is not None else om0
            return x[:m], x[m:m + 2 * J].reshape(2, J), om

        def operators(om, om_dot):
            A = K_diag + om * self._CD
            if self._L is not None:
                A = A - (1 - p.alpha) * om**2 * self._L
            return A, om * self._G1 + self._C, model.inflation_load + om**2 * self._f_omega - om_dot * self._f_euler

        fixed = None if wheel is not None else operators(om0, om_dot0)  # the spin is given: build them once

        def residual(x, s, jacobian):
            eta, delta, om = split(x)
            om_dot = (a0 * om + om_hist) / dt if wheel is not None else om_dot0
            A, Gc, load = fixed or operators(om, om_dot)
            vel = (a0 * eta + eta_hist) / dt
            a, w, edge, _ = self._edge(g, local[2], eta, s, paths[0], frozen[0])
            args = self._args(g, eta, vel, delta, up, up2, om, s, (a, w))
            if jacobian:
                out, jl = local[0](*args)
                jl = jl.reshape(8, J, N_LOCAL)
            else:
                out, = local[1](*args)
            found = []
            if kinked(s):  # the located stick/slip boundaries: weights w + dw on the contact integrals
                dw, found = kinks(out[6], out[7], s[3], s[2], held[0], *self._located)
                if found:
                    out, Qw = weigh_kinks(out, jl if jacobian else None, w, dw, 12)
            acc = (a0 * vel + vel_hist) / dt
            belt = Mass * acc + Gc @ vel + A @ eta - load - g.Tz.T @ out[2:5].ravel()
            if self._string is not None:  # the string sidewall's pull (no rate terms: massless, elastic)
                f_string, H_string = self._string(eta, jacobian)
                belt = belt + f_string
            parts = [belt, out[0], out[1]]
            if wheel is not None:
                parts.append([(I_w * om_dot + M_drive - k_rim * (eta[rot] + p.beta * vel[rot])) / p.R])
            r = np.concatenate(parts)
            if not jacobian:
                return r
            Dz3 = Tdz3 + Tz3 * (a0 / (dt * om))  # d(dz_eff)/d eta
            belt_static = (Mass * a0**2 / dt**2)[:, None] * np.eye(m) + Gc * (a0 / dt) + A
            if self._string is not None:
                belt_static = belt_static + H_string
            if edge is not None and edge[0] is not None:  # the touch-down's sigma moves with its own z_j
                j, _, da = edge[0]
                jl[:, j, 0:3] += np.outer(jl[:, j, 9], da)
            if edge is not None and edge[1] is not None:  # the weights' sigma with z_{j-1}, z_j: belt rows only
                j, dsig, dw = edge[1]
                dQ = Tz3[:, j].T @ (dw[0] * jl[2:5, j, 12]) + Tz3[:, j + 1].T @ (dw[1] * jl[2:5, j + 1, 12])
                belt_static = belt_static - np.outer(dQ, dsig)
            spin = None
            if wheel is not None:  # the spin column and the wheel row
                dz_om = -(g.Tz @ vel).reshape(3, J) / om**2  # d dz_eff / d Omega_z
                d_out_om = jl[:, :, 8] + sum(jl[:, :, 3 + c] * dz_om[c] for c in range(3))
                belt_om = self._G1 @ vel + self._CD @ eta - 2 * om * self._f_omega + (a0 / dt) * self._f_euler
                if self._L is not None:
                    belt_om = belt_om - 2 * (1 - p.alpha) * om * self._L @ eta
                w_eta = np.zeros(m)
                w_eta[rot] = -k_rim * (1 + p.beta * a0 / dt) / p.R
                spin = (belt_om, d_out_om, w_eta, I_w * a0 / dt / p.R)
            lu = CondensedLU(jl, Tz3, Dz3, belt_static, spin)
            if not found:
                return r, lu
            return r, LowRankLU(lu, conveyor_kink_pairs(found, jl, Tz3, Dz3, Qw, n_x, None if spin is None else spin[1]))

        def newton(x, s, tol, max_iter=o.max_iter):
            x, ok, self._lu = chord_newton(residual, x, s, tol, max_iter, self._lu, n_x, stats, o.verbose, t)
            return x, ok

        def done(x):
            eta, delta, om = split(x)
            out = (eta, delta, (a0 * eta + eta_hist) / dt)
            return out + (om,) if wheel is not None else out

        eta0 = eta_n + dt * vel_n if guess is None else guess[0]
        if guess is not None:
            delta0 = guess[1]
        start = np.concatenate([eta0, delta0.ravel()] + ([[om0]] if wheel is not None else []))

        def edges(x, s):
            """The located edges' slots at x (None: "node", or the smoothing above EDGE_EPS)."""
            e = None if paths[0] is None else self._edge(g, local[2], split(x)[0], s, paths[0])[2]
            return None if e is None else e[2]

        def kinked(s):
            return self._kinked and paths[0] is not None and s[2] <= EDGE_EPS

        def boundaries(x, s, keep=None):
            """The stick/slip boundaries at x (:func:`~.rolling_edge.kink_keys`; None: not located)."""
            if not kinked(s):
                return None
            eta, delta, om = split(x)
            a, w, _, _ = self._edge(g, local[2], eta, s, paths[0], frozen[0])
            out, = local[1](*self._args(g, eta, (a0 * eta + eta_hist) / dt, delta, up, up2, om, s, (a, w)))
            return kink_keys(out[6], out[7], s[3], s[2], keep, *self._located)

        paths = [path]  # the located edge's path (None: "node"; the last fallback below)
        # the located edges are held at their slots during each Newton solve (the residual is then smooth in
        # eta; their switching slot is a jump) and moved to where the solution puts them (an active-set loop)
        # (the stick/slip boundaries likewise, at their cells: held, moved, the steady solver's move_kinks)
        frozen = [edges(start, s)]
        # the last step's (steady in space; the Newton start, an extrapolation, is no state to classify stick on)
        held = [self._step_kinks if kinked(s) and self._step_kinks is not None else boundaries(start, s)]
        x, ok = newton(start, s, o.tol)
        for _ in range(EDGE_PASSES):
            now = edges(x, s) if ok else None
            now_kinks = boundaries(x, s, held[0]) if ok else None
            if not ok or (now == frozen[0] and now_kinks == held[0]):
                break
            move = "edge_moves" if now != frozen[0] else "kink_moves"
            stats[move] = stats.get(move, 0) + 1
            frozen[0], held[0] = now, now_kinks
            x, ok = newton(x, s, o.tol)
        if ok:
            self._step_edges, self._step_kinks = frozen[0], held[0]
            return done(x)
        # fallback: continuation in the complementarity smoothing from the same start (as the steady solver)
        # and, if that fails with the located edge, this one step with the touch-down at one slot ("node")
        for trial in ([path, None] if path is not None else [None]):
            paths[0], x, s = trial, start, s.copy()
            for eps in (10.0, 1.0, 1e-1, 1e-2, 1e-3, 1e-4, 1e-6, EPS):
                s[2] = eps
                frozen[0] = edges(x, s)
                held[0] = boundaries(x, s, self._step_kinks)
                x, ok = newton(x, s, o.tol if eps == EPS else max(o.tol, 1e-3 * eps), 4 * o.max_iter)
                if not ok:
                    break
            if ok:
                break
        else:
            raise SolverError(f"transient rolling: a step did not converge at t = {t:.6g} s (smoothing "
                              f"eps = {eps:g} N, {4 * o.max_iter} Newton iterations)", status="MaxIterations",
                              iterations=stats["iterations"], case=f"t = {t:.6g} s")
        stats["fallbacks"] = stats.get("fallbacks", 0) + 1
        self._step_edges, self._step_kinks = frozen[0], held[0]
        if paths[0] is None and path is not None:
            stats["node_steps"] = stats.get("node_steps", 0) + 1
            self._step_edges = NODE_STEP
        return done(x)


__all__ = ["bdf_weights", "TransientRollingOptions", "TransientRollingSolver", "NotSettledWarning", "cleat_profile"]
