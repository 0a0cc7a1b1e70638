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


def element_coefficients(params) -> tuple:
    """(K_r, K_t, C_r, C_t): the stiffness (N/m) and damping (N*s/m) of one element, the per-area
    parameters times its area b*ds (``params`` a :class:`~casadi_tyre.model.symbols.ParameterView`)."""
    area = params.b * params.ds
    return (params.k_tread_r * area, params.k_tread_t * area, params.c_tread_r * area, params.c_tread_t * area)


def kelvin_voigt(params, normal, tangent, deformation, rate) -> tuple:
    """The tread's Kelvin-Voigt law in the element axes (MODEL.md 4, 9.3), the one copy of it.

    ``deformation`` = [delta_n, delta_t] (m) and ``rate`` = [rate_n, rate_t] (m/s) along ``normal`` and
    ``tangent``. Returns ``F`` = (K_r delta_n + C_r rate_n) n + (K_t delta_t + C_t rate_t) t, the force of
    the road on the tyre (N, global), ``E`` = (K_r delta_n^2 + K_t delta_t^2) / 2 the stored energy (J) and
    ``power`` = C_r rate_n^2 + C_t rate_t^2 the damper dissipation (W). Which rate the damper sees is the
    caller's: the standing element passes the projections of d(delta)/dt, the rolling one the
    co-rotational rates (they differ by delta . dn/dt: equal while the element axes do not turn).
    """
    k_r, k_t, c_r, c_t = element_coefficients(params)
    F = (k_r * deformation[0] + c_r * rate[0]) * normal + (k_t * deformation[1] + c_t * rate[1]) * tangent
    E = 0.5 * k_r * deformation[0] ** 2 + 0.5 * k_t * deformation[1] ** 2
    power = c_r * rate[0] ** 2 + c_t * rate[1] ** 2
    return F, E, power


def belt_point(params, theta, z) -> tuple:
    """(e_r, e_theta, r) of the belt node at ``theta`` with state ``z`` = [u_r, u_theta, beta]:
    r = (R + u_r) e_r + u_theta e_theta (m)."""
    e_r, e_t = unit_radial(theta), unit_tangential(theta)
    return e_r, e_t, (params.R + z[0]) * e_r + z[1] * e_t


def belt_load(F, e_r, e_t, arm):
    """Generalised force on the belt node of a force F acting at ``arm`` from the node (MODEL.md 4):
    [F.e_r, F.e_theta, arm x F] (N, N, N*m)."""
    return ca.vertcat(ca.dot(F, e_r), ca.dot(F, e_t), cross2(arm, F))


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
    l = params.l_tread

    theta = ca.SX.sym("theta")
    z, zdot = ca.SX.sym("z", 3), ca.SX.sym("zdot", 3)
    c, cdot = ca.SX.sym("c", 2), ca.SX.sym("cdot", 2)
    e_r, e_t, r = belt_point(params, theta, z)
    n, t = unit_radial(theta + z[2]), unit_tangential(theta + z[2])
    tip = r + l * n
    delta = c - tip
    delta_dot = cdot - (zdot[0] * e_r + zdot[1] * e_t + l * zdot[2] * t)
    F, E, _ = kelvin_voigt(params, n, t, ca.vertcat(ca.dot(delta, n), ca.dot(delta, t)),
                           ca.vertcat(ca.dot(delta_dot, n), ca.dot(delta_dot, t)))
    Q = belt_load(F, e_r, e_t, c - r)
    return ca.Function(
        "tread_element",
        [theta, z, zdot, c, cdot, p],
        [F, Q, E, tip, n, delta],
        ["theta", "z", "zdot", "c", "cdot", "p"],
        ["F", "Q", "E", "tip", "normal", "delta"],
    )


def free_tips_function(n_nodes: int, n: int) -> ca.Function:
    """The free-tip positions of :func:`tread_element` (output ``tip``) at ``n`` elements at once, for
    compiling and calling through buffers (the transient's check of the nodes outside its window):
    inputs ``theta`` (1 x n, rad), ``z`` (3 x n) and ``p`` (shared); output ``tip`` (2 x n, m). The
    kernel's own expression, its contact point and rates zero (the tip depends on neither)."""
    kernel = tread_element(n_nodes)
    mapped = kernel.map(n, [False] * 5 + [True], [False] * kernel.n_out())
    theta, z, p = ca.MX.sym("theta", 1, n), ca.MX.sym("z", 3, n), ca.MX.sym("p", kernel.size1_in(5))
    zero3, zero2 = ca.MX.zeros(3, n), ca.MX.zeros(2, n)
    tip = mapped(theta, z, zero3, zero2, zero2, p)[3]
    return ca.Function("free_tips", [theta, z, p], [tip], ["theta", "z", "p"], ["tip"])
