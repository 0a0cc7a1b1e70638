"""Steady rolling on a flat track (or a drum: the rig, solvers/rolling_rig.py) solved directly, without time marching (docs/MODEL.md 9.4, 9.6; ROLLING.md 5).

In the fixed frame the steady state has d/dt = 0 and D/Dt = Omega_z d/dtheta. The unknowns are the modal
amplitudes eta, the deformation of each tread element in its own axes (delta_n, delta_t) at the points
of a window grid (front to rear, ``refine`` points per node spacing, finer than the modal node grid)
and, when the torque is imposed (free rolling: M = 0), the spin Omega_z. The equations:

- belt: (K + Omega_z C D_theta - (1 - alpha) m Omega^2 L) eta = f_inflation + F_Omega + T^T Q(eta, delta)
  [+ Phi^T Q_string(Phi eta)]. The string sidewall (model/sidewall.py, the static solvers' kernel) pulls
  each belt node towards the wheel centre with a force that depends only on the node's displacement
  (u_r, u_theta) relative to the rim it is tied to. The rim is a rigid body of revolution spinning with the
  belt, so that relative displacement is exactly the space-fixed field u(theta) of the fixed frame: in
  steady rolling the string forces are steady in space, the same function of eta as in the static
  problem. The strings are massless and elastic: no inertia, no damping, hence no material-rate or
  gyroscopic term (and no power: what material takes in entering a deformed region it returns leaving
  it). Their pull is central, so they pass no torque to the rim;
- tread: the material rates are upwind differences along the characteristics, second order by default
  (``scheme="bdf2"``, as the transient's), D delta/Dt = |Omega_z| (1.5 delta_j - 2 delta_{j-1} + 0.5 delta_{j-2})
  / dtheta_w, or first order (``"euler"``), |Omega_z| (delta_j - delta_{j-1}) / dtheta_w, with the inflow
  condition delta_{-1} = 0 (elements arrive relaxed); the tip rate Dq/Dt uses the analytic Dp/Dt of the belt (model/rolling.py), so only
  the small relaxation states are transported, not the tip's rigid motion at Omega R;
- leading contact edge (``edge``): "node" resolves the touch-down to one window point; "located" places it
  between the last free point and the first in contact on the free tip's gap, takes the first point's rate
  from there and cuts its cell in the contact integrals (``_System.edge_coefficients``), which makes R_e
  second order in the window spacing (docs/MODEL.md 9.4); "located" also places the stick/slip boundaries
  between points and cuts their cells in the contact integrals (``_System.kinks``: F_x(K) smooth);
- contact: min(F_y, k_e g) = 0 with the actual tip's gap g (no penetration, no tension, one of them zero);
- Coulomb: F_x = clip(F_x - r v, -mu F_y, mu F_y), v = Dq_x/Dt + V the slip velocity on the road (stick
  v = 0 inside the cone, slip F_x = -mu F_y sign v on it);
- drive torque (imposed-torque mode, free rolling M = 0): M = sum (q_x F_y - q_y F_x) = M_target, the
  moment of the road forces about the axle. [decision] Not the linear belt's rim-side value
  2 pi R^2 k_theta eta_rotation: the small-displacement torque balance of the belt omits the lever arm of
  the displacement (u x F), 1.8 N*m at F_z = 8.7 kN, which is 6 % of the rolling-resistance moment; with
  the contact-side torque the power balance closes (docs/MODEL.md 9.4). Both are reported.

This square, semismooth system (min/clip) is solved by Newton's method with a backtracking line search
on the residual norm, with the min/clip smoothed as 1/2 (a + b - sqrt((a - b)^2 + eps^2)) and eps
continued from 1 N down to 1e-9 N (the last stage is the exact complementarity to 1e-9 N). The start is
the static (mu = 0) solution at the same deflection; then continuation in the slip ratio when Newton
fails on a direct step. Imposed slip needs the effective rolling radius R_e = V / Omega_free, so a free-
rolling solve comes first (cached per deflection and speed).
"""

from __future__ import annotations

import math
import sys
import time
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..errors import ParameterError, SolverError
from ..lru import LRUDict
from ..model.kinematics import EXACT_STATIC_ONLY
from ..model.rolling import (centrifugal_load, centrifugal_matrix, d_theta, damping_matrix, rolling_tread_element,
                             rotation_column)
from ..model.tyre import TyreModel
from ..ring import sample_shapes
from .load_control import check_load, find_deflection
from .blas import single_threaded_blas
from .rolling_edge import EDGE_EPS, move_edge, move_kinks
from .rolling_rig import drum_radius_value, rig_of
from .rolling_system import StringBelt, _System
from .static import StaticSolver

#: largest accepted speed (m/s): 100 m/s = 360 km/h, the belt spins at ~330 rad/s
MAX_SPEED = 100.0
#: smoothing continuation of the complementarity functions (N)
EPS_SEQUENCE = (1.0, 1e-2, 1e-4, 1e-6, 1e-9)
#: an element is in contact when its tip is within this of the road (m)
CONTACT_GAP = 1e-8
#: an element in contact slips when its slip velocity exceeds this (m/s)
SLIP_SPEED = 1e-6


@dataclass(frozen=True)
class RollingOptions:
    """Build and run options of the steady rolling solver."""

    refine: int = 4  # window points per node spacing
    window_margin: float = 1.6  # window half width / geometric contact half width
    tol: float = 1e-6  # N, largest residual (force) at the end
    max_iter: int = 40  # Newton iterations per smoothing stage
    verbose: int = 0
    scheme: str = "bdf2"  # transport: "bdf2" (second-order upwind, default as in the transient) or "euler" (first order)
    # leading contact edge: "located" (sub-point, 9.4) or "node" (resolved to one point); None: "located" with
    # scheme "bdf2", "node" with "euler" (with first-order transport the located edge only removes the part of
    # the edge error that cancels the interior upwinding error, 9.4)
    edge: str | None = None
    # stick/slip boundary: "located" (between two points, cut cells in the contact integrals: F_x(K) smooth;
    # with edge "located" only, 9.4) or "node" (resolved to one point); None: "located" with the located edge
    # (the default, as in the transient), else "node"
    stick_slip: str | None = None
    # lift-off (trailing contact edge): "located" (where F_n extended linearly from the last two contact points
    # reaches 0, its cell cut in the contact integrals; with edge "located" only, 9.4) or "node" (default)
    lift_off: str = "node"
    # the rig: None, the flat track; a number, the radius (m) of a drum the tyre rolls on (solvers/rolling_rig.py,
    # validated there against the tyre radius when the solver is built)
    drum_radius: float | None = None

    def __post_init__(self):
        check_scheme(self.scheme)
        if self.edge is None:
            object.__setattr__(self, "edge", "located" if self.scheme == "bdf2" else "node")
        if self.edge not in EDGES:
            raise ParameterError(f"edge = {self.edge!r} is not valid; choose one of {', '.join(map(repr, EDGES))} "
                                 "(the touch-down resolved to one window point, or located between two)")
        if self.stick_slip is None:
            object.__setattr__(self, "stick_slip", self.edge)
        if self.stick_slip not in EDGES:
            raise ParameterError(f"stick_slip = {self.stick_slip!r} is not valid; choose one of "
                                 f"{', '.join(map(repr, EDGES))} (the boundary resolved to one point, or located between two)")
        if self.stick_slip == "located" and self.edge != "located":
            raise ParameterError(f"stick_slip = 'located' needs edge = 'located' (got edge = {self.edge!r})")
        if self.lift_off not in EDGES:
            raise ParameterError(f"lift_off = {self.lift_off!r} is not valid; choose one of "
                                 f"{', '.join(map(repr, EDGES))} (the lift-off resolved to one point, or located between two)")
        if self.lift_off == "located" and self.edge != "located":
            raise ParameterError(f"lift_off = 'located' needs edge = 'located' (got edge = {self.edge!r})")
        object.__setattr__(self, "drum_radius", drum_radius_value(self.drum_radius))
        if int(self.refine) != self.refine or not 1 <= self.refine <= 64:
            raise ParameterError(f"refine = {self.refine!r} is out of range; valid range is integers [1, 64]")
        if not 1.0 <= self.window_margin <= 5.0:
            raise ParameterError(f"window_margin = {self.window_margin!r} is out of range; valid range is [1, 5]")


#: upwind (backward-difference) weights of the material rate along a characteristic, D delta/Dt =
#: (c0 delta_j + c1 delta_{j-1} + c2 delta_{j-2}) / dt: first order (implicit Euler) and second order (BDF2)
SCHEMES = {"euler": (1.0, -1.0, 0.0), "bdf2": (1.5, -2.0, 0.5)}


#: treatments of the leading contact edge (touch-down): see _System.edge_coefficients
EDGES = ("node", "located")


def check_scheme(scheme: str) -> str:
    if scheme not in SCHEMES:
        raise ParameterError(f"scheme = {scheme!r} is not valid; choose one of {', '.join(map(repr, SCHEMES))} "
                             "(first- or second-order backward differences along the material paths)")
    return scheme


class _Grid:
    """Window points theta_j, front (theta > 0) to rear, and the node operators of eta there."""

    def __init__(self, model: TyreModel, half: int, refine: int):
        p = model.params
        self.half, self.refine = half, refine
        self.dtheta = 2 * math.pi / (p.n_nodes * refine)
        self.theta = half * refine * self.dtheta - self.dtheta * np.arange(2 * half * refine + 1)
        self.J = len(self.theta)
        s = sample_shapes(model.basis.modes, self.theta)
        beta, dbeta = (s.t - s.dr) / p.R, (s.dt - s.ddr) / p.R
        self.Tz = np.vstack([s.r, s.t, beta])  # [u_r; u_theta; beta] = Tz eta
        self.Tdz = np.vstack([s.dr, s.dt, dbeta])  # their theta-derivatives


class SteadyRollingSolver:
    """Builds (once per window) and solves the steady rolling problem of one :class:`TyreModel`."""

    def __init__(self, model: TyreModel, options: RollingOptions | None = None):
        if rotation_column(model.basis) is None:
            raise ParameterError("steady rolling needs the rotation mode (n = 0) in the mode selection")
        if model.exact:  # its ring operators and tread rates are those of the linear kinematics
            raise ParameterError(EXACT_STATIC_ONLY)
        self.model = model
        self.options = options or RollingOptions()
        p = model.params
        self.rig = rig_of(self.options.drum_radius, p.R + model.inflated.u_r0 + p.l_tread)  # flat track or drum
        self.kernel = rolling_tread_element(model.params.n_nodes * self.options.refine, model.tread)
        b = model.basis
        self._D = d_theta(b)
        self._CD = damping_matrix(b) @ self._D
        self._L = centrifugal_matrix(b) if model.params.alpha < 1 else None
        self._f_omega = centrifugal_load(b, 1.0)  # per (rad/s)^2
        self._functions: LRUDict = LRUDict(8)
        self._free: LRUDict = LRUDict(16)  # free-rolling solutions by (deflection, speed, mu)
        self._static = StaticSolver(model)
        self._last_edge = -1  # the located edge's point where the last Newton solve held it (-1: none)
        self._last_kinks = None  # the stick/slip boundaries where the last Newton solve held them

    # --- building ------------------------------------------------------------------------------------
    def _function(self, half: int, free: bool, edge: str | None = None):
        key = (half, free, edge or self.options.edge)
        return self._functions.get_or_build(key, lambda: self._build(_Grid(self.model, half, self.options.refine),
                                                                      free, key[2]))

    def _build(self, g: _Grid, free: bool, edge: str) -> "_System":
        return _System(self, g, free, edge, SCHEMES[self.options.scheme])

    # --- solving -------------------------------------------------------------------------------------
    def check_speed(self, speed: float) -> float:
        try:
            v = float(speed)
        except (TypeError, ValueError):
            v = math.nan
        if not math.isfinite(v) or v <= 0 or v > MAX_SPEED:
            raise ParameterError(f"speed = {speed!r} m/s is out of range; valid range is (0, {MAX_SPEED:g}] m/s "
                                 "(the road moves backwards at V > 0)")
        return v

    @staticmethod
    def check_slip(slip: float) -> float:
        try:
            k = float(slip)
        except (TypeError, ValueError):
            k = math.nan
        if not math.isfinite(k) or k <= -1 or k > 1:
            raise ParameterError(f"slip = {slip!r} is out of range; valid range is (-1, 1] "
                                 "(K = (Omega R_e - V)/V; -1 is the locked wheel, not a rolling state)")
        return k

    def solve(self, deflection: float, speed: float, slip: float | None = None, torque: float | None = None,
              mu: float | None = None):
        """Steady rolling at deflection ``deflection`` (m) and speed ``speed`` (m/s), with the slip ratio
        ``slip`` imposed, or the drive torque ``torque`` (N*m, positive in the spin direction); neither:
        free rolling (torque 0). Returns a :class:`~casadi_tyre.results.RollingResult`."""
        from ..results import RollingResult

        model = self.model
        d = model.check_deflection(deflection)
        V = self.check_speed(speed)
        mu = model.params.mu if mu is None else float(mu)
        if not math.isfinite(mu) or mu <= 0 or mu > 5:
            raise ParameterError(f"mu = {mu!r} is out of range for rolling; valid range is (0, 5] (with mu = 0 the "
                                 "road passes no tangential force, so the spin and the slip ratio are undetermined)")
        if slip is not None and torque is not None:
            raise ParameterError("give the slip ratio or the drive torque, not both")
        if slip is not None:
            slip = self.check_slip(slip)
        if torque is not None:
            try:
                torque = float(torque)
            except (TypeError, ValueError):
                torque = math.nan
            if not math.isfinite(torque):
                raise ParameterError(f"torque must be a finite number of N*m, got {torque!r}")
        if d == 0:
            raise ParameterError("deflection = 0 m: the tyre only touches the road; valid range for rolling is "
                                 f"(0, {model.max_deflection_text}] m")
        start = time.perf_counter()
        stats = {"iterations": 0, "stages": 0}
        half = model.window_half_width(d, self.options.window_margin)
        with single_threaded_blas():  # a few hundred unknowns: BLAS threads only contend (superlu)
            while True:
                free_x, R_e = self._free_rolling(half, d, V, mu, stats)
                if slip is None and not torque:
                    x, omega_z, fun_free = free_x, free_x[-1], True
                    par = self._par(V, omega_z, 0.0, d, mu)
                elif slip is not None:
                    omega_z = -V * (1 + slip) / R_e
                    x, par = self._imposed_spin(half, free_x, d, V, mu, R_e, slip, stats)
                    fun_free = False
                else:
                    x, par = self._imposed_torque(half, free_x, d, V, mu, torque, stats)
                    omega_z, fun_free = x[-1], True
                par[6] = self._last_edge  # the located edge where the last solve held it
                system = self._function(half, fun_free)
                system.held_kinks = self._last_kinks  # and the stick/slip boundaries
                grid = system.grid
                problem = self._window_problem(system, x, par, d)
                if not problem:
                    break
                new = min(int(math.ceil(1.4 * half / 4)) * 4, (model.params.n_nodes - 1) // 2)
                if new == half:
                    raise SolverError(f"steady rolling: {problem} and the window covers the belt", case=f"d = {d} m")
                half = new
        elapsed = time.perf_counter() - start
        model.check_string_domain(x[:model.basis.n_modes], where="in steady rolling")
        solver = {"method": "semismooth Newton (smoothed min/clip, eps -> 1e-9 N)", "status": "converged",
                  "iterations": stats["iterations"], "time_s": elapsed, "window_points": grid.J,
                  "smoothing_stages": stats["stages"], "refine": self.options.refine, "window_half_nodes": half,
                  "edge_moves": stats.get("edge_moves", 0),
                  "kink_moves": stats.get("kink_moves", 0), "scheme": self.options.scheme, "edge": self.options.edge,
                  "stick_slip": self.options.stick_slip, "lift_off": self.options.lift_off}
        fields, weight = system.fields(x, par)
        eta = x[:model.basis.n_modes]
        return RollingResult.build(model, grid, eta, fields, d, V, float(-omega_z), R_e, slip, mu,
                                   self._D, solver, self.options.refine, free_rolling=slip is None and not torque,
                                   contact_gap=CONTACT_GAP, slip_speed=SLIP_SPEED, weight=weight,
                                   rig=(self.rig, par[3]))

    def solve_load(self, load: float, speed: float, slip: float | None = None, torque: float | None = None,
                   mu: float | None = None, rtol: float = 1e-5):
        """Steady rolling at vertical load ``load`` (N): the deflection is found by a secant method on
        log F_z(log d), started from the static (mu = 0) load-deflection curve, to ``rtol``; result as
        :meth:`solve`, with ``solver["deflection_iterations"]`` (rolling solves)."""
        model = self.model
        F = check_load(load)
        self.check_speed(speed)

        def static(d):
            r = self._static.solve(d, mu=0.0)
            return r.vertical_load_N, r

        def rolling(d):
            r = self.solve(d, speed, slip, torque, mu)
            return r.vertical_load_N, r

        # the static (mu = 0) load-deflection curve gives the start (cheap solves); rolling then corrects it
        try:
            d, _, _ = find_deflection(static, F, 0.02, model.max_deflection, 1e-3, model.max_deflection_text)
        except ParameterError:  # beyond the static range: rolling at the largest deflection decides
            d = model.max_deflection
        d, r, k = find_deflection(rolling, F, d, model.max_deflection, rtol, model.max_deflection_text,
                                  "rolling solves")
        r.solver["deflection_iterations"] = k
        return r

    def _par(self, V, omega_z, torque, d, mu, eps=EPS_SEQUENCE[0], edge=-1) -> np.ndarray:
        """[V, Omega_z, M_target, road level, eps, mu, the located edge's point (held there; -1: searched),
        1 if x holds rho_j = delta_j / sigma at that point (the Newton unknown), 0 if delta_j]."""
        return np.array([V, omega_z, torque, self.model.road_level(d), eps, mu, edge, 0], dtype=float)

    def _free_rolling(self, half, d, V, mu, stats):
        """Free rolling (M = 0) at (d, V): the solution vector (with Omega_z last) and R_e = V / Omega."""
        key = (half, d, V, mu)
        if key not in self._free:
            x0 = self._initial_guess(half, d, V)
            x = self._newton(half, True, x0, self._par(V, x0[-1], 0.0, d, mu), stats,
                             f"free rolling d = {d} m, V = {V} m/s")
            self._free[key] = (x, -V / x[-1], self._last_edge, self._last_kinks)
        x, R_e, self._last_edge, self._last_kinks = self._free[key]
        return x, R_e

    def _imposed_spin(self, half, free_x, d, V, mu, R_e, slip, stats):
        """Imposed Omega = V (1 + K) / R_e, continued in K from free rolling (steps halved on failure)."""
        def par(k):
            return self._par(V, -V * (1 + k) / R_e, 0.0, d, mu)

        x = self._continue(half, False, free_x[:-1], slip, par, stats, "slip")
        return x, par(slip)

    def _imposed_torque(self, half, free_x, d, V, mu, torque, stats):
        """Imposed drive torque, continued from free rolling (M = 0). A torque beyond the friction limit
        mu F_z R_t has no steady state (the wheel spins up or locks): ParameterError."""
        system = self._function(half, True)
        system.held_kinks = self._last_kinks  # of the free rolling solve (_free_rolling)
        fields, weight = system.fields(free_x, self._par(V, free_x[-1], 0.0, d, mu))
        F_z = float(np.sum(fields[0][1] * (1.0 if weight is None else weight)))
        p = self.model.params
        limit = mu * F_z * (p.R + self.model.inflated.u_r0 + p.l_tread)
        if abs(torque) > limit:
            raise ParameterError(f"torque = {torque:g} N*m is out of range; valid range at this load is "
                                 f"[-{limit:.6g}, {limit:.6g}] N*m (mu F_z R_t: beyond it no steady rolling exists, "
                                 "the wheel spins up or locks)")

        def par(m):
            return self._par(V, free_x[-1], m, d, mu)

        x = self._continue(half, True, free_x, torque, par, stats, "torque")
        return x, par(torque)

    def _continue(self, half, free, x, target, par, stats, name):
        """Newton solves from 0 to ``target`` of the continuation parameter (first one full step; a
        failed step is halved, a successful one doubles the next)."""
        x = np.array(x, dtype=float)
        now, step = 0.0, target
        while True:
            nxt = now + step if abs(target - now) > abs(step) else target
            try:
                x = self._newton(half, free, x, par(nxt), stats, f"{name} {nxt:.6g}")
            except SolverError:
                step /= 2
                if abs(step) < 1e-4 * max(abs(target), 1e-12):
                    raise
                continue
            now = nxt
            if now == target:
                return x
            step = (target - now) if abs(step) * 2 > abs(target - now) else 2 * step

    def _initial_guess(self, half, d, V) -> np.ndarray:
        """The static (mu = 0) solution at the same deflection; each window element compressed onto the
        road without shear; Omega_z from the loaded radius estimate R_t - d / 3."""
        model, p = self.model, self.model.params
        static = self._static.solve(d, mu=0.0)
        eta = static.eta
        grid = self._function(half, True).grid
        theta = grid.theta
        z = (grid.Tz @ eta).reshape(3, -1)
        tread = model.mapped(model.tread, grid.J)(theta[None, :], z, np.zeros((3, grid.J)), np.zeros((2, grid.J)),
                                                  np.zeros((2, grid.J)), model.p)
        tip, n = np.asarray(tread[3]), np.asarray(tread[4])
        lift = np.maximum(-self.rig.coordinates(tip, model.road_level(d))[1], 0.0)
        t = np.array([-n[1], n[0]])
        nu = self.rig.normal(tip, model.road_level(d))  # the tip is lifted along the road's normal
        dn, dt = lift * (nu[0] * n[0] + nu[1] * n[1]), lift * (nu[0] * t[0] + nu[1] * t[1])
        R_t = p.R + model.inflated.u_r0 + p.l_tread
        return np.concatenate([eta, dn, dt, [-V / (R_t - d / 3)]])

    def _newton(self, half, free, x0, par, stats, case) -> np.ndarray:
        """Newton with backtracking on |residual|_2 through the smoothing stages; raises SolverError.
        The located edge enters from eps = EDGE_EPS on (the stages before use "node"): with a smoothed
        complementarity the relaxed elements ahead of the edge carry a little force, and the located
        rate delta_j / (sigma dtheta) of a point the edge has just passed would then jump."""
        x = np.array(x0, dtype=float)
        par = par.copy()
        par[6:8] = -1, 0  # x holds delta
        opts = self.options
        stages = [(k, eps, 0) for k, eps in enumerate(EPS_SEQUENCE)]
        tried, tried_kinks = {}, {}  # the held edge's points, the held stick/slip boundaries tried in this stage
        while stages:
            k, eps, passes = stages.pop(0)
            system = self._function(half, free, "node" if eps > EDGE_EPS else None)
            par[4] = eps
            last = k == len(EPS_SEQUENCE) - 1
            tol = opts.tol if last else max(opts.tol, 1e-3 * eps)
            if system.located and par[6] < 0:  # hold the edge where x puts it; unknown rho_j there
                j = system.edge_point(x, par)
                x, par[6], par[7] = system.hold(x, par, j), j, j >= 0
            if system.kinked and passes == 0:  # hold the stick/slip boundaries where x puts them (move_kinks)
                system.held_kinks = system.kink_keys(x, par, search=True)
            for it in range(opts.max_iter + 1):
                r, A = system.residual(x, par, jacobian=True)
                norm = float(np.abs(r).max())
                if opts.verbose:
                    print(f"  {case}: eps {eps:g} N, iteration {it}, residual {norm:.3e} N", file=sys.stderr)
                if norm <= tol:
                    break
                if it == opts.max_iter:
                    raise SolverError(f"steady rolling did not converge at {case}: residual {norm:.3e} N after "
                                      f"{opts.max_iter} Newton iterations (smoothing eps = {eps:g} N)",
                                      status="MaxIterations", iterations=stats["iterations"], case=case)
                with warnings.catch_warnings():  # an exactly singular factor: reported below
                    warnings.simplefilter("ignore", sla.LinAlgWarning)
                    lu = sla.lu_factor(A, check_finite=False) if np.all(np.isfinite(A)) else None
                if lu is None or not np.all(np.isfinite(lu[0])) or not np.all(np.diag(lu[0])):
                    raise SolverError(f"steady rolling: singular Jacobian at {case}", status="Singular",
                                      iterations=stats["iterations"], case=case)
                dx = sla.lu_solve(lu, -r, check_finite=False)
                stats["iterations"] += 1
                r2, step = float(r @ r), 1.0
                while step > 1e-6:
                    trial = x + step * dx
                    if not free or trial[-1] < 0:
                        rt = system.residual(trial, par)
                        if np.all(np.isfinite(rt)) and float(rt @ rt) <= (1 - 1e-4 * step) * r2:
                            x = trial
                            break
                    step *= 0.5
                else:
                    raise SolverError(f"steady rolling: line search failed at {case} (residual {norm:.3e} N, "
                                      f"eps = {eps:g} N)", status="LineSearchFailed",
                                      iterations=stats["iterations"], case=case)
            stats["stages"] += 1
            if system.located and par[7]:  # is the held edge where the solution puts it?
                x, par, again = move_edge(system, x, par, passes, tried, case, stats)
                if again:
                    stages.insert(0, (k, eps, passes + 1))
            if system.kinked and not (stages and stages[0][2]):  # are the held boundaries the solution's?
                x, par, again = move_kinks(system, x, par, passes, tried_kinks, case, stats)
                if again:
                    stages.insert(0, (k, eps, passes + 1))
            if not stages or stages[0][2] == 0:
                tried, tried_kinks = {}, {}
        self._last_edge = int(par[6])
        self._last_kinks = system.held_kinks if system.kinked else None
        return system.release(x, par)

    def _window_problem(self, system, x, par, d) -> str:
        """Why the window is too small ("" if it is not): an end element in contact, or a free tip outside
        the window below the road."""
        model = self.model
        grid = system.grid
        gap = system.fields(x, par)[0][7].ravel()
        if gap[0] < 10 * CONTACT_GAP or gap[-1] < 10 * CONTACT_GAP:
            return "an end element of the window is in contact"
        n = model.params.n_nodes
        inside = np.arange(-grid.half, grid.half + 1) % n
        outside = np.setdiff1d(np.arange(n), inside)
        tips = model.free_tips(x[:model.basis.n_modes], outside)
        if np.any(self.rig.coordinates(tips, model.road_level(d))[1] < 0):
            return "a free tread tip outside the window is below the road"
        return ""


__all__ = ["RollingOptions", "SteadyRollingSolver", "StringBelt", "MAX_SPEED", "SCHEMES", "check_scheme"]
