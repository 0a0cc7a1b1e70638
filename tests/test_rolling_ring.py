"""The spinning ring in the fixed frame (casadi_tyre.model.rolling) against closed forms (ROLLING.md 1, 3).

The references are written out here from the ring equations (MODEL.md 2 and ROLLING.md 1.1/1.2): the
per-harmonic quartics are built from the harmonic stiffness formulas and solved with np.roots; none
of them calls the code under test.
"""

import math

import numpy as np
import pytest

from casadi_tyre.model.rolling import (centrifugal_load, centrifugal_matrix, d_theta, damping_matrix,
                                       gyroscopic_matrix, rim_force, rim_torque, spin_stiffness,
                                       spinning_frequencies)
from casadi_tyre.model.tyre import TyreModel
from casadi_tyre.ring import ModalBasis, sample_shapes


def _harmonic(p, n):
    """K00, K01, K11 of harmonic n (MODEL.md 2.1), written out again."""
    R, D, K, N = p.R, p.E * p.b * p.d**3 / 12, p.E * p.b * p.d, p.P * p.b * p.R
    return (D * n**4 / R**4 + K / R**2 + N * n**2 / R**2 + p.k_r,
            D * n**3 / R**4 + K * n / R**2 + N * n / R**2,
            D * n**2 / R**4 + K * n**2 / R**2 + N * n**2 / R**2 + p.k_theta)


def _quartic_fixed(p, n, om, alpha=1.0):
    """Signed roots (Hz) of (K00 - m w^2 - 2 m n Om w)(K11 - m w^2 - 2 m n Om w) = (K01 - 2 m Om w)^2
    (ROLLING.md 1.2), with the residual -(1 - alpha) m Om^2 [[1+n^2, 2in], [-2in, 1+n^2]]."""
    m = p.rho * p.b * p.d
    a, b, c = _harmonic(p, n)
    s = (1 - alpha) * m * om**2
    a, c, b = a - s * (1 + n * n), c - s * (1 + n * n), b - 2 * n * s
    P1 = np.poly1d([-m, -2 * m * n * om, a])
    P2 = np.poly1d([-m, -2 * m * n * om, c])
    P3 = np.poly1d([-2 * m * om, b])
    return np.sort(np.roots((P1 * P2 - P3 * P3).coeffs).real) / (2 * math.pi)


def _quartic_rotating(p, n, om):
    """Signed roots (Hz) of (K00 + m n^2 Om^2 - m w^2)(K11 + m n^2 Om^2 - m w^2) = (K01 + 2 m n Om^2 - 2 m Om w)^2
    (ROLLING.md 1.1, co-rotating frame, Green hoop tension T = m Om^2 R^2)."""
    m = p.rho * p.b * p.d
    a, b, c = _harmonic(p, n)
    P1 = np.poly1d([-m, 0, a + m * n * n * om**2])
    P2 = np.poly1d([-m, 0, c + m * n * n * om**2])
    P3 = np.poly1d([-2 * m * om, b + 2 * m * n * om**2])
    return np.sort(np.roots((P1 * P2 - P3 * P3).coeffs).real) / (2 * math.pi)


def _harmonic_basis(params, n):
    sel = [(0, "rotation"), (0, "tangential")] if n == 0 else [(n, "radial"), (n, "tangential")]
    return ModalBasis(params, "linear", sel)


@pytest.mark.parametrize("om", [0.0, 30.0, -100.0, 100.0])
def test_modal_frequencies_match_the_closed_form_quartic(params, om):
    # measured: largest relative difference 2e-13 (n = 0..12)
    for n in range(0, 13):
        exact = np.sort(np.abs(_quartic_fixed(params, n, om)))
        modal = spinning_frequencies(_harmonic_basis(params, n), om)
        modal = modal[-4:] if n > 0 else modal[-2:]  # n = 0: one real pair of +-roots per mode
        exact = exact if n > 0 else exact[::2]  # n = 0: the quartic repeats each |root|
        np.testing.assert_allclose(modal, exact, rtol=1e-6)


def test_zero_spin_gives_todays_frequencies(params):
    basis = ModalBasis(params, "linear", 700.0)
    today = np.sort([m.frequency_hz for m, _ in basis.columns])
    np.testing.assert_allclose(spinning_frequencies(basis, 0.0), today, rtol=1e-9)
    # MODEL.md 7/ROLLING.md 1.5: rotation 64.4, radial n = 1..5 at 88, 108, 127, 149, 173, breathing 610.5 Hz
    f = {(m.n, m.group): m.frequency_hz for m in basis.modes}
    assert f[(0, "rotation")] == pytest.approx(64.40, abs=0.005)
    assert f[(0, "tangential")] == pytest.approx(610.51, abs=0.005)
    assert [round(f[(n, "radial")]) for n in range(1, 6)] == [88, 108, 127, 149, 173]


# ROLLING.md 1.4, Hz: (n, branch) -> fixed 30 rad/s (against, with), fixed 100 rad/s, rotating 100 rad/s
TABLE = {
    (0, "rotation"): ((64.40, 64.40), (64.32, 64.32), (64.32, 64.32)),
    (0, "breathing"): ((610.59, 610.59), (611.35, 611.35), (611.35, 611.35)),
    (1, "radial"): ((87.96, 87.96), (87.96, 87.96), (103.87, 72.05)),
    (1, "tangential"): ((846.07, 865.17), (824.33, 887.99), (840.24, 872.07)),
    (2, "radial"): ((102.64, 114.08), (90.81, 128.92), (122.64, 97.09)),
    (3, "radial"): ((116.14, 139.04), (94.51, 170.83), (142.25, 123.08)),
    (5, "radial"): ((152.38, 196.44), (114.51, 261.38), (194.09, 181.80)),
}


@pytest.mark.parametrize("key", list(TABLE))
def test_wave_splitting_table(params, key):
    n, branch = key
    basis = _harmonic_basis(params, n)
    for k, om in enumerate((30.0, 100.0)):
        f = spinning_frequencies(basis, om)[-4:] if n else spinning_frequencies(basis, om)[-2:]
        if n == 0:
            value = f[0] if branch == "rotation" else f[1]
            assert round(value, 2) == pytest.approx(TABLE[key][k][0], abs=0.0051)
            continue
        pair = sorted(f[:2] if branch == "radial" else f[2:])
        assert [round(x, 2) for x in pair] == pytest.approx(sorted(TABLE[key][k]), abs=0.0051)
    if n:  # rotating frame, 100 rad/s: the co-rotating quartic
        rot = _quartic_rotating(params, n, 100.0)
        mags = np.sort(np.abs(rot))
        pair = mags[:2] if branch == "radial" else mags[2:]
        assert [round(x, 2) for x in pair] == pytest.approx(sorted(TABLE[key][2]), abs=0.0051)


@pytest.mark.parametrize("n", [1, 2, 3, 7])
def test_fixed_is_rotating_minus_n_omega(params, n):
    # omega_fixed = omega_rot - n Omega_z: the two independently derived quartics; measured agreement 1e-10 Hz
    for om in (30.0, -100.0):
        shifted = np.sort(_quartic_rotating(params, n, om) - n * om / (2 * math.pi))
        np.testing.assert_allclose(shifted, _quartic_fixed(params, n, om), rtol=1e-9, atol=1e-9)


def test_n1_does_not_split_in_the_fixed_frame(params):
    basis = _harmonic_basis(params, 1)
    f = spinning_frequencies(basis, 100.0)
    # rigid translation: spin changes nothing to first order (inextensible); the extensible ring splits
    # by 0.0016 Hz at 100 rad/s (measured; the quartic gives the same), against 38 Hz for n = 2
    assert f[1] - f[0] < 2e-3
    assert f[0] == pytest.approx(87.96, abs=0.005)
    assert np.diff(spinning_frequencies(_harmonic_basis(params, 2), 100.0)[:2])[0] > 30.0


def test_gyroscopic_matrix_structure_and_closed_form(params):
    basis = ModalBasis(params, "linear", 1200.0)
    G = gyroscopic_matrix(basis)
    scale = np.abs(G).max()
    assert np.abs(G + G.T).max() < 1e-12 * scale  # skew
    R, m = params.R, params.m
    for j, (mj, oj) in enumerate(basis.columns):
        for k, (mk, ok) in enumerate(basis.columns):
            if mj.n != mk.n or (oj == ok and mj.n > 0):
                assert abs(G[j, k]) < 1e-12 * scale, (mj, oj, mk, ok)  # block-diagonal in n, cos <-> sin
            elif mj.n > 0 and oj == "cos":
                n = mj.n
                expected = 2 * math.pi * R * m * (n * (mj.A * mk.A + mj.B * mk.B) + mj.A * mk.B + mk.A * mj.B)
                assert G[j, k] == pytest.approx(expected, rel=1e-12)
    jb = next(j for j, (md, _) in enumerate(basis.columns) if md.key == (0, "tangential"))
    jr = next(j for j, (md, _) in enumerate(basis.columns) if md.key == (0, "rotation"))
    assert G[jb, jr] == pytest.approx(-4 * math.pi * R * m, rel=1e-12)


def test_d_theta_is_the_derivative_and_damping_is_circulatory(params):
    basis = ModalBasis(params, "linear", 900.0)
    D = d_theta(basis)
    eta = np.random.default_rng(1).normal(size=basis.n_modes)
    theta = np.random.default_rng(2).uniform(-np.pi, np.pi, 7)
    h = 1e-6  # central differences of the sampled shapes: error ~ h^2 n^3 < 1e-8
    plus, minus = sample_shapes(basis.modes, theta + h), sample_shapes(basis.modes, theta - h)
    here = sample_shapes(basis.modes, theta)
    np.testing.assert_allclose(here.r @ (D @ eta), (plus.r - minus.r) @ eta / (2 * h), atol=1e-6)
    np.testing.assert_allclose(here.t @ (D @ eta), (plus.t - minus.t) @ eta / (2 * h), atol=1e-6)
    CD = damping_matrix(basis) @ D
    assert np.abs(CD + CD.T).max() < 1e-12 * np.abs(CD).max()
    A = spin_stiffness(basis, -50.0)
    np.testing.assert_allclose(0.5 * (A + A.T), np.diag(basis.stiffness), rtol=0, atol=1e-9 * basis.stiffness.max())


def test_centrifugal_breathing_growth(params):
    # u_Omega = m Omega^2 R / (K/R^2 + k_r): 0.018 mm at 30 rad/s, 0.20 mm at 100 rad/s (ROLLING.md 1.1)
    basis = ModalBasis(params, "linear", 700.0)
    jb = basis.breathing_column
    for om, mm in ((30.0, 0.018), (100.0, 0.20)):
        u = centrifugal_load(basis, om)[jb] / basis.stiffness[jb]
        assert round(u * 1e3, 3 if om == 30 else 2) == pytest.approx(mm, abs=1e-12)
        f = centrifugal_load(basis, om)
        assert abs(np.delete(f, jb)).max() < 1e-15 * f[jb]  # round-off of the node sums only


def test_rim_force_and_torque_against_the_node_sum(params):
    model = TyreModel(params, "linear", 1000.0)
    basis = model.basis
    eta = np.random.default_rng(3).normal(scale=1e-3, size=basis.n_modes)
    np.testing.assert_allclose(rim_force(basis, eta), model.wheel_force(eta), rtol=1e-10)
    u_t = basis.phi_t @ eta
    node_sum = -params.k_theta * params.ds * params.R * u_t.sum()  # torque of -k_theta u_theta e_theta at R
    assert rim_torque(basis, eta) == pytest.approx(node_sum, rel=1e-10)


def test_hoop_share_alpha_creates_a_critical_speed(params):
    # ROLLING.md 1.4: critical speed V = Omega R at n = 8: alpha = 0 -> 64 m/s, 0.5 -> 90 m/s (measured
    # here from the modal stiffness: 63.67 and 90.06 m/s; the quartic gives the same). alpha = 1: none.
    for alpha, v_c in ((0.0, 64.0), (0.5, 90.0)):
        basis = _harmonic_basis(params.with_overrides(alpha=alpha, beta=0.0), 8)
        lowest = lambda om: np.linalg.eigvalsh(spin_stiffness(basis, om)).min()  # noqa: E731
        lo, hi = 1.0, 2000.0
        assert lowest(lo) > 0 > lowest(hi)
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if lowest(mid) > 0 else (lo, mid)
        assert round(lo * params.R) == v_c
        assert min(abs(_quartic_fixed(params, 8, lo, alpha))) < 1e-3  # a standing wave (0 Hz) there
    basis = _harmonic_basis(params.with_overrides(beta=0.0), 8)
    assert np.linalg.eigvalsh(spin_stiffness(basis, 2000.0)).min() == pytest.approx(
        np.linalg.eigvalsh(spin_stiffness(basis, 0.0)).min(), rel=1e-12)
    # the hoop operator's entries: pi R m [(1+n^2)(A_j A_k + B_j B_k) + 2n (A_j B_k + B_j A_k)], same orientation
    L, n = centrifugal_matrix(basis), 8
    for j, (mj, oj) in enumerate(basis.columns):
        for k, (mk, ok) in enumerate(basis.columns):
            expected = 0.0 if oj != ok else math.pi * params.R * params.m * (
                (1 + n * n) * (mj.A * mk.A + mj.B * mk.B) + 2 * n * (mj.A * mk.B + mj.B * mk.A))
            assert L[j, k] == pytest.approx(expected, rel=1e-12, abs=1e-12 * np.abs(L).max())
