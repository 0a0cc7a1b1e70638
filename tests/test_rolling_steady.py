"""Steady rolling solved directly (solvers/rolling.py) against independent facts (issue 11, ROLLING.md 3-5).

Default tests use the 1000 Hz model (46 basis columns) and 4 window points per node spacing; measured
agreement is in the comments (d = 20 mm, V = 10 m/s, tsotras2009).
"""

import json
import subprocess
import sys

import numpy as np
import pytest

from casadi_tyre import ParameterError, SolverError, Tyre
from casadi_tyre.solvers.rolling import RollingOptions, SteadyRollingSolver

D, V = 0.02, 10.0


@pytest.fixture(scope="module")
def tyre():
    return Tyre("tsotras2009", modes=1000.0)


@pytest.fixture(scope="module")
def free(tyre):
    return tyre.run_rolling(D, V)


@pytest.mark.parametrize("scheme, edge, drum", [("euler", "node", None), ("bdf2", "node", None), ("euler", "located", None),
                                                ("bdf2", "located", None), ("bdf2", "located", 0.854)])
def test_assembled_jacobian_matches_finite_differences(scheme, edge, drum):
    solver = SteadyRollingSolver(Tyre("tsotras2009", modes=600.0).model,
                                 RollingOptions(refine=1, scheme=scheme, edge=edge, drum_radius=drum))
    half = 40
    system = solver._function(half, True)
    x = solver._initial_guess(half, D, V)
    par = solver._par(V, x[-1], 0.0, D, 1.0, eps=1e-2)
    if edge == "located":  # the edge's sigma and its eta-derivative are in play (not clamped, not absent)
        located = system.edge_coefficients((system.grid.Tz @ x[:system.m]).reshape(3, -1), solver.model.road_level(D))[2]
        assert located is not None and 0.05 < located[1] < 0.95 and np.abs(located[2]).max() > 0
        x = system.hold(x, par, located[0])  # the Newton unknowns: rho_j = delta_j / sigma at the held edge
        par[6:8] = located[0], 1
    x = x + 1e-5 * np.random.default_rng(0).normal(size=x.size) * np.r_[np.ones(x.size - 1), 1e3]
    _, A = system.residual(x, par, jacobian=True)
    A = np.asarray(A)
    fd = np.zeros_like(A)
    for k in range(x.size):
        h = 1e-9 * (1e3 if k == x.size - 1 else 1.0)
        e = np.zeros(x.size)
        e[k] = h
        fd[:, k] = (system.residual(x + e, par) - system.residual(x - e, par)) / (2 * h)
    # measured: largest error 0.026 of entries up to 1.1e8 (2.5e-10), round-off of the differences; with
    # h = 1e-7 m it was 41 (4e-7): the truncation error h^2 f''' is large where an element sits near a smoothed kink
    # (on the 0.854 m drum, bdf2 + located: 0.031 of 1.06e8, 2.9e-10; flat the same case 6.4e-10)
    assert np.abs(A - fd).max() < 2e-9 * np.abs(A).max()


@pytest.mark.parametrize("sidewall, load_tol", [("linear", 5e-3), ("string", 1e-3)])
def test_slow_free_rolling_is_the_static_solution(sidewall, load_tol):
    # V -> 0, K = 0 against the static NLP with the same sidewall (a different solver, loading by indentation).
    # Default bdf2 + located edge, measured: load -1.0e-4 (linear; euler/node -1.46e-4) / string within 1e-3,
    # vertical pressure within 0.81 % of the peak (linear; euler/node 0.87 %) at every static contact node but
    # the leading one (V = 0.01 m/s). There the located edge cuts the cell at the touch-down and the reported
    # pressure is the cut cell's weighted force over the full cell area (MODEL.md 9.4), not a point value:
    # 2.13 % of the peak off the static node pressure (euler/node 0.82 %), bounded below at 4 %.
    # The string tyre's F_z at this deflection is 18 % below the linear
    tyre = Tyre("tsotras2009", sidewall=sidewall, modes=1000.0)
    static = tyre.solve_static(D)
    r = tyre.run_rolling(D, 0.01)
    assert r.sidewall == sidewall and (r.solver["scheme"], r.solver["edge"]) == ("bdf2", "located")  # the default
    assert r.vertical_load_N == pytest.approx(static.vertical_load_N, rel=load_tol)
    c = static.contact
    m = c.in_contact
    p_roll = np.interp(c.x_m[m], r.x_m[::-1], r.pressure_vertical_Pa[::-1])
    err = np.abs(p_roll - c.pressure_vertical_Pa[m]) / c.pressure_vertical_Pa.max()
    lead = np.argmax(c.x_m[m])  # the leading contact node (the road moves towards -x)
    assert np.delete(err, lead).max() < 0.02 and err[lead] < 0.04


def test_free_rolling_power_balance(tyre, free):
    # F_r V = dissipation (tread dampers, belt damping, sliding, relaxation outflow). Measured balance error
    # with the default bdf2 + located edge: -9.45 W (0.76 %) at refine 2, -2.00 W (0.16 %) at refine 4 (of
    # ~1240 W): second order, ratio 4.72 (euler/node, the default before 2026-12-18: -20.1 / -1.3 W, ratio 15)
    p = free.power_W
    assert free.free_rolling and abs(free.wheel_torque_Nm) < 1e-6
    assert free.rolling_resistance_N * V == pytest.approx(p["input"], rel=1e-12)
    assert abs(p["balance_error"]) < 0.005 * p["input"]
    assert free.rolling_resistance_N > 0  # the road holds the free-rolling tyre back
    coarse = tyre.run_rolling(D, V, refine=2).power_W
    assert abs(coarse["balance_error"]) > 3 * abs(p["balance_error"])  # second order in the window spacing: 4


def test_rim_and_contact_torque_agree_to_the_linear_belt_error(free):
    # the linear belt's rim-side torque omits the displacement's lever arm: measured 1.86 N*m at F_z = 8.7 kN,
    # 0.07 % of F_z R
    assert abs(free.rim_torque_Nm - free.wheel_torque_Nm) < 1e-3 * free.vertical_load_N * free.params.R


def test_slip_sign_and_monotone(tyre, free):
    forces = [tyre.run_rolling(D, V, slip=k).longitudinal_force_N for k in (-0.05, -0.01, 0.01, 0.05)]
    # measured F_x = -7284, -2257, +1979, +7779 N; free rolling -121 N
    assert forces[0] < forces[1] < free.longitudinal_force_N < forces[2] < forces[3]
    assert forces[1] < 0 < forces[2]


@pytest.mark.parametrize("slip", [1.0, -0.5])
def test_large_slip_saturates_at_mu_fz(tyre, slip):
    r = tyre.run_rolling(D, V, slip=slip)
    # measured |F_x| / (mu F_z) - 1: 1.4e-8 (K = 1), 3e-12 (K = -0.5): every element slides
    assert abs(r.longitudinal_force_N) == pytest.approx(r.mu * r.vertical_load_N, rel=1e-7)  # the issue asks 2 %
    assert np.sign(r.longitudinal_force_N) == np.sign(slip)
    assert np.all(r.state[r.in_contact] == "slip")


def test_imposed_torque_reproduces_the_slip(tyre):
    driven = tyre.run_rolling(D, V, slip=0.01)
    r = tyre.run_rolling(D, V, torque=driven.wheel_torque_Nm)
    # measured: K back to 4e-14, F_x to 1e-13 relative (continued in torque from free rolling)
    assert r.slip_ratio == pytest.approx(0.01, abs=1e-6)
    assert r.longitudinal_force_N == pytest.approx(driven.longitudinal_force_N, rel=1e-6)
    assert r.wheel_torque_Nm == pytest.approx(driven.wheel_torque_Nm, rel=1e-9)


def test_result_dict_fields(free):
    d = json.loads(json.dumps(free.to_dict()))
    for key in ("vertical_load_N", "longitudinal_force_N", "wheel_torque_Nm", "effective_rolling_radius_m",
                "slip_ratio", "speed_m_s", "rolling_resistance_N"):
        assert isinstance(d[key], float), key
    assert set(d["contact"]) == {"x_m", "pressure_vertical_Pa", "pressure_horizontal_Pa", "state"}
    assert {"method", "status", "time_s"} <= set(d["solver"])
    assert set(d["contact"]["state"]) <= {"stick", "slip"}
    assert sum(d["contact"]["pressure_vertical_Pa"]) * free.element_area_m2 == pytest.approx(d["vertical_load_N"])


@pytest.mark.parametrize("kwargs, names", [
    ({"speed": 0.0}, "speed"), ({"speed": -1.0}, "speed"), ({"speed": 1e3}, "speed"), ({"speed": float("nan")}, "speed"),
    ({"slip": 1.5}, "slip"), ({"slip": -1.0}, "slip"), ({"mu": 0.0}, "mu"), ({"slip": 0.1, "torque": 1.0}, "not both"),
    ({"deflection": 0.0}, "deflection"), ({"deflection": 0.2}, "deflection"), ({"steady": False, "torque": 1e9}, "torque = 1e\\+09 N.m is out of range"),
    ({"duration": 1.0}, "steady=False"),
    ({"refine": 0}, "refine"), ({"bogus": 1}, "option"), ({"torque": 5000.0}, "torque = 5000 N.m is out of range"), ({"torque": "x"}, "torque"), ({"speed": None}, "speed"),
])
def test_bad_input_names_the_input_and_its_range(tyre, kwargs, names):
    args = {"deflection": D, "speed": V, **kwargs}
    with pytest.raises(ParameterError, match=names):
        tyre.run_rolling(**args)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "casadi_tyre", "rolling", *args], capture_output=True, text=True,
                          timeout=300)


def test_cli_rolling_json_and_text():
    out = _cli("--deflection", "0.02", "--speed", "10", "--steady", "--f-cut", "1000", "--json")
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert d["rolling_resistance_N"] > 0 and d["vertical_load_N"] > 8000
    text = _cli("--deflection", "0.02", "--speed", "10", "--slip", "0.01", "--steady", "--f-cut", "1000")
    assert text.returncode == 0 and "longitudinal force F_x" in text.stdout
    by_load = _cli("--load", "5000", "--speed", "10", "--steady", "--f-cut", "1000", "--json")
    assert by_load.returncode == 0 and json.loads(by_load.stdout)["vertical_load_N"] == pytest.approx(5000, rel=1e-5)


@pytest.mark.parametrize("args, word", [(("--speed", "-1"), "speed"), (("--speed", "10", "--slip", "2"), "slip"),
                                        (("--speed", "10", "--slip", "0.1", "--torque", "1"), "not allowed")])
def test_cli_rolling_bad_input(args, word):
    out = _cli("--deflection", "0.02", "--steady", *args)
    assert out.returncode == 2 and word in out.stderr.strip().splitlines()[-1]  # one-line error (after argparse's usage)


def test_cli_rolling_transient_options_need_no_steady():
    out = _cli("--deflection", "0.02", "--speed", "10", "--steady", "--duration", "1")
    assert out.returncode == 2 and "--steady" in out.stderr


@pytest.mark.slow
def test_convergence_in_the_window_spacing():
    # measured (d = 20 mm, V = 10 m/s, 1000 Hz): F_x = -118.33, -121.10, -122.49, -123.09 N and F_z = 8731.74,
    # 8732.47, 8732.53, 8732.29 N at refine 2, 4, 8, 16; first order in the spacing (differences 2.8, 1.4, 0.6 N)
    tyre = Tyre("tsotras2009", modes=1000.0)
    fx = [tyre.run_rolling(D, V, refine=k).longitudinal_force_N for k in (2, 4, 8, 16)]
    steps = np.abs(np.diff(fx))
    assert steps[1] < 0.7 * steps[0] and steps[2] < 0.7 * steps[1]


def test_load_controlled_rolling(tyre):
    r = tyre.run_rolling(load=5000.0, speed=V)
    # measured: F_z = 5000.02 N at d = 12.756 mm after 3 rolling solves (static start at the static d)
    assert r.vertical_load_N == pytest.approx(5000.0, rel=1e-5)
    static = tyre.solve_static(r.deflection_m)  # an independent solver at the deflection found
    assert static.vertical_load_N == pytest.approx(5000.0, rel=0.01)  # measured: -0.63 % (rolling at 10 m/s carries 0.6 % more)
    with pytest.raises(ParameterError, match=r"load = 1e\+06 N is out of range; valid range is \(0, "):
        tyre.run_rolling(load=1e6, speed=V)
    with pytest.raises(ParameterError, match="exactly one"):
        tyre.run_rolling(deflection=D, load=5000.0, speed=V)
    with pytest.raises(ParameterError, match="load"):
        tyre.run_rolling(load=-1.0, speed=V)


def test_a_solve_that_does_not_converge_raises_solver_error():
    tyre = Tyre("tsotras2009", modes=600.0)
    with pytest.raises(SolverError, match="did not converge") as info:
        tyre.run_rolling(D, V, max_iter=2)
    assert info.value.status == "MaxIterations" and info.value.iterations > 0
