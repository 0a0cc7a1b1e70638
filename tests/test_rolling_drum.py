"""Steady rolling on a drum (solvers/rolling_rig.py, docs/MODEL.md 9.6) against independent facts: the flat-track
limit R_d -> infinity and its rate, the static NLP on the same drum (a circle profile, IPOPT), the power balance,
full sliding, and the drum effect at the same load; the moment balance about the drum centre (an identity of the
rig's force components) as a check of the wiring.

1000 Hz model, refine 4, d = 20 mm, V = 10 m/s (tsotras2009); measured agreement in the comments.
"""

import json
import math
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

from casadi_tyre import ParameterError, Tyre
from casadi_tyre.model.road import Road

D, V, R_D = 0.02, 10.0, 0.854


@pytest.fixture(scope="module")
def tyre():
    return Tyre("tsotras2009", modes=1000.0)


@pytest.fixture(scope="module")
def drum(tyre):
    return tyre.run_rolling(D, V, drum_radius=R_D)


def _centre_y(tyre, result) -> float:
    """The drum centre's height (m): its top is at the flat road's level -(R + u_r0 + l_tread) + d."""
    return tyre.model.road_level(result.deflection_m) - result.drum_radius_m


def test_large_drum_tends_to_the_flat_track_at_the_rate_one_over_r(tyre):
    # R_d -> infinity: every difference from the flat track falls as 1/R_d (the drum surface sinks by x^2 / 2R_d).
    # Measured R_d (drum - flat) at R_d = 1e3 / 1e4 / 1e5 m: F_z -722.5 / -722.7 / -722.7 N*m, F_x -1.930 / -1.853 /
    # -1.845 N*m, R_e -1.6448e-3 / -1.6444e-3 / -1.6444e-3 m^2; at 1e4 m: F_z -8.3e-6 relative, R_e -1.6e-7 m, the
    # vertical pressure within 1.65e-3 of the peak, the same points in contact
    flat = tyre.run_rolling(D, V)
    far, farther = (tyre.run_rolling(D, V, drum_radius=R) for R in (1e3, 1e4))
    for name in ("vertical_load_N", "effective_rolling_radius_m"):
        a, b, f = getattr(far, name), getattr(farther, name), getattr(flat, name)
        assert 1e3 * (a - f) == pytest.approx(1e4 * (b - f), rel=2e-3)  # measured 2.7e-4 (F_z), 2.1e-4 (R_e)
        assert b != f
    assert 1e4 * (farther.longitudinal_force_N - flat.longitudinal_force_N) == pytest.approx(
        1e3 * (far.longitudinal_force_N - flat.longitudinal_force_N), rel=0.15)  # measured 4.2 %
    assert farther.vertical_load_N == pytest.approx(flat.vertical_load_N, rel=3e-5)  # measured 8.3e-6
    assert farther.effective_rolling_radius_m == pytest.approx(flat.effective_rolling_radius_m, abs=5e-7)  # 1.6e-7 m
    assert np.array_equal(farther.in_contact, flat.in_contact)
    peak = flat.pressure_vertical_Pa.max()
    assert np.abs(farther.pressure_vertical_Pa - flat.pressure_vertical_Pa).max() < 5e-3 * peak  # measured 1.65e-3
    assert np.abs(farther.pressure_horizontal_Pa - flat.pressure_horizontal_Pa).max() < 5e-4 * peak  # measured 1.5e-4
    assert (flat.rig, farther.rig, farther.drum_radius_m) == ("flat", "drum", 1e4)


def test_slow_rolling_on_a_drum_is_the_static_solution_on_that_drum(tyre):
    # V -> 0, K = 0 on the drum against the static NLP (IPOPT, frictional indentation path) on a road profile that
    # is the same circle, h(X) = sqrt(R_d^2 - X^2) - R_d: a different solver and formulation (contact points
    # constrained onto the profile, no road coordinates). Measured: load -5.4e-4, vertical pressure within 0.98 %
    # of the peak at every static contact node (flat track, test_rolling_steady: -1.0e-4, 0.81 %). The flat track
    # at this deflection carries 8.5 % more (8732 N against 8046 N)
    X = ca.SX.sym("X")
    road = Road(ca.Function("drum", [X], [ca.sqrt(R_D**2 - X**2) - R_D]))
    static = Tyre("tsotras2009", modes=1000.0, road=road).solve_static(D)
    r = tyre.run_rolling(D, 0.01, drum_radius=R_D)
    assert r.vertical_load_N == pytest.approx(static.vertical_load_N, rel=2e-3)
    c = static.contact
    m = c.in_contact
    p_roll = np.interp(c.x_m[m], r.x_m[::-1], r.pressure_vertical_Pa[::-1])
    assert np.abs(p_roll - c.pressure_vertical_Pa[m]).max() < 0.02 * c.pressure_vertical_Pa.max()
    assert static.vertical_load_N < 0.95 * tyre.run_rolling(D, 0.01).vertical_load_N  # the check can tell


def test_free_rolling_power_and_moment_balance_on_a_drum(tyre, drum):
    # F_r V = dissipation, with F_r the force along the drum surface (the drum's power). Measured balance error
    # -2.31 W of 1657 W (0.14 %; flat track -2.00 W of 1237 W)
    p = drum.power_W
    assert drum.free_rolling and drum.rig == "drum" and drum.drum_radius_m == R_D
    assert abs(p["balance_error"]) < 0.005 * p["input"]
    # moment balance about the drum centre (M = 0 about the axle): sum F_tau = F_x (1 + r_L / R_d), r_L = axle to
    # drum top (ISO 28580's spindle-force conversion, here exact). An identity once M ~ 0 and the tips lie on the
    # circle: a check of the rig's force components and the weights, not of the physics. Measured 6.6e-10
    r_L = -(_centre_y(tyre, drum) + R_D)
    assert drum.surface_force_N == pytest.approx(drum.longitudinal_force_N * (1 + r_L / R_D), rel=5e-9)
    # the tips in contact are on the drum's circle (numpy, from the reported positions): measured 2.2e-16 m
    m = drum.in_contact
    dx, dy = drum.x_m[m], drum.y_m[m] - _centre_y(tyre, drum)
    assert np.abs(np.hypot(dx, dy) - R_D).max() < 1e-12
    angle = np.arctan2(dx, dy)  # the contact length is the arc along the drum
    assert drum.contact_length_m == pytest.approx(R_D * (angle.max() - angle.min()), rel=1e-12)


def test_sticking_tips_move_with_the_drum_surface(tyre, drum):
    # In stick a tip is carried by the drum: consecutive sticking window points, which the material passes
    # dtheta / Omega apart, lie V dtheta / Omega apart along the drum's arc. Computed from the reported positions
    # and spin only (numpy): the check of the rig's surface rate at speed (the static comparison above is at
    # V -> 0). Measured, refine 4: largest deviation 2.64e-4 (refine 2 / 8: 5.2e-4 / 1.3e-4, mean -9.5e-6); the
    # flat track's own x spacing: 1.9e-4. The tangential rate taken as the flat track's dx/dt would be off by
    # 1 - cos(phi), 1.5e-3 at the contact's ends
    n = tyre.model.params.n_nodes
    dtheta = 2 * math.pi / n / drum.solver["refine"]
    stick = np.flatnonzero(drum.state == "stick")
    pairs = stick[np.flatnonzero(np.diff(stick) == 1)]
    assert pairs.size > 50  # 77 pairs
    phi = np.arctan2(drum.x_m, drum.y_m - _centre_y(tyre, drum))
    arc = R_D * np.abs(np.diff(phi))[pairs]
    expected = V * dtheta / abs(drum.spin_rad_s)
    assert np.abs(arc / expected - 1).max() < 6e-4
    assert 1 - math.cos(np.abs(phi[drum.in_contact]).max()) > 1e-3  # so the check tells the tangent apart


@pytest.mark.parametrize("slip", [1.0, -0.5])
def test_large_slip_saturates_at_mu_times_the_normal_force(tyre, slip):
    # every element slides: along the drum surface F_tau = mu F_nu at each point, so sum F_tau = mu sum F_nu
    # (computed here from the reported forces and positions). Measured 1.7e-8 (K = 1), -3.4e-12 (K = -0.5). The
    # spindle forces are not so bound: |F_x| / (mu F_z) - 1 = +0.035 / +0.015 (the forces along the curved
    # contact turn against the axle frame); they satisfy the moment balance about the drum centre,
    # F_x = (R_d sum F_tau + M) / (R_d + r_L): measured 1e-12 / 4e-13
    r = tyre.run_rolling(D, V, slip=slip, drum_radius=R_D)
    dx, dy = r.x_m, r.y_m - _centre_y(tyre, r)
    F_nu = (r.force_x_N * dx + r.force_y_N * dy) / np.hypot(dx, dy)
    assert abs(r.surface_force_N) == pytest.approx(r.mu * F_nu.sum(), rel=1e-7)
    assert np.sign(r.surface_force_N) == np.sign(slip) and np.all(r.state[r.in_contact] == "slip")
    assert abs(r.longitudinal_force_N) > r.mu * r.vertical_load_N
    r_L = -(_centre_y(tyre, r) + R_D)
    moment = (R_D * r.surface_force_N + r.wheel_torque_Nm) / (R_D + r_L)
    assert r.longitudinal_force_N == pytest.approx(moment, rel=1e-9)


def test_the_drum_shortens_the_contact_and_raises_the_rolling_resistance(tyre):
    # At the same load (5000 N, 10 m/s, load control), measured: contact 82.33 (flat) / 71.30 (R_d = 1.5 m) /
    # 65.18 mm (0.854 m); F_r = 75.35 / 94.65 / 111.20 N (x 1.256 / 1.476). The classical conversion (Clark; ISO
    # 28580, SAE J2452) F_r,flat ~ F_r,drum sqrt(R_d / (R_d + R_t)), R_t = 310.6 mm, is approximate: from the
    # model's drum values it gives 1.143 / 1.264 x the model's flat F_r, i.e. it under-corrects: the model's
    # rolling resistance (80 % tread damping, a rate effect of the shorter, more sharply curved contact) rises
    # more on the drum than the formula's assumption. Asserted: the order and the measured Clark ratios +- 0.03
    flat = tyre.rolling_solver().solve_load(5000.0, V)
    p = flat.params
    R_t = p.R + tyre.model.inflated.u_r0 + p.l_tread
    clark = {1.5: 1.143, 0.854: 1.264}
    previous = flat
    for R_d, ratio in clark.items():
        r = tyre.rolling_solver(drum_radius=R_d).solve_load(5000.0, V)
        assert r.vertical_load_N == pytest.approx(5000.0, rel=1e-5)
        assert r.contact_length_m < 0.95 * previous.contact_length_m  # measured x 0.866, x 0.914 (each step)
        assert r.rolling_resistance_N > 1.1 * previous.rolling_resistance_N  # measured x 1.256, x 1.175
        assert r.rolling_resistance_N * math.sqrt(R_d / (R_d + R_t)) / flat.rolling_resistance_N == pytest.approx(
            ratio, abs=0.03)
        previous = r


@pytest.mark.slow
def test_drum_longitudinal_force_converges_in_the_window_spacing(tyre):
    # K = 0.05 on R_d = 0.854 m: F_x = 6169.49 / 6230.96 / 6235.29 / 6234.75 / 6235.61 N at refine 1/2/4/8/16
    # (flat track: 7733.44 / 7760.49 / 7766.43 / 7767.05 / 7767.26 N): changes 61.5 / 4.33 / -0.55 / +0.86 N, so
    # converged to 1.4e-4 from refine 4 on but not further: the free-rolling R_e behind K (0.30232994 / 0.30235109 /
    # 0.30235147 / 0.30235200 m) moves erratically by 5e-7 m (flat: 2.5e-8 m), and C_Fkappa turns that into ~0.5 N
    # (with stick_slip="located" alike: 6166.90 / 6230.78 / 6235.00 / 6234.75 / 6235.63 N)
    fx = [tyre.run_rolling(D, V, slip=0.05, refine=k, drum_radius=R_D).longitudinal_force_N for k in (1, 2, 4, 8, 16)]
    steps = np.abs(np.diff(fx))
    assert steps[1] < 0.2 * steps[0] and steps[2] < 0.3 * steps[1]  # measured 0.070, 0.127
    assert max(steps[2:]) < 5e-4 * fx[-1]  # measured 1.4e-4


@pytest.mark.parametrize("value", [0.3, -1.0, 0.0, 2e6, float("inf"), float("nan")])
def test_bad_drum_radius_names_it_and_its_range(tyre, value):
    with pytest.raises(ParameterError, match=r"drum_radius = .* m is out of range; valid range is a finite number >= 0.6"
                                             r".* and <= 1e\+06 m"):
        tyre.run_rolling(D, V, drum_radius=value)


@pytest.mark.parametrize("value", ["x", True, [0.854], None.__class__])
def test_a_drum_radius_that_is_not_a_number_is_refused(tyre, value):
    with pytest.raises(ParameterError, match=r"drum_radius = .* is not a number; valid range is a finite number >= 2 x"):
        tyre.run_rolling(D, V, drum_radius=value)


def test_a_numpy_drum_radius_is_taken_as_its_value():
    from casadi_tyre.solvers.rolling import RollingOptions

    assert RollingOptions(drum_radius=np.float64(0.854)).drum_radius == 0.854
    assert type(RollingOptions(drum_radius=np.array(0.854)).drum_radius) is float  # hashable: the solver cache


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "casadi_tyre", "rolling", *args], capture_output=True, text=True,
                          timeout=300)


def test_cli_drum(drum):
    out = _cli("--deflection", "0.02", "--speed", "10", "--steady", "--f-cut", "1000", "--drum-radius", "0.854", "--json")
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert (d["rig"], d["drum_radius_m"]) == ("drum", 0.854)
    assert d["rolling_resistance_N"] == pytest.approx(drum.rolling_resistance_N, rel=1e-9)
    text = _cli("--deflection", "0.02", "--speed", "10", "--steady", "--f-cut", "1000", "--drum-radius", "0.854")
    assert text.returncode == 0 and "on a drum, R_d = 0.854 m" in text.stdout
    bad = _cli("--deflection", "0.02", "--speed", "10", "--steady", "--drum-radius", "0.1")
    assert bad.returncode == 2 and "drum_radius" in bad.stderr.strip().splitlines()[-1]
    flat = json.loads(_cli("--deflection", "0.02", "--speed", "10", "--steady", "--f-cut", "1000", "--json").stdout)
    assert (flat["rig"], flat["drum_radius_m"]) == ("flat", None)
