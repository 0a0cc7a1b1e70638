"""Transient rolling (solvers/rolling_transient.py) against the steady solver and physical facts (issue 11).

The steady solver (solvers/rolling.py) is an independent algorithm: one Newton solve of the periodic state
with the spin unknown (free rolling), against time marching from the static solution with the speed
ramped up at the imposed spin V / R_e. Model: tsotras2009, modes up to 600 Hz (32 basis columns), 400 nodes,
refine 2 (177 window slots), d = 20 mm, V = 10 m/s; measured agreement in the comments.
"""

import json
import subprocess
import sys
import warnings

import numpy as np
import pytest

from casadi_tyre import ParameterError, Tyre
from casadi_tyre.solvers.rolling_transient import NotSettledWarning

D, V, REFINE = 0.02, 10.0, 2


@pytest.fixture(scope="module")
def tyre():
    return Tyre("tsotras2009", modes=600.0)


@pytest.fixture(scope="module")
def settled(tyre):
    return tyre.run_rolling(D, V, steady=False, duration=0.5, refine=REFINE)


@pytest.fixture(scope="module")
def steady(tyre):
    # the steady problem with the transient's transport scheme (BDF2 = second-order upwinding): the settled
    # transient is exactly its discrete problem
    return tyre.run_rolling(D, V, refine=REFINE, scheme="bdf2")


def test_settled_transient_matches_the_steady_solution(settled, steady):
    """Measured at t = 0.5 s (2057 BDF2 steps from the static start, against the steady solver with the same
    second-order transport, both with the located touch-down, the default): F_z 8775.5195 vs 8775.5200 N
    (5.9e-8), F_x -132.5074 vs -132.4870 N (1.5e-4), drive torque -6.7e-3 N m; pressure within 1.0e-5 and shear
    within 7.9e-5 of their peaks; every window point in the same state (free/stick/slip). (``edge="node"`` in
    both: 6.5e-8, 1.4e-4, -6.2e-3 N m, 1.2e-5, 7.8e-5.) (Implicit Euler: 1e-9, 1.8e-5, 8e-8, 2.4e-6: BDF2 rings down
    more slowly, its settle variation is 2.6e-5 F_z at the end.)"""
    assert settled.solver["status"] == "settled"
    assert settled.vertical_load_N == pytest.approx(steady.vertical_load_N, rel=5e-3)
    assert settled.longitudinal_force_N == pytest.approx(steady.longitudinal_force_N, rel=5e-3)
    # the imposed spin V / R_e reproduces free rolling: the drive torque relaxes to ~0 (of F_z R ~ 2.8 kN m)
    assert abs(settled.wheel_torque_Nm) < 1e-3 * steady.vertical_load_N * steady.params.R
    assert settled.x_m.shape == steady.x_m.shape
    for a, b in ((settled.pressure_vertical_Pa, steady.pressure_vertical_Pa),
                 (settled.pressure_horizontal_Pa, steady.pressure_horizontal_Pa)):
        assert np.max(np.abs(a - b)) <= 0.02 * np.max(np.abs(b))
    assert (settled.state == steady.state).mean() > 0.95  # same contact patch and stick/slip zones


def test_history_starts_at_the_static_load_and_reports_axle_forces(tyre, settled):
    """Starts from the static (mu = 0) solution: the first F_z 8709.71 N against the static 8708.69 N
    (1.2e-4: the first step rolls at 0.2 V, at the spin of the step's end; 5e-6 with the spin of its start); the rim (axle) force balances the contact force once settled
    (measured 8733.6 vs 8775.4 N, 0.5 % apart: the 600 Hz basis's truncation of the belt's force balance)."""
    h = settled.history
    static = tyre.solve_static(D, mu=0.0).vertical_load_N
    assert h["vertical_load_N"][0] == pytest.approx(static, rel=5e-4)  # measured 1.2e-4
    assert h["axle_vertical_N"][-1] == pytest.approx(h["vertical_load_N"][-1], rel=1e-2)
    assert np.all(np.diff(h["t_s"]) > 0) and h["t_s"][-1] == pytest.approx(0.5, abs=1e-3)
    assert h["speed_m_s"][-1] == V and h["spin_rad_s"][-1] == pytest.approx(V / settled.effective_rolling_radius_m)
    assert h["transitions"].sum() > 0  # touch-down / lift-off / stick-slip transitions happened
    d = settled.to_dict()
    assert {"t_s", "vertical_load_N", "longitudinal_force_N", "wheel_torque_Nm"} <= set(d["history"])
    assert len(d["history"]["t_s"]) == settled.solver["steps"]
    json.dumps(d)


def test_a_run_that_has_not_settled_says_so(tyre):
    with pytest.warns(NotSettledWarning, match="not settled"):
        r = tyre.run_rolling(D, V, steady=False, duration=0.16, refine=REFINE)
    assert r.solver["status"] == "not settled" and r.solver["settle_variation"] > 1e-4


@pytest.mark.parametrize("kwargs, names", [
    ({"duration": 0.01}, r"duration = 0.01 s is out of range; valid range is \[0.14"),
    ({"cleat": (0.5, 0.02)}, "cleat height"), ({"cleat": (0.01, 0.0)}, "cleat length"),
    ({"cleat": (-0.01, 0.02)}, "cleat height"), ({"torque": 1e9}, "torque = 1e\\+09 N.m is out of range"), ({"slip": 2.0}, "slip"),
    ({"speed": 0.0}, "speed"), ({"ramp_time": -1.0}, "ramp_time"), ({"bogus": 1}, "option"),
])
def test_bad_input_names_the_input_and_its_range(tyre, kwargs, names):
    args = {"deflection": D, "speed": V, "steady": False, "refine": REFINE, **kwargs}
    with pytest.raises(ParameterError, match=names):
        tyre.run_rolling(**args)


def test_cleat_enveloping_at_low_speed(tyre):
    """10 mm x 20 mm cleat at 2 m/s (quasi-static: the passage takes ~ 0.1 s, the n = 1 periods 11 ms),
    started from the steady flat-road state. Measured (s = cleat centre behind the contact centre): F_z
    first 1 % above the flat-road load at s = -0.120 m (first touch sqrt(2 R_t (d + h)) = 0.14 m ahead; the
    flat-road contact half length is 0.11 m), peak +18.7 % at s = -0.058 m; F_x relative to the flat road
    -0.93 % of F_z at s = -0.091 m, then +3.9 % at s = +0.098 m."""
    r = tyre.run_rolling(D, 2.0, steady=False, cleat=(0.01, 0.02), refine=REFINE)
    h = r.history
    s = h["road_travel_m"] - r.solver["cleat_at_m"]
    base = s < -0.2
    Fz0, Fx0 = h["vertical_load_N"][base][-1], h["longitudinal_force_N"][base][-1]
    assert h["vertical_load_N"][0] == pytest.approx(Fz0, rel=1e-3)  # the steady start stays put until the cleat
    dFz, dFx = h["vertical_load_N"] - Fz0, h["longitudinal_force_N"] - Fx0
    assert dFz.max() > 0.1 * Fz0  # a real bump
    first = s[np.argmax(dFz > 0.01 * Fz0)]
    assert first < -0.08  # F_z is up by 1 % while the cleat is still well ahead of the contact centre
    w = (s > -0.2) & (s < 0.3)
    k_min, k_max = np.argmin(np.where(w, dFx, np.inf)), np.argmax(np.where(w, dFx, -np.inf))
    assert dFx[k_min] < -0.005 * Fz0 and dFx[k_max] > 0.02 * Fz0
    assert s[k_min] < 0 < s[k_max]  # backward in the front half, forward in the rear half
    assert "road profile" in r.solver["status"] and r.solver["start"] == "steady"


def test_cli_transient_json():
    out = subprocess.run([sys.executable, "-m", "casadi_tyre", "rolling", "--deflection", "0.02", "--speed", "10",
                          "--f-cut", "600", "--refine", "2", "--duration", "0.16", "--json"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert d["solver"]["status"] == "not settled" and "not settled" in out.stderr
    assert len(d["history"]["t_s"]) == len(d["history"]["vertical_load_N"]) == d["solver"]["steps"]
    bad = subprocess.run([sys.executable, "-m", "casadi_tyre", "rolling", "--deflection", "0.02", "--speed", "10",
                          "--f-cut", "600", "--cleat", "0.01", "-0.02"], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "cleat length" in bad.stderr.strip().splitlines()[-1]


def test_warning_free_when_settled(tyre, settled):
    with warnings.catch_warnings():
        warnings.simplefilter("error", NotSettledWarning)
        assert settled.solver["settle_variation"] <= 1e-4


@pytest.mark.slow
@pytest.mark.parametrize("slip", [0.05, -0.05])
def test_settled_transient_matches_the_steady_solution_in_slip(tyre, slip):
    """Imposed slip (a stick zone at the front, sliding at the rear): the settled transient against the steady
    solver at the same spin. Measured at t = 0.5 s: K = 0.05 F_z 8793.88 N, F_x 7905.69 N (9e-11, 5e-9), pressure
    and shear within 6e-9 of peak, 34 sliding / 18 sticking slots; K = -0.05 F_z 8747.52 N, F_x -7313.08 N
    (9e-12, 1e-11), within 3e-10 of peak, 35 / 15 slots; the same state at every slot."""
    st = tyre.run_rolling(D, V, slip=slip, refine=REFINE, scheme="bdf2")
    r = tyre.run_rolling(D, V, slip=slip, steady=False, duration=0.5, refine=REFINE)
    assert r.solver["status"] == "settled"
    assert r.vertical_load_N == pytest.approx(st.vertical_load_N, rel=5e-3)
    assert r.longitudinal_force_N == pytest.approx(st.longitudinal_force_N, rel=5e-3)
    for a, b in ((r.pressure_vertical_Pa, st.pressure_vertical_Pa), (r.pressure_horizontal_Pa, st.pressure_horizontal_Pa)):
        assert np.max(np.abs(a - b)) <= 0.02 * np.max(np.abs(b))
    assert (r.state == "slip").any() and (r.state == "stick").any()
