"""Transient rolling on a drum (``drum_radius``, solvers/rolling_rig.py; docs/MODEL.md 9.5, 9.6).

Settled on the bare drum it must be the steady drum solution (an independent algorithm: one Newton solve of the
periodic state on the same rig); over a cleat fixed on the drum it must tend to the flat-track cleat run as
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


@pytest.mark.parametrize("slip, force_tol", [(0.0, 1.5e-3), (0.05, 1e-4)])
def test_settled_drum_transient_is_the_steady_drum_solution(tyre, settled, slip, force_tol):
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
        assert np.max(np.abs(a - b)) <= 3e-4 * np.max(np.abs(b))
    assert (r.state == st.state).all()
    # the spin from the drum's own free-rolling R_e (0.80 % below the flat track's here)
    free = tyre.run_rolling(D, V, refine=REFINE, scheme="bdf2", drum_radius=R_D)
    assert r.spin_rad_s == pytest.approx(V * (1 + slip) / free.effective_rolling_radius_m, rel=1e-12)
    if slip == 0:
        assert abs(r.wheel_torque_Nm) < 0.05  # measured 0.010 N m (of F_z R ~ 2.4 kN m)
    else:
        assert r.wheel_torque_Nm == pytest.approx(st.wheel_torque_Nm, rel=1e-4)
    flat = tyre.run_rolling(D, V, refine=REFINE, scheme="bdf2").effective_rolling_radius_m
    assert free.effective_rolling_radius_m < flat * (1 - 5e-3)  # measured -0.80 %: the spin is the drum's
