"""Load control: the axle deflection that carries a given vertical load, for static and rolling solves.

The load grows with the deflection like a power, F_z ~ d^gamma (gamma = 1 for a rigid-ring brush, about
1.1-1.4 for the flexible ring), so the deflection is found by a secant method on log F_z(log d): the
exponent is taken from the last two points (1.3 to start, kept in [0.5, 3]), which converges in 3-5
solves where a secant on F_z(d) needs more near the first touch.
"""

from __future__ import annotations

import math
from typing import Callable

from ..errors import ParameterError, SolverError

#: the exponent of the first step, before two points give their own
GAMMA_START = 1.3
#: solves allowed per search
MAX_SOLVES = 20


def check_load(load) -> float:
    """The load as a float > 0, or a ParameterError naming it and its range."""
    try:
        F = float(load)
    except (TypeError, ValueError):
        F = math.nan
    if not math.isfinite(F) or F <= 0:
        raise ParameterError(f"load = {load!r} N is out of range; valid range is F_z > 0 N")
    return F


def find_deflection(evaluate: Callable[[float], tuple[float, object]], load: float, d_start: float, d_max: float,
                    rtol: float, d_max_text: str, what: str = "static solves"):
    """(deflection, result) with ``evaluate(d) = (F_z(d), result)`` within ``rtol`` of ``load``.

    The search stays in (0, d_max]; a load above F_z(d_max) is a ParameterError naming the range, and no
    convergence in :data:`MAX_SOLVES` solves a SolverError."""
    d, prev = min(d_start, d_max), None
    for k in range(1, MAX_SOLVES + 1):
        F_d, result = evaluate(d)
        if abs(F_d - load) <= rtol * load:
            return d, result, k
        if d >= d_max and F_d < load:
            raise ParameterError(f"load = {load:g} N is out of range; valid range is (0, {F_d:.6g}] N (the load "
                                 f"at the largest deflection, {d_max_text} m)")
        gamma = GAMMA_START
        if prev is not None and prev[0] != d and prev[1] > 0 and F_d > 0:
            gamma = min(max(math.log(F_d / prev[1]) / math.log(d / prev[0]), 0.5), 3.0)
        prev = (d, F_d)
        d = min(d * (load / F_d) ** (1 / gamma), d_max) if F_d > 0 else min(2 * d, d_max)
    raise SolverError(f"no deflection found for load = {load:g} N in {MAX_SOLVES} {what} (last d = {d:.6g} m)",
                      status="LoadNotFound", iterations=MAX_SOLVES, case=f"load = {load:g} N")
