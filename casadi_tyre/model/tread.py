"""Tread element: a massless Kelvin-Voigt element on the deformed belt normal (MODEL.md section 4).

The kernel works on one element; solvers ``map`` it over elements. Stiffness and damping are per
unit contact area in the parameter set and are multiplied by b*ds here.
"""

from __future__ import annotations

import casadi as ca

from .symbols import symbolic

#: An element is in static contact when its gap to the road is below this (m); shared by the static
#: solvers (IPOPT NLP and the structured Newton solver), so that both classify the same contact set.
CONTACT_GAP = 1e-9


def unit_radial(angle):
    """Outward radial unit vector e_r at ``angle`` from the downward vertical."""
    return ca.vertcat(ca.sin(angle), -ca.cos(angle))


def unit_tangential(angle):
    """Tangential unit vector e_theta (towards increasing angle)."""
    return ca.vertcat(ca.cos(angle), ca.sin(angle))


def cross2(a, b):
    """z-component of the 2-D cross product a x b."""
    return a[0] * b[1] - a[1] * b[0]


def tread_element(n_nodes: int) -> ca.Function:
    """CasADi kernel of one tread element on a belt of ``n_nodes`` nodes.

    Inputs: ``theta`` node angle (rad); ``z`` = [u_r, u_theta, beta] belt node state (m, m, rad);
    ``zdot`` its rate (m/s, m/s, rad/s); ``c`` = [X_c, Y_c] contact point (m); ``cdot`` its rate (m/s);
    ``p`` the parameter vector (:mod:`casadi_tyre.model.symbols`).
    Outputs: ``F`` force of the road on the tyre through the element (N, global x/y);
    ``Q`` generalised force on the belt node conjugate to z: [F.e_r, F.e_theta, (c - r) x F]
    (N, N, N*m); ``E`` elastic energy (J); ``tip`` free-tip position p (m); ``normal`` n (-);
    ``delta`` deformation c - p (m).

    [decision, docs/MODEL.md 4] The element passes to the belt both the force F and its moment about
    the node (F acts at the contact point c): the coupling is then the virtual work of the tread, the
    static equilibrium minimises the potential energy (MODEL.md 6) and an undamped bounce conserves
    energy. For the elastic part Q = -dE/dz exactly.
    """
    p, params = symbolic(n_nodes)
    area = params.b * params.ds
    k_r, k_t = params.k_tread_r * area, params.k_tread_t * area
    c_r, c_t = params.c_tread_r * area, params.c_tread_t * area
    R, l = params.R, params.l_tread

    theta = ca.SX.sym("theta")
    z, zdot = ca.SX.sym("z", 3), ca.SX.sym("zdot", 3)
    c, cdot = ca.SX.sym("c", 2), ca.SX.sym("cdot", 2)
    e_r, e_t = unit_radial(theta), unit_tangential(theta)
    n, t = unit_radial(theta + z[2]), unit_tangential(theta + z[2])
    r = (R + z[0]) * e_r + z[1] * e_t
    tip = r + l * n
    delta = c - tip
    delta_dot = cdot - (zdot[0] * e_r + zdot[1] * e_t + l * zdot[2] * t)
    dn, dt = ca.dot(delta, n), ca.dot(delta, t)
    F = (k_r * dn + c_r * ca.dot(delta_dot, n)) * n + (k_t * dt + c_t * ca.dot(delta_dot, t)) * t
    Q = ca.vertcat(ca.dot(F, e_r), ca.dot(F, e_t), cross2(c - r, F))
    E = 0.5 * k_r * dn**2 + 0.5 * k_t * dt**2
    return ca.Function(
        "tread_element",
        [theta, z, zdot, c, cdot, p],
        [F, Q, E, tip, n, delta],
        ["theta", "z", "zdot", "c", "cdot", "p"],
        ["F", "Q", "E", "tip", "normal", "delta"],
    )
