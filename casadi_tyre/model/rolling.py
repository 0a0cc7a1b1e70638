"""The spinning ring in the fixed (spatial, Eulerian) frame and the rolling tread element.

docs/MODEL.md section 9 (after ROLLING.md 1-3). Modal coordinates eta stay space-fixed: a coordinate
belongs to whatever material is at its angle theta, the material derivative is D/Dt = d/dt + Omega_z d/dtheta,
and the belt equations read

    M eta'' + (G + C) eta' + (K + Omega_z C D_theta + K_alpha) eta = F + F_Omega

with Omega_z the signed spin about +Z (forward rolling: Omega_z = -Omega < 0):

- D_theta, the exact d/dtheta of the basis: (D_theta eta)_cos = n eta_sin, (D_theta eta)_sin = -n eta_cos;
- G = Omega_z G_1, the gyroscopic (Coriolis) matrix, G_1,jk = 2 m int Phi_j . (Phi_k' + J Phi_k) ds with
  J(u_r, u_theta) = (-u_theta, u_r): skew, block-diagonal in n, coupling cos with sin only;
- C = beta K acting on the material rate eta' + Omega_z D_theta eta (the belt's hysteresis loss);
- K_alpha = -(1 - alpha) m Omega^2 L, L_jk = int Phi_j . L(Phi_k) ds with L(u) = (u_r - u_r'' + 2 u_theta',
  u_theta - 2 u_r' - u_theta''): what is left of the centrifugal softening when hoop tension carries only
  the share alpha of the centrifugal load (alpha = 1, the default: every Omega^2 stiffness term cancels);
- F_Omega = m Omega^2 R int Phi_r ds, the centrifugal breathing load.

The matrices are numpy (they depend on the basis and the parameter values only); the integrals are node
sums, exact for the harmonics the grid resolves (n <= n_nodes / 4).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ..ring import ModalBasis, sample_shapes
from .symbols import symbolic
from .tread import belt_load, belt_point, kelvin_voigt


def _pairs(basis: ModalBasis) -> list[tuple[int, int, int]]:
    """(n, cos column, sin column) of every n >= 1 mode of the basis."""
    index = {(mode.key, orientation): j for j, (mode, orientation) in enumerate(basis.columns)}
    return [(mode.n, index[(mode.key, "cos")], index[(mode.key, "sin")]) for mode in basis.modes if mode.n > 0]


def d_theta(basis: ModalBasis) -> np.ndarray:
    """The exact d/dtheta in modal coordinates: Phi(theta) D_theta eta = d/dtheta [Phi(theta) eta]."""
    D = np.zeros((basis.n_modes, basis.n_modes))
    for n, c, s in _pairs(basis):
        D[c, s], D[s, c] = n, -n
    return D


def _node_shapes(basis: ModalBasis):
    shapes = sample_shapes(basis.modes, basis.theta)
    return shapes.r, shapes.t, shapes.dr, shapes.dt


def gyroscopic_matrix(basis: ModalBasis) -> np.ndarray:
    """G_1 (kg/s per rad/s of spin): the gyroscopic matrix is G = Omega_z G_1,
    G_1,jk = 2 m int Phi_j . (Phi_k' + J Phi_k) ds (node quadrature)."""
    p = basis.params
    r, t, dr, dt = _node_shapes(basis)
    return 2.0 * p.m * p.ds * (r.T @ (dr - t) + t.T @ (dt + r))


def centrifugal_matrix(basis: ModalBasis) -> np.ndarray:
    """m L (kg): the Galerkin matrix m int Phi_j . L(Phi_k) ds of the centrifugal hoop operator, in its
    weak (symmetric) form m int [r_j r_k + r_j' r_k' + 2 (r_j t_k' - t_j r_k') + t_j t_k + t_j' t_k'] ds;
    times Omega^2 it is a stiffness (N/m)."""
    p = basis.params
    r, t, dr, dt = _node_shapes(basis)
    weak = r.T @ r + dr.T @ dr + 2.0 * (r.T @ dt - t.T @ dr) + t.T @ t + dt.T @ dt
    return p.m * p.ds * weak


def centrifugal_load(basis: ModalBasis, omega_z: float) -> np.ndarray:
    """Modal force (N) of the centrifugal load m Omega^2 R per unit length (radial, every node)."""
    p = basis.params
    return basis.phi_r.T @ np.full(p.n_nodes, p.m * omega_z**2 * p.R * p.ds)


def damping_matrix(basis: ModalBasis) -> np.ndarray:
    """C = beta K (diagonal, N*s/m): stiffness-proportional modal damping of the material rate."""
    return np.diag(basis.params.beta * basis.stiffness)


def spin_stiffness(basis: ModalBasis, omega_z: float) -> np.ndarray:
    """The fixed-frame stiffness K + Omega_z C D_theta - (1 - alpha) m Omega^2 L (N/m) of a ring
    spinning at Omega_z (rad/s): the steady belt equation is spin_stiffness @ eta = loads."""
    p = basis.params
    K = np.diag(basis.stiffness) + omega_z * damping_matrix(basis) @ d_theta(basis)
    if p.alpha < 1.0:
        K -= (1.0 - p.alpha) * omega_z**2 * centrifugal_matrix(basis)
    return K


def spinning_frequencies(basis: ModalBasis, omega_z: float) -> np.ndarray:
    """Undamped natural frequencies (Hz, >= 0, sorted) of the ring spinning at Omega_z, in the fixed
    frame, from the modal matrices: the eigenvalues of the state form [[0, I], [-M^-1 K, -M^-1 G]]
    (each harmonic n >= 1 gives four: radial and tangential branch, each split into a wave with and
    one against the spin)."""
    p = basis.params
    m = basis.n_modes
    K = np.diag(basis.stiffness)
    if p.alpha < 1.0:
        K = K - (1.0 - p.alpha) * omega_z**2 * centrifugal_matrix(basis)
    G = omega_z * gyroscopic_matrix(basis)
    Minv = 1.0 / basis.mass
    A = np.block([[np.zeros((m, m)), np.eye(m)], [-Minv[:, None] * K, -Minv[:, None] * G]])
    lam = np.linalg.eigvals(A)
    f = np.abs(lam.imag[lam.imag >= 0]) / (2 * math.pi)
    return np.sort(f)


def rim_force(basis: ModalBasis, eta: np.ndarray) -> np.ndarray:
    """Force (N, [X, Y]) that the linear sidewall passes from the belt to the rim,
    int (k_r u_r e_r + k_theta u_theta e_theta) ds: only n = 1 contributes,
    F_x = pi R sum_b (k_r A_b - k_theta B_b) eta_1b,sin,  F_y = -pi R sum_b (k_r A_b - k_theta B_b) eta_1b,cos."""
    p = basis.params
    out = np.zeros(2)
    for j, (mode, orientation) in enumerate(basis.columns):
        if mode.n != 1:
            continue
        w = math.pi * p.R * (p.k_r * mode.A - p.k_theta * mode.B) * eta[j]
        out += (w, 0.0) if orientation == "sin" else (0.0, -w)
    return out


def rim_torque(basis: ModalBasis, eta: np.ndarray) -> float:
    """Torque (N*m, about +Z) of the rim on the belt through the tangential foundation,
    M_z = -2 pi R^2 k_theta eta_rotation (0 if the basis has no rotation mode)."""
    p = basis.params
    j = rotation_column(basis)
    return 0.0 if j is None else -2.0 * math.pi * p.R**2 * p.k_theta * float(eta[j])


def rotation_column(basis: ModalBasis) -> int | None:
    """Column of the rigid rotation mode, or None."""
    return next((j for j, (mode, _) in enumerate(basis.columns) if mode.key == (0, "rotation")), None)


def rolling_tread_element(n_nodes: int, tread: ca.Function) -> ca.Function:
    """CasADi kernel of one tread element of a steadily rolling tyre (fixed frame, docs/MODEL.md 9.3).

    The element is stored by its deformation in its own axes, delta = [delta_n, delta_t] (m), and its
    objective (co-rotational) material rate ``rate`` = [D delta_n/Dt, D delta_t/Dt] (m/s); the free tip
    p = r + l n and the normal n come from the model's tread kernel ``tread``, the force law and the belt
    load from :func:`~casadi_tyre.model.tread.kelvin_voigt` and ``belt_load``. Inputs: ``theta`` (rad),
    ``z`` = [u_r, u_theta, beta] and ``dz`` = d z / d theta (per rad) of the belt at the element, ``delta``,
    ``rate``, ``omega_z`` (rad/s), ``p``. Outputs: ``F`` force of the road on the tyre (N, global x/y),
    ``Q`` generalised force on the belt [F.e_r, F.e_theta, (q - r) x F], ``q`` the deformed tip (m),
    ``q_rate`` its material velocity Dq/Dt (m/s, global) from the analytic Dp/Dt, ``power`` the damper
    dissipation (W) and ``E`` the stored energy (J).

    Dp/Dt = v_b + l (Omega_z + D beta/Dt) t with v_b = Omega_z [(u_r' - u_theta) e_r + (R + u_r + u_theta') e_theta]
    (steady: D/Dt = Omega_z d/dtheta), and q = p + delta_n n + delta_t t, so
    Dq/Dt = Dp/Dt + (D delta_n/Dt - w delta_t) n + (D delta_t/Dt + w delta_n) t,  w = Omega_z (1 + beta').
    """
    p, params = symbolic(n_nodes)
    R, l = params.R, params.l_tread

    theta, z, dz = ca.SX.sym("theta"), ca.SX.sym("z", 3), ca.SX.sym("dz", 3)
    delta, rate, omega_z = ca.SX.sym("delta", 2), ca.SX.sym("rate", 2), ca.SX.sym("omega_z")
    zero2, zero3 = ca.SX.zeros(2), ca.SX.zeros(3)
    out = tread(theta, z, zero3, zero2, zero2, p)
    tip, n = out[3], out[4]
    t = ca.vertcat(-n[1], n[0])  # e_theta(theta + beta) from e_r(theta + beta)
    e_r, e_t, r = belt_point(params, theta, z)
    w = omega_z * (1 + dz[2])
    v_b = omega_z * ((dz[0] - z[1]) * e_r + (R + z[0] + dz[1]) * e_t)
    tip_rate = v_b + l * w * t
    q = tip + delta[0] * n + delta[1] * t
    q_rate = tip_rate + (rate[0] - w * delta[1]) * n + (rate[1] + w * delta[0]) * t
    F, E, power = kelvin_voigt(params, n, t, delta, rate)
    Q = belt_load(F, e_r, e_t, q - r)
    return ca.Function("rolling_tread_element", [theta, z, dz, delta, rate, omega_z, p],
                       [F, Q, q, q_rate, power, E],
                       ["theta", "z", "dz", "delta", "rate", "omega_z", "p"],
                       ["F", "Q", "q", "q_rate", "power", "E"])


__all__ = ["d_theta", "gyroscopic_matrix", "centrifugal_matrix", "centrifugal_load", "damping_matrix",
           "spin_stiffness", "spinning_frequencies", "rim_force", "rim_torque", "rotation_column",
           "rolling_tread_element"]
