"""Sidewall models (MODEL.md section 3).

linear: k_r and k_theta sit in the ring equations (see ``ring.foundation_k_r``); nothing is added.
string: each node is pulled towards the wheel centre by two inflated inextensible strings of arc
length l_string from the rim (radius R_w). With L = |r| - R_w the chord, the string is a circular
arc whose half opening angle alpha = pi/2 - w solves L / l_string = sin(alpha) / alpha; the pull of
both sidewalls is F_s = n_sw P ds l_string sin(w) / (pi - 2w) = n_sw P ds l_string cos(alpha)/(2 alpha).
Its potential is minus the pressure work on the area between arc and chord,
V = -n_sw P ds A(alpha), A = l_string^2 (2 alpha - sin 2 alpha) / (8 alpha^2), so dV/dL = F_s.
"""

from __future__ import annotations

import math

import casadi as ca

from ..errors import ModelDomainError
from ..parameters import N_SIDEWALLS
from .symbols import symbolic

#: Newton iterations for sin(alpha)/alpha = L/l from the start below; 6 reach round-off on (0, 1).
NEWTON_ITERATIONS = 6


def string_angle(ratio):
    """Half opening angle alpha in (0, pi) of the string arc for chord/length ``ratio`` in (0, 1).

    Newton on sin(a) - ratio*a (concave on (0, pi)) from a start that blends the two limits
    a ~ sqrt(6(1-ratio)) (nearly straight) and a ~ pi(1-ratio) (collapsed onto the rim).
    """
    x = 1 - ratio
    alpha = ca.sqrt(6 * x) * (1 - x) + math.pi * x * x
    for _ in range(NEWTON_ITERATIONS):
        alpha = alpha - (ca.sin(alpha) - ratio * alpha) / (ca.cos(alpha) - ratio)
        alpha = ca.fmin(ca.fmax(alpha, 1e-12), math.pi)
    return alpha


def _string_geometry(u, params):
    """Node radius |r| (m), chord L = |r| - R_w (m) and its ratio L / l_string at node displacement
    ``u`` (SX)."""
    radius = ca.sqrt((params.R + u[0]) ** 2 + u[1] ** 2)
    L = radius - params.R_w
    return radius, L, L / params.l_string


def _string_expressions(u, radius, alpha, params):
    """Potential V, generalised force Q = [Q_r, Q_theta] and pull F_s of the string at node displacement
    ``u`` (radius from :func:`_string_geometry`) for the half opening angle ``alpha``."""
    l = params.l_string
    scale = N_SIDEWALLS * params.P * params.ds
    F_s = scale * l * ca.cos(alpha) / (2 * alpha)
    V = -scale * l**2 * (2 * alpha - ca.sin(2 * alpha)) / (8 * alpha**2)
    Q = -F_s * ca.vertcat(params.R + u[0], u[1]) / radius
    return V, Q, F_s


def string_growth(params, residual) -> float:
    """The uniform radial growth u (m) of a belt on the string sidewall at which ``residual(u)``, a float
    function increasing in u, changes sign: bisection on the string's chord domain 0 < L < l_string,
    R_w - R < u < R_w + l_string - R (the inflated equilibrium of the linear and of the exact belt); a
    :class:`ModelDomainError` if it has no sign change there."""
    lo = params.R_w - params.R + 1e-12 * params.R
    hi = params.R_w + params.l_string - params.R - 1e-12 * params.R
    if not residual(lo) < 0 < residual(hi):
        raise ModelDomainError("no inflated equilibrium of the string sidewall with 0 < L < l_string")
    for _ in range(200):  # monotone residual: bisection is robust near the straight string
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if residual(mid) < 0 else (lo, mid)
        if hi - lo < 1e-15:
            break
    return 0.5 * (lo + hi)


def string_node(n_nodes: int) -> ca.Function:
    """CasADi kernel of the string sidewall at one node of a belt of ``n_nodes`` nodes.

    Inputs ``u`` = [u_r, u_theta] (m) and the parameter vector ``p``. Outputs: ``V`` potential (J, zero-point arbitrary);
    ``Q`` generalised force on the node along [e_r, e_theta] (N); ``L`` chord rim-to-node (m);
    ``w`` string angle (rad); ``F_s`` pull of both sidewalls towards the wheel centre (N).
    Outside 0 < L < l_string every output is NaN (the solvers report it as an error).
    """
    p, params = symbolic(n_nodes)
    u = ca.SX.sym("u", 2)
    radius, L, ratio = _string_geometry(u, params)
    inside = ca.logic_and(ratio > 0, ratio < 1)
    alpha = string_angle(ca.if_else(inside, ratio, 0.5))
    V, Q, F_s = _string_expressions(u, radius, alpha, params)
    nan = ca.SX.nan()
    outs = [ca.if_else(inside, v, nan) for v in (V, Q[0], Q[1], L, math.pi / 2 - alpha, F_s)]
    return ca.Function(
        "string_node", [u, p], [outs[0], ca.vertcat(outs[1], outs[2]), outs[3], outs[4], outs[5]],
        ["u", "p"], ["V", "Q", "L", "w", "F_s"],
    )


def string_tangent(n_nodes: int) -> ca.Function:
    """The string's potential V (J), its gradient dV/du = -Q (2) and Hessian entries [rr, rt, tt] at one
    node (the static solvers' tangent), from the expressions of :func:`string_node`. The angle's
    derivative is the implicit function theorem's, d alpha / d ratio = alpha / (cos alpha - ratio)
    (sin alpha = ratio alpha), instead of AD through the Newton iterations of :func:`string_angle`:
    the same V and gradient, the Hessian to round-off (1e-15 relative), 30 % cheaper (measured).
    Outside 0 < L < l_string every output is NaN."""
    p, params = symbolic(n_nodes)
    u, a = ca.SX.sym("u", 2), ca.SX.sym("alpha")
    radius, _, ratio = _string_geometry(u, params)
    V, Q, _ = _string_expressions(u, radius, a, params)
    grad = -Q
    dalpha = a / (ca.cos(a) - ratio) * ca.jacobian(ratio, u)
    H = ca.jacobian(grad, u) + ca.jacobian(grad, a) @ dalpha
    inside = ca.logic_and(ratio > 0, ratio < 1)
    alpha = string_angle(ca.if_else(inside, ratio, 0.5))
    nan = ca.SX.nan()
    outs = [ca.if_else(inside, ca.substitute(v, a, alpha), nan) for v in (V, grad[0], grad[1], H[0, 0], H[0, 1], H[1, 1])]
    return ca.Function("string_tangent", [u, p], [outs[0], ca.vertcat(outs[1], outs[2]), ca.vertcat(*outs[3:])],
                       ["u", "p"], ["V", "grad", "H"])
