"""Ring modes and the modal basis (MODEL.md section 2), each against an independent fact."""

import math

import numpy as np
import pytest

from casadi_tyre import ModalBasis, ParameterError, load_parameters, ring_modes, select_modes


def radial(modes):
    return {m.n: m for m in modes if m.group == "radial"}


def test_default_radial_frequencies_match_paper_fig1(params):
    """MODEL.md section 7: k_r, k_theta were calibrated to the paper's Fig. 1 radial frequencies."""
    paper = {1: 88.0, 2: 108.0, 3: 127.0, 4: 149.0, 5: 173.0}
    got = radial(ring_modes(params))
    for n, f in paper.items():
        assert got[n].frequency_hz == pytest.approx(f, rel=0.01)


def test_n0_modes_closed_form(params):
    modes = {m.key: m for m in ring_modes(params)}
    breathing = math.sqrt((params.K / params.R**2 + params.k_r) / params.m)
    assert modes[(0, "tangential")].omega == pytest.approx(breathing, rel=1e-12)
    assert modes[(0, "rotation")].omega == pytest.approx(math.sqrt(params.k_theta / params.m), rel=1e-12)
    # MODEL.md 7: rotation ~ 64 Hz, breathing ~ 610 Hz
    assert modes[(0, "rotation")].frequency_hz == pytest.approx(64, abs=1)
    assert modes[(0, "tangential")].frequency_hz == pytest.approx(610, abs=2)


def test_free_ring_has_zero_frequency_rigid_body_modes(params):
    free = params.with_overrides(k_r=0.0, k_theta=0.0)
    modes = {m.key: m for m in ring_modes(free)}
    reference = modes[(2, "radial")].omega
    assert modes[(1, "radial")].omega <= 1e-6 * reference
    assert modes[(0, "rotation")].omega == 0.0
    # the n = 1 radial shape is then a rigid translation: A = -B (u_r = cos, u_theta = -sin)
    assert modes[(1, "radial")].A == pytest.approx(-modes[(1, "radial")].B, rel=1e-9)


def inextensible(p, n):
    num = p.D * n**2 * (n**2 - 1) ** 2 / p.R**4 + p.N * n**2 * (n**2 - 1) / p.R**2 + p.k_r * n**2 + p.k_theta
    return math.sqrt(num / (p.m * (n**2 + 1)))


def test_radial_branch_tends_to_inextensible_limit(params):
    """E*b*d grows by s^2 while E*b*d^3 and the mass per length stay fixed: error ~ 1/(E b d)."""
    errors = []
    for s in (1.0, 3.0, 9.0):
        p = params.with_overrides(E=params.E * s**3, d=params.d / s, rho=params.rho * s)
        assert p.D == pytest.approx(params.D) and p.m == pytest.approx(params.m)
        got = radial(ring_modes(p))
        errors.append(max(abs(got[n].omega / inextensible(p, n) - 1) for n in range(1, 11)))
    assert errors[0] > errors[1] > errors[2]
    assert errors[1] / errors[2] == pytest.approx(9.0, rel=5e-4)  # O(1/K) convergence (measured 8.9987)
    assert errors[2] < 2e-5


def test_second_tyre_against_closed_form_2x2():
    """A truck-like ring, eigenvalues of K_n/m from the quadratic formula, written out independently."""
    truck = dict(R=0.5, b=0.3, d=5e-3, E=20e9, rho=7000.0, P=8e5, k_r=3e6, k_theta=1e6, beta=2e-4,
                 R_w=0.3, l_string=0.25, l_tread=0.015, k_tread_r=5e8, c_tread_r=1e6, k_tread_t=2e8,
                 c_tread_t=4e5, mu=0.8, n_nodes=200)
    p = load_parameters(overrides=truck)
    Dm, Km, Nm = 20e9 * 0.3 * 5e-3**3 / 12, 20e9 * 0.3 * 5e-3, 8e5 * 0.3 * 0.5
    mass = 7000.0 * 0.3 * 5e-3
    R = 0.5
    got = {m.key: m.omega for m in ring_modes(p)}
    for n in range(1, 51):
        a = Dm * n**4 / R**4 + Km / R**2 + Nm * n**2 / R**2 + 3e6
        b = Dm * n**3 / R**4 + Km * n / R**2 + Nm * n / R**2
        c = Dm * n**2 / R**4 + Km * n**2 / R**2 + Nm * n**2 / R**2 + 1e6
        root = math.sqrt(((a - c) / 2) ** 2 + b**2)
        low, high = ((a + c) / 2 - root) / mass, ((a + c) / 2 + root) / mass
        assert got[(n, "radial")] == pytest.approx(math.sqrt(low), rel=1e-10)
        assert got[(n, "tangential")] == pytest.approx(math.sqrt(high), rel=1e-10)


def test_complete_basis_size_and_mass_orthogonality(params):
    basis = ModalBasis(params)
    assert basis.n_modes == 4 * params.n_max + 2 == 402
    gram = params.m * params.ds * (basis.phi_r.T @ basis.phi_r + basis.phi_t.T @ basis.phi_t)
    assert np.allclose(np.diag(gram), basis.mass, rtol=1e-12)
    off = gram - np.diag(np.diag(gram))
    assert np.abs(off).max() < 2e-14 * basis.mass.max()  # measured 5.3e-15 (discrete orthogonality)
    # normalised shapes (A^2 + B^2 = 1): M_j = m*pi*R for n >= 1, 2*pi*R*m for n = 0
    n = np.array([m.n for m, _ in basis.columns])
    expected = np.where(n == 0, 2 * np.pi * params.R * params.m, np.pi * params.R * params.m)
    assert np.allclose(basis.mass, expected, rtol=1e-12)
    assert np.allclose(basis.stiffness, basis.omega**2 * basis.mass)
    assert np.allclose(basis.zeta, params.beta * basis.omega / 2)


def test_complete_basis_reproduces_band_limited_fields(params):
    rng = np.random.default_rng(1)
    basis = ModalBasis(params)
    th = basis.theta
    u_r = np.zeros_like(th)
    u_t = np.zeros_like(th)
    for n in range(params.n_max + 1):
        a, b, c, d = rng.normal(size=4) / (1 + n)
        u_r += a * np.cos(n * th) + b * np.sin(n * th)
        u_t += c * np.cos(n * th) + d * np.sin(n * th)
    eta = basis.project(u_r, u_t)
    r, t = basis.displacement(eta)
    assert np.abs(r - u_r).max() < 1e-12 and np.abs(t - u_t).max() < 1e-12
    # a harmonic above n_max is not representable: the projection loses it
    r, t = basis.displacement(basis.project(np.cos((params.n_max + 5) * th), 0 * th))
    assert np.abs(r).max() < 1e-12


def test_normal_rotation_of_rigid_motions(params):
    """MODEL.md 1: a rigid translation rotates no normal; a rigid rotation u_theta = c turns all by c/R."""
    basis = ModalBasis(params)
    th = basis.theta
    vx, vy, c = 0.003, -0.002, 0.004
    trans = basis.project(vx * np.sin(th) - vy * np.cos(th), vx * np.cos(th) + vy * np.sin(th))
    assert np.abs(basis.phi_beta @ trans).max() < 5e-12 * math.hypot(vx, vy) / params.R  # measured 1.6e-12
    rot = basis.project(0 * th, c + 0 * th)
    assert np.allclose(basis.phi_beta @ rot, c / params.R, rtol=1e-12)


def test_analytic_slope_matches_finite_difference(params):
    basis = ModalBasis(params, selection=40.0 * 10)  # modes up to 400 Hz
    th = basis.theta
    h = th[1]
    central = (np.roll(basis.phi_r, -1, axis=0) - np.roll(basis.phi_r, 1, axis=0)) / (2 * h)
    n = np.array([m.n for m, _ in basis.columns])
    # central difference error is (n h)^2/6 relative for harmonic n
    bound = (n * h) ** 2 / 6 * np.maximum(n, 1) * 1.01 + 1e-12
    assert np.all(np.abs(central - basis.dphi_r).max(axis=0) <= bound)


def test_cut_off_selection(params):
    modes = ring_modes(params)
    for f_cut in (100.0, 200.0, 400.0, 1000.0, 5000.0):
        # strict cut-off: exactly the modes at or below f_cut; the default also keeps breathing (610 Hz)
        kept = select_modes(modes, f_cut, keep_breathing=False)
        assert all(m.frequency_hz <= f_cut for m in kept)
        assert {m.key for m in modes if m.frequency_hz <= f_cut} == {m.key for m in kept}
        assert {m.key for m in select_modes(modes, f_cut)} == {m.key for m in kept} | {(0, "tangential")}
    kept = select_modes(modes, 1000.0)
    assert {(0, "rotation"), (0, "tangential"), (1, "tangential"), (21, "radial")} <= {m.key for m in kept}
    assert (22, "radial") not in {m.key for m in kept}
    basis = ModalBasis(params, selection=1000.0)
    assert basis.n_modes == 2 * len(kept) - 2  # two n = 0 modes have no sin partner


def test_explicit_selection(params):
    basis = ModalBasis(params, selection=[(0, "tangential"), (3, "radial"), (5, "radial")])
    assert [m.key for m in basis.modes] == [(0, "tangential"), (3, "radial"), (5, "radial")]
    assert basis.n_modes == 5


def test_string_sidewall_basis_has_no_k_r(params):
    string = {m.key: m.omega for m in ring_modes(params, "string")}
    linear_without_kr = {m.key: m.omega for m in ring_modes(params.with_overrides(k_r=0.0))}
    assert string == linear_without_kr
    assert string[(0, "tangential")] == pytest.approx(math.sqrt(params.K / params.R**2 / params.m))


def test_participation_combines_cos_sin_pairs(params):
    basis = ModalBasis(params, selection=700.0)
    eta = np.zeros(basis.n_modes)
    j_cos = next(j for j, (m, o) in enumerate(basis.columns) if m.key == (3, "radial") and o == "cos")
    eta[j_cos], eta[j_cos + 1] = 3e-3, -4e-3
    eta[basis.breathing_column] = -1e-3
    part = {(n, g): a for n, g, a in basis.participation(eta)}
    assert part[(3, "radial")] == pytest.approx(5e-3)
    assert part[(0, "tangential")] == pytest.approx(-1e-3)  # n = 0 keeps its sign
    assert part[(2, "radial")] == 0.0


@pytest.mark.parametrize(
    "selection, fragment",
    [
        (10.0, "f_cut = 10 Hz keeps no mode; valid range is f_cut >= 64.41 Hz"),  # printed bound rounded up: accepted
        (math.nan, "keeps no mode"),
        ("some", "mode selection must be 'complete'"),
        ([(101, "radial")], "n must be in 0..100"),
        ([(0, "radial")], "no mode (0, 'radial')"),
        ([], "empty"),
        ([("x",)], "a mode is given as (n, group)"),
    ],
)
def test_bad_selection(params, selection, fragment):
    with pytest.raises(ParameterError) as err:
        ModalBasis(params, selection=selection)
    assert fragment in str(err.value)


def test_bad_sidewall(params):
    with pytest.raises(ParameterError, match="sidewall must be one of"):
        ModalBasis(params, sidewall="rubber")
