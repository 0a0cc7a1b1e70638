"""Torque-driven transient rolling: the spin a state, wheel inertia I_wheel (issue 11, docs/MODEL.md 9.5).

Independent facts: the steady solver (solvers/rolling.py: one Newton solve of the periodic state with the
spin unknown) at the same drive torque, and the angular momentum balance of rim and belt computed here from
the belt's node velocities (not from the modal rotation row that the solver integrates). Model:
tsotras2009, 600 Hz, refine 2, d = 20 mm, V = 10 m/s; measured agreement in the comments.
"""

import numpy as np
import pytest

from casadi_tyre import ParameterError, Tyre

D, V, REFINE = 0.02, 10.0, 2


@pytest.fixture(scope="module")
def tyre():
    return Tyre("tsotras2009", modes=600.0)


def _steady(tyre, **kw):
    return tyre.run_rolling(D, V, refine=REFINE, scheme="bdf2", **kw)


def test_torque_out_of_range_names_it(tyre):
    with pytest.raises(ParameterError, match=r"torque = 1e\+06 N\*m is out of range; valid range at this load"):
        tyre.run_rolling(D, V, torque=1e6, steady=False, duration=0.2, refine=REFINE)


def test_wheel_inertia_parameter_is_defined_with_unit_and_range():
    from casadi_tyre.parameters import SCHEMA, load_parameters

    spec = SCHEMA["I_wheel"]
    assert spec.unit == "kg*m^2" and spec.low_open and spec.low == 0.0
    with pytest.raises(ParameterError, match="'I_wheel' = 0 is out of range"):
        load_parameters("tsotras2009").with_overrides(I_wheel=0.0)
    for name, value in (("tsotras2009", 0.3), ("passenger_185_80r14", 0.25), ("truck_335_65r22_5", 3.5)):
        assert load_parameters(name).I_wheel == value


def _angular_momentum_error(tyre, r, M):
    """L = I_wheel Omega_z + sum_nodes m ds (r x v)_z of the belt (linear in u: R u_theta' + Omega_z R^2 +
    2 R Omega_z u_r; the u_theta' term sums to zero) against the time integral of the torques about +Z on
    rim and belt: the drive torque -M and the tread forces on the belt (history belt_contact_torque_Nm).
    Returns (max |Delta L - integral|, max |Delta L|)."""
    h, b, p = r.history, tyre.model.basis, tyre.model.params
    om = -h["spin_rad_s"]
    u_r, u_t_rate = h["eta"] @ b.phi_r.T, h["eta_rate"] @ b.phi_t.T
    L = p.I_wheel * om + p.m * p.ds * (p.R * u_t_rate.sum(1) + om * p.R**2 * p.n_nodes + 2 * p.R * om * u_r.sum(1))
    torque = -M + h["belt_contact_torque_Nm"]
    t = h["t_s"]
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (torque[1:] + torque[:-1]) * np.diff(t))])
    return float(np.abs(L - L[0] - integral).max()), float(np.abs(L - L[0]).max())


@pytest.fixture(scope="module")
def torque_step(tyre):
    """M = 300 N*m applied as a step to the steadily free-rolling wheel, 0.5 s (2100 steps)."""
    return tyre.run_rolling(D, V, torque=300.0, steady=False, duration=0.5, refine=REFINE, start="steady",
                            record_modal=True)


@pytest.mark.slow
def test_torque_step_settles_to_the_steady_solution_at_that_torque(tyre, torque_step):
    """Measured: settled (F variation 4.7e-6 F_z over the last transit); the rim torque 299.999 N*m = M; the
    contact-side torque 298.80 N*m (the linear belt's missing lever arm u x F, docs/MODEL.md 9.4). The steady
    solver at that contact-side torque: spin 32.96758 vs 32.96759 rad/s (1.5e-7), F_x 849.512 N (4.8e-8), F_z
    (3.2e-8), K = 0.004557. At the nominal 300 N*m (contact side) the steady spin is 1.8e-5 higher and
    F_x = 853.45 N (0.46 % more)."""
    r, h = torque_step, torque_step.history
    assert r.solver["status"] == "settled"
    assert h["rim_torque_damped_Nm"][-1] == pytest.approx(300.0, abs=0.01)  # the wheel's balance: rim = M
    st = _steady(tyre, torque=float(h["wheel_torque_Nm"][-1]))
    assert h["spin_rad_s"][-1] == pytest.approx(st.spin_rad_s, rel=5e-7)  # measured 1.5e-7
    assert h["longitudinal_force_N"][-1] == pytest.approx(st.longitudinal_force_N, rel=2e-7)  # measured 4.8e-8
    assert h["vertical_load_N"][-1] == pytest.approx(st.vertical_load_N, rel=2e-7)  # measured 3.2e-8
    # a driving torque gives a driving slip and force, consistent with M ~ F_x R_l + F_z x_p
    free = _steady(tyre)
    assert st.slip_ratio > 0 and h["longitudinal_force_N"][-1] > 0
    assert abs(h["wheel_torque_Nm"][-1] - 300.0) < 2.0  # the rim/contact torque difference (measured 1.2 N*m)
    assert h["spin_rad_s"][-1] > free.spin_rad_s


@pytest.mark.slow
def test_angular_momentum_balance_of_the_torque_step(tyre, torque_step):
    """Delta L of rim and belt against the time integral of the drive and contact torques. Measured: largest
    |Delta L| 0.903 N*m*s, largest difference 2.3e-3 N*m*s (0.26 %, in the first steps after the torque step,
    where the trapezoidal integral of the history and BDF2 differ most), 1.4e-4 at the end."""
    err, scale = _angular_momentum_error(tyre, torque_step, 300.0)
    assert scale > 0.5  # the torque step spins the wheel up: a real change of angular momentum
    assert err < 0.01 * scale  # measured 2.6e-3 of the change


@pytest.mark.slow
def test_zero_torque_settles_to_free_rolling(tyre):
    """Released from the steady state at K = 0.01 (F_x = +1988 N) with M = 0, 0.5 s (2088 steps): the wheel spins
    down through a decaying ~57 Hz torsional oscillation (rim and belt inertia against the tread's shear) to
    free rolling. Measured: settled (1.2e-5 F_z); rim torque 0.002 N*m; spin 32.81907 rad/s against the
    steady solver's free rolling 32.81802 (3.2e-5 = K: the transient's free rolling is zero rim torque, the
    steady solver's zero contact-side torque, 2.14 N*m apart; F_x -125.26 against -132.30 N, 5 %); against
    the steady solver at the settled contact-side torque 2.1426 N*m: spin 5.0e-7, F_x 7.7e-7, F_z 5.4e-8.
    Angular momentum balance: |Delta L| up to 1.92 N*m*s, largest difference 5.3e-3 (0.27 %)."""
    r = tyre.run_rolling(D, V, torque=0.0, slip=0.01, steady=False, duration=0.5, refine=REFINE, start="steady",
                         record_modal=True)
    h = r.history
    free = _steady(tyre)
    assert r.solver["status"] == "settled"
    # a real transient: the spin swings by +-4 % (measured 29.56 .. 34.11 rad/s) before it settles
    assert h["spin_rad_s"].max() > 1.02 * free.spin_rad_s and h["spin_rad_s"].min() < 0.98 * free.spin_rad_s
    assert abs(h["rim_torque_damped_Nm"][-1]) < 0.01  # measured 0.0023 N*m
    assert h["spin_rad_s"][-1] == pytest.approx(free.spin_rad_s, rel=1e-4)  # measured 3.2e-5 (see above)
    st = _steady(tyre, torque=float(h["wheel_torque_Nm"][-1]))
    assert h["spin_rad_s"][-1] == pytest.approx(st.spin_rad_s, rel=2e-6)  # measured 5.0e-7
    assert h["longitudinal_force_N"][-1] == pytest.approx(st.longitudinal_force_N, rel=3e-6)  # measured 7.7e-7
    err, scale = _angular_momentum_error(tyre, r, 0.0)
    assert scale > 1.0 and err < 0.01 * scale  # measured 2.7e-3 of the change
