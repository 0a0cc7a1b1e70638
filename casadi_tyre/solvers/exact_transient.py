"""Transient equations of motion with geometrically exact belt kinematics (``kinematics="nonlinear"``).

The same per-node kernels as the exact static NLP (:func:`casadi_tyre.solvers.exact.node_potential`:
Biot membrane, Reissner bending, follower pressure, foundation, and the string sidewall), now as forces.
The kinetic energy is unchanged (1/2 sum_j M_j eta_dot_j^2: the mass matrix of MODEL.md 2.2), so

    M eta_ddot = -dPi_belt/deta  +  F_tread  -  beta diag(k) eta_dot,
    Pi_belt(eta) = sum_{all nodes} E_node(F_i eta),        dPi_belt/deta = Phi^T [dE_node/df]_i

with F_i eta the node fields [u_r, u_theta, eps, beta, eps', beta'] (linear in eta, model/kinematics.py).
The inflation load is in E_node (follower pressure, -P b dA), not a separate modal force.
**[decision]** The damping stays stiffness-proportional with the linear modal stiffness k_j of MODEL.md 2.2
(C = beta diag(k)); beta = 0 is the undamped, energy-conserving model.

The tread element is the transient kernel of :mod:`casadi_tyre.model.dynamics` on the exact normal: its
state z = [u_r, u_theta, psi] with psi = atan2(beta, 1 + eps), its rate zdot = [u_r', u_theta', psi'] with
psi' = (dpsi/deps) eps' + (dpsi/dbeta) beta' (time derivatives), and its generalised force Q = [Q_r, Q_theta,
Q_psi] goes to the modal coordinates through the chain rule, Q_psi dpsi/d(eps, beta).

Why only the CasADi integrator path: the exponential stepper (solvers/stepper.py) propagates the linear
belt exactly and treats every other node force explicitly. The exact belt's remainder (the nonlinear
modal force minus k eta) is not soft: its tangent couples the membrane (K/R^2) to the rotation beta near
the contact, so its stiffness is of the order beta^2 K n^2 / R^2 for high harmonics, far above the step's
stability limit. A complete nonlinear transient on the stepper needs that force implicit in the step (a
Newton iteration over all modal coordinates per step, with the Gram-assembled tangent of solvers/exact.py
as its Jacobian), not an extrapolation.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..model.kinematics import FIELDS, TREAD_FIELDS
from ..model.symbols import N_P
from ..model.tyre import TyreModel
from .exact import _KERNELS, node_potential

NF = len(FIELDS)
#: methods of TransientOptions that take exact kinematics, and the message of the others
EXACT_METHODS = ("auto", "integrator")
EXACT_TRANSIENT_METHOD = ("kinematics='nonlinear' in transients needs method 'integrator' (or 'auto'): the "
                          "exponential stepper and the time-stepped reference propagate a linear belt "
                          "(docs/MODEL.md section 10); got method={method!r}")


def node_force(model: TyreModel) -> ca.Function:
    """(f, p) -> (E, dE/df): the node potential of the exact belt (plus the string) and its gradient in
    the node fields."""
    def build():
        f, p = ca.SX.sym("f", NF), ca.SX.sym("p", N_P)
        E = node_potential(model)(f, p)
        return ca.Function("exact_node_force", [f, p], [E, ca.gradient(E, f)], ["f", "p"], ["E", "g"])
    return _KERNELS.get_or_build(("node_force", model.structure), build)


def parameter_sizes(model: TyreModel, n: int) -> tuple[int, int]:
    """Sizes of the window tread-field operator (TREAD_FIELDS*n x m) and the all-node field operator
    (NF*N x m) in the hybrid model's parameter vector."""
    m, N = model.basis.n_modes, model.params.n_nodes
    return TREAD_FIELDS * n * m, NF * N * m


def parameter_values(model: TyreModel, nodes: np.ndarray) -> list[np.ndarray]:
    """The two operators of :func:`parameter_sizes`, flat and column-major."""
    f = model.fields
    return [f.operator(nodes, TREAD_FIELDS).ravel(order="F"), f.operator().ravel(order="F")]


def window_states(Tw, eta, eta_dot, n: int):
    """Tread states of the window: z = [u_r, u_theta, psi] and zdot (3 x n), and dpsi/d(eps, beta) (2 x n).
    ``Tw`` (TREAD_FIELDS*n x m) maps eta to [u_r; u_theta; eps; beta] at the window nodes."""
    f = ca.reshape(ca.mtimes(Tw, eta), n, TREAD_FIELDS).T
    fd = ca.reshape(ca.mtimes(Tw, eta_dot), n, TREAD_FIELDS).T
    one_eps, beta = 1 + f[2, :], f[3, :]
    lam2 = one_eps**2 + beta**2
    d_eps, d_beta = -beta / lam2, one_eps / lam2
    psi = ca.atan2(beta, one_eps)
    z = ca.vertcat(f[0, :], f[1, :], psi)
    zdot = ca.vertcat(fd[0, :], fd[1, :], d_eps * fd[2, :] + d_beta * fd[3, :])
    return z, zdot, ca.vertcat(d_eps, d_beta)


def tread_modal_force(Tw, Q, dpsi):
    """Modal force (N) of the tread's generalised forces Q = [Q_r; Q_theta; Q_psi] (3 x n) through the exact
    tread angle: Tw^T [Q_r, Q_theta, Q_psi dpsi/deps, Q_psi dpsi/dbeta]."""
    q = ca.vertcat(Q[0, :], Q[1, :], Q[2, :] * dpsi[0, :], Q[2, :] * dpsi[1, :])
    return ca.mtimes(Tw.T, ca.vec(q.T))


def belt(model: TyreModel, Phi, eta, p):
    """(modal force -dPi_belt/deta (N), Pi_belt (J)) of the exact belt and sidewall at every node;
    ``Phi`` (NF*N x m) maps eta to the node fields, stacked field by field."""
    N = model.params.n_nodes
    F = ca.reshape(ca.mtimes(Phi, eta), N, NF).T
    E, g = model.mapped(node_force(model), N)(F, p)
    return -ca.mtimes(Phi.T, ca.vec(g.T)), ca.sum2(E)


def modal_acceleration(force, eta_dot, mass, stiffness, beta):
    """eta_ddot = (F - beta k eta_dot) / M: the belt's potential force is in F (exact kinematics)."""
    return (force - beta * stiffness * eta_dot) / mass


__all__ = ["EXACT_METHODS", "EXACT_TRANSIENT_METHOD", "belt", "modal_acceleration", "node_force", "parameter_sizes",
           "parameter_values", "tread_modal_force", "window_states"]
