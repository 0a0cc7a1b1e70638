"""The condensed step Jacobian of transient rolling (solvers/rolling_linalg.py) against the assembled system.

The reference writes out the whole (m + 2 J [+ 1])^2 step Jacobian block by block from the same element
derivatives (the layout the transient solver factorised with a sparse LU before) and solves it with a dense
LAPACK solve; the condensed form eliminates the tread blocks slot by slot instead. Random element
derivatives, with the elements of a "free" stretch exerting no force (their rows of dQ zero), as in the
solver.
"""

import numpy as np
import pytest

from casadi_tyre.solvers.rolling_linalg import CondensedLU


def _case(seed, m=7, J=11, wheel=False):
    rng = np.random.default_rng(seed)
    jl = rng.normal(size=(6, J, 9))
    jl[0:2, :, 6:8] += 4 * np.eye(2)[:, None, :]  # the element's own 2 x 2 block: well conditioned
    jl[2:6, :3] = 0.0  # free elements ahead of the contact: no force on the belt
    Tz3, Dz3 = rng.normal(size=(3, J, m)), rng.normal(size=(3, J, m))
    P = rng.normal(size=(m, m)) + 10 * np.eye(m)
    spin = None
    if wheel:
        spin = (rng.normal(size=m), rng.normal(size=(6, J)), rng.normal(size=m), 3.0)
    return jl, Tz3, Dz3, P, spin


def _assembled(jl, Tz3, Dz3, P, spin):
    """The full step Jacobian, rows [belt; contact, Coulomb (per slot, all contact rows first); wheel],
    columns [eta; delta_n, delta_t; Omega_z]."""
    _, J, m = Tz3.shape
    n = m + 2 * J + (spin is not None)
    A = np.zeros((n, n))
    d_eta = sum(jl[:, :, c, None] * Tz3[c] + jl[:, :, 3 + c, None] * Dz3[c] for c in range(3))  # (6, J, m)
    A[:m, :m] = P - Tz3.reshape(3 * J, m).T @ d_eta[2:5].reshape(3 * J, m)
    for a in range(2):
        A[m + a * J:m + (a + 1) * J, :m] = d_eta[a]
        for c in range(2):
            A[m + a * J + np.arange(J), m + c * J + np.arange(J)] = jl[a, :, 6 + c]
        for j in range(J):
            A[:m, m + a * J + j] = -sum(Tz3[c, j] * jl[2 + c, j, 6 + a] for c in range(3))
    if spin is not None:
        belt_om, d_out_om, w_eta, w_om = spin
        A[:m, -1] = belt_om - np.einsum("cjm,cj->m", Tz3, d_out_om[2:5])
        A[m:m + 2 * J, -1] = d_out_om[0:2].ravel()
        A[-1, :m], A[-1, -1] = w_eta, w_om
    return A


@pytest.mark.parametrize("wheel", [False, True])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_condensed_solve_equals_the_assembled_system(seed, wheel):
    """Measured over the six cases: largest |x - x_ref| / max |x_ref| 5.5e-16 .. 3.4e-14, residual
    |A x - rhs| / max |rhs| <= 1.4e-14 (round-off of the two factorisations)."""
    case = _case(seed, wheel=wheel)
    lu = CondensedLU(*case)
    A = _assembled(*case)
    assert lu.shape == A.shape
    rhs = np.random.default_rng(10 + seed).normal(size=A.shape[0])
    x = lu.solve(rhs)
    ref = np.linalg.solve(A, rhs)
    assert np.abs(x - ref).max() <= 1e-13 * np.abs(ref).max()
    assert np.abs(A @ x - rhs).max() <= 1e-13 * np.abs(rhs).max()
    assert lu.contact_slots == 11 - 3  # the free stretch (no force on the belt) is left out of the sum


def test_a_singular_tread_block_is_reported():
    jl, Tz3, Dz3, P, spin = _case(0)
    jl[0:2, 4, 6:8] = 0.0
    with pytest.raises(RuntimeError, match="singular tread block"):
        CondensedLU(jl, Tz3, Dz3, P, spin)
