"""Geometrically exact belt kinematics (kinematics="nonlinear", model/kinematics.py, solvers/exact.py).

Targets come from the independent derivation in the shared KINEMATICS.md (numpy/sympy checks that do
not use casadi_tyre) and from closed forms written out here; none is produced by the code under test.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from casadi_tyre.errors import ParameterError
from casadi_tyre.model import TyreModel
from casadi_tyre.model.kinematics import TERMS
from casadi_tyre.parameters import load_parameters
from casadi_tyre.solvers import exact
from casadi_tyre.solvers.static import StaticSolver

N_NODES = 100


@pytest.fixture(scope="module")
def params():
    return load_parameters("tsotras2009").with_overrides({"n_nodes": N_NODES})


@pytest.fixture(scope="module")
def exact_linear(params):
    return TyreModel(params, "linear", kinematics="nonlinear")


def test_unknown_kinematics_is_a_parameter_error(params):
    with pytest.raises(ParameterError, match=r"kinematics must be one of \('linear', 'nonlinear'\)"):
        TyreModel(params, kinematics="exact")


def test_rolling_refuses_nonlinear_kinematics(params):
    """Rolling (steady and transient) is linear-kinematics only: a clear error, not the linear ring with the
    exact tread angle (transients with exact kinematics: tests/test_exact_transient.py)."""
    from casadi_tyre.simulation import Tyre

    tyre = Tyre(params, kinematics="nonlinear")
    with pytest.raises(ParameterError, match=r"valid kinematics here: \('linear',\)"):
        tyre.run_rolling(0.01, speed=10.0)
    with pytest.raises(ParameterError, match=r"valid kinematics here: \('linear',\)"):
        tyre.run_rolling(0.01, speed=10.0, steady=False)


def test_field_derivatives_match_spectral_derivatives(exact_linear):
    """u_theta', u_r'' and u_theta'' of the analytic field basis equal FFT derivatives of the sampled
    shapes (exact for the band-limited fields n <= N/4); beta equals the ring's phi_beta."""
    f, b = exact_linear.fields, exact_linear.basis
    k = np.fft.fftfreq(N_NODES, 1.0 / N_NODES)

    def d(x):
        return np.real(np.fft.ifft(1j * k[:, None] * np.fft.fft(x, axis=0), axis=0))

    R = exact_linear.params.R
    refs = [(b.phi_r + d(b.phi_t)) / R, b.phi_beta, (d(b.phi_r) + d(d(b.phi_t))) / R, (d(b.phi_t) - d(d(b.phi_r))) / R]
    for shape, ref in zip(f.shapes[2:], refs):  # measured: 4e-14 of the largest entry (FFT round-off)
        assert np.max(np.abs(shape - ref)) < 1e-12 * np.max(np.abs(ref))


def _terms(model, eta):
    return exact.belt_energy_terms(model, eta)


def test_rigid_translation_has_zero_strain(exact_linear):
    """A rigid translation a: eps = beta = 0 exactly, no membrane/bending energy, no area change."""
    th, a = exact_linear.theta, np.array([0.012, -0.007])
    u_r = a[0] * np.sin(th) - a[1] * np.cos(th)
    u_t = a[0] * np.cos(th) + a[1] * np.sin(th)
    eta = exact_linear.basis.project(u_r, u_t)
    F = exact_linear.fields.fields(eta)
    assert np.allclose(F[0], u_r, atol=1e-15) and np.allclose(F[1], u_t, atol=1e-15)
    assert np.max(np.abs(F[2:])) < 1e-11  # measured 1.7e-13 (round-off of the projection, times n^2)
    t = _terms(exact_linear, eta)
    assert t["membrane"] < 1e-15 and t["bending"] < 1e-15  # J; the translation moves ~14 mm
    assert abs(t["pressure"]) < 1e-9  # P b dA with dA = 0 to round-off (P b R^2 ~ 3e3 J scale)


@pytest.mark.parametrize("alpha", [0.1, 0.7, 2.0])
def test_rigid_rotation_is_exact(exact_linear, alpha):
    """Rigid rotation by alpha: u_r = R(cos a - 1), u_theta = R sin a (breathing and rotation modes).
    Exact: lambda = 1, psi = alpha, no strain energy, no area change; the linear strain is cos a - 1."""
    R = exact_linear.params.R
    b = exact_linear.basis
    eta = np.zeros(b.n_modes)
    eta[_column(b, 0, "tangential")] = R * (np.cos(alpha) - 1)  # breathing: u_r = 1 per unit amplitude
    eta[_column(b, 0, "rotation")] = R * np.sin(alpha)  # rotation: u_theta = 1
    F = exact_linear.fields.fields(eta)
    assert np.allclose(F[0], R * (np.cos(alpha) - 1), atol=1e-16) and np.allclose(F[1], R * np.sin(alpha), atol=1e-16)
    assert np.allclose(F[2], np.cos(alpha) - 1, atol=1e-15)  # the linear membrane strain
    out = exact_linear.mapped(exact_linear.exact_belt, N_NODES)(F, exact_linear.p)
    names = exact_linear.exact_belt.name_out()
    lam, psi = (np.asarray(out[names.index(k)]).ravel() for k in ("stretch", "psi"))
    assert np.max(np.abs(lam - 1)) < 1e-15
    assert np.max(np.abs(psi - alpha)) < 1e-15
    t = _terms(exact_linear, eta)
    assert t["membrane"] < 1e-20 and t["bending"] < 1e-20
    assert abs(t["pressure"]) < 1e-9


def test_inflated_state_closed_form(params, exact_linear):
    """u0/R = N/(K + k_r R^2 - N) (KINEMATICS.md 2(ii): 1.989e-3, u0 = 0.5966 mm); the inflated
    state is stationary for the exact energy, for both sidewalls."""
    p = params
    u0 = p.R * p.N / (p.K + p.k_r * p.R**2 - p.N)
    assert exact_linear.inflated.u_r0 == pytest.approx(u0, rel=1e-14)
    assert round(u0 / p.R, 6) == 1.989e-3 and round(u0 * 1e3, 4) == 0.5966
    for model in (exact_linear, TyreModel(p, "string", kinematics="nonlinear")):
        F = ca.DM(model.fields.fields(model.inflated.eta))
        eta = ca.SX.sym("eta", model.basis.n_modes)
        Fs = ca.reshape(ca.mtimes(ca.DM(model.fields.operator()), eta), N_NODES, -1).T
        E = ca.sum2(exact.node_potential(model).map(N_NODES)(Fs, model.p))
        g = np.asarray(ca.Function("g", [eta], [ca.gradient(E, eta)])(model.inflated.eta)).ravel()
        assert F.shape[0] == 6
        # residual force / inflation force per column: round-off (bisection to 1e-15 m for the string)
        assert np.max(np.abs(g)) < 1e-9 * p.P * p.b * p.ds * N_NODES


def _hessian(model, eta, term=None):
    """Dense Hessian (N/m) of the exact belt potential (or one term of it) in the modal amplitudes."""
    f, p = ca.SX.sym("f", 6), ca.SX.sym("p", model.p.size)
    out = model.exact_belt(f, p)
    E = out[0] if term is None else out[1 + TERMS.index(term)]
    if term is None and model.string is not None:
        E += model.string(f[:2], p)[0]
    Hf = ca.Function("h", [f, p], [ca.densify(ca.hessian(E, f)[0])]).map(N_NODES)
    S = model.fields.shapes  # 6 x N x m
    H = np.asarray(Hf(model.fields.fields(eta), model.p)).reshape(6, N_NODES, 6).transpose(0, 2, 1)
    return np.einsum("fim,fgi,gik->mk", S, H, S)


def _column(basis, n, group):
    return next(j for j, (m, o) in enumerate(basis.columns) if m.key == (n, group) and o == "cos")


# KINEMATICS.md section 3, "Biot" columns: f/f_MODEL - 1 in %, n = 0..10 (n = 0: rotation / breathing)
BIOT_RADIAL = [-0.272, -0.000, -0.173, -0.450, -0.684, -0.850, -0.952, -1.007, -1.029, -1.027, -1.010]
BIOT_TANGENTIAL = [-0.099, -0.104, -0.104, -0.103, -0.103, -0.103, -0.103, -0.102, -0.102, -0.102, -0.102]


def test_inflated_hessian_gives_ring_frequencies(exact_linear):
    """The linearisation about the inflated state reproduces the MODEL.md ring frequencies to
    O(u_r0/R); the per-n relative differences equal KINEMATICS.md's independently computed ones to
    their printed precision (0.001 %: measured agreement within 0.0005 %)."""
    b = exact_linear.basis
    H = _hessian(exact_linear, exact_linear.inflated.eta)
    for n in range(11):
        if n == 0:
            cols = [_column(b, 0, "rotation"), _column(b, 0, "tangential")]
            w2 = [H[j, j] / b.mass[j] for j in cols]
        else:
            cols = [_column(b, n, "radial"), _column(b, n, "tangential")]
            block = H[np.ix_(cols, cols)] / np.sqrt(np.outer(b.mass[cols], b.mass[cols]))
            w2 = np.linalg.eigvalsh(block)
        rel = 100 * (np.sqrt(w2) / b.omega[cols] - 1)
        assert rel[0] == pytest.approx(BIOT_RADIAL[n], abs=6e-4), n
        assert rel[1] == pytest.approx(BIOT_TANGENTIAL[n], abs=6e-4), n


def test_inflated_hessian_term_by_term(params, exact_linear):
    """Per term at inflation (KINEMATICS.md 2, table): membrane K/R^2 vs MODEL.md's (K+N)/R^2 (-2.05e-3),
    pre-tension T0/(R rho0) vs N/R^2 (-3.05e-2), bending D/(R rho0)^2 vs D/R^4 (-0.40 %), follower
    pressure -P b/R P_n equal to MODEL.md's -N/R^2 P_n, foundation unchanged. The 2x2 harmonic block per
    unit length is recovered from the Hessian in [cos n theta in u_r, sin n theta in u_theta]."""
    p, b = params, exact_linear.basis
    R, K, N, D = p.R, p.K, p.N, p.D
    eta0 = exact_linear.inflated.eta

    def block(term, n):
        H = _hessian(exact_linear, eta0, term)
        cols = [_column(b, n, "radial"), _column(b, n, "tangential")]
        Q = np.array([[b.columns[j][0].A for j in cols], [b.columns[j][0].B for j in cols]])
        return Q @ H[np.ix_(cols, cols)] @ Q.T / (N_NODES / 2 * p.ds)  # per unit length, N/m^2

    n = 3
    Mn, Sn = np.array([[1, n], [n, n * n]]), np.array([[n * n, n], [n, 1]])
    Bn, Pn = np.array([[n**4, n**3], [n**3, n**2]]), np.array([[1, n], [n, 1]])
    mem = block("membrane", n)
    x, y = np.linalg.solve([[Mn[0, 0], Sn[0, 0]], [Mn[1, 1], Sn[1, 1]]], [mem[0, 0], mem[1, 1]])
    assert np.allclose(mem, x * Mn + y * Sn, rtol=1e-9)
    assert x / ((K + N) / R**2) - 1 == pytest.approx(-2.05e-3, abs=1e-5)  # printed to 3 digits
    assert y / (N / R**2) - 1 == pytest.approx(-3.05e-2, abs=1e-4)
    bend = block("bending", n)
    assert np.allclose(bend / (D / R**4 * Bn) - 1, -0.40e-2, atol=1e-4)
    assert np.allclose(block("pressure", n), -N / R**2 * Pn, rtol=1e-9)
    assert np.allclose(block("foundation", n), np.diag([p.k_r, p.k_theta]), rtol=1e-9)


def _independent_energy(model, eta, c, nodes):
    """The exact potential written out in numpy from its definition: spectral derivatives of the nodal
    fields, membrane/bending from |r'| and the tangent angle, the area by 1/2 sum r x r' dtheta, and
    the tread energy from the tip on the normal e_r(theta + psi)."""
    p = model.params
    R, th, dth = p.R, model.theta, 2 * np.pi / p.n_nodes
    u_r, u_t = model.basis.displacement(eta)
    k = np.fft.fftfreq(p.n_nodes, 1.0 / p.n_nodes)

    def d(x):
        return np.real(np.fft.ifft(1j * k * np.fft.fft(x)))

    x = (R + u_r) * np.sin(th) + u_t * np.cos(th)
    y = -(R + u_r) * np.cos(th) + u_t * np.sin(th)
    dx, dy = d(x), d(y)
    lam = np.hypot(dx, dy) / R
    angle = np.unwrap(np.arctan2(dy, dx))  # tangent direction; psi = angle - theta
    chi = ((dx * d(dy) - dy * d(dx)) / (dx**2 + dy**2) - 1) / R  # psi'/R from the curvature of r
    area = 0.5 * np.sum(x * dy - y * dx) * dth
    E = np.sum(0.5 * p.K * (lam - 1) ** 2 + 0.5 * p.D * chi**2 + 0.5 * p.k_r * u_r**2
               + 0.5 * p.k_theta * u_t**2) * p.ds - p.P * p.b * (area - np.pi * R**2)
    psi = (angle - th)[nodes]
    tn = th[nodes] + psi
    n_vec, t_vec = np.array([np.sin(tn), -np.cos(tn)]), np.array([np.cos(tn), np.sin(tn)])
    tip = np.array([x[nodes], y[nodes]]) + p.l_tread * n_vec
    delta = c - tip
    area_el = p.b * p.ds
    E += np.sum(0.5 * p.k_tread_r * area_el * np.sum(delta * n_vec, 0) ** 2
                + 0.5 * p.k_tread_t * area_el * np.sum(delta * t_vec, 0) ** 2)
    return E


def test_nlp_energy_and_gradient_against_independent_energy(exact_linear):
    """At a random state near the 10 mm solution the NLP objective equals the independent numpy energy
    (up to its constant; measured 2e-14 relative, asserted 1e-12), and its gradient equals central
    differences of that energy (measured 1.3e-10 of the largest component, asserted 1e-8)."""
    model = exact_linear
    solver = StaticSolver(model)
    w = solver.window(8)
    data = ca.MX.sym("data", w.data.size)
    d = solver.nlps.split_data(w, data)
    eta = ca.MX.sym("eta", w.n_belt)
    dc = ca.MX.sym("dc", 2 * w.n)
    c = d["c_ref"] + ca.reshape(dc, w.n, 2).T
    E = exact.energy(model, d, eta, c, ca.DM(model.theta[w.nodes]).T, w.n)
    fn = ca.Function("E", [eta, dc, data], [E, ca.gradient(E, eta)])
    rng = np.random.default_rng(7)
    eta0 = model.inflated.eta + 2e-4 * rng.standard_normal(w.n_belt) / (1 + np.arange(w.n_belt)) ** 0.5
    dc0 = 1e-3 * rng.standard_normal(2 * w.n)
    c0 = w.c_ref + dc0.reshape(2, w.n)
    E_nlp, g_nlp = fn(eta0, dc0, w.data)
    E_ref = _independent_energy(model, eta0, c0, w.nodes)
    E_inf = float(fn(model.inflated.eta, np.zeros(2 * w.n), w.data)[0]) - _independent_energy(
        model, model.inflated.eta, w.c_ref, w.nodes)
    assert float(E_nlp) - E_inf == pytest.approx(E_ref, rel=1e-12)
    h = 1e-7
    g_fd = np.array([(_independent_energy(model, eta0 + h * e, c0, w.nodes)
                      - _independent_energy(model, eta0 - h * e, c0, w.nodes)) / (2 * h) for e in np.eye(w.n_belt)])
    g_nlp = np.asarray(g_nlp).ravel()
    assert np.max(np.abs(g_nlp - g_fd)) < 1e-8 * np.max(np.abs(g_nlp))


@pytest.mark.parametrize("sidewall", ["linear", "string"])
def test_static_balance_and_symmetry(params, sidewall):
    """Frictionless 30 mm: the summed contact forces equal the force passed to the wheel (measured
    ~1e-15 relative; asserted 1e-9) and the solution is mirror-symmetric about theta = 0."""
    model = TyreModel(params, sidewall, kinematics="nonlinear")
    r = StaticSolver(model).solve(0.03, mu=0.0)
    assert r.kinematics == "nonlinear" and r.to_dict()["kinematics"] == "nonlinear"
    assert abs(r.wheel_force_N[1] - r.vertical_load_N) < 1e-9 * r.vertical_load_N
    assert abs(r.wheel_force_N[0]) < 1e-9 * r.vertical_load_N
    mirror = (-np.arange(N_NODES)) % N_NODES
    scale = np.max(np.abs(r.u_r_m))
    assert np.max(np.abs(r.u_r_m - r.u_r_m[mirror])) < 1e-7 * scale
    assert np.max(np.abs(r.u_theta_m + r.u_theta_m[mirror])) < 1e-7 * scale
    c = r.contact
    on = c.in_contact
    assert np.allclose(np.sort(c.x_m[on]), -np.sort(c.x_m[on])[::-1], atol=1e-9)


def test_frictional_path_with_exact_kinematics(params):
    """mu = 1 through the same increment path: Coulomb's cone holds (to the friction tolerance) and
    the forces balance."""
    model = TyreModel(params, "linear", kinematics="nonlinear")
    r = StaticSolver(model).solve(0.01, mu=1.0)
    c = r.contact
    on = c.in_contact
    assert np.all(np.abs(c.force_x_N[on]) <= c.force_y_N[on] * (1 + 1e-8) + 1e-8)
    assert abs(r.wheel_force_N[1] - r.vertical_load_N) < 1e-9 * r.vertical_load_N
    assert r.peak_pressure_horizontal_Pa > 0


@pytest.mark.parametrize("mu", [0.0, 0.1, 1.0])
def test_complementarity_with_exact_kinematics(params, mu):
    """tests/test_static.py's complementarity checks, with exact kinematics (complete model, 30 mm): no
    penetration, no tensile force, Coulomb's cone, 0 <= gap _|_ F_y >= 0, stick elements did not move in
    the last increment, at mu = 0.1 the edges slip on the cone against their sliding direction."""
    r = StaticSolver(TyreModel(params, "linear", kinematics="nonlinear")).solve(0.03, mu=mu)
    c = r.contact
    peak = c.force_y_N.max()
    assert c.gap_m.min() >= -1e-9
    assert c.force_y_N.min() >= -1e-9 * peak
    assert np.all(np.abs(c.force_x_N) <= mu * c.force_y_N + 1e-9 * peak)
    free = ~c.in_contact
    assert np.abs(c.force_y_N[free]).max() <= 1e-6 and np.abs(c.force_x_N[free]).max() <= 1e-6
    assert np.abs(c.gap_m * c.force_y_N).max() <= 1e-9
    if mu == 0:
        assert np.abs(c.force_x_N).max() <= 1e-9 * peak
        return
    stick, slip = c.state == "stick", c.state == "slip"
    assert stick.sum() + slip.sum() == c.in_contact.sum() and stick.sum() > 0
    assert np.abs(c.slip_m[stick]).max() <= 1e-10
    if mu == 0.1:
        assert slip.sum() >= 2
        assert np.allclose(np.abs(c.force_x_N[slip]), mu * c.force_y_N[slip], rtol=1e-9, atol=1e-9 * peak)
        assert np.all(np.sign(c.slip_m[slip]) == -np.sign(c.force_x_N[slip]))


def test_friction_path_converges_with_increments_exact(params):
    """tests/test_static.py's increment-convergence check with exact kinematics (complete 100-node model,
    30 mm, mu = 1): p_x against a 4x finer path, measured 7.9 % (6 increments) and 1.9 % (default, 12;
    linear kinematics: 6.2 % and 2.5 %), asserted 3 % as there; the load to 4.4e-6 (asserted 1e-5)."""
    tyre = TyreModel(params, "linear", kinematics="nonlinear")
    solver = StaticSolver(tyre)

    def horizontal(result):
        return dict(zip(result.contact.node, result.contact.pressure_horizontal_Pa))
    coarse = solver.solve(0.03, mu=1.0, increments=6)
    default = solver.solve(0.03, mu=1.0)
    fine = solver.solve(0.03, mu=1.0, increments=4 * default.solver.increments)
    ref, peak = horizontal(fine), fine.peak_pressure_horizontal_Pa
    err = [max(abs(v - ref[k]) for k, v in horizontal(r).items() if k in ref) / peak for r in (coarse, default)]
    assert err[1] < err[0] and err[1] <= 0.03
    assert abs(default.vertical_load_N / fine.vertical_load_N - 1) <= 1e-5


def test_small_displacement_limit(params):
    """Without inflation (P = 0) both kinematics have the same quadratic energy at the reference
    circle, so the relative load difference vanishes like O(d): measured -0.156 % at 0.25 mm and
    -0.306 % at 0.5 mm (ratio 1.96)."""
    p0 = params.with_overrides({"P": 0.0})
    lin = StaticSolver(TyreModel(p0, "linear"))
    nl = StaticSolver(TyreModel(p0, "linear", kinematics="nonlinear"))
    rel = [nl.solve(d, mu=0.0).vertical_load_N / lin.solve(d, mu=0.0).vertical_load_N - 1 for d in (2.5e-4, 5e-4)]
    assert -2e-3 < rel[0] < 0
    assert 1.8 < rel[1] / rel[0] < 2.2


def test_cli_static_kinematics(capsys):
    """--kinematics is recorded in the JSON; an unknown value is a usage error naming the choices;
    linear kinematics stay the default."""
    import json

    from casadi_tyre.cli import main

    args = ["static", "--deflection", "0.01", "--mu", "0", "--set", f"n_nodes={N_NODES}", "--json"]
    assert main(args + ["--kinematics", "nonlinear"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["kinematics"] == "nonlinear" and out["vertical_load_N"] > 0
    assert main(args) == 0
    assert json.loads(capsys.readouterr().out)["kinematics"] == "linear"
    with pytest.raises(SystemExit):
        main(args + ["--kinematics", "exact"])
    assert "choose from 'linear', 'nonlinear'" in capsys.readouterr().err


def test_sensitivities_refuse_nonlinear_kinematics(params):
    from casadi_tyre.simulation import Tyre

    with pytest.raises(ParameterError, match="kinematics='linear' only"):
        Tyre(params, kinematics="nonlinear").solve_static(0.01, mu=0.0, sensitivities=["k_r"])


def test_structure_keys_built_nlps_by_kinematics(params):
    """Built NLPs are keyed by the model structure, which includes the kinematics."""
    a, b = TyreModel(params), TyreModel(params, kinematics="nonlinear")
    assert a.structure != b.structure and a.structure[-1] == "linear"


def test_truncated_basis_is_refused_with_exact_kinematics(params):
    """A reduced model locks the exact membrane (measured +22 % load at 20 mm, 1000 Hz): refused."""
    with pytest.raises(ParameterError, match="kinematics='nonlinear' needs the complete model"):
        TyreModel(params, modes=1000.0, kinematics="nonlinear")
    assert TyreModel(params, modes=1e9, kinematics="nonlinear").basis.n_modes == 4 * (N_NODES // 4) + 2  # every mode kept
