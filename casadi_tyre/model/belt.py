"""Belt: modal coordinates -> node states, and the inflation load (MODEL.md sections 1, 2, 5)."""

from __future__ import annotations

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
