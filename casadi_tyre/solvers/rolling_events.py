"""Touch-down located inside the step of transient rolling (solvers/rolling_transient.py; issue 11, item 2).

A conveyor step moves every tread element one slot. An element that is free at t_n and in contact at
t_{n+1} touched the road at some t* = t_n + phi dt inside the step. Without locating t*, its material rate
D delta/Dt = (delta^{n+1} - delta^n)/dt spreads the deformation that builds up after t* over the whole step:
the damper force at touch-down (C_r v_pen, C_t v_rel) is low by the fraction phi and the stick anchor is
set as if the tip had stuck since t_n, off by phi dt times the slip velocity of the free tip. Each element
carries that anchor error through the contact, so F_x converges at first order in the step.

The event is located on the free tip's gap, linear in time between the element's gap at t_n and its
free-tip gap at t_{n+1} (the tip with the element's relaxed deformation delta^n, at the predicted belt
state): phi = g_n / (g_n - g_{n+1}). Its rate weights then start at the event:

- first step in contact: implicit Euler over the contact part of the step, rate = (delta^{n+1} - delta*) /
  ((1 - phi) dt), with delta* = delta^n (a free element's deformation stays relaxed, F = 0);
- second step: implicit Euler over the whole step (the BDF2 stencil would reach back across t*, where
  delta(t) has a kink: an O(1) rate error);
- later steps: the scheme's own weights.

So each element's entry costs O(dt^2) in its deformation instead of O(dt). [decision] Lift-off and the
stick/slip transitions are not located: the element forces are continuous there (F_n -> 0 at lift-off,
F_t = mu F_n at the slip boundary), so placing them to one slot leaves no first-order force error.
"""

from __future__ import annotations

import numpy as np

#: shortest contact part of a touch-down step (fraction of the step) used in the Euler weight: an event in
#: the last 2 % of the step leaves delta^{n+1} ~ (1 - phi) dt v, ill-determined relative to its rate
MIN_CONTACT_FRACTION = 0.02


def touchdown_fractions(gap_n: np.ndarray, free_n: np.ndarray, gap_free: np.ndarray) -> np.ndarray:
    """Fraction phi of the step before touch-down for the element arriving at each slot (NaN: no touch-down
    in this step). ``gap_n``, ``free_n``: gap and free flag per slot at t_n; ``gap_free``: the free tip's gap
    per slot at t_{n+1}. The element at slot j came from slot j - 1 (slot 0: a new, free element)."""
    g0 = np.concatenate([[np.inf], gap_n[:-1]])
    was_free = np.concatenate([[True], free_n[:-1]])
    phi = np.full(gap_free.shape, np.nan)
    hit = was_free & (gap_free <= 0) & np.isfinite(g0)
    phi[hit] = np.clip(g0[hit] / (g0[hit] - gap_free[hit]), 0.0, 1.0 - MIN_CONTACT_FRACTION)
    return phi


def rate_weights(a: tuple[float, float, float], phi: np.ndarray, entered: np.ndarray) -> np.ndarray:
    """Per-slot weights (3, J) of D delta/Dt = (w0 delta + w1 delta_up + w2 delta_up2) / dt: the scheme's
    ``a`` everywhere; (1, -1, 0) / (1 - phi) for a touch-down in this step; (1, -1, 0) where the element
    touched down in the previous step (``entered``, per slot at t_n: it is now one slot further)."""
    w = np.tile(np.asarray(a, dtype=float)[:, None], (1, phi.size))
    second = np.concatenate([[False], entered[:-1]])
    w[:, second] = np.array([[1.0], [-1.0], [0.0]])
    now = np.isfinite(phi)
    w[:, now] = np.array([[1.0], [-1.0], [0.0]]) / (1.0 - phi[now])
    return w


EDGE_SHARE = __import__("os").environ.get("EDGE_SHARE", "1") == "1"


def edge_shares(gap_free: np.ndarray) -> np.ndarray:
    """Each element's share of its contact cell (J): 1, except at a leading edge (slot j's free tip below
    the road, slot j - 1's above), where the cell reaches from the edge, located by linear interpolation
    of the free tip's gap between the two slots, to the middle between slots j and j + 1: 1/2 + lambda."""
    share = np.ones(gap_free.size)
    ahead = np.concatenate([[-np.inf], gap_free[:-1]])
    lead = (gap_free <= 0) & (ahead > 0)
    share[lead] = 0.5 + -gap_free[lead] / (ahead[lead] - gap_free[lead])
    return share


__all__ = ["edge_shares", "touchdown_fractions", "rate_weights", "MIN_CONTACT_FRACTION"]
