"""The located leading contact edge of the rolling solvers (``edge="located"``, docs/MODEL.md 9.4, 9.5): one
copy of its formulas for the steady solver (solvers/rolling.py, on the window points) and the transient's
conveyor (solvers/rolling_transient.py, along the elements' paths and in space at a step's end).

The touch-down theta* = theta_j + sigma dtheta is placed between the last free point j - 1 and the first point j
in contact by linear interpolation of the free tip's (delta = 0) gap; delta starts from 0 there (point j's rate
delta_j / (sigma dt), point j + 1's two-step stencil through the linear extension), and the contact integrals
cut point j's cell at theta* (weights w_j, w_{j+1}). The steady solver's stick/slip boundaries likewise
(``stick_slip``, ``kink_weights``): placed between two points on the stick-side excess mu F_n - |F_t|, their
cells' weights cut.
"""

from __future__ import annotations

import numpy as np

from ..errors import SolverError

#: smallest located touch-down distance behind the last free point, in window spacings (keeps 1/sigma finite)
EDGE_MIN = 1e-3
#: the located edge is used in the smoothing stages from this eps on (N)
EDGE_EPS = 1e-4
#: Newton solves of a smoothing stage that move the held located edge to the solution's point
EDGE_PASSES = 4
#: accepted range of a held edge's sigma (its residual extrapolated a little beyond the point's interval when
#: the solution's edge falls on a point, where the edge's switch leaves a jump of O(p'' dtheta^2); _move_edge)
SIGMA_HELD = (-0.25, 1.25)
#: a held stick/slip boundary's s is extrapolated within S_LIMIT (clamped beyond); a held solution is accepted
#: at most S_HELD beyond [0, 1] (move_kinks)
S_LIMIT, S_HELD = (-1.0, 2.0), 0.25


def touch_down(gap_before: np.ndarray, gap_after: np.ndarray, at: int | None = None, clamp: bool = True):
    """The located touch-down (``edge="located"``, docs/MODEL.md 9.4) on a path of points front to rear:
    ``gap_before[k]``, ``gap_after[k]`` are the free tip's (delta = 0) gap at the last free point j - 1 and at
    the first point j = k + 1 in contact, along the element's path (steady: the window points at one state;
    transient: slot j - 1 at the step's start, slot j at its end). The edge is the first j with
    gap_before > 0 >= gap_after, by linear interpolation of the gap at theta* = theta_j + sigma dtheta (sigma
    the fraction of the path's last spacing, or step, after the crossing). ``at``: the edge held at point j =
    ``at`` (a Newton solve with the edge frozen), sigma from the same interpolation, clamped to [EDGE_MIN, 1]
    when the gaps no longer bracket zero there (``clamp`` False: extrapolated, for the steady solver's
    division-free form). Returns (j, sigma, d sigma / d gap_before, d sigma / d gap_after), or None; a clamped
    sigma (at least EDGE_MIN, keeping 1/sigma finite) has no derivatives."""
    if at is None:
        front = np.nonzero((gap_before > 0) & (gap_after <= 0))[0]
        if not len(front):
            return None
        k = int(front[0])
    else:
        k = at - 1
    before, after = float(gap_before[k]), float(gap_after[k])
    span = before - after
    sigma = -after / span if span > 0 else 1.0
    if span <= 0 or (clamp and not EDGE_MIN <= sigma <= 1.0):
        return k + 1, min(max(sigma, EDGE_MIN), 1.0), 0.0, 0.0
    return k + 1, sigma, after / span**2, -before / span**2


def touch_down_rate(sigma: float):
    """Rate weights of the touch-down point j, D delta/Dt = delta_j / (sigma dt) (delta starts from 0 at
    theta*), and d a_0 / d sigma."""
    return (1.0 / sigma, 0.0, 0.0), -1.0 / sigma**2


def extended_stencil(coef, sigma: float):
    """Backward-difference weights of point j + 1 behind the touch-down with the two-step stencil ``coef`` =
    (a0, a1, a2): in place of the relaxed delta_{j-1} the linear extension of the contact's delta through 0 at
    theta*, delta_j (sigma - 1) / sigma (the stencil must not reach across the kink); and d a_1 / d sigma."""
    return (coef[0], extended_weight(coef, sigma)[0] / sigma, 0.0), coef[2] / sigma**2


def extended_weight(coef, sigma: float):
    """The weight of rho_j = delta_j / sigma in point j + 1's extended stencil (:func:`extended_stencil` times
    sigma: a1 sigma + a2 (sigma - 1), no division) and its sigma-derivative."""
    return coef[1] * sigma + coef[2] * (sigma - 1), coef[1] + coef[2]


def edge_weights(sigma: float):
    """Force weights (w_j, w_{j+1}) of the touch-down point and the one behind, and their sigma-derivatives:
    the midpoint rule with point j's cell cut at theta*, its extra length (sigma - 1/2) dtheta taken at the
    traction extrapolated linearly from j, j + 1 to theta*: exact for a linear traction, continuous when the
    edge passes a point (sigma 1 -> 0 at the next one)."""
    return (1 + (sigma - 0.5) * (1 + sigma), 1 - (sigma - 0.5) * sigma), (2 * sigma + 0.5, 0.5 - 2 * sigma)



def stick_slip(F_t: np.ndarray, F_n: np.ndarray, mu: float, tol: float, held=None):
    """The stick/slip boundaries located between two points (``edge="located"``, docs/MODEL.md 9.4) on one state's
    window forces ``F_t``, ``F_n`` (J, front to rear): a boundary lies between points j and j + 1 when j - 1, j
    stick (stick-side excess e = mu F_n - |F_t| > ``tol``) and j + 1, j + 2, j + 3 slip (e <= ``tol``), all in
    contact (F_n > ``tol``), or the reverse (slip -> stick, j - 2 .. j slip). (A slip zone of two points ending
    at the lift-off is left alone: its slip-side slope would be the lift-off cell's; corrected there, the
    free-rolling F_r at refine 4 moved 1.3 N away from its converged value.) It is where the stick-side excess, extended
    linearly from the two stick points to the first slip point (stick -> slip: e_j and mu F_n,j+1 - 2|F_t,j| +
    |F_t,j-1|), crosses 0: at theta_j - s dtheta, s in [0, 1]. Returns [(j, s, points, d s / d F_t, d s / d F_n)]
    with the derivatives at ``points`` (the three whose forces enter); a clamped s has none.

    ``held``: the boundaries held at their cells [(j, points[0])] (a Newton solve with them frozen,
    :func:`move_kinks`): not searched, s extrapolated beyond [0, 1] (within S_LIMIT), so the weights are smooth
    in the forces; the search's s is clamped."""
    e = mu * F_n - np.abs(F_t)
    sign = np.sign(F_t)
    if held is None:
        contact = F_n > tol
        stick = contact & (e > tol)
        slip = contact & ~stick
        # a third point on the slip side: the slip-side slope (j + 1, j + 2) must not reach into the lift-off's cell
        held = [(int(j), int(j) - 1) for j in  # stick -> slip
                np.nonzero(stick[:-4] & stick[1:-3] & slip[2:-2] & slip[3:-1] & slip[4:])[0] + 1]
        held += [(int(j), int(j)) for j in  # slip -> stick
                 np.nonzero(slip[:-4] & slip[1:-3] & slip[2:-2] & stick[3:-1] & stick[4:])[0] + 2]
        limit = (0.0, 1.0)
    else:
        limit = S_LIMIT
    out = []
    for j, first in held:
        if first == j - 1:  # stick -> slip
            a, b = e[j], mu * F_n[j + 1] - 2 * abs(F_t[j]) + abs(F_t[j - 1])  # s = 0, 1
            da = np.array([[0.0, 0.0], [-sign[j], mu], [0.0, 0.0]])
            db = np.array([[sign[j - 1], 0.0], [-2 * sign[j], 0.0], [0.0, mu]])
        else:
            a, b = mu * F_n[j] - 2 * abs(F_t[j + 1]) + abs(F_t[j + 2]), e[j + 1]
            da = np.array([[0.0, mu], [-2 * sign[j + 1], 0.0], [sign[j + 2], 0.0]])
            db = np.array([[0.0, 0.0], [-sign[j + 1], mu], [0.0, 0.0]])
        points = (first, first + 1, first + 2)
        span = a - b
        s = a / span if span != 0 else 0.5
        if span == 0 or not limit[0] <= s <= limit[1]:
            out.append((j, min(max(s, limit[0]), limit[1]), points, np.zeros(3), np.zeros(3)))
            continue
        ds = (-b * da + a * db) / span**2  # d s / d (F_t, F_n) at the three points
        out.append((j, s, points, ds[:, 0], ds[:, 1]))
    return out


def lift_offs(F_n: np.ndarray, tol: float, held=None):
    """The located lift-off (``lift_off="located"``, docs/MODEL.md 9.4) on one state's unweighted normal element
    forces ``F_n`` (J, front to rear): behind the last point L in contact (L - 1, L: F_n > ``tol``, F_n falling;
    L + 1, L + 2 free). The tread's tip leaves the road where its force kdelta + c Ddelta/Dt crosses 0 with a
    nonzero slope (delta > 0 there), so the traction (F_n, and F_t = mu F_n sliding) falls linearly to 0: the
    lift-off is where F_n extended linearly from L - 1, L crosses 0, theta_L + s dtheta, s = F_L / (F_{L-1} -
    F_L). Returns [(L, s, d s / d (F_{L-1}, F_L))]; the search's s is clamped to [0, 1] (a clamped s has no
    derivatives). ``held``: the lift-offs held at their points [L] (a Newton solve with them frozen,
    :func:`move_kinks`): not searched, s extrapolated (within S_LIMIT)."""
    if held is None:
        on = F_n > tol
        held = [int(L) for L in np.nonzero(on[:-3] & on[1:-2] & ~on[2:-1] & ~on[3:] & (F_n[:-3] > F_n[1:-2]))[0] + 1]
        limit = (0.0, 1.0)
    else:
        limit = S_LIMIT
    out = []
    for L in held:
        before, at = float(F_n[L - 1]), float(F_n[L])
        span = before - at
        s = at / span if span > 0 else limit[1]
        if span <= 0 or not limit[0] <= s <= limit[1]:
            out.append((L, min(max(s, limit[0]), limit[1]), np.zeros(2)))
        else:
            out.append((L, s, np.array([-at, before]) / span**2))
    return out


def lift_off_weights(s: float):
    """Force weights' changes of points L - 1, L (+k, -k), k = (s - 1/2)^2 / 2, for a traction falling linearly to 0
    at theta_L + s dtheta (a kink to zero): the midpoint rule integrates point L's cell to theta_L + dtheta / 2,
    the traction a (s - x) with a = F_{L-1} - F_L, and misses a (s - 1/2)^2 / 2 (s > 1/2: the part beyond; s < 1/2:
    the negative part it counted). Exact for a linear traction, continuous when the lift-off passes a point (s 1 ->
    0 at the next one: F_L (1 + 1/8) both ways). Returns (dw (4, L - 1 .. L + 2), d dw / d s)."""
    k = 0.5 * (s - 0.5) ** 2
    return np.array([k, -k, 0.0, 0.0]), np.array([1.0, -1.0, 0.0, 0.0]) * (s - 0.5)


def _located(F_t, F_n, mu, eps, held, slip, lift):
    """[(key, j, s, points, d s / d F_t, d s / d F_n, weights' change (4, j - 1 .. j + 2), its d / d s)] of the
    stick/slip boundaries (``slip``; key (j, first point)) and lift-offs (``lift``; key (L, -1)) inside the window."""
    J = len(F_t)
    found = []
    if slip:
        tol = max(100 * eps, 1e-7 * max(mu * float(F_n.max()), 1.0))  # N: a slipping element's excess, smoothed
        kept = None if held is None else [h for h in held if h[1] >= 0]
        for j, sig, points, ds_t, ds_n in stick_slip(F_t, F_n, mu, tol, kept):
            found.append(((j, points[0]), j, sig, points, ds_t, ds_n) + tuple(kink_weights(sig)))
    if lift:
        tol = max(100 * eps, 1e-7 * max(float(F_n.max()), 1.0))  # N: contact (F_n above the smoothed complementarity's)
        kept = None if held is None else [h[0] for h in held if h[1] < 0]
        for L, sig, ds in lift_offs(F_n, tol, kept):
            found.append(((L, -1), L, sig, (L - 1, L, L + 1), np.zeros(3), np.r_[ds, 0.0]) + tuple(lift_off_weights(sig)))
    return [f for f in found if f[1] - 1 >= 0 and f[1] + 2 < J]


def kinks(F_t: np.ndarray, F_n: np.ndarray, mu: float, eps: float, held=None, slip: bool = True, lift: bool = False):
    """The stick/slip boundaries (:func:`stick_slip`; ``slip``) and the lift-offs (:func:`lift_offs`; ``lift``) on the
    unweighted element forces ``F_t``, ``F_n`` (J) of one state (the steady solver's window points, the transient's
    slots at a step's end) and the changes of the force weights (1 x J) that cut their cells (:func:`kink_weights`,
    :func:`lift_off_weights`): (dw, [(j, d dw / d s (4, points j - 1 .. j + 2), s's points, d s / d F_t, d s / d F_n,
    s)]). ``eps``: the complementarity smoothing (N), which sets the stick and contact tolerances; ``held``: as
    :func:`stick_slip` (lift-offs: (L, -1))."""
    dw, found = np.zeros((1, len(F_t))), []
    for _, j, sig, points, ds_t, ds_n, k, dk in _located(F_t, F_n, mu, eps, held, slip, lift):
        dw[0, j - 1:j + 3] += k
        found.append((j, dk, points, ds_t, ds_n, sig))
    return dw, found


def kink_keys(F_t, F_n, mu, eps, keep=None, slip: bool = True, lift: bool = False):
    """The stick/slip boundaries [(j, first point)] and lift-offs [(L, -1)] the search (:func:`kinks`) finds on the
    forces; with ``keep`` (held ones), ``keep`` itself when as many are found and each held one lies in its cell
    (s in [0, 1]): where a boundary falls on a point both cells' extrapolations hold it (:func:`move_kinks`),
    and on the transient's conveyor the search alternated between them from step to step."""
    found = [f[0] for f in _located(F_t, F_n, mu, eps, None, slip, lift)]
    if keep is not None and len(keep) == len(found):
        places = [f[2] for f in _located(F_t, F_n, mu, eps, keep, slip, lift)]
        if len(places) == len(keep) and all(0.0 <= v <= 1.0 for v in places):
            return keep
    return found


def weigh_kinks(out, jl, w, dw, columns):
    """The kink weights on the contact integrals' rows out[2:6] (weighted by ``w`` in the kernel) and, if ``jl``
    is given, on their local Jacobian's first ``columns`` columns (not d / d w, which stays the unweighted
    value): (out, the unweighted rows Qw); ``jl`` in place."""
    Qw = out[2:6] / w
    out = out.copy()
    out[2:6] = Qw * (w + dw)
    if jl is not None:
        jl[2:6, :, :columns] *= ((w + dw) / w)[0][None, :, None]
    return out, Qw


def kink_belt_column(Tz3, Qw, j, dk):
    """d (belt residual) / d s of the boundary at j (m): the weights' change moves T^T Q of points j - 1 .. j + 2."""
    cut = slice(j - 1, j + 3)
    return -np.einsum("cjm,cj->m", Tz3[:, cut], Qw[:3, cut] * dk)


def conveyor_kink_pairs(found, jl, Tz3, Dz3, Qw, n_x, d_out_om=None):
    """The low-rank part of the transient's step Jacobian (solvers/rolling_linalg.py LowRankLU) from the located
    stick/slip boundaries ``found`` (:func:`kinks`): per boundary (u, v), u = d belt / d s (belt rows), v =
    d s / d x through F_tau, F_nu (the step kernel's rows 6, 7 of ``jl``, 8 x J x columns [z, dz, delta, Omega_z,
    ...]) at its three slots; ``Tz3``, ``Dz3`` (3, J, m): eta -> z, dz; ``d_out_om`` (8 x J): the rows'
    spin derivative of a torque-driven wheel (the last unknown), else None."""
    _, J, m = Tz3.shape
    pairs = []
    for j, dk, points, ds_t, ds_n, _ in found:
        v = np.zeros(n_x)
        for i, k in enumerate(points):
            for row, c in ((6, ds_t[i]), (7, ds_n[i])):
                v[:m] += c * (jl[row, k, 0:3] @ Tz3[:, k] + jl[row, k, 3:6] @ Dz3[:, k])
                v[[m + k, m + J + k]] += c * jl[row, k, 6:8]
                if d_out_om is not None:
                    v[-1] += c * d_out_om[row, k]
        pairs.append((np.r_[kink_belt_column(Tz3, Qw, j, dk), np.zeros(n_x - m)], v))
    return pairs


def move_kinks(system, x, par, passes, tried, case, stats):
    """After a stage solved with the stick/slip boundaries held at their cells (``system.held_kinks``, found at
    the stage's start): (x, par, solve again?). The held boundaries are the ones the search finds at the
    solution, each s in [0, 1]: done. Otherwise the boundaries the search finds are held and the stage solved
    again, unless they were tried in this stage: where a boundary falls on a point the two cells' stick-side
    extrapolations disagree by the excess's second difference (large next to the touch-down), the weights jump
    by k (a_L - a_R) when the held cell switches, and the iterates alternated between the two (at K = -0.149,
    d = 15 mm, 1000 Hz: line search failed, residual 0.055 N); the held solution extrapolated least beyond
    [0, 1] (within S_HELD) is then taken. Raises SolverError when there is none."""
    held = list(system.held_kinks or [])
    places = system.kink_places(x, par)
    worst = max((max(-s, s - 1.0, 0.0) for s in places), default=0.0)
    found = system.kink_keys(x, par, search=True)
    if found == held and worst == 0.0:
        return x, par, False
    tried[tuple(held)] = (worst, x, par.copy()) if worst <= S_HELD else None
    if tuple(found) not in tried and passes < EDGE_PASSES:
        system.held_kinks = found
        stats["kink_moves"] = stats.get("kink_moves", 0) + 1
        return x, par, True
    best = min(((v, k) for k, v in tried.items() if v is not None), default=None, key=lambda v: v[0][0])
    if best is None:
        raise SolverError(f"steady rolling: the located stick/slip boundaries did not settle at {case} (held at "
                          f"{held}, s = {places}; tried {sorted(tried)})", status="StickSlipNotSettled",
                          iterations=stats["iterations"], case=case)
    system.held_kinks = list(best[1])
    return best[0][1], best[0][2], False


def kink_weights(s: float):
    """Force weights' changes of points j - 1, j, j + 1, j + 2 (+k, -k, -k, +k) for a kink of the traction at
    theta_j - s dtheta (the stick/slip boundary), k = (s - 1/2)^2 / 2, and d k / d s. The midpoint rule of a
    piecewise linear traction with that kink (left slope from j - 1, j, right from j + 1, j + 2) is then exact;
    continuous when the kink passes a point (s 1 -> 0 at the next one: both give the same sum for a
    piecewise linear traction)."""
    k = 0.5 * (s - 0.5) ** 2
    return np.array([k, -k, -k, k]), np.array([1.0, -1.0, -1.0, 1.0]) * (s - 0.5)


def conveyor_edge(a, w, gap, dgap, Tz3, coef, path, frozen=None):
    """The located edge on the transient's conveyor (solvers/rolling_transient.py): ``a`` (3 x J), ``w``
    (1 x J) set in place, returned with the edge for the step Jacobian, ((j, sigma, d a_j0 / d z_j) of the
    touch-down or None, (j, d sigma / d eta, d (w_j, w_{j+1}) / d sigma) of the weights or None, the slots
    found). ``gap``, ``dgap`` (J, J x 3): the free tips' gaps at the step's end and their z-derivatives; ``Tz3``
    (3, J, m): eta -> z; ``coef``: the step's backward-difference weights; ``path`` = (free gaps at the step's
    start, (j, sigma) of the previous step's touch-down or None).

    - rate, along the elements' paths: the element now in slot j was in slot j - 1 at the step's start, so it
      touched down in this step if its free tip was above the road then and is on or below it now, sigma the
      fraction of the step after the crossing (linear in time). Its rate is delta_j / (sigma dt); the element
      that touched down in the previous step (now one slot behind that step's touch-down) takes BDF2's two-step
      stencil through the extension of its delta through 0 at its own touch-down (that step's sigma, a
      constant here). A step in which the edge moves back past a slot has no touch-down;
    - force weights w_j, w_{j+1}, in space at the step's end: the contact integrals at that instant, point j's
      cell cut at the edge between the last free slot and the first in contact (the steady solver's sigma on
      the free tips' gaps now; continuous when the edge passes a slot).
    Settled, both sigmas are the steady solver's (each step moves the elements one slot). ``frozen`` =
    (touch-down slot or None, weights' slot or None): the edges held there (sigma clamped, :func:`touch_down`),
    as in the step's Newton solve (the slots found are then not searched: None in the result); None: where
    they are found."""
    J = len(gap)
    gap_start, before = path
    if before is not None and coef[2] and before[0] + 1 < J:
        a[:, before[0] + 1] = extended_stencil(coef, before[1])[0]
    found = None
    if frozen is None:
        found = [touch_down(gap_start[:-1], gap[1:]), touch_down(gap[:-1], gap[1:])]
        found = frozen = tuple(None if e is None or e[0] + 1 >= J else e[0] for e in found)
    rate = None if frozen[0] is None else touch_down(gap_start[:-1], gap[1:], at=frozen[0])
    if rate is not None:
        j, sigma, _, d_after = rate
        a[:, j], d_a0 = touch_down_rate(sigma)
        rate = (j, sigma, d_a0 * d_after * dgap[j])
    space = None if frozen[1] is None else touch_down(gap[:-1], gap[1:], at=frozen[1])
    if space is not None:
        j, sigma, d_before, d_after = space
        (w[0, j], w[0, j + 1]), dw = edge_weights(sigma)
        space = (j, d_before * dgap[j - 1] @ Tz3[:, j - 1] + d_after * dgap[j] @ Tz3[:, j], dw)
    return a, w, (rate, space, found)


def move_edge(system, x, par, passes, tried, case, stats):
    """After a stage solved with the edge held at point j = par[6]: (x, par, solve again?). sigma in
    (EDGE_MIN, 1]: the solution's edge is there. Otherwise the edge is moved to the point the search finds
    and the stage solved again, unless that point was tried in this stage: when the solution's edge falls
    on a point, the switch between the two points leaves a jump of O(p'' dtheta^2) in the residual and
    neither has a root inside its interval; the held solution extrapolated least beyond its interval (within
    SIGMA_HELD, and not at |sigma| <= EDGE_MIN, where an undamped tread element's rows vanish identically and
    the solution is spurious) is then taken. Raises SolverError when there is none."""
    sigma = system.sigma(x, par)
    if EDGE_MIN < sigma <= 1.0:
        return x, par, False
    if SIGMA_HELD[0] <= sigma <= SIGMA_HELD[1] and abs(sigma) > EDGE_MIN:
        tried[int(par[6])] = (max(-sigma, sigma - 1.0), x, par.copy())
    else:
        tried.setdefault(int(par[6]), None)
    found = system.edge_point(x, par[:6].tolist() + [-1, 0])
    if found >= 0 and found not in tried and passes < EDGE_PASSES:
        x = system.hold(system.release(x, par), par, found)
        par[6], par[7] = found, 1
        stats["edge_moves"] = stats.get("edge_moves", 0) + 1
        return x, par, True
    best = min((v for v in tried.values() if v is not None), default=None, key=lambda v: v[0])
    if best is None:
        raise SolverError(f"steady rolling: the located edge did not settle at {case} (held at point "
                          f"{int(par[6])}, sigma = {sigma:.3g}; points tried {sorted(tried)})",
                          status="EdgeNotSettled", iterations=stats["iterations"], case=case)
    return best[1], best[2], False


__all__ = ["EDGE_EPS", "EDGE_MIN", "conveyor_edge", "conveyor_kink_pairs", "EDGE_PASSES", "SIGMA_HELD", "edge_weights", "extended_stencil", "extended_weight",
           "kink_belt_column", "kink_keys", "kink_weights", "kinks", "lift_off_weights", "lift_offs", "move_edge", "move_kinks", "S_HELD", "S_LIMIT", "stick_slip", "touch_down", "touch_down_rate", "weigh_kinks"]
