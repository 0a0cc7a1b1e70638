"""The event functions of the exact friction path (:mod:`.friction_path`) and their location in d.

Each element's state (free, stick, slip) ends at its event: touch-down (the free tip's gap reaches 0),
stick -> slip (the cone mu F_y - |F_x| reaches 0), slip -> stick (the slip rate sigma dX/dd reaches 0)
and lift-off (a slipping element's F_y reaches 0). An event is located on its function's values by
Illinois (regula falsi) in d, to the function's tolerance.
"""

from __future__ import annotations

import numpy as np

from ..errors import SolverError
from .friction_kernels import FREE, SLIP, STICK

#: Event tolerances: gap (m), forces relative to the largest element force, slip rate (dX/dd, -).
GAP_TOL = 1e-13
FORCE_RTOL = 1e-11
RATE_TOL = 1e-11
#: Iterations of one event's location (bisection off its zero, then Illinois).
MAX_LOCATE = 60
#: Event kind by element state (FREE, STICK, SLIP): 1 touch-down, 2 stick -> slip, 3 slip -> stick.
_KINDS = np.array([1, 2, 3])


class EventFunctions:
    """The per-element event functions of a path point; ``k_element``: an element's radial tread
    stiffness (N/m), which turns the gap tolerance into a force tolerance."""

    def __init__(self, k_element: float):
        self.k_element = k_element

    def all(self, pt, mode, sigma, mu, fscale):
        """:meth:`values` of point ``pt``, cached on it (by its version and the force scale)."""
        key = (getattr(pt, "version", None), fscale)
        cached = getattr(pt, "events", None)
        if cached is not None and key[0] is not None and cached[0][0] == key[0]:
            if cached[0][1] == fscale:
                return cached[1]
            if not (mode == SLIP).any():  # the force scale enters only the sticking elements' tolerance
                g, gr, tol, kind = cached[1]
                out = (g, gr, np.where(mode == STICK, FORCE_RTOL * fscale + 10 * self.k_element * GAP_TOL, tol), kind)
                pt.events = (key, out)
                return out
        out = self.values(pt, mode, sigma, mu, fscale)
        pt.events = (key, out)
        return out

    def one(self, pt, j, kind, mode, sigma, mu, fscale):
        """(value, rate, tolerance) of element j's event function of ``kind`` as :meth:`values`
        gives them (the same arithmetic on one element: touch-down and stick -> slip, whose kinds the
        state fixes), or (None, None, None) if j's most urgent event is not of that kind."""
        if kind == 1 and mode[j] == FREE:
            return float(pt.el["gap"][0, j]), float(pt.rate_gap[j]), GAP_TOL
        if kind == 2 and mode[j] == STICK:
            F0, F1 = pt.el["F"][:, j]
            r0, r1 = pt.rate_F[:, j]
            s0 = np.sign(F0)
            cone_rate = mu * r1 - (s0 if s0 != 0 else np.sign(r0)) * r0
            return float(mu * F1 - abs(F0)), float(cone_rate), FORCE_RTOL * fscale + 10 * self.k_element * GAP_TOL
        g, gr, tol, kinds = self.all(pt, mode, sigma, mu, fscale)
        return (g[j], gr[j], tol[j]) if kinds[j] == kind else (None, None, None)

    def values(self, pt, mode, sigma, mu, fscale):
        """Per element: (value, rate, tolerance, kind) of the event function that can end its state,
        the smallest (most urgent) per element. Kinds: 1 touch-down, 2 stick->slip, 3 slip->stick,
        4 lift-off, 0 none."""
        F, rF = pt.el["F"], pt.rate_F
        s0 = np.sign(F[0])
        cone = mu * F[1] - np.abs(F[0])
        cone_rate = mu * rF[1] - np.where(s0 != 0, s0, np.sign(rF[0])) * rF[0]
        ftol = FORCE_RTOL * fscale + 10 * self.k_element * GAP_TOL  # a tip GAP_TOL off the road: k GAP_TOL
        rate = sigma * pt.rate_X
        # by state (FREE, STICK, SLIP = 0, 1, 2): gap, cone and slip rate (its rate by secant: nan)
        g = np.choose(mode, (pt.el["gap"].ravel(), cone, rate))
        gr = np.choose(mode, (pt.rate_gap, cone_rate, np.full(len(mode), np.nan)))
        tol = np.array([GAP_TOL, ftol, RATE_TOL])[mode]
        kind = _KINDS[mode]
        # lift-off: slipping elements only; a sticking one whose F_y falls to 0 reaches the cone first
        # (mu F_y - |F_x| <= mu F_y), so its event is stick -> slip
        lift = (mode == SLIP) & (F[1] / ftol < rate / RATE_TOL)
        if lift.any():
            g, gr = np.where(lift, F[1], g), np.where(lift, rF[1], gr)
            tol, kind = np.where(lift, ftol, tol), np.where(lift, 4, kind)
        return g, gr, tol, kind


def locate(evaluate, i, a, b, due, stats):
    """The first event in (a, b] that b shows crossed, starting with element i: Illinois on its event
    function (a: not yet, b: past) to its tolerance; then again on any other element that is past its
    event there. Returns (point, forced): ``forced`` is an element to switch there although its event
    function is not past its tolerance (an event that follows a start on its zero, e.g. a cone
    function starting at 0 at touch-down, closer than the resolution of d)."""
    forced = -1
    while True:
        p, forced_i = _locate_one(evaluate, i, a, b, due, stats)
        g, _, tol, _, flagged = due(p)
        others = flagged & (g < -tol)
        others[i] = False
        if forced_i >= 0:
            forced = forced_i
        if not others.any():
            return p, forced
        ga = due(a)[0]
        frac = np.where(others, (ga - tol) / np.where(ga - g != 0, ga - g, 1), np.inf)
        i, b, forced = int(np.argmin(frac)), p, -1

def _locate_one(evaluate, i, a, b, due, stats):
    g_of = lambda p: due(p)[0][i]  # noqa: E731
    tol = due(a)[2][i]
    ga, gb = g_of(a), g_of(b)
    # a on the event's zero (moving away from it): bisect until the function is clearly positive
    for _ in range(MAX_LOCATE):
        if ga > tol:
            break
        if b.d - a.d <= 1e-14:
            return b, i
        p = evaluate(0.5 * (a.d + b.d), a)
        stats["locate_solves"] += 1
        gp = g_of(p)
        if gp > tol:
            a, ga = p, gp
        else:
            b, gb = p, gp
    side = 0
    for _ in range(MAX_LOCATE):
        d = (a.d * gb - b.d * ga) / (gb - ga) if gb != ga else 0.5 * (a.d + b.d)
        if not a.d < d < b.d:
            d = 0.5 * (a.d + b.d)
        p = evaluate(d, a)
        stats["locate_solves"] += 1
        gp = g_of(p)
        if abs(gp) <= tol:
            return p, -1
        if b.d - a.d <= 1e-15:
            return b, -1
        if gp > 0:
            a, ga = p, gp
            if side == 1:
                gb *= 0.5
            side = 1
        else:
            b, gb = p, gp
            if side == -1:
                ga *= 0.5
            side = -1
    raise SolverError("friction path: an event could not be located", status="EventNotLocated",
                      iterations=MAX_LOCATE, case=f"d in [{a.d:.9g}, {b.d:.9g}] m")
