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


@pytest.mark.parametrize("sidewall, selection", [("linear", "complete"), ("string", "complete"), ("string", 300.0)])
def test_harmonic_coefficients_reproduce_the_sampled_shapes(sidewall, selection):
    """ModalBasis.harmonics (read off the amplitudes A, B) against the sampled node fields u_r, u_theta
    and beta = (u_theta - du_r/dtheta) / R, and against a least-squares fit of cos/sin to the samples
    (the numerical projection used before). Measured at 120 nodes: <= 2.8e-16 of the largest field value;
    the fit <= 2.3e-15."""
    basis = ModalBasis(load_parameters().with_overrides(n_nodes=120), sidewall, selection)
    n, alpha, gamma = basis.harmonics
    th = basis.theta
    c, s = np.cos(np.outer(th, n)), np.sin(np.outer(th, n))
    for f, sampled in enumerate((basis.phi_r, basis.phi_t, basis.phi_beta)):
        scale = np.abs(sampled).max()
        assert np.abs(alpha[f] * c + gamma[f] * s - sampled).max() <= 2e-15 * scale
        fitted = [np.linalg.lstsq(np.c_[c[:, j], s[:, j]], sampled[:, j], rcond=None)[0] for j in range(len(n))]
        fitted = np.array(fitted).T  # 2 x n_modes; sin n theta = 0 at the nodes for n = 0: minimum norm
        assert np.abs(fitted - np.array([alpha[f], gamma[f]])).max() <= 2e-14 * np.abs(alpha[f]).max()
