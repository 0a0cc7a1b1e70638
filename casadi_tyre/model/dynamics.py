"""Hybrid dynamics of one tread element: contact modes, tip motion, switching indicators, transitions.

MODEL.md sections 4-5. The tread force law itself is :func:`tread.tread_element`; this module only adds
what the transient needs on top of it. Per element the state is the contact point X_c (m), the
relaxation deformation out of contact (delta_n, delta_t in element axes, m) and a discrete mode:

    FREE (0): out of contact; the deformation relaxes, K delta + C d(delta)/dt = 0; no force.
    STICK (1): tip on the road, X_c fixed.
    SLIP_FWD (2) / SLIP_BWD (3): tip on the road sliding with sign(dX_c/dt) = +1 / -1, the force on the
        cone F_t = -s mu F_n, which with the damping terms is a first-order ODE for X_c.
        Frictionless contact (mu = 0) uses SLIP_FWD.

Indicators (two per element) are positive while the mode is valid and cross zero downwards at a
switch: touch-down (gap), lift-off (F_n), stick -> slip (mu F_n - |F_t|), slip -> stick (s dX_c/dt).
Small offsets make every indicator strictly positive right after the transition that armed it.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..parameters import Parameters
from .road import Road
from .symbols import N_P, ParameterView
from .tread import belt_load, belt_point, element_coefficients, kelvin_voigt, tread_element, unit_tangential

FREE, STICK, SLIP_FWD, SLIP_BWD = 0.0, 1.0, 2.0, 3.0
#: the counted transitions, in the order of :func:`transition_counts` and of the state's event slots
EVENT_TYPES = ("touch_down", "lift_off", "stick_to_slip", "slip_to_stick")
#: indicator offsets: gap (m), force (N), slip velocity (m/s)
EPS_GAP, EPS_FORCE, EPS_SLIP = 1e-12, 1e-8, 1e-10


def is_mode(mode, value):
    """Discrete modes are stored as floats; compare with a tolerance, never with ==."""
    return ca.fabs(mode - value) < 0.5


def transition_counts(old_mode, new_mode):
    """Numbers of (touch-down, lift-off, stick -> slip, slip -> stick) transitions between the element
    modes ``old_mode`` and ``new_mode`` (same shape), in the order of :data:`EVENT_TYPES`.

    numpy arrays give a numpy array of 4 floats; CasADi expressions (SX/MX/DM) give a 4 x 1 expression
    of the same counts, so the integrator's transition Function and the stepper count alike.
    """
    symbolic = isinstance(old_mode, (ca.SX, ca.MX, ca.DM)) or isinstance(new_mode, (ca.SX, ca.MX, ca.DM))
    if symbolic:
        def flag(mode, value):
            return is_mode(mode, value)

        def total(x):
            return ca.sum1(ca.vec(x))
    else:
        def flag(mode, value):
            return (np.abs(np.asarray(mode) - value) < 0.5).astype(float)

        def total(x):
            return np.sum(x)
    was_free, now_free = flag(old_mode, FREE), flag(new_mode, FREE)
    was_stick, now_stick = flag(old_mode, STICK), flag(new_mode, STICK)
    # flags are 0/1: products are logical ands, 1 - f is the negation
    counts = [total(was_free * (1 - now_free)),
              total((1 - was_free) * now_free),
              total(was_stick * (1 - now_free) * (1 - now_stick)),
              total((1 - was_free) * (1 - was_stick) * now_stick)]
    return ca.vertcat(*counts) if symbolic else np.array(counts, dtype=float)


@dataclass(frozen=True)
class StateLayout:
    """Where each part lives in the transient state of a window of ``n`` elements on ``m`` modes:

        [eta (m), eta_dot (m), X (n), delta_n (n), delta_t (n), mode (n), events (4), t (1)]

    eta: modal amplitudes (m); eta_dot their rates; X contact points (m); delta_n, delta_t relaxation
    deformations (m); mode the element modes (FREE, STICK, SLIP_FWD, SLIP_BWD); events the counts of
    :data:`EVENT_TYPES`; t the time (s; the state carries it so that the DAE is autonomous).
    Every attribute is a slice (``t`` an index), valid for numpy arrays (also 2-D histories, states
    along axis 0) and CasADi vectors alike.
    """

    m: int
    n: int

    @property
    def eta(self) -> slice:
        return slice(0, self.m)

    @property
    def eta_dot(self) -> slice:
        return slice(self.m, 2 * self.m)

    def _element(self, k: int) -> slice:
        start = 2 * self.m + k * self.n
        return slice(start, start + self.n)

    @property
    def X(self) -> slice:
        return self._element(0)

    @property
    def delta_n(self) -> slice:
        return self._element(1)

    @property
    def delta_t(self) -> slice:
        return self._element(2)

    @property
    def mode(self) -> slice:
        return self._element(3)

    @property
    def events(self) -> slice:
        start = 2 * self.m + 4 * self.n
        return slice(start, start + len(EVENT_TYPES))

    @property
    def t(self) -> int:
        return self.size - 1

    @property
    def size(self) -> int:
        return 2 * self.m + 4 * self.n + len(EVENT_TYPES) + 1

    def split(self, x):
        """(eta, eta_dot, X, delta_n, delta_t, mode) of a state vector."""
        return x[self.eta], x[self.eta_dot], x[self.X], x[self.delta_n], x[self.delta_t], x[self.mode]


def tread_is_undamped(params: Parameters) -> bool:
    return params.c_tread_r == 0.0 and params.c_tread_t == 0.0


class ElementDynamics:
    """CasADi kernels of one element's hybrid dynamics; built once per structure (node count, road,
    damped or not), the parameter values are the kernels' last input ``p``.

    Common inputs: ``theta`` (rad), ``z`` = [u_r, u_theta, beta] and ``zdot`` of the belt node,
    ``X`` contact point (m), ``dfree`` relaxation deformation [delta_n, delta_t] (m), ``mode``,
    ``level`` flat-road height (m) and ``level_rate`` its rate (m/s), ``mu`` friction coefficient,
    ``p`` the parameter vector (:mod:`casadi_tyre.model.symbols`).
    """

    inputs = ["theta", "z", "zdot", "X", "dfree", "mode", "level", "level_rate", "mu", "p"]

    def __init__(self, n_nodes: int, road: Road | None = None, undamped: bool = False):
        self.road = road or Road()
        self.undamped = undamped
        kernel = tread_element(n_nodes)
        sx = {k: ca.SX.sym(k, n) for k, n in zip(self.inputs, (1, 3, 3, 1, 2, 1, 1, 1, 1, N_P))}
        theta, z, zdot, X, dfree, mode = (sx[k] for k in self.inputs[:6])
        level, level_rate, mu, p = sx["level"], sx["level_rate"], sx["mu"], sx["p"]
        params = ParameterView(p, n_nodes)
        k_r, k_t, c_r, c_t = element_coefficients(params)

        def tread(*args):  # the tread kernel at this element's parameters
            return kernel(*args, p)

        def road_point(x):
            return ca.vertcat(x, self.road.height(x, level))

        slope = self.road.slope(X)
        tangent_x = ca.vertcat(1, slope)  # d c / d X on the road
        norm = ca.sqrt(1 + slope**2)
        nu, tau = ca.vertcat(-slope, 1) / norm, tangent_x / norm

        # free tip, and the element's axes (the tread kernel with zero deformation)
        zero2 = ca.SX.zeros(2)
        out0 = tread(theta, z, zdot, zero2, zero2)
        tip, normal = out0[3], out0[4]
        tangent = unit_tangential(theta + z[2])

        # --- contact: tip on the road ---------------------------------------------------------
        X_c = X
        if self.undamped:  # massless, undamped, frictionless tip: X_c solves F_t(X_c) = 0 (algebraic)
            residual = self._elastic_tangential_force(kernel)
            for _ in range(4):  # Newton; exact after one step on a flat road (F_t is linear in X_c)
                ft, dft = residual(X_c, theta, z, level, p)
                X_c = X_c - ft / dft
            slope = self.road.slope(X_c)
            norm = ca.sqrt(1 + slope**2)
            nu, tau, tangent_x = ca.vertcat(-slope, 1) / norm, ca.vertcat(1, slope) / norm, ca.vertcat(1, slope)
        c = road_point(X_c)
        cdot0 = ca.vertcat(0, level_rate)  # the rising road carries the tip
        F0 = tread(theta, z, zdot, c, cdot0)[0]
        G = tread(theta, z, zdot, c, cdot0 + tangent_x)[0] - F0  # F is affine in dX_c/dt: F = F0 + Xdot G
        s = ca.if_else(is_mode(mode, SLIP_BWD), -1.0, 1.0)
        direction = tau + s * mu * nu
        slip_rate = -ca.dot(F0, direction) / ca.dot(G, direction)
        sliding = ca.logic_or(is_mode(mode, SLIP_FWD), is_mode(mode, SLIP_BWD))
        Xdot = ca.if_else(sliding, 0.0 if self.undamped else slip_rate, 0.0)
        F_contact = F0 + Xdot * G

        # --- free: relaxation ------------------------------------------------------------------
        free = is_mode(mode, FREE)
        if self.undamped:
            c_free = tip
            dfree_dot = ca.SX.zeros(2)
        else:
            c_free = tip + dfree[0] * normal + dfree[1] * tangent
            dfree_dot = ca.vertcat(-k_r / c_r * dfree[0], -k_t / c_t * dfree[1])
        gap = c_free[1] - self.road.height(c_free[0], level)

        point = ca.if_else(free, c_free, c)
        F = ca.if_else(free, ca.SX.zeros(2), F_contact)
        e_r, e_t, r = belt_point(params, theta, z)
        Q = belt_load(F, e_r, e_t, point - r)
        Fn, Ft = ca.dot(F, nu), ca.dot(F, tau)
        # elastic energy of the element; out of contact its relaxing deformation still stores energy
        E_free = kelvin_voigt(params, normal, tangent, dfree, ca.SX.zeros(2))[1] if not self.undamped else 0.0
        E = ca.if_else(free, E_free, tread(theta, z, zdot, c, cdot0)[2])

        stick = is_mode(mode, STICK)
        ind_contact = ca.if_else(free, gap + EPS_GAP, Fn + EPS_FORCE)
        ind_friction = ca.if_else(stick, mu * Fn - ca.fabs(Ft) + EPS_FORCE,
                                  ca.if_else(ca.logic_and(sliding, mu > 0), s * Xdot + EPS_SLIP, 1.0))
        ind = ca.vertcat(ind_contact, ind_friction)
        if self.undamped:
            ind = ca.vertcat(ind_contact, 1.0)
        # an indicator within a tenth of its offset of zero counts as fired at an event (simultaneous
        # crossings); the offsets keep freshly armed indicators above these thresholds
        ind_tol = 0.1 * ca.vertcat(ca.if_else(free, EPS_GAP, EPS_FORCE),
                                   ca.if_else(stick, EPS_FORCE, ca.if_else(sliding, EPS_SLIP, 0.0)))

        args = [sx[k] for k in self.inputs]
        self.rates = ca.Function(
            "element_rates", args,
            [point, F, Q, ca.if_else(free, 0.0, Xdot), ca.if_else(free, dfree_dot, ca.SX.zeros(2)), ind, ind_tol,
             Fn, Ft, E],
            self.inputs, ["c", "F", "Q", "Xdot", "dfree_dot", "ind", "ind_tol", "Fn", "Ft", "E"],
        )

        # --- transitions -------------------------------------------------------------------------
        # touch-down: contact at the tip's x; stick if the stick force lies in the cone, else slip
        X_td = c_free[0]
        c_td = road_point(X_td)
        F_td = tread(theta, z, zdot, c_td, cdot0)[0]
        s_td = self.road.slope(X_td)
        Fn_td = (F_td[1] - s_td * F_td[0]) / ca.sqrt(1 + s_td**2)
        Ft_td = (F_td[0] + s_td * F_td[1]) / ca.sqrt(1 + s_td**2)
        slip_dir_td = ca.if_else(Ft_td > 0, SLIP_BWD, SLIP_FWD)  # friction opposes sliding
        mode_td = ca.if_else(mu == 0, SLIP_FWD, ca.if_else(ca.fabs(Ft_td) <= mu * Fn_td, STICK, slip_dir_td))
        # lift-off: keep the current deformation, in element axes
        delta = point - tip
        dfree_lo = ca.vertcat(ca.dot(delta, normal), ca.dot(delta, tangent))
        if self.undamped:
            dfree_lo = ca.SX.zeros(2)
        # stick -> slip against the tangential force; slip -> stick unless the stick force leaves the cone
        F_st = tread(theta, z, zdot, c, cdot0)[0]
        Fn_st, Ft_st = ca.dot(F_st, nu), ca.dot(F_st, tau)
        mode_stick_or_slip = ca.if_else(ca.fabs(Ft_st) <= mu * Fn_st, STICK,
                                        ca.if_else(Ft_st > 0, SLIP_BWD, SLIP_FWD))
        fire = ca.SX.sym("fire", 2)  # which of the two indicators fired (the integrator's index, or <= 0)
        lift = fire[0] > 0.5
        switch = fire[1] > 0.5
        new_mode = ca.if_else(
            free, ca.if_else(lift, mode_td, mode),
            ca.if_else(lift, FREE,
                       ca.if_else(switch, ca.if_else(stick, ca.if_else(Ft > 0, SLIP_BWD, SLIP_FWD),
                                                     mode_stick_or_slip), mode)))
        new_X = ca.if_else(ca.logic_and(free, lift), X_td, X_c)
        new_dfree = ca.if_else(ca.logic_and(ca.logic_not(free), lift), dfree_lo, dfree)
        self.transition = ca.Function("element_transition", args + [fire], [new_X, new_dfree, new_mode],
                                      self.inputs + ["fire"], ["X_new", "dfree_new", "mode_new"])

    def _elastic_tangential_force(self, tread) -> ca.Function:
        """(X, theta, z, level, p) -> (F_t, dF_t/dX) of the elastic tread force with the tip on the road at X."""
        x, theta, z, level = ca.SX.sym("x"), ca.SX.sym("theta"), ca.SX.sym("z", 3), ca.SX.sym("level")
        p = ca.SX.sym("p", N_P)
        c = ca.vertcat(x, self.road.height(x, level))
        F = tread(theta, z, ca.SX.zeros(3), c, ca.SX.zeros(2), p)[0]
        slope = self.road.slope(x)
        ft = (F[0] + slope * F[1]) / ca.sqrt(1 + slope**2)
        return ca.Function("ft", [x, theta, z, level, p], [ft, ca.jacobian(ft, x)])
