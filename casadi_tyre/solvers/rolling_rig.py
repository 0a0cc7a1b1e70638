"""The test rig's road surface for steady and transient rolling (docs/MODEL.md 9.6): a flat track or a drum.

The steady rolling kernel (solvers/rolling_system.py) sees the road only through a rig object: the tread tip q
(axle frame, x forward, y up) in road coordinates (s, n) = (arc length along the surface, distance from the
surface along its normal), the force's components along the surface tangent and normal, and the tip's speed
along the surface ds/dt. The road material moves at ds/dt = -V (stick: the tip moves with the surface; the
slip speed is ds/dt + V). Gap and normal force are along n, Coulomb friction along the tangent; the forces
on the tyre stay in the axle frame (x, y), so F_x, F_z are the spindle forces.

- :class:`FlatTrack`: (s, n) = (x, y - level), tangent x, normal y: exactly the expressions of the flat
  track before the rig existed (the same CasADi graph, so the flat results are bit-identical).
- :class:`Drum`: the tyre on the outside of a drum of radius R_d, whose top is at ``level`` (so the
  deflection d is the overlap of the undeformed tyre circle and the drum along the line of centres) and
  whose centre is C = (0, level - R_d) below the axle. With (dx, dy) = q - C and r = |q - C|:
  n = r - R_d (computed as (dx^2 + h (h + 2 R_d)) / (r + R_d), h = y - level, free of cancellation at a large
  R_d), s = R_d atan2(dx, dy), normal nu = (dx, dy)/r, tangent tau = (dy, -dx)/r (towards +s), and
  ds/dt = R_d (Dq/Dt . tau) / r. Exact (no parabola); the flat track is its R_d -> infinity limit.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ..errors import ParameterError

#: the smallest drum, in tyre radii R_t (R + u_r0 + l_tread): test drums are 0.854 m and 1.707 m (ISO 28580,
#: SAE J1269) for tyres of 0.3-0.5 m
MIN_DRUM_RATIO = 2.0


class FlatTrack:
    """The flat track: road coordinates (x, y - level)."""

    name = "flat"
    radius = None

    def coordinates(self, q, level):
        """(s, n) of the point q (CasADi or numpy, rows x, y) on the road at height ``level``."""
        return q[0], q[1] - level

    def components(self, F, q, level):
        """(F_tau, F_nu): the components of F along the road's tangent and normal at q."""
        return F[0], F[1]

    def surface_rate(self, q, q_rate, level):
        """ds/dt of a point at q moving at q_rate."""
        return q_rate[0]

    def profile_slope(self, h, dh):
        """The slope, in the road's (tangent, normal) axes, of a profile n = h(s) on the surface with dh = dh/ds."""
        return dh

    def normal(self, q, level):
        """The unit normal (2 x n, numpy) of the road at q's foot."""
        q = np.asarray(q, dtype=float)
        return np.vstack([np.zeros(q.shape[1:]), np.ones(q.shape[1:])])

    def to_dict(self) -> dict:
        return {"rig": self.name, "drum_radius_m": None}


class Drum(FlatTrack):
    """The outside of a drum of radius ``radius`` (m) with its top at ``level``, centre (0, level - R_d)."""

    name = "drum"

    def __init__(self, radius: float):
        self.radius = float(radius)

    def _centred(self, q, level):
        h = q[1] - level
        dx, dy = q[0], h + self.radius
        sq = ca.sqrt if isinstance(dx, (ca.SX, ca.MX, ca.DM)) else np.sqrt
        return dx, dy, sq(dx**2 + dy**2), h

    def coordinates(self, q, level):
        dx, dy, r, h = self._centred(q, level)
        atan2 = ca.atan2 if isinstance(dx, (ca.SX, ca.MX, ca.DM)) else np.arctan2
        return self.radius * atan2(dx, dy), (dx**2 + h * (h + 2 * self.radius)) / (r + self.radius)

    def components(self, F, q, level):
        dx, dy, r, _ = self._centred(q, level)
        return (F[0] * dy - F[1] * dx) / r, (F[0] * dx + F[1] * dy) / r

    def surface_rate(self, q, q_rate, level):
        dx, dy, r, _ = self._centred(q, level)
        return self.radius * (q_rate[0] * dy - q_rate[1] * dx) / r**2

    def profile_slope(self, h, dh):
        # the profile's surface r = R_d + h at arc s = R_d phi: d/ds of its point is ((R_d + h)/R_d) tau + h' nu
        return dh * self.radius / (self.radius + h)

    def normal(self, q, level):
        dx, dy, r, _ = self._centred(np.asarray(q, dtype=float), level)
        return np.vstack([dx / r, dy / r])

    def to_dict(self) -> dict:
        return {"rig": self.name, "drum_radius_m": self.radius}


#: the largest drum (m): beyond it the drum is the flat track to round-off (R_d (drum - flat) is constant from
#: 1e3 m on, docs/MODEL.md 9.6) and |q - C|^2 would overflow near 1e154 m
MAX_DRUM_RADIUS = 1e6

RANGE = (f"a finite number >= {MIN_DRUM_RATIO:g} x the tyre radius R_t and <= {MAX_DRUM_RADIUS:g} m, or None for the "
         "flat track (test drums: 0.854 m, 1.707 m)")


def drum_radius_value(drum_radius) -> float | None:
    """``drum_radius`` as a float (None: the flat track); a value that is not a real number is a ParameterError
    (the range against the tyre radius is checked by :func:`rig_of`)."""
    if drum_radius is None:
        return None
    try:
        if isinstance(drum_radius, (bool, np.bool_)):
            raise TypeError
        return float(drum_radius)
    except (TypeError, ValueError):
        raise ParameterError(f"drum_radius = {drum_radius!r} is not a number; valid range is {RANGE}") from None


def rig_of(drum_radius: float | None, tyre_radius: float) -> FlatTrack:
    """The rig for ``drum_radius`` (m; None: the flat track), validated: a finite number of at least
    MIN_DRUM_RATIO x the tyre radius ``tyre_radius`` (m)."""
    if drum_radius is None:
        return FlatTrack()
    lo = MIN_DRUM_RATIO * tyre_radius
    R_d = drum_radius_value(drum_radius)
    if not math.isfinite(R_d) or not lo <= R_d <= MAX_DRUM_RADIUS:
        raise ParameterError(f"drum_radius = {drum_radius!r} m is out of range; valid range is a finite number "
                             f">= {lo:.6g} m ({MIN_DRUM_RATIO:g} x the tyre radius R_t = {tyre_radius:.6g} m) and "
                             f"<= {MAX_DRUM_RADIUS:g} m, or None for the flat track (test drums: 0.854 m, 1.707 m)")
    return Drum(R_d)


__all__ = ["FlatTrack", "Drum", "rig_of", "drum_radius_value", "MIN_DRUM_RATIO", "MAX_DRUM_RADIUS"]
