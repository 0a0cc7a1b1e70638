"""Geometrically exact belt kinematics (``kinematics="nonlinear"``; derivation: shared KINEMATICS.md).

The belt position r = (R + u_r) e_r + u_theta e_theta is exact for any displacement; what linear
kinematics approximate are the strain measures. With eps = (u_r + u_theta')/R (today's membrane strain)
and beta = (u_theta - u_r')/R (today's tread rotation), the exact measures are

    stretch            lambda = |r'|/R = sqrt((1 + eps)^2 + beta^2)
    tangent rotation   psi = atan2(beta, 1 + eps)            (tread normal n = e_r(theta + psi))
    bending strain     chi = psi'/R,  psi' = [(1 + eps) beta' - beta eps'] / lambda^2   (Reissner)

and the belt potential per node (arc length ds, angle dtheta = ds/R) is

    K/2 (lambda - 1)^2 ds + D/2 chi^2 ds + (k_r u_r^2 + k_theta u_theta^2)/2 ds - P b dA,
    dA = [R u_r + (u_r^2 + u_theta^2 - 2 u_theta u_r')/2] dtheta        (the enclosed area, exactly quadratic)

(Biot membrane and Reissner bending: work-conjugate and objective; the inflation pressure is a follower
load, its work P b times the change of the enclosed area). The mass matrix does not change.

Every node field below is linear in the modal amplitudes: each basis column is one harmonic of order
n in every field, so the u_theta derivatives follow analytically from the mode amplitudes (no finite
differences), as ``ModalBasis.dphi_r`` does for u_r.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from ..errors import ParameterError
from ..ring import ModalBasis
from .sidewall import string_growth
from .symbols import symbolic

KINEMATICS: tuple[str, ...] = ("linear", "nonlinear")
#: Exact kinematics with a truncated basis: the kept modes cannot follow the belt inextensibly (the
#: second-order tangential motion u_theta' = -u_r - R beta^2/2 needs the cut modes), so the exact membrane
#: locks. Measured (100 nodes, 20 mm, mu = 0): f_cut = 1000 Hz gives +22 % load against the complete
#: model with exact kinematics (+0.1 % with linear kinematics).
EXACT_COMPLETE_ONLY = ("kinematics='nonlinear' needs the complete model (modes='complete'): a truncated basis "
                       "locks the exact membrane (+22 % load at 20 mm with f_cut = 1000 Hz); valid combinations: "
                       "kinematics='linear' with any modes, kinematics='nonlinear' with modes='complete'")
#: The error of the solvers that do not implement exact kinematics (rolling; the transient stepper and
#: time-stepped reference say so in solvers/exact_transient.py).
EXACT_STATIC_ONLY = ("kinematics='nonlinear' is available for static solves and the transient integrator "
                     "(method 'integrator') only; valid kinematics here: ('linear',)")

#: The node fields of the exact belt energy, in order: u_r, u_theta (m); eps, beta (-); eps', beta' (-).
FIELDS: tuple[str, ...] = ("u_r", "u_theta", "eps", "beta", "eps_p", "beta_p")
#: The fields the tread element reads (u_r, u_theta and the tread angle psi(eps, beta)).
TREAD_FIELDS = 4
#: Energy terms of :func:`exact_belt_node`, in output order after the total.
TERMS: tuple[str, ...] = ("membrane", "bending", "pressure", "foundation")


def check_kinematics(kinematics: str) -> str:
    """Validate the ``kinematics`` option."""
    if kinematics not in KINEMATICS:
        raise ParameterError(f"kinematics must be one of {KINEMATICS}, got {kinematics!r}")
    return kinematics


def stretch(eps, beta):
    """lambda = |r'|/R of the deformed belt (exact)."""
    return ca.sqrt((1 + eps) ** 2 + beta**2)


def tangent_rotation(eps, beta):
    """psi: rotation of the belt tangent (and of the tread normal), atan2(beta, 1 + eps), rad."""
    return ca.atan2(beta, 1 + eps)


@dataclass(frozen=True)
class FieldBasis:
    """The node fields of :data:`FIELDS` per unit modal amplitude, for every basis column.

    Field f of column j is alpha[f, j] cos(n_j theta) + gamma[f, j] sin(n_j theta); ``shapes[f]`` is
    it sampled at the nodes (n_nodes x n_modes)."""

    orders: np.ndarray  # n_j
    alpha: np.ndarray  # len(FIELDS) x n_modes
    gamma: np.ndarray
    theta: np.ndarray

    @classmethod
    def of(cls, basis: ModalBasis) -> "FieldBasis":
        R = basis.params.R
        cols = basis.columns
        n = np.array([m.n for m, _ in cols], dtype=float)
        # u_r, u_theta of each column: cos: (A cos, B sin); sin: (A sin, -B cos); n = 0: uniform (A, B)
        a_r = np.array([m.A if o == "cos" else 0.0 for m, o in cols])
        g_r = np.array([0.0 if o == "cos" else m.A for m, o in cols])
        a_t = np.array([(m.B if m.n == 0 else 0.0) if o == "cos" else -m.B for m, o in cols])
        g_t = np.array([(0.0 if m.n == 0 else m.B) if o == "cos" else 0.0 for m, o in cols])

        def d(a, g):  # d/dtheta of a cos n theta + g sin n theta
            return n * g, -n * a

        a_r1, g_r1 = d(a_r, g_r)
        a_t1, g_t1 = d(a_t, g_t)
        a_r2, g_r2 = d(a_r1, g_r1)
        a_t2, g_t2 = d(a_t1, g_t1)
        alpha = np.array([a_r, a_t, (a_r + a_t1) / R, (a_t - a_r1) / R, (a_r1 + a_t2) / R, (a_t1 - a_r2) / R])
        gamma = np.array([g_r, g_t, (g_r + g_t1) / R, (g_t - g_r1) / R, (g_r1 + g_t2) / R, (g_t1 - g_r2) / R])
        return cls(n, alpha, gamma, basis.theta)

    @cached_property
    def shapes(self) -> np.ndarray:
        """len(FIELDS) x n_nodes x n_modes: the fields at the nodes per unit amplitude."""
        arg = np.outer(self.theta, self.orders)
        return self.alpha[:, None, :] * np.cos(arg)[None] + self.gamma[:, None, :] * np.sin(arg)[None]

    def operator(self, nodes: np.ndarray | None = None, fields: int = len(FIELDS)) -> np.ndarray:
        """Matrix (fields*len(nodes) x n_modes) of the first ``fields`` fields at ``nodes`` (all if
        None), stacked field by field."""
        s = self.shapes[:fields]
        if nodes is not None:
            s = s[:, np.asarray(nodes, dtype=int)]
        return s.reshape(-1, s.shape[2])

    def fields(self, eta: np.ndarray, nodes: np.ndarray | None = None) -> np.ndarray:
        """The fields (len(FIELDS) x nodes) for modal amplitudes ``eta``."""
        s = self.shapes if nodes is None else self.shapes[:, np.asarray(nodes, dtype=int)]
        return s @ np.asarray(eta, dtype=float)


def exact_belt_node(n_nodes: int, sidewall: str) -> ca.Function:
    """CasADi kernel of the exact belt potential at one node of a belt of ``n_nodes`` nodes.

    Inputs ``f`` = the node fields of :data:`FIELDS` and the parameter vector ``p``. Outputs: ``E`` the
    node's belt potential (J; the sum of the terms), its terms ``membrane``, ``bending``, ``pressure``
    (-P b dA: the follower inflation load), ``foundation`` (the linear sidewall's radial and
    tangential springs; only the tangential one with the string sidewall, whose radial part is the
    string kernel), and ``stretch`` lambda, ``psi`` (rad), ``chi`` (1/m).
    """
    p, par = symbolic(n_nodes)
    f = ca.SX.sym("f", len(FIELDS))
    u_r, u_t, eps, beta, eps_p, beta_p = (f[i] for i in range(len(FIELDS)))
    R, ds = par.R, par.ds
    lam = stretch(eps, beta)
    psi_p = ((1 + eps) * beta_p - beta * eps_p) / lam**2
    chi = psi_p / R
    membrane = 0.5 * par.K * (lam - 1) ** 2 * ds
    bending = 0.5 * par.D * chi**2 * ds
    du_r = u_t - R * beta  # u_r'
    pressure = -par.P * par.b * (R * u_r + 0.5 * (u_r**2 + u_t**2 - 2 * u_t * du_r)) * ds / R
    k_r = par.k_r if sidewall == "linear" else 0.0
    foundation = 0.5 * (k_r * u_r**2 + par.k_theta * u_t**2) * ds
    E = membrane + bending + pressure + foundation
    return ca.Function("exact_belt_node", [f, p],
                       [E, membrane, bending, pressure, foundation, lam, tangent_rotation(eps, beta), chi],
                       ["f", "p"], ["E", *TERMS, "stretch", "psi", "chi"])


def exact_tread_element(tread: ca.Function, n_nodes: int) -> ca.Function:
    """The tread element (``model.tread``) on the exact tread normal n = e_r(theta + psi): inputs
    ``theta``, ``f`` = [u_r, u_theta, eps, beta] (the first :data:`TREAD_FIELDS` fields), ``c``, ``p``;
    outputs ``E`` (J) and ``z`` = [u_r, u_theta, psi], the state the tread kernel reads. Static (no rates)."""
    p, _ = symbolic(n_nodes)
    theta, f, c = ca.SX.sym("theta"), ca.SX.sym("f", TREAD_FIELDS), ca.SX.sym("c", 2)
    z = ca.vertcat(f[0], f[1], tangent_rotation(f[2], f[3]))
    E = tread(theta, z, ca.SX.zeros(3), c, ca.SX.zeros(2), p)[2]
    return ca.Function("exact_tread_element", [theta, f, c, p], [E, z], ["theta", "f", "c", "p"], ["E", "z"])


def inflated_growth(params, sidewall: str, string_radial_force=None) -> float:
    """Uniform radial growth u0 (m) of the exact belt under inflation (KINEMATICS.md 2(ii)).

    Equilibrium of the uniform state: K (lambda0 - 1) + k_r R u0 - R Q_s(u0)/ds = P b (R + u0), with
    lambda0 = 1 + u0/R. Linear sidewall (Q_s = 0): u0/R = N/(K + k_r R^2 - N) in closed form. String
    sidewall (k_r = 0): ``string_radial_force(u)`` = Q_s, the radial string force on one node (N),
    decreasing in u; solved by bisection on the chord domain."""
    R, K, N, Pb = params.R, params.K, params.N, params.P * params.b
    if sidewall == "linear":
        return R * N / (K + params.k_r * R**2 - N)
    ds = params.ds

    def residual(u: float) -> float:
        return K * u / R - R * string_radial_force(u) / ds - Pb * (R + u)

    return string_growth(params, residual)


__all__ = ["KINEMATICS", "EXACT_COMPLETE_ONLY", "EXACT_STATIC_ONLY", "FIELDS", "TERMS", "FieldBasis", "check_kinematics", "exact_belt_node",
           "exact_tread_element", "inflated_growth", "stretch", "tangent_rotation"]
