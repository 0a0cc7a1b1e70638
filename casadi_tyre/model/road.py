"""Road surface under the tyre (MODEL.md section 4).

The road height is Y_road(X) = -(R + u_r0 + l_tread) + d + h(X): d = 0 is the first touch of the
inflated tyre, d > 0 raises the road by d. ``h`` is a profile (m) given as a CasADi Function of X (m);
the flat road has h = 0. Solvers only ever call :meth:`Road.height`. Also the rounded cleat profile of
transient rolling (:func:`cleat_profile`, on the road-material coordinate) and its validated position.
"""

from __future__ import annotations

import math

import casadi as ca

from ..errors import ParameterError


class Road:
    """A road profile h(X) (m), flat unless a CasADi Function ``profile: X -> h`` is given."""

    def __init__(self, profile: ca.Function | None = None, name: str | None = None):
        if profile is not None:
            if not isinstance(profile, ca.Function) or profile.n_in() != 1 or profile.n_out() != 1:
                raise ParameterError("road profile must be a casadi.Function of one input X (m) and one output h (m)")
            if profile.size1_in(0) * profile.size2_in(0) != 1 or profile.size1_out(0) * profile.size2_out(0) != 1:
                raise ParameterError("road profile must map a scalar X (m) to a scalar h (m)")
        self.profile = profile
        self.name = name or ("flat" if profile is None else profile.name())

    @property
    def is_flat(self) -> bool:
        return self.profile is None

    @property
    def key(self) -> str:
        """What identifies the road in built functions: "flat" or the profile's serialisation."""
        return "flat" if self.profile is None else self.profile.serialize()

    def _mapped(self, fn: ca.Function, X):
        """Apply a scalar Function elementwise to a column or row of X (MX, SX or DM)."""
        shape = X.shape
        row = ca.reshape(X, 1, X.numel())
        return ca.reshape(fn.map(X.numel())(row), *shape)

    def height(self, X, level):
        """Road height Y (m) at X (m); ``level`` is the flat-road height -(R + u_r0 + l_tread) + d."""
        if self.profile is None:
            return level + 0 * X
        return level + self._mapped(self.profile, X)

    def _derivative(self, order: int) -> ca.Function:
        X = ca.SX.sym("X")
        h = self.profile(X)
        for _ in range(order):
            h = ca.gradient(h, X)
        return ca.Function(f"road_d{order}", [X], [h])

    def slope(self, X):
        """dh/dX (-) at X; zero for the flat road."""
        return 0 * X if self.profile is None else self._mapped(self._derivative(1), X)

    def curvature(self, X):
        """d2h/dX2 (1/m) at X; zero for the flat road."""
        return 0 * X if self.profile is None else self._mapped(self._derivative(2), X)

    def __repr__(self) -> str:
        return f"Road({self.name})"


def cleat_position(value) -> float:
    """The road travel (m) before the cleat centre reaches the contact centre, validated: [0, 100] m."""
    try:
        at = float(value)
    except (TypeError, ValueError):
        at = math.nan
    if not 0.0 <= at <= 100.0:  # also NaN
        raise ParameterError(f"cleat_at = {value!r} m is out of range; valid range is [0, 100] m (road travel before "
                             "the cleat centre reaches the contact centre)")
    return at


def cleat_profile(height: float, length: float, position: float, edge: float = 5e-3,
                  max_height: float | None = None) -> ca.Function:
    """A rounded rectangular cleat h(xi) (m) on the road-material coordinate xi (m): height ``height``,
    length ``length`` (at half height) centred at ``position``, edges rounded over ~``edge`` (tanh steps,
    h = H/2 [tanh((xi - a)/w) - tanh((xi - b)/w)], w = edge / 2; the rectangle as edge -> 0).
    ``max_height``: the tyre's deflection range (a taller cleat: ParameterError)."""
    H, L, w = float(height), float(length), float(edge)
    if not math.isfinite(H) or H <= 0 or (max_height is not None and H > max_height):
        top = "inf" if max_height is None else f"{max_height:.6g}"
        raise ParameterError(f"cleat height = {height!r} m is out of range; valid range is (0, {top}] m (what is left "
                             "of the tyre's deflection range above the axle deflection)")
    if not math.isfinite(L) or L <= 0:
        raise ParameterError(f"cleat length = {length!r} m is out of range; valid range is L > 0 m")
    if not math.isfinite(w) or w <= 0 or w > L:
        raise ParameterError(f"cleat edge = {edge!r} m is out of range; valid range is (0, {L:g}] m (the length)")
    xi = ca.SX.sym("xi")
    a, b, half = position - L / 2, position + L / 2, w / 2
    h = 0.5 * H * (ca.tanh((xi - a) / half) - ca.tanh((xi - b) / half))
    return ca.Function("cleat", [xi], [h])
