"""Belt: modal coordinates -> node states, the inflation load and the modal equations (MODEL.md 1, 2, 5, 6)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..ring import ModalBasis


def node_operator(basis: ModalBasis, nodes: np.ndarray) -> np.ndarray:
    """Matrix T (3*len(nodes) x n_modes) with z = T eta: rows u_r (m), u_theta (m), beta (rad) per node,
    stacked field by field (all u_r rows, then u_theta, then beta)."""
    nodes = np.asarray(nodes, dtype=int)
    return np.vstack([basis.phi_r[nodes], basis.phi_t[nodes], basis.phi_beta[nodes]])


def inflation_load(basis: ModalBasis) -> np.ndarray:
    """Modal force (N) of the inflation step load P*b per unit length on every node (radial)."""
    p = basis.params
    return basis.phi_r.T @ np.full(p.n_nodes, p.P * p.b * p.ds)


# --- the modal belt equations (MODEL.md 2.2, 6), one copy for every solver ------------------------------
# Symbolic (CasADi) in the modal amplitudes eta, their rates and the basis data (which the solvers pass
# as runtime inputs, so one built function serves every parameter set).

def node_displacements(phi_r, phi_t, eta):
    """[u_r; u_theta] (2 x nodes, m) for modal amplitudes eta: U = Phi eta."""
    return ca.vertcat(ca.mtimes(phi_r, eta).T, ca.mtimes(phi_t, eta).T)


def ring_potential(eta, stiffness, inflation):
    """Strain energy of the ring on its foundation minus the work of the inflation load (J):
    1/2 sum_j k_j eta_j^2 - f_inflation . eta."""
    return 0.5 * ca.sumsqr(eta * ca.sqrt(stiffness)) - ca.dot(inflation, eta)


def kinetic_energy(eta_dot, mass):
    """Kinetic energy of the belt (J): 1/2 sum_j M_j eta_dot_j^2."""
    return 0.5 * ca.sum1(mass * eta_dot**2)


def modal_force(T, Q, inflation):
    """Modal force (N) of the inflation load and of the generalised node forces Q (stacked as the rows
    of the node operator T: Q_r, Q_theta, Q_beta): F = f_inflation + T^T Q."""
    return inflation + ca.mtimes(T.T, Q)


def string_modal_force(phi_r, phi_t, Q_string):
    """Modal force (N) of the string sidewall's node forces Q_string (2 x nodes: along e_r, e_theta)."""
    return ca.mtimes(phi_r.T, Q_string[0, :].T) + ca.mtimes(phi_t.T, Q_string[1, :].T)


def modal_acceleration(force, eta, eta_dot, mass, stiffness, beta):
    """eta_ddot of the modal equations M (eta_ddot + 2 zeta omega eta_dot + omega^2 eta) = F, with
    stiffness-proportional damping 2 zeta omega M = beta k."""
    return (force - beta * stiffness * eta_dot - stiffness * eta) / mass
