"""The discrete-Fourier Gram identity (solvers/gram.py) against the dense product Phi^T diag(h) Phi,
for a structure built once and the values of two different parameter sets."""

import numpy as np
import pytest

from casadi_tyre import load_parameters
from casadi_tyre.ring import ModalBasis
from casadi_tyre.solvers.gram import TrigGram

PAIRS = [(0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2)]


@pytest.mark.parametrize("overrides", [{}, {"P": 2.6e5, "E": 8.0e9, "k_theta": 0.9e6}])
def test_gram_identity_equals_dense_product(overrides):
    params = load_parameters().with_overrides(n_nodes=120, **overrides)
    structure = TrigGram.of(ModalBasis(load_parameters().with_overrides(n_nodes=120), "string"), PAIRS)
    basis = ModalBasis(params, "string")  # same columns, other amplitudes: the values follow the parameters
    rng = np.random.default_rng(3)
    nodes = np.arange(-25, 26) % 120
    weights = rng.normal(size=(len(PAIRS), len(nodes)))
    G = structure.numeric(basis, weights, nodes)
    shapes = [basis.phi_r[nodes], basis.phi_t[nodes], basis.phi_beta[nodes]]
    dense = np.zeros_like(G)
    for w, (f, g) in zip(weights, PAIRS):
        block = shapes[f].T @ (w[:, None] * shapes[g])
        dense += block if f == g else block + block.T
    assert np.abs(G - dense).max() <= 3e-14 * np.abs(dense).max()  # measured 9.5e-15
