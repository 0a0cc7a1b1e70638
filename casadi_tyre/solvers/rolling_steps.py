"""Time stepping of transient rolling (solvers/rolling_transient.py, docs/MODEL.md 9.5): the step scheduled on
the rotation angle, the variable-step BDF weights, the Newton start from the two previous steps, the speed ramp,
the settling criterion and the history recorded per step."""

from __future__ import annotations

import sys

import numpy as np

from ..model.rolling import rim_force, rim_torque

#: the history recorded per step (arrays in RollingResult.history)
HISTORY = ("t_s", "vertical_load_N", "longitudinal_force_N", "wheel_torque_Nm", "axle_vertical_N",
           "axle_longitudinal_N", "rim_torque_Nm", "speed_m_s", "spin_rad_s", "road_travel_m", "n_contact", "n_slip",
           "transitions", "belt_contact_torque_Nm", "rim_torque_damped_Nm")


def record(hist, model, g, t, eta, vel, F, q, contact, state, changes, Vn, om, travel):
    """Append one step's values to ``hist`` (lists by HISTORY): ``F`` the slots' forces as the contact integrals
    weigh them, ``q`` the tips, ``contact``, ``state`` (0 free, 1 stick, 2 slip) per slot, ``changes`` the
    state transitions, the speed ``Vn``, spin ``om`` (Omega_z) and road travel at the step's end ``t``."""
    J = g.J
    # the sidewall's pull on the rim: the linear foundation's n = 1 closed form, or every string
    rim = rim_force(model.basis, eta) if model.string is None else model.wheel_force(eta)
    zb = (g.Tz @ eta).reshape(3, J)
    e_r = np.array([np.sin(g.theta), -np.cos(g.theta)])
    e_t = np.array([np.cos(g.theta), np.sin(g.theta)])
    r_b = (model.params.R + zb[0]) * e_r + zb[1] * e_t
    # torque of the tread forces on the belt as the linear belt carries it (lever R, plus the moments)
    belt_torque = float(np.sum(model.params.R * np.sum(F * e_t, 0) + (q[0] - r_b[0]) * F[1]
                               - (q[1] - r_b[1]) * F[0]))
    for k, v in (("t_s", t), ("vertical_load_N", F[1].sum()), ("longitudinal_force_N", F[0].sum()),
                 ("wheel_torque_Nm", float(np.sum(q[0] * F[1] - q[1] * F[0]))),
                 ("axle_vertical_N", rim[1]), ("axle_longitudinal_N", rim[0]),
                 ("rim_torque_Nm", -rim_torque(model.basis, eta)), ("speed_m_s", Vn),
                 ("spin_rad_s", -om), ("road_travel_m", travel), ("n_contact", int(contact.sum())), ("n_slip", int((state == 2).sum())),
                 ("transitions", changes), ("belt_contact_torque_Nm", belt_torque),
                 ("rim_torque_damped_Nm", -rim_torque(model.basis, eta + model.params.beta * vel))):
        hist[k].append(float(v))


def bdf_weights(dt: float, dt_prev: float | None) -> tuple[float, float, float]:
    """Backward-difference weights (a0, a1, a2) of y'(t_{n+1}) ~ (a0 y_{n+1} + a1 y_n + a2 y_{n-1}) / dt for the
    step dt after a step dt_prev: variable-step BDF2, exact for quadratics; implicit Euler (1, -1, 0) when
    dt_prev is None (the first step, or scheme "euler")."""
    if dt_prev is None:
        return 1.0, -1.0, 0.0
    w = dt / dt_prev
    return (1 + 2 * w) / (1 + w), -(1 + w), w * w / (1 + w)


def schedule(dtheta, t, spin_of):
    """Step dt and spin Omega_z at its end such that the rotation over the step is one slot,
    dt (Omega(t) + Omega(t + dt)) / 2 = dtheta (trapezoidal in the angle; fixed point, exact at constant spin)."""
    w0 = spin_of(t)
    dt = dtheta / w0
    for _ in range(3):
        dt = 2 * dtheta / (w0 + spin_of(t + dt))
    return dt, -spin_of(t + dt)


def predict(eta, vel, delta, prev, dt):
    """Newton start of the next step from the two previous ones: eta from the quadratic through
    eta^{n-1}, eta^n with slope eta'^n at t_n, the slot fields delta linearly extrapolated in time
    (in steady rolling they stand still in the fixed frame). None on the first step."""
    if prev is None:
        return None
    h = prev[4]
    curv = (prev[0] - eta + h * vel) / h**2
    return eta + dt * vel + dt**2 * curv, delta + (dt / h) * (delta - prev[2])


def speed_ramp(t: float, ramp_time: float, ramp_start: float) -> float:
    """V(t) / V: smoothstep from ``ramp_start`` to 1 over ``ramp_time`` (s)."""
    if ramp_time <= 0 or t >= ramp_time:
        return 1.0
    x = t / ramp_time
    return ramp_start + (1 - ramp_start) * x * x * (3 - 2 * x)


def settling(hist, transit: float, settle_tol: float) -> tuple[bool, float]:
    """(settled?, the largest variation of F_x and F_z over the last window transit ``transit`` (s), relative
    to F_z): settled below ``settle_tol``."""
    t = hist["t_s"]
    last = t >= t[-1] - transit
    Fz = abs(hist["vertical_load_N"][-1]) or 1.0
    var = max(np.ptp(hist["vertical_load_N"][last]), np.ptp(hist["longitudinal_force_N"][last])) / Fz
    return bool(var <= settle_tol), float(var)


def remember(memo: list, key, value, size: int = 3):
    """Append (key, value) to the small memo list ``memo``, keeping the last ``size``; returns value."""
    memo.append((key, value))
    del memo[:-size]
    return value


def chord_newton(residual, x, s, tol, max_iter, lu, n_x, stats, verbose=0, t=0.0):
    """Chord Newton on ``residual(x, s, jacobian)`` (-> r, or (r, factorised Jacobian with .solve, .shape)):
    the last factorised Jacobian ``lu`` (kept across steps; None: none) while it reduces the residual by half
    per iteration, else a fresh Jacobian with a backtracking line search on |r|^2, to max |r| <= ``tol``.
    Returns (x, converged?, the factorised Jacobian to keep)."""
    r = residual(x, s, False)
    for it in range(max_iter + 1):
        norm = float(np.abs(r).max())
        if verbose > 1:
            print(f"  t = {t:.6f} s, eps {s[2]:g}, iteration {it}, residual {norm:.3e} N", file=sys.stderr)
        if norm <= tol:
            return x, True, lu
        if it == max_iter:
            break
        if lu is not None and lu.shape[0] == n_x:
            xt = x + lu.solve(-r)
            rt = residual(xt, s, False)
            if np.all(np.isfinite(rt)) and float(np.abs(rt).max()) <= 0.5 * norm:
                x, r = xt, rt
                stats["chord"] = stats.get("chord", 0) + 1
                continue
        try:
            r, Jac = residual(x, s, True)  # the factorised (condensed) Jacobian
        except RuntimeError:
            lu = None
            break
        lu = Jac
        dx = lu.solve(-r)
        stats["iterations"] += 1
        r2, step = float(r @ r), 1.0
        while step > 1e-6:  # backtracking on |r|^2
            xt = x + step * dx
            rt = residual(xt, s, False)
            if np.all(np.isfinite(rt)) and float(rt @ rt) <= (1 - 1e-4 * step) * r2:
                x, r = xt, rt
                break
            step *= 0.5
        else:
            break
    return x, False, lu


__all__ = ["HISTORY", "bdf_weights", "chord_newton", "predict", "record", "remember", "schedule", "settling", "speed_ramp"]
