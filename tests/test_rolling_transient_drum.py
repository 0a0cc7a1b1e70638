"""Transient rolling on a drum (``drum_radius``, solvers/rolling_rig.py; docs/MODEL.md 9.5, 9.6).

Settled on the bare drum it must be the steady drum solution (a consistency check of two algorithms on the same
discrete model: time marching against one Newton solve of the periodic state; they share the rig and the kernels,
so the rig itself is checked by tests/test_rolling_drum.py); over a cleat fixed on the drum it must tend to the flat-track cleat run as
R_d -> infinity, and show the enveloping features of the cleat run-over. Model: tsotras2009, 600 Hz (32 columns),
refine 2, d = 20 mm, V = 10 m/s, BDF2; measured agreement in the comments.
"""

import numpy as np
import pytest

from casadi_tyre import ParameterError, Tyre

D, V, REFINE, R_D = 0.02, 10.0, 2, 0.854


@pytest.fixture(scope="module")
def tyre():
    return Tyre("tsotras2009", modes=600.0)


@pytest.fixture(scope="module")
def settled(tyre):
    return {k: tyre.run_rolling(D, V, slip=k, steady=False, duration=0.5, refine=REFINE, drum_radius=R_D)
            for k in (0.0, 0.05)}


@pytest.mark.parametrize("slip, force_tol, field_tol", [(0.0, 1.5e-3, 2.5e-4), (0.05, 4e-5, 2e-4)])
def test_settled_drum_transient_is_the_steady_drum_solution(tyre, settled, slip, force_tol, field_tol):
    """Measured, K = 0: F_z 8080.3468 vs 8080.3482 N (1.7e-7), F_x -121.5567 vs -121.5894 N (2.7e-4, BDF2's
    unfinished ring-down as on the flat track), surface force -162.931 vs -162.963 N, pressure / shear within
    4.5e-5 / 5.0e-5 of their peaks, every slot in the same state, drive torque 0.010 N m (free rolling on the
    drum at the drum's R_e); K = 0.05: F_z 1.1e-7, F_x 5975.608 vs 5975.564 N (7.3e-6), fields 4.3e-5 / 2.4e-5,
    torque 1821.267 vs 1821.253 N m (7.4e-6)."""
    st = tyre.run_rolling(D, V, slip=slip, refine=REFINE, scheme="bdf2", drum_radius=R_D)
    r = settled[slip]
    assert r.solver["status"] == "settled"
    assert (r.rig, r.drum_radius_m) == ("drum", R_D) and r.to_dict()["drum_radius_m"] == R_D
    assert r.vertical_load_N == pytest.approx(st.vertical_load_N, rel=1e-6)
    assert r.longitudinal_force_N == pytest.approx(st.longitudinal_force_N, rel=force_tol)
    assert r.surface_force_N == pytest.approx(st.surface_force_N, rel=force_tol)
    for a, b in ((r.pressure_vertical_Pa, st.pressure_vertical_Pa),
                 (r.pressure_horizontal_Pa, st.pressure_horizontal_Pa)):
        assert np.max(np.abs(a - b)) <= field_tol * np.max(np.abs(b))
    assert (r.state == st.state).all()
    # the spin from the drum's own free-rolling R_e (0.80 % below the flat track's here)
    free = tyre.run_rolling(D, V, refine=REFINE, scheme="bdf2", drum_radius=R_D)
    assert r.spin_rad_s == pytest.approx(V * (1 + slip) / free.effective_rolling_radius_m, rel=1e-12)
    if slip == 0:
        assert abs(r.wheel_torque_Nm) < 0.05  # measured 0.010 N m (of F_z R ~ 2.4 kN m)
    else:
        assert r.wheel_torque_Nm == pytest.approx(st.wheel_torque_Nm, rel=4e-5)  # measured 7.4e-6
    flat = tyre.run_rolling(D, V, refine=REFINE, scheme="bdf2").effective_rolling_radius_m
    assert free.effective_rolling_radius_m < flat * (1 - 5e-3)  # measured -0.80 %: the spin is the drum's


H, L = 0.01, 0.02  # the cleat (m)


@pytest.fixture(scope="module")
def cleat_runs(tyre):
    """The cleat run-overs from the steady start (the cleat's default position): flat track and drums."""
    return {R: tyre.run_rolling(D, V, steady=False, cleat=(H, L), refine=REFINE, drum_radius=R)
            for R in (None, R_D, 1e3, 1e4)}


def test_cleat_on_a_large_drum_tends_to_the_flat_cleat_run_at_the_rate_one_over_r(cleat_runs):
    # R_d -> infinity: the drum run's histories (against the road travel) approach the flat track's as 1/R_d.
    # Measured max |drum - flat| over the run at R_d = 1e3 / 1e4 m: F_z 21.74 / 2.648 N (x R_d: 2.17e4 / 2.65e4),
    # F_x 2.570 / 0.2558 N (x R_d: 2570 / 2558); the peak cleat load is +2.5 kN
    flat = cleat_runs[None].history
    scaled = {}
    for R in (1e3, 1e4):
        h = cleat_runs[R].history
        assert cleat_runs[R].rig == "drum" and len(h["t_s"]) == len(flat["t_s"])
        scaled[R] = [R * np.max(np.abs(np.interp(flat["road_travel_m"], h["road_travel_m"], h[k]) - flat[k]))
                     for k in ("vertical_load_N", "longitudinal_force_N")]
    print("R_d x max|drum - flat| (F_z, F_x):", scaled)
    assert scaled[1e4][0] < 1e5 and scaled[1e4][1] < 1e4  # measured 2.65e4 N m, 2558 N m
    for a, b in zip(scaled[1e3], scaled[1e4]):
        assert 0.5 < b / a < 2  # measured 1.22 (F_z), 0.995 (F_x): the rate 1/R_d (1/R_d^2 would give 0.1)


def _bump(result, threshold=0.03):
    """First and last instants (s) at which F_z exceeds its settled value (before the cleat) by ``threshold``."""
    h = result.history
    fz = h["vertical_load_N"]
    above = np.flatnonzero(fz - fz[10] > threshold * fz[10])  # fz[10]: after the start's first-step kick
    return h["t_s"][above[0]], h["t_s"][above[-1]]


def test_cleat_run_over_on_a_drum_envelops_earlier_and_shorter(tyre, cleat_runs):
    # The cleat reaches the contact centre at t_c = cleat_at / V (22.7 ms). Measured, drum 0.854 m: F_z rises
    # from 12.6 ms (+3 %, 10.2 ms before t_c), peaks at +3.18 kN (x 1.39); F_x is first backward (min -274.7 N at
    # 22.3 ms, 153 N below the settled -121.8 N) then forward (max +352.7 N at 27.5 ms, +474 N). The cleat's time
    # in contact (F_z > 3 % over its settled value) is 22.07 ms on the drum, 25.36 ms on the flat track: ratio
    # 0.8704 against 0.8692 of the rigid tyre's geometry (the cleat top's first touch at +-114.5 mm of arc on the
    # drum, +-133.2 mm on the flat, plus L; 0.13 %). Flat: F_z from 12.2 ms before t_c, +2.48 kN, F_x -194 / +538 N
    drum, flat = cleat_runs[R_D], cleat_runs[None]
    h = drum.history
    t, fz, fx = h["t_s"], h["vertical_load_N"], h["longitudinal_force_N"]
    t_c = drum.solver["cleat_at_m"] / V
    first, last = _bump(drum)
    assert first < t_c - 5e-3  # measured 10.1 ms before
    assert fz.max() > 1.3 * fz[10]  # measured 1.39
    before = t < t_c
    assert fx[before].min() < fx[10] - 100  # backward: measured -153 N below the settled value
    assert t[np.argmin(fx)] < t[np.argmax(fx)] and fx[~before].max() > fx[10] + 300  # then forward: +474 N
    ratio = (last - first) / np.subtract(*_bump(flat)[::-1])
    p = tyre.model.params
    R_t = p.R + tyre.model.inflated.u_r0 + p.l_tread
    a_flat = np.sqrt(R_t**2 - (R_t - D - H)**2)  # the undeformed tyre's circle meets the cleat top
    centres = R_t + R_D - D
    phi = np.arccos(((R_D + H)**2 + centres**2 - R_t**2) / (2 * (R_D + H) * centres))
    rigid = (2 * R_D * phi + L) / (2 * a_flat + L)
    print("contact time ratio drum / flat:", ratio, "rigid geometry:", rigid)
    assert ratio == pytest.approx(rigid, rel=0.01)  # measured 0.13 %
    assert ratio < 0.93


@pytest.mark.parametrize("options, match", [
    (dict(cleat=(0.2, 0.02)), "cleat height = 0.2 m is out of range; valid range is \\(0, "),
    (dict(cleat=(0.01, 3.0)), "cleat length = 3.0 m is out of range on the drum of radius 0.854 m; valid range is "
                              "\\(0, 2.68"),
    (dict(cleat=(0.01, 0.02), duration=1.0), "duration = 1.0 s is out of range on the drum; valid range is"),
    (dict(drum_radius=0.3), "drum_radius = 0.3 m is out of range; valid range is a finite number >= 0.62"),
    (dict(drum_radius=float("nan")), "drum_radius = nan m is out of range"),
    (dict(cleat=(0.01, 0.02), cleat_at=5.3), "cleat_at = 5.3 m is out of range on the drum of radius 0.854 m; valid "
                                             "range is \\[0, 5\\.[0-9]+\\] m \\(one turn"),
    (dict(cleat=(0.01, 0.02), cleat_at=float("nan")), "cleat_at = nan m is out of range; valid range is \\[0, 100\\] m"),
    (dict(cleat=(0.01, 0.02), cleat_at=-0.1, drum_radius=None), "cleat_at = -0.1 m is out of range"),
])
def test_bad_drum_transient_input_is_refused(tyre, options, match):
    kwargs = dict(drum_radius=R_D, refine=REFINE) | options
    with pytest.raises(ParameterError, match=match):
        tyre.run_rolling(D, V, steady=False, **kwargs)


def test_cli_transient_drum_cleat(cleat_runs):
    import json
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "casadi_tyre", "rolling", "--deflection", str(D), "--speed", str(V),
                          "--f-cut", "600", "--refine", str(REFINE), "--drum-radius", str(R_D), "--cleat", str(H),
                          str(L), "--json"], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert (d["rig"], d["drum_radius_m"]) == ("drum", R_D)
    assert d["vertical_load_N"] == pytest.approx(cleat_runs[R_D].vertical_load_N, rel=1e-12)
    assert d["solver"]["cleat_height_m"] == H
