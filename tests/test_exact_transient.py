"""Transients with geometrically exact belt kinematics (solvers/exact_transient.py, docs/MODEL.md section 10).

References: an energy written out here in numpy from its definition (curve, tangent angle, shoelace
area; no library kernel), its central differences, the closed-form inflated growth, and energy
conservation of the undamped frictionless hybrid system.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from casadi_tyre import ParameterError, Scenario, Tyre, load_parameters
from casadi_tyre.model.dynamics import FREE, SLIP_FWD
from casadi_tyre.solvers.transient import CHUNK

N_NODES = 32  # complete model: n <= 8, 34 modes


@pytest.fixture(scope="module")
def elastic():
    """Undamped belt (beta = 0) and undamped tread: the conservative system."""
    return load_parameters().with_overrides(beta=0.0, c_tread_r=0.0, c_tread_t=0.0, n_nodes=N_NODES)


@pytest.fixture(scope="module")
def exact_tyre(elastic):
    return Tyre(elastic, kinematics="nonlinear")


def _curve(model, eta):
    p = model.params
    R, th = p.R, model.theta
    u_r, u_t = model.basis.displacement(eta)
    k = np.fft.fftfreq(p.n_nodes, 1.0 / p.n_nodes)

    def d(x):
        return np.real(np.fft.ifft(1j * k * np.fft.fft(x)))

    x = (R + u_r) * np.sin(th) + u_t * np.cos(th)
    y = -(R + u_r) * np.cos(th) + u_t * np.sin(th)
    return x, y, d, u_r, u_t


def independent_energy(model, eta, c=None, nodes=None):
    """Exact belt potential from its definition (|r'|, curvature of r, area 1/2 sum r x r' dtheta), plus
    the tread energy of the tips on the normal e_r(theta + psi) pressed to the points c (2 x len(nodes))."""
    p = model.params
    x, y, d, u_r, u_t = _curve(model, eta)
    dx, dy = d(x), d(y)
    lam = np.hypot(dx, dy) / p.R
    chi = ((dx * d(dy) - dy * d(dx)) / (dx**2 + dy**2) - 1) / p.R
    area = 0.5 * np.sum(x * dy - y * dx) * 2 * np.pi / p.n_nodes
    E = np.sum(0.5 * p.K * (lam - 1) ** 2 + 0.5 * p.D * chi**2 + 0.5 * p.k_r * u_r**2
               + 0.5 * p.k_theta * u_t**2) * p.ds - p.P * p.b * area
    if c is None:
        return E
    tn = np.arctan2(dy, dx)[nodes]  # theta + psi: the tangent is e_theta(theta + psi), the normal e_r(theta + psi)
    n_vec, t_vec = np.array([np.sin(tn), -np.cos(tn)]), np.array([np.cos(tn), np.sin(tn)])
    delta = c - (np.array([x[nodes], y[nodes]]) + p.l_tread * n_vec)
    a = p.b * p.ds
    return E + np.sum(0.5 * p.k_tread_r * a * np.sum(delta * n_vec, 0) ** 2
                      + 0.5 * p.k_tread_t * a * np.sum(delta * t_vec, 0) ** 2)


def _hybrid(tyre, deflection=0.0):
    solver = tyre.transient_solver(method="integrator", compile=False)
    scenario = Scenario(deflection, ramp_time=1e-6, hold_time=0.0)
    h = solver.hybrid(tyre.model.window_half_width(0.02), scenario)
    return h, h.parameters(0.0)


def _modal_force(h, x, par):
    """M eta_ddot of the DAE at state x (the modal force; beta = 0, eta_dot = 0)."""
    ode = np.asarray(h.dae(0.0, x, [], par, [])[0]).ravel()
    return h.model.basis.mass * ode[h.layout.eta_dot]


def test_belt_force_is_minus_gradient_of_independent_energy(exact_tyre):
    """Out of contact, the transient's modal force equals minus the central differences of the numpy
    energy at a large random deformation (|beta| up to 0.24): measured 2.1e-10 of the largest component
    (the differences' truncation and round-off), asserted 2e-9."""
    model = exact_tyre.model
    h, par = _hybrid(exact_tyre)
    rng = np.random.default_rng(3)
    eta = model.inflated.eta + 3e-3 * rng.standard_normal(model.basis.n_modes)
    x = h.initial_state()
    x[h.layout.eta], x[h.layout.eta_dot], x[h.layout.mode] = eta, 0.0, FREE
    force = _modal_force(h, x, par)
    step = 1e-7
    grad = np.array([(independent_energy(model, eta + step * e) - independent_energy(model, eta - step * e))
                     / (2 * step) for e in np.eye(len(eta))])
    beta = np.abs(model.fields.fields(eta)[3]).max()
    assert beta > 0.2  # a large rotation: the nonlinear terms matter
    assert np.max(np.abs(force + grad)) < 2e-9 * np.max(np.abs(grad))


def test_tread_force_goes_through_the_exact_tread_angle(exact_tyre):
    """In frictionless contact (undamped tread: the tip slides to F_t = 0, so the contact point is
    stationary for the energy) the modal force of belt and tread equals minus the central differences
    of the numpy energy with the tips' contact points held: this checks the chain rule through
    psi = atan2(beta, 1 + eps). Measured 1.0e-10, asserted 1e-9 of the largest component; the energy
    Function equals the numpy energy to 1.5e-15 (asserted 1e-14)."""
    model = exact_tyre.model
    h, par = _hybrid(exact_tyre, 0.02)
    L = h.layout
    x = h.initial_state()
    rng = np.random.default_rng(5)
    eta = model.inflated.eta + 1e-3 * rng.standard_normal(model.basis.n_modes)
    x[L.t] = 1.0  # after the ramp: the road at d = 20 mm
    on = model.free_tips(eta, h.nodes)[1] < model.road_level(0.02)  # the tips below the road are pressed on
    x[L.eta], x[L.eta_dot], x[L.mode] = eta, 0.0, np.where(on, SLIP_FWD, FREE)
    out = h.outputs(x, par)
    c, Fn = np.asarray(out[0]), np.asarray(out[2]).ravel()
    assert on.sum() >= 3 and np.all(Fn[on] > 0)
    assert np.abs(np.asarray(out[3])).max() < 1e-15 * Fn.max()  # frictionless: F_t = 0 (measured 4.7e-17)
    nodes = h.nodes[on]
    force = _modal_force(h, x, par)
    step = 1e-7
    c = c[:, on]
    grad = np.array([(independent_energy(model, eta + step * e, c, nodes)
                      - independent_energy(model, eta - step * e, c, nodes)) / (2 * step) for e in np.eye(len(eta))])
    assert np.max(np.abs(force + grad)) < 1e-9 * np.max(np.abs(grad))
    # and the hybrid energy Function is the same energy (up to its constant pi R^2 P b)
    E = float(h.energy(x, par))
    E_ref = independent_energy(model, eta, c, nodes) + model.params.P * model.params.b * np.pi * model.params.R**2
    assert E == pytest.approx(E_ref, rel=1e-14)


def test_inflated_state_is_at_rest(exact_tyre):
    """The closed-form exact inflation u0/R = N/(K + k_r R^2 - N) is an equilibrium of the transient
    equations: the modal force there is round-off (measured 2.1e-9 N against a pressure load P b ds =
    1970 N per node, 1.1e-12 of it), asserted 1e-11 of it."""
    model = exact_tyre.model
    p = model.params
    assert model.inflated.u_r0 == pytest.approx(p.R * p.N / (p.K + p.k_r * p.R**2 - p.N), rel=1e-14)
    h, par = _hybrid(exact_tyre)
    x = h.initial_state()
    assert np.abs(_modal_force(h, x, par)).max() < 1e-11 * p.P * p.b * p.ds


@pytest.mark.parametrize("method", ["stepper", "timestep"])
def test_exact_transient_needs_the_integrator(exact_tyre, method):
    with pytest.raises(ParameterError, match=r"kinematics='nonlinear' in transients needs method 'integrator'"):
        exact_tyre.transient_solver(method=method)


def _drop(tyre, velocity, tol):
    solver = tyre.transient_solver(method="integrator", abstol=tol, reltol=tol, compile=False)
    run = solver.run(Scenario(0.0, ramp_time=0.01, hold_time=0.01, drop_velocity=velocity), mu=0.0)
    th = tyre.model.theta
    v0 = tyre.model.basis.project(velocity * np.cos(th), -velocity * np.sin(th))
    return solver, run, 0.5 * np.sum(tyre.model.basis.mass * v0**2)


def _states(solver, half, scenario):
    """The state history of the integrator path (as TransientSolver._integrate runs it)."""
    h = solver.hybrid(half, scenario)
    integ = solver.integrator(h)[0]
    x, par, out = h.initial_state(), h.parameters(0.0), []
    out.append(x)
    n_chunks = int(np.ceil(scenario.end_time / (solver.options.output_dt * CHUNK) - 1e-9))
    for _ in range(n_chunks):
        xf = np.asarray(integ(x0=x, p=par)["xf"])
        out.extend(xf.T)
        x = xf[:, -1]
    return np.array(out).T


@pytest.mark.slow
@pytest.mark.parametrize("sidewall", ["linear", "string"])
def test_undamped_frictionless_exact_drop_conserves_energy(elastic, sidewall):
    """Issue 10: a belt dropped at 3 m/s onto the road (undamped belt and tread, mu = 0, 32-node complete
    model, rosenbrock at 1e-11) bounces (peak load 3.8 kN, |beta| to 0.052, u_r to -5.1 mm); the total energy (kinetic +
    exact belt and sidewall potential - follower-pressure work + tread) stays constant: measured 1.5e-11
    (linear sidewall) and 7.5e-12 (string) of the kinetic energy, asserted 1e-10 (the issue's target: 1e-6).

    The test detects a wrong force: the linear-kinematics trajectory (the linear modal force) evaluated
    in the exact energy varies by 2.1e-2 (linear sidewall) and 4.8e-2 (string) of the kinetic energy
    (asserted > 1e-3)."""
    exact_tyre = Tyre(elastic, sidewall=sidewall, kinematics="nonlinear")
    solver, run, K0 = _drop(exact_tyre, 3.0, 1e-11)
    assert run.final.kinematics == "nonlinear" and run.to_dict()["kinematics"] == "nonlinear"
    assert run.events["touch_down"] >= 3 and run.events["lift_off"] >= 3
    assert run.vertical_load_N.max() > 3e3
    E = run.energy_J
    assert np.abs(E - E[0]).max() <= 1e-10 * K0
    # the linear force in the exact energy
    linear = Tyre(elastic, sidewall=sidewall)
    lin_solver, lin_run, _ = _drop(linear, 3.0, 1e-11)
    assert lin_run.window_nodes.tolist() == run.window_nodes.tolist()
    assert np.abs(lin_run.energy_J - lin_run.energy_J[0]).max() <= 1e-10 * K0  # its own energy is conserved
    half = (len(run.window_nodes) - 1) // 2
    h_exact = solver.hybrid(half, run.scenario)
    states = _states(lin_solver, half, lin_run.scenario)
    assert np.allclose(states[lin_solver.hybrid(half, lin_run.scenario).layout.eta], lin_run.eta, rtol=0, atol=1e-15)
    E_mixed = np.asarray(h_exact.energy.map(states.shape[1])(states, h_exact.parameters(0.0))).ravel()
    assert np.abs(E_mixed - E_mixed[0]).max() > 1e-3 * K0


def test_cli_transient_kinematics(capsys):
    """``transient --kinematics nonlinear`` runs the exact transient and records it in the JSON."""
    from casadi_tyre.cli import main

    main(["transient", "--set", f"n_nodes={N_NODES}", "--deflection", "0.002",
          "--ramp-time", "0.002", "--hold-time", "0.0", "--mu", "0", "--kinematics", "nonlinear", "--no-compile",
          "--json"])
    out = json.loads(capsys.readouterr().out)
    assert out["kinematics"] == "nonlinear" and out["vertical_load_N"] > 0


def test_settled_exact_transient_equals_exact_static():
    """MODEL.md 5: the settled transient and the static equilibrium are the same state. 32 nodes, 20 mm
    (3 elements in contact), mu = 0, default damping: final load 8567.05 N against 8564.94 N static
    (+2.5e-4), peak pressure -7.8e-6; the run's own settling measure (max |F_z - F_z(end)| over the last
    10 % of the hold) is 5.4e-4, so the load difference is the unfinished settling: asserted below that
    measure and below 1e-3; the pressure to 1e-4."""
    tyre = Tyre(load_parameters().with_overrides(n_nodes=N_NODES), kinematics="nonlinear")
    static = tyre.solve_static(0.02, mu=0.0)
    assert static.contact.in_contact.sum() == 3
    run = tyre.run_transient(0.02, ramp_time=0.02, hold_time=0.08, mu=0.0, method="integrator", compile=False)
    assert run.solver.extra["method"] == "integrator" and run.kinematics == "nonlinear"
    assert run.to_xarray().attrs["kinematics"] == "nonlinear"
    err = abs(run.final.vertical_load_N / static.vertical_load_N - 1)
    assert err <= min(run.settling["value"], 1e-3)
    assert run.final.peak_pressure_vertical_Pa == pytest.approx(static.peak_pressure_vertical_Pa, rel=1e-4)
