"""Reduced models: the breathing mode in cut-offs, the static correction and the wheel force balance.

References are independent of the code under test: the complete model solved with all its modes
(another basis and another NLP than the corrected reduced one), the harmonic series of the ring
flexibility summed to convergence from MODEL.md's 2x2 stiffness written out here, and the vertical
resultant of the cut modes' overlap with the rigid translation.
"""

import json

import numpy as np
import pytest

from casadi_tyre import ParameterError, Tyre, load_parameters, ring_modes, select_modes
from casadi_tyre.cli import main


@pytest.fixture(scope="module")
def complete():
    return Tyre(sidewall="linear")


def by_node(result, name="pressure_vertical_Pa"):
    c = result.contact
    return dict(zip(c.node.tolist(), getattr(c, name).tolist()))


def pressure_error(result, reference, name="pressure_vertical_Pa"):
    """Largest nodewise pressure difference relative to the reference's peak."""
    a, b = by_node(result, name), by_node(reference, name)
    peak = max(abs(v) for v in b.values())
    return max(abs(a.get(k, 0.0) - b.get(k, 0.0)) for k in set(a) | set(b)) / peak


# --- breathing in the cut-off --------------------------------------------------------------------------

def test_cut_off_keeps_breathing_unless_told(params):
    modes = ring_modes(params)
    breathing = next(m for m in modes if m.key == (0, "tangential"))
    assert breathing.frequency_hz > 600.0  # 610 Hz: above the paper's 130/180 Hz cut-offs
    for f_cut in (130.0, 180.0, 200.0):
        kept = {m.key for m in select_modes(modes, f_cut)}
        strict = {m.key for m in select_modes(modes, f_cut, keep_breathing=False)}
        assert kept - strict == {(0, "tangential")}
        assert all(m.frequency_hz <= f_cut for m in modes if m.key in strict)
    # above breathing both forms agree; an explicit list is taken as given
    assert select_modes(modes, 700.0) == select_modes(modes, 700.0, keep_breathing=False)
    assert [m.key for m in select_modes(modes, [(1, "radial")], keep_breathing=True)] == [(1, "radial")]


def test_breathing_carries_the_inflation_growth(params):
    """With breathing the reduced tyre is inflated like the complete one (u_r0 = P b / (K/R^2 + k_r),
    MODEL.md 5.1); the strict cut-off leaves the belt at its uninflated radius."""
    p = params
    u_r0 = p.P * p.b / (p.E * p.b * p.d / p.R**2 + p.k_r)
    assert Tyre(modes=200.0).model.inflated.u_r0 == pytest.approx(u_r0, rel=1e-12)
    assert Tyre(modes=200.0, keep_breathing=False).model.inflated.u_r0 == 0.0


# --- wheel force balance -------------------------------------------------------------------------------

def cut_translation_resultant(tyre_cut, tyre_complete, result):
    """Vertical resultant of the contact loads on the cut modes: sum over the cut columns j of
    c_j F_j, where c_j is the mass-weighted overlap of the rigid vertical translation
    (u_r = -cos theta, u_theta = sin theta) with column j and F_j the column's modal force of the
    generalised tread forces. A truncated model balances t_y^T P_k f, so its wheel force misses this."""
    full, model = tyre_complete.model, tyre_cut.model
    b = full.basis
    theta = b.theta
    t_r, t_t = -np.cos(theta), np.sin(theta)
    overlap = (b.phi_r.T @ t_r + b.phi_t.T @ t_t) * full.params.m * full.params.ds / b.mass
    kept = {(m.n, m.group, o) for m, o in model.basis.columns}
    cut = np.array([(m.n, m.group, o) not in kept for m, o in b.columns])
    c = result.contact
    Q = model.evaluate_tread(result.eta, c.node, np.array([c.x_m, c.y_m]))["Q"]
    F = full.node_operator(c.node).T @ Q.ravel()
    return float(overlap[cut] @ F[cut])


@pytest.mark.parametrize("deflection", [0.01, 0.03])
def test_truncated_model_misses_the_cut_modes_resultant(complete, deflection):
    ref = complete.solve_static(deflection, mu=0.0)
    # complete model: measured 2e-15 relative (round-off of the modal sums)
    assert ref.force_balance_relative <= 1e-10
    tyre = Tyre(modes=200.0)
    r = tyre.solve_static(deflection, mu=0.0)
    relative = r.force_balance_N[1] / r.vertical_load_N
    # measured -0.491 % at 30 mm (issue 10: -0.49 %); the n = 1 extensional pair (856 Hz) is cut
    if deflection == 0.03:
        assert relative == pytest.approx(-4.9e-3, rel=0.03)
    # the imbalance is the cut modes' share of the vertical resultant; measured agreement 1e-11
    missing = cut_translation_resultant(tyre, complete, r)
    assert r.force_balance_N[1] == pytest.approx(-missing, rel=1e-8)
    assert abs(r.force_balance_N[0]) <= 1e-9 * r.vertical_load_N  # symmetric load: no X resultant lost


def test_truncated_string_model_imbalance():
    r = Tyre(sidewall="string", modes=200.0).solve_static(0.03, mu=0.0)
    # measured +0.126 % at 100 nodes and +0.12 % at 400 nodes (issue 10: +0.12 %)
    assert r.force_balance_N[1] / r.vertical_load_N == pytest.approx(1.2e-3, abs=0.3e-3)
    data = r.to_dict()
    assert data["wheel_force_N"] == pytest.approx(r.wheel_force_N.tolist())
    assert data["force_balance_N"][1] == pytest.approx(r.force_balance_N[1])
    assert data["static_correction"] is False
    ds = r.to_xarray()
    assert ds["force_balance_N"].values.tolist() == pytest.approx(r.force_balance_N.tolist())
    assert ds.attrs["static_correction"] == 0


# --- static correction, linear sidewall: exact ----------------------------------------------------------

@pytest.mark.parametrize("deflection", [0.01, 0.03, 0.05])
@pytest.mark.parametrize("modes,keep_breathing", [(200.0, True), (200.0, False), (1000.0, True)])
def test_corrected_linear_model_is_the_complete_model(complete, deflection, modes, keep_breathing):
    ref = complete.solve_static(deflection, mu=0.0)
    tyre = Tyre(modes=modes, keep_breathing=keep_breathing, static_correction=True)
    r = tyre.solve_static(deflection, mu=0.0)
    # both on their structured Newton solvers (the complete model's modal one, the corrected model's on its
    # condensed window: other unknowns, other code); IPOPT of the corrected NLP: the next test
    assert (r.solver.method, ref.solver.method) == ("newton-corrected", "newton")
    # measured <= 3.5e-13 load, <= 1.6e-12 of the peak pressure (10-50 mm), belt fields 1.0e-13 of
    # max |u_r| (IPOPT on the corrected NLP: 3.5e-11, 1.5e-9, 3e-11); required by issue 10: 1e-8
    assert r.vertical_load_N == pytest.approx(ref.vertical_load_N, rel=3e-12)
    assert pressure_error(r, ref) <= 1e-11
    # the corrected belt is the complete one (kept modes + the cut modes' quasi-static response)
    scale = np.abs(ref.u_r_m).max()
    assert np.abs(r.u_r_m - ref.u_r_m).max() <= 1e-12 * scale
    assert np.abs(r.u_theta_m - ref.u_theta_m).max() <= 1e-12 * scale
    # and it balances the wheel force (measured <= 2.5e-15); the uncorrected model does not (-0.49 % at 30 mm)
    assert r.force_balance_relative <= 2e-14
    assert r.inflation.u_r0 == pytest.approx(ref.inflation.u_r0, rel=1e-12)
    assert r.static_correction and r.to_dict()["static_correction"] is True


@pytest.mark.parametrize("deflection", [0.01, 0.03, 0.05])
def test_corrected_newton_solves_the_corrected_nlp(deflection):
    """The corrected model's structured Newton solver (solvers/newton_corrected.py) against IPOPT on the
    corrected model's own NLP: the same equations, another algorithm."""
    tyre = Tyre(modes=200.0, static_correction=True)
    r = tyre.solve_static(deflection, mu=0.0, method="newton")
    ref = tyre.solve_static(deflection, mu=0.0, method="ipopt")
    assert (r.solver.method, ref.solver.method) == ("newton-corrected", "ipopt")
    assert r.contact.in_contact.tolist() == ref.contact.in_contact.tolist()
    # measured 5.5e-12 .. 3.7e-11 load, 7.5e-10 .. 1.7e-9 of the peak pressure: IPOPT stops at its tolerance
    assert r.vertical_load_N == pytest.approx(ref.vertical_load_N, rel=3e-10)
    assert pressure_error(r, ref) <= 1e-8
    # its own KKT check with the original tread kernel: measured stationarity <= 2.9e-14, |F_x| / peak <= 1.7e-15
    assert r.solver.extra["kkt_stationarity"] <= 3e-13 and r.solver.extra["kkt_tangential"] <= 1e-14
    assert r.solver.extra["kkt_feasibility"] == 0.0 and r.solver.extra["kkt_normal_sign"] == 0.0


def test_corrected_newton_scope():
    """A uniform incremental path (increments given) stays on IPOPT (the string sidewall's corrected model
    on the structured solvers: tests/test_correction_string.py)."""
    assert Tyre(modes=200.0, static_correction=True).solve_static(0.01, mu=0.5, increments=2).solver.method == "ipopt"


@pytest.mark.parametrize("deflection,mu", [(0.02, 1.0), (0.03, 0.3)])
def test_corrected_friction_path_is_the_complete_models(complete, deflection, mu):
    """The exact friction path on the corrected window equations (solvers/friction_corrected.py) against the
    complete model's exact path (another basis: its window flexibility from all modes), and against IPOPT's
    incremental path of the corrected NLP with its increments ending at the path's events."""
    tyre = Tyre(modes=200.0, static_correction=True)
    r = tyre.solve_static(deflection, mu=mu)
    ref = complete.solve_static(deflection, mu=mu)
    assert (r.solver.method, ref.solver.method) == ("newton-path", "newton-path")
    assert r.solver.extra["breakpoints_m"] == pytest.approx(ref.solver.extra["breakpoints_m"], rel=1e-9)
    assert [s for s in r.contact.state] == [s for s in ref.contact.state]
    # measured <= 5.6e-14 load, 1.5e-13 of the peak p_y and p_x, belt 2.4e-14 of max |u_r|, balance 2.7e-15
    assert r.vertical_load_N == pytest.approx(ref.vertical_load_N, rel=5e-13)
    assert pressure_error(r, ref) <= 1e-12 and pressure_error(r, ref, "pressure_horizontal_Pa") <= 1e-12
    assert np.abs(r.u_r_m - ref.u_r_m).max() <= 2e-13 * np.abs(ref.u_r_m).max()
    assert r.force_balance_relative <= 2e-14
    # its KKT/Coulomb check on the corrected window equations: measured stationarity <= 2.1e-14
    assert r.solver.extra["kkt_stationarity"] <= 2e-13 and r.solver.extra["kkt_cone"] == 0.0
    ipopt = tyre.static_solver(method="ipopt", friction_tol=1e-8).solve(deflection, mu,
                                                                        breakpoints=r.solver.extra["breakpoints_m"])
    # measured 2.3e-10 .. 5.6e-10 load, 8.6e-9 .. 1.2e-8 of the peak p_y, 2.9e-7 .. 3.8e-7 of the peak p_x
    # (IPOPT's friction fixed point stops at 1e-8 of the friction bound)
    assert ipopt.solver.method == "ipopt"
    assert r.vertical_load_N == pytest.approx(ipopt.vertical_load_N, rel=3e-9)
    assert pressure_error(r, ipopt) <= 6e-8 and pressure_error(r, ipopt, "pressure_horizontal_Pa") <= 2e-6


def test_corrected_linear_model_with_friction(complete):
    """The friction path goes through the same window equations: corrected = complete."""
    ref = complete.solve_static(0.02, mu=1.0, increments=8)  # the same uniform IPOPT path on both
    r = Tyre(modes=200.0, static_correction=True).solve_static(0.02, mu=1.0, increments=8)
    # both stop the friction fixed point at its tolerance; measured 1.0e-9 load, 1.8e-7 of the peak vertical
    # pressure, 1.3e-5 of the peak horizontal pressure (11x smaller than the vertical one)
    assert r.vertical_load_N == pytest.approx(ref.vertical_load_N, rel=1e-8)
    assert pressure_error(r, ref) <= 1e-6
    assert pressure_error(r, ref, "pressure_horizontal_Pa") <= 5e-5
    assert r.force_balance_relative <= 1e-8


def test_residual_flexibility_of_a_point_load_is_the_harmonic_series(params):
    """u_r at theta = 0 per unit radial point force there: the ring's harmonic series (MODEL.md 2.1 with
    the 2x2 K_n written out here) minus the kept modes' share, summed to convergence."""
    p = params
    R, D, K, N, k_r, k_t = p.R, p.E * p.b * p.d**3 / 12, p.E * p.b * p.d, p.P * p.b * p.R, p.k_r, p.k_theta

    def flexibility_00(n):  # [K_n^-1]_00 (m^2/N) of harmonic n
        a = D * n**4 / R**4 + K / R**2 + N * n**2 / R**2 + k_r
        b = D * n**3 / R**4 + K * n / R**2 + N * n / R**2
        c = D * n**2 / R**4 + K * n**2 / R**2 + N * n**2 / R**2 + k_t
        return c / (a * c - b * b)

    # a point force F at a node is F / ds per unit length: harmonic amplitude F/(2 pi R) at n = 0, F/(pi R) above
    series = lambda n_hi: flexibility_00(0) / (2 * np.pi * R) + sum(flexibility_00(n) / (np.pi * R)  # noqa: E731
                                                                   for n in range(1, n_hi + 1))
    tyre = Tyre(modes=200.0, static_correction=True)
    kept = sum(m.A**2 / (p.m * m.omega**2 * (2 if m.n == 0 else 1) * np.pi * R) for m in tyre.model.basis.modes)
    G_r = tyre.model.correction.window(np.array([0])).G_r[0, 0]
    # the complete model is the series up to n_max = 100 (measured agreement 2e-15) ...
    assert G_r == pytest.approx(series(p.n_max) - kept, rel=1e-12)
    # ... and misses the bending-dominated tail R^3/(3 pi D n_max^3) = 7.3e-10 m/N, 8.5e-4 of G_r (measured
    # 7.1e-10 from the series summed to n = 20000; the integral estimate is 3 % high at n_max = 100)
    tail = series(20000) - series(p.n_max)
    assert tail == pytest.approx(R**3 / (3 * np.pi * D * p.n_max**3), rel=0.05)
    assert tail < 1e-3 * G_r
    assert series(p.n_max) - kept > 0.1 * series(p.n_max)  # the correction is not negligible: 200 Hz cuts much


# --- static correction, string sidewall: linearised about the inflated state -----------------------------

@pytest.fixture(scope="module")
def string_100():
    p = load_parameters().with_overrides(n_nodes=100)
    return p, Tyre(p, sidewall="string")


def test_corrected_string_model_approaches_the_complete_model(string_100):
    """Exact for the linearised strings, with the strings' nonlinear remainder carried as a window force:
    the error vanishes with the deflection, to first order. Measured (100 nodes, 200 Hz, breathing kept):
    load 2.0e-5 / 1.4e-4 / 6.7e-4 and peak pressure 2.0e-5 / 1.4e-4 / 6.1e-4 at 0.3 / 2 / 10 mm, against
    22 % / 22 % / 15 % (load) and 22 % / 22 % / 55 % (pressure) without the correction."""
    p, full = string_100
    corrected = Tyre(p, sidewall="string", modes=200.0, static_correction=True)
    plain = Tyre(p, sidewall="string", modes=200.0)
    errors = []
    for deflection, tol in ((0.0003, 3e-5), (0.002, 2e-4), (0.01, 1e-3)):
        ref = full.solve_static(deflection, mu=0.0)
        r, q = corrected.solve_static(deflection, mu=0.0), plain.solve_static(deflection, mu=0.0)
        error = abs(r.vertical_load_N / ref.vertical_load_N - 1)
        assert error <= tol and pressure_error(r, ref) <= tol
        assert error < 0.01 * abs(q.vertical_load_N / ref.vertical_load_N - 1)
        errors.append(error)
    assert errors[0] < 0.2 * errors[1]  # first order in the deflection: measured ratio 0.14 (d ratio 0.15)


@pytest.mark.parametrize("modes", [200.0, 1000.0])
def test_corrected_string_model_balances_the_wheel_force(string_100, modes):
    """The wheel force of a corrected string model is the derivative of its own sidewall energy under a
    rigid translation of the belt (StaticCorrection.wheel_force): the summed contact forces must equal it
    wherever the corrected equilibrium is stationary. Measured at 100 nodes: |balance| <= 7e-14 of the load
    (200 Hz and 1 kHz, mu 0 and 1, 10-50 mm); 400 nodes, 200 Hz: 9e-14 .. 1.1e-12. The strings' field-wise
    reaction on the reconstructed belt (nonlinear outside the window too) differs by 6e-6 .. 1 %."""
    p, _ = string_100
    tyre = Tyre(p, sidewall="string", modes=modes, static_correction=True)
    for deflection, mu in ((0.01, 0.0), (0.03, 0.0), (0.05, 0.0), (0.03, 1.0)):
        r = tyre.solve_static(deflection, mu=mu, increments=4)
        assert abs(r.force_balance_N[1]) <= 2e-13 * r.vertical_load_N
        assert abs(r.force_balance_N[0]) <= 2e-13 * r.vertical_load_N
        complete = tyre.model.correction.complete
        field_wise = complete.wheel_force(complete.basis.project(r.u_r_m, r.u_theta_m))
        # the same force up to the strings' nonlinearity outside the window: measured <= 1.03 % (200 Hz, 50 mm)
        assert abs(field_wise[1] / r.wheel_force_N[1] - 1) <= 0.02


# --- static correction in transients (linear sidewall, stepper) -----------------------------------------

def test_corrected_transient_follows_the_complete_model():
    """The cut modes answer the contact forces quasi-statically (with their own damping lag beta) inside
    the stepper's implicit step. 100 nodes (complete: 102 modes), 200 Hz, mu = 1, 30 mm ramped in 50 ms,
    held 100 ms; measured at the end: load 6.4e-7, pressure 4.5e-5 of the peak (uncorrected: 4.1 %, 76 %);
    over the history the load differs by at most 1.1 % of its peak (the cut modes' inertia during the
    ramp; uncorrected 8.1 %). 400 nodes, 150 ms hold: 1.7e-8, 1.7e-5 and 0.38 % (report)."""
    p = load_parameters().with_overrides(n_nodes=100)
    kw = dict(ramp_time=0.05, hold_time=0.1, mu=1.0)
    ref = Tyre(p).run_transient(0.03, method="stepper", **kw)
    run = Tyre(p, modes=200.0, static_correction=True).run_transient(0.03, **kw)
    assert run.solver.extra["method"] == "stepper"
    assert run.final.vertical_load_N == pytest.approx(ref.final.vertical_load_N, rel=5e-6)
    assert pressure_error(run.final, ref.final) <= 3e-4
    assert np.abs(run.vertical_load_N - ref.vertical_load_N).max() <= 0.02 * ref.vertical_load_N.max()
    # still moving at the end (inertia): both balance alike, measured 2.49e-4 / 2.61e-4
    assert run.final.force_balance_relative <= 1.5 * ref.final.force_balance_relative + 1e-6
    assert run.final.static_correction and run.to_dict()["static_correction"] is True


# --- options that do not apply ---------------------------------------------------------------------------

def test_correction_of_the_complete_model_is_an_error():
    with pytest.raises(ParameterError, match="static_correction needs a reduced model"):
        Tyre(static_correction=True)
    with pytest.raises(ParameterError, match="linear sidewall only"):
        Tyre(sidewall="string", modes=200.0, static_correction=True).transient_solver()
    with pytest.raises(ParameterError, match="needs method 'stepper'"):
        Tyre(modes=200.0, static_correction=True).transient_solver(method="integrator")


def test_cli_records_the_correction_and_the_balance(capsys):
    code = main(["static", "--deflection", "0.02", "--f-cut", "200", "--mu", "0", "--static-correction", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["static_correction"] is True and out["modes"] == "f_cut=200Hz"
    assert abs(out["force_balance_N"][1]) <= 1e-8 * out["vertical_load_N"]
    code = main(["static", "--deflection", "0.02", "--f-cut", "200", "--no-breathing", "--mu", "0", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["modes"] == "f_cut=200Hz,no-breathing" and out["static_correction"] is False
    assert out["wheel_force_N"][1] == pytest.approx(out["vertical_load_N"] + out["force_balance_N"][1], rel=1e-12)
    assert main(["static", "--deflection", "0.02", "--mu", "0", "--static-correction"]) == 2
    assert "static_correction needs a reduced model" in capsys.readouterr().err
    code = main(["transient", "--deflection", "0.01", "--f-cut", "200", "--static-correction", "--ramp-time", "0.01",
                 "--hold-time", "0.01", "--set", "n_nodes=100", "--no-compile", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["static_correction"] is True and out["integrator"]["method"] == "stepper"
    assert len(out["wheel_force_N"]) == 2 and len(out["force_balance_N"]) == 2
