"""The friction path's window inverse (solvers/window_inverse.py) against the direct dense algebra it
replaces: after each low-rank update (elements joining, leaving, changing state) the kept inverse equals
numpy's inverse of I + G_AA H_A formed from scratch, and its solves with drifted blocks equal
numpy.linalg.solve of the whole (I + G H) system."""

import numpy as np
import pytest

from casadi_tyre.solvers.window_inverse import WindowInverse

N_EL = 12


def _problem(seed=0):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((3 * N_EL, 3 * N_EL))
    G = A @ A.T / (3 * N_EL) + 0.1 * np.eye(3 * N_EL)  # flexibility: symmetric positive definite
    B = rng.standard_normal((N_EL, 3, 3))
    H = np.einsum("aij,akj->aik", B, B)  # stick blocks: symmetric positive semidefinite
    slip = H + 0.3 * rng.standard_normal((N_EL, 3, 3))  # slip blocks: not symmetric
    return G, H, slip


def _direct(G, H_all, order):
    """(I + G_AA H_A)^-1 for the elements ``order``, from scratch."""
    ie = (3 * np.asarray(order)[:, None] + np.arange(3)).ravel()
    S = np.eye(len(ie)) + G[np.ix_(ie, ie)] @ _blockdiag(H_all[order])
    return np.linalg.inv(S)


def _blockdiag(H):
    out = np.zeros((3 * len(H), 3 * len(H)))
    for i, h in enumerate(H):
        out[3 * i:3 * i + 3, 3 * i:3 * i + 3] = h
    return out


def _full(G, H_all, mode):
    """I + G H on the whole window (H zero off contact)."""
    Hd = _blockdiag(np.where((mode > 0)[:, None, None], H_all, 0.0))
    return np.eye(3 * N_EL) + G @ Hd


def test_low_rank_updates_equal_the_direct_inverse():
    G, H, slip = _problem()
    inv = WindowInverse(G)
    mode = np.zeros(N_EL, int)
    worst = 0.0
    steps = [("touch", [4, 5, 6]), ("touch", [3, 7]), ("touch", [2]), ("slip", [2]),
             ("touch", [8, 1]), ("lift", [2]), ("stick", [7]), ("slip", [3, 8]), ("lift", [1, 8])]
    for what, els in steps:
        mode[els] = {"touch": 1, "stick": 1, "slip": 2, "lift": 0}[what]
        H_all = np.where((mode == 2)[:, None, None], slip, H)
        inv.sync(mode, H_all)
        assert sorted(inv.A) == list(np.flatnonzero(mode > 0))
        ref = _direct(G, H_all, inv.A)
        worst = max(worst, float(np.abs(inv.Sinv - ref).max() / np.abs(ref).max()))
    # one rebuild (the first set), the rest low-rank (a set more than half new is rebuilt instead)
    assert inv.stats["factorisations"] == 1
    assert min(inv.stats[k] for k in ("border_updates", "remove_updates", "block_updates")) >= 2
    assert worst <= 1e-14  # measured 7.9e-16


@pytest.mark.parametrize("rtol", [1e-6, 1e-12])
def test_solves_with_drifted_blocks_equal_the_dense_solve(rtol):
    """The blocks drift from those the inverse holds (the tread's geometry along the path): the
    refined solve reaches rtol on the exact system."""
    G, H, _ = _problem(1)
    inv = WindowInverse(G)
    mode = np.zeros(N_EL, int)
    mode[3:9] = 1
    inv.sync(mode, H)
    rng = np.random.default_rng(2)
    drifted = H * (1 + 0.02 * rng.standard_normal((N_EL, 1, 1)))  # 2 %, as measured along a path
    b = rng.standard_normal(3 * N_EL)
    J = _full(G, drifted, mode)
    # measured (error over rtol): solve 0.045 / 0.08, solve_G 0.89 / 1.6 at rtol 1e-6 / 1e-12
    x = inv.solve(mode, drifted, b, rtol)
    ref = np.linalg.solve(J, b)
    assert np.abs(x - ref).max() / np.abs(ref).max() <= 10 * rtol
    assert inv.stats["refinements"] >= 1  # the drift needed refinement
    q = np.where(np.repeat(mode > 0, 3), rng.standard_normal(3 * N_EL), 0.0)
    t = inv.solve_G(mode, drifted, q, rtol)
    ref_t = np.linalg.solve(J, G @ q)
    assert np.abs(t - ref_t).max() / np.abs(ref_t).max() <= 10 * rtol
    assert np.allclose(inv.times_G(mode, drifted, q), G @ q, rtol=1e-14, atol=0)
