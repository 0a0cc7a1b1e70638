"""Rolling with the string (nonlinear) sidewall (solvers/rolling.py ``StringBelt``, issue 11) against
independent facts: the power balance, the strings' central pull (no torque, no power), finite differences,
and the settled transient (slow). The V -> 0 limit against the static NLP with the string is in
test_rolling_steady.py.

Model: tsotras2009 with the string sidewall, modes up to 1000 Hz, 400 nodes, d = 20 mm, V = 10 m/s;
measured agreement in the comments.
"""

import json
import subprocess
import sys

import numpy as np
import pytest

from casadi_tyre import ParameterError, Tyre
from casadi_tyre.model.rolling import d_theta
from casadi_tyre.solvers.rolling import RollingOptions, SteadyRollingSolver, StringBelt

D, V = 0.02, 10.0


@pytest.fixture(scope="module")
def tyre():
    return Tyre("tsotras2009", sidewall="string", modes=1000.0)


@pytest.fixture(scope="module")
def free(tyre):
    return tyre.run_rolling(D, V)


@pytest.mark.parametrize("scheme, edge", [("euler", "node"), ("bdf2", "located")])
def test_assembled_jacobian_with_the_string_matches_finite_differences(scheme, edge):
    solver = SteadyRollingSolver(Tyre("tsotras2009", sidewall="string", modes=600.0).model,
                                 RollingOptions(refine=1, scheme=scheme, edge=edge))
    half = 40
    system = solver._function(half, True)
    x = solver._initial_guess(half, D, V)
    par = solver._par(V, x[-1], 0.0, D, 1.0, eps=1e-2)
    if edge == "located":  # hold the edge where x puts it: the Newton unknowns rho_j = delta_j / sigma there
        j = system.edge_point(x, par)
        assert j >= 0
        x = system.hold(x, par, j)
        par[6:8] = j, 1
    x = x + 1e-5 * np.random.default_rng(0).normal(size=x.size) * np.r_[np.ones(x.size - 1), 1e3]
    A = np.asarray(system.residual(x, par, jacobian=True)[1])
    fd = np.zeros_like(A)
    for k in range(x.size):
        e = np.zeros(x.size)
        e[k] = h = 1e-9 * (1e3 if k == x.size - 1 else 1.0)
        fd[:, k] = (system.residual(x + e, par) - system.residual(x - e, par)) / (2 * h)
    # measured: largest error 0.030 of entries up to 1.06e8 (2.8e-10), round-off of the differences
    assert np.abs(A - fd).max() < 2e-9 * np.abs(A).max()


def test_free_rolling_power_balance_with_the_string(tyre, free):
    # F_r V = dissipation. Measured balance error -8.8, +1.58, -5.2, -1.1 W (1.0, 0.18, 0.57, 0.12 %) at refine
    # 2, 4, 8, 16 (of 877-912 W; F_r = 87.7 .. 91.2 N). The strings are elastic and pull centrally, so in steady
    # rolling they do no work: Omega_z (D_theta eta) . f_string measured 1e-14 .. 2e-12 W
    p = free.power_W
    assert free.free_rolling and abs(free.wheel_torque_Nm) < 1e-6
    assert free.rolling_resistance_N > 0
    assert abs(p["balance_error"]) < 0.01 * p["input"]  # the 1 %
    force, _ = StringBelt(tyre.model)(free.eta)
    assert abs(free.spin_rad_s * float(d_theta(tyre.model.basis) @ free.eta @ force)) < 1e-9 * p["input"]


def test_the_strings_pass_no_torque(free):
    # the rim torque is the tangential foundation's alone (the string pull is central); it agrees with the
    # contact-side torque to the linear belt's lever-arm error: measured 1.23 N*m = 5.7e-4 F_z R at F_z = 7.16 kN
    assert abs(free.rim_torque_Nm - free.wheel_torque_Nm) < 1.5e-3 * free.vertical_load_N * free.params.R


def test_slip_sign_with_the_string(tyre, free):
    forces = [tyre.run_rolling(D, V, slip=k).longitudinal_force_N for k in (-0.01, 0.01)]
    # measured: free rolling F_x = -89.8 N
    assert forces[0] < free.longitudinal_force_N < 0 < forces[1]


def test_cli_rolling_with_the_string_sidewall(free):
    out = subprocess.run([sys.executable, "-m", "casadi_tyre", "rolling", "--sidewall", "string", "--deflection",
                          str(D), "--speed", str(V), "--steady", "--f-cut", "1000", "--json"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert d["vertical_load_N"] == pytest.approx(free.vertical_load_N, rel=1e-9)
    assert d["rolling_resistance_N"] == pytest.approx(free.rolling_resistance_N, rel=1e-6)


@pytest.mark.parametrize("kwargs, name", [({"speed": -1.0}, "speed"), ({"slip": 2.0}, "slip"),
                                          ({"deflection": 0.5}, "deflection")])
def test_bad_input_names_the_input_with_the_string(tyre, kwargs, name):
    args = {"deflection": D, "speed": V, **kwargs}
    with pytest.raises(ParameterError, match=name):
        tyre.run_rolling(args.pop("deflection"), args.pop("speed"), **args)


@pytest.mark.slow
def test_settled_transient_matches_the_steady_solution_with_the_string():
    """Time marching (BDF2, imposed spin V / R_e, 600 Hz model, refine 2) against the steady solver with the same
    transport. Measured at t = 1.0 s (66 s CPU): F_z 7171.657 vs 7171.562 N (1.3e-5), F_x -96.468 vs -96.471 N
    (3.6e-5), drive torque 3.1e-3 N*m, pressure within 2.3e-4 and shear within 2.5e-3 of their peaks, every
    window point in the same state, settle variation 3.5e-5 F_z. (At 0.5 s it has not settled, 5.3e-4: the
    string tyre has no radial foundation, its vertical mode is lower and rings down more slowly.)"""
    tyre = Tyre("tsotras2009", sidewall="string", modes=600.0)
    st = tyre.run_rolling(D, V, refine=2, scheme="bdf2")
    r = tyre.run_rolling(D, V, steady=False, duration=1.0, refine=2)
    assert r.solver["status"] == "settled"
    assert r.vertical_load_N == pytest.approx(st.vertical_load_N, rel=2e-4)
    assert r.longitudinal_force_N == pytest.approx(st.longitudinal_force_N, rel=5e-4)
    assert abs(r.wheel_torque_Nm) < 1e-3 * st.vertical_load_N * st.params.R
    for a, b in ((r.pressure_vertical_Pa, st.pressure_vertical_Pa), (r.pressure_horizontal_Pa, st.pressure_horizontal_Pa)):
        assert np.max(np.abs(a - b)) <= 0.02 * np.max(np.abs(b))  # the 2 %; measured <= 0.25 %
    assert (r.state == st.state).mean() > 0.95
    # the axle force summed over the strings balances the contact force once settled: measured 7178.9 vs
    # 7171.7 N (1.0e-3: the 600 Hz basis's truncation of the belt's force balance, 0.5 % with the linear sidewall)
    assert r.history["axle_vertical_N"][-1] == pytest.approx(r.vertical_load_N, rel=3e-3)
