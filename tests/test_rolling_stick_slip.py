"""The stick/slip boundary located between two window points in the steady rolling solver (``edge="located"``,
docs/MODEL.md 9.4; ``solvers/rolling_edge.py`` ``stick_slip``, ``kink_weights``).

Checks against independent facts: the midpoint rule of a piecewise linear function with a kink (closed form),
the Jacobian against central differences, the smoothness of F_x(K) over a fine slip sweep, the power balance
and the large-slip limit |F_x| -> mu F_z. Measured: tsotras2009, d = 20 mm, V = 10 m/s, scheme "bdf2".
"""

import numpy as np
import pytest

from casadi_tyre import ParameterError, SolverError, Tyre
from casadi_tyre.solvers import rolling, rolling_system
from casadi_tyre.solvers.rolling import RollingOptions, SteadyRollingSolver
from casadi_tyre.solvers.rolling_edge import kink_weights, stick_slip

D, V = 0.02, 10.0


@pytest.mark.parametrize("s_kink", [0.1, 0.37, 0.5, 0.83, 0.99])
def test_kink_weights_make_the_midpoint_rule_exact_for_a_kinked_line(s_kink):
    # f = stick line rising to the kink at theta_j - s dtheta, then a falling slip line; cells of unit width
    # centred on the points k = 0 .. 12, the kink between j = 6 and 7: the exact integral in closed form
    j, a_left, a_right = 6, 1.3, -2.1
    k = np.arange(13.0)
    kink = j + s_kink
    f = np.where(k <= kink, a_left * (k - kink), a_right * (k - kink))
    lo, hi = -0.5, 12.5
    exact = a_left * ((kink - lo) * (lo - kink) / 2) + a_right * (hi - kink) ** 2 / 2
    w = np.ones(13)
    w[j - 1:j + 3] += kink_weights(s_kink)[0]
    assert abs(w @ f - exact) < 1e-12 * abs(exact)
    # the plain midpoint rule's error, (a_left - a_right)(s - 1/2)^2 / 2, zero only at s = 1/2
    assert f.sum() - exact == pytest.approx((a_left - a_right) * (s_kink - 0.5) ** 2 / 2, abs=1e-12)


def test_stick_slip_boundary_is_the_stick_side_excess_crossing():
    # forces of a brush-like profile: stick |F_t| = 10 k rising, slip F_t = mu F_n; mu F_n falls with slope -3;
    # the stick line 2 + 4 k crosses mu F_n = 40 - 3 k at k = 38 / 7 = 5.43 (between points 5 and 6)
    mu, k = 0.8, np.arange(10.0)
    muFn = 40.0 - 3.0 * k
    Ft = np.minimum(2.0 + 4.0 * k, muFn)
    found = stick_slip(Ft, muFn / mu, mu, 1e-4)
    assert len(found) == 1
    j, s, points, ds_t, ds_n = found[0]
    assert j == 5 and points == (4, 5, 6)
    assert s == pytest.approx(38.0 / 7.0 - 5.0, rel=1e-12)
    # the derivatives against central differences of the same location
    for i, p in enumerate(points):
        for F, grad in ((Ft, ds_t), (muFn / mu, ds_n)):
            e = np.zeros(10)
            e[p] = 1e-6
            up = stick_slip(Ft + e * (F is Ft), muFn / mu + e * (F is not Ft), mu, 1e-4)[0][1]
            dn = stick_slip(Ft - e * (F is Ft), muFn / mu - e * (F is not Ft), mu, 1e-4)[0][1]
            assert grad[i] == pytest.approx((up - dn) / 2e-6, rel=1e-6, abs=1e-9)


def test_held_boundary_extrapolates_the_same_crossing_from_a_neighbouring_cell():
    # the profile above with the boundary held one cell ahead (j = 4, a Newton solve with it frozen): the same
    # crossing of the linear excess, s = 38 / 7 - 4 = 1.43 (beyond its cell, not clamped), with derivatives
    mu, k = 0.8, np.arange(10.0)
    muFn = 40.0 - 3.0 * k
    Ft = np.minimum(2.0 + 4.0 * k, muFn)
    j, s, points, ds_t, ds_n = stick_slip(Ft, muFn / mu, mu, 1e-4, held=[(4, 3)])[0]
    assert j == 4 and points == (3, 4, 5)
    assert s == pytest.approx(38.0 / 7.0 - 4.0, rel=1e-12)
    assert np.abs(ds_t).max() > 0 and np.abs(ds_n).max() > 0
    # searched, the same boundary from its own cell
    assert stick_slip(Ft, muFn / mu, mu, 1e-4)[0][:3] == (5, pytest.approx(38.0 / 7.0 - 5.0, rel=1e-12), (4, 5, 6))


def test_located_stick_slip_converges_where_the_boundary_switched_cells(monkeypatch):
    """d = 15 mm, K = -0.15 (the F_x(K) study's grid, 1000 Hz, refine 4): a stick zone of two or three points
    behind the touch-down. Searched afresh in every residual, the boundary switched between cell 102 (s = 0.11)
    and 103 (s = 0.015) as point 103's excess crossed the stick tolerance (the two cells' stick-side
    extrapolations disagree by the excess's second difference, large at the touch-down): the weights jumped and
    the line search failed at the continuation's K = -0.149487 (residual 0.055 N, eps = 1e-4 N). Held during each
    Newton solve (move_kinks) it converges. Measured: F_x -6011.339 N ("node": -6012.146 N, 0.81 N apart),
    F_z 6027.779 N, power balance error -4.00 W of 9714 W (4.1e-4; "node" -3.50 W), 31 Newton iterations."""
    tyre = Tyre("tsotras2009", modes=1000.0)
    r = tyre.rolling_solver(refine=4, scheme="bdf2", stick_slip="located").solve(0.015, V, slip=-0.15)
    node = tyre.rolling_solver(refine=4, scheme="bdf2", stick_slip="node").solve(0.015, V, slip=-0.15)
    assert r.force_weight is not None and np.count_nonzero(r.force_weight != 1) == 4  # one boundary located
    assert abs(r.longitudinal_force_N - node.longitudinal_force_N) < 3.0  # measured 0.81 N
    assert abs(r.longitudinal_force_N) < r.mu * r.vertical_load_N and np.any(r.state == "stick")
    assert abs(r.power_W["balance_error"]) < 1e-3 * r.power_W["input"]  # measured 4.1e-4
    # the boundaries searched in every residual (not held): the line search fails as before
    monkeypatch.setattr(rolling_system._System, "kink_keys", lambda self, x, par, search=False: None)
    monkeypatch.setattr(rolling, "move_kinks", lambda system, x, par, *args: (x, par, False))
    with pytest.raises(SolverError, match="line search failed"):
        tyre.rolling_solver(refine=4, scheme="bdf2", stick_slip="located").solve(0.015, V, slip=-0.15)


def test_jacobian_with_a_located_stick_slip_boundary_matches_finite_differences():
    """The assembled Jacobian at a converged driven state (torque 1500 N*m, refine 2, exact complementarity)
    with a stick -> slip boundary located inside its interval, against central differences."""
    solver = SteadyRollingSolver(Tyre("tsotras2009", modes=600.0).model, RollingOptions(refine=2, scheme="bdf2", stick_slip="located"))
    r = solver.solve(D, V, torque=1500.0)
    half = r.solver["window_half_nodes"]
    stats = {"iterations": 0, "stages": 0}
    free_x, _ = solver._free_rolling(half, D, V, 1.0, stats)
    x, par = solver._imposed_torque(half, free_x, D, V, 1.0, 1500.0, stats)
    system = solver._function(half, True)
    j = solver._last_edge
    par[4], par[6], par[7] = 1e-9, j, 1
    x = system.hold(x, par, j)
    out, = system.local_r(*system._split(x, par)[2])
    dw, kinks = system.kinks(out, par)
    assert len(kinks) == 1  # measured: between points 107 and 108, s = 0.536 (inside, not clamped)
    s = kinks[0][1][0] + 0.5  # d k / d s = s - 1/2
    assert 0.05 < s < 0.95 and np.abs(kinks[0][3]).max() > 0
    x = x + 1e-7 * np.random.default_rng(0).normal(size=x.size) * np.r_[np.ones(x.size - 1), 1e3]
    _, A = system.residual(x, par, jacobian=True)
    steps = 1e-9 * np.r_[np.ones(x.size - 1), 1e3]  # m (delta, rho, eta) and rad/s (Omega_z)
    fd = np.column_stack([(system.residual(x + e, par) - system.residual(x - e, par)) / (2 * h)
                          for h, e in zip(steps, np.diag(steps))])
    # measured: largest error 0.014 of entries up to 1.1e8 (1.4e-10); the boundary's own terms are up to 6.4e6
    assert np.abs(A - fd).max() < 1e-9 * np.abs(A).max()


@pytest.mark.parametrize("slip, balance", [(0.05, 1e-3), (1.0, 3e-4)])
def test_located_stick_slip_keeps_the_power_balance_and_the_sliding_limit(slip, balance):
    # measured (1000 Hz, refine 4): K = 0.05 balance error -1.98 W of 5044 W input (3.9e-4; boundary resolved to
    # one point: -1.91 W), F_x 7766.32 N (7766.43); K = 1: -7.56 W of 92275 W (8.2e-5), every element slides (no boundary),
    # |F_x| / (mu F_z) - 1 = 1.45e-8
    r = Tyre("tsotras2009", modes=1000.0).rolling_solver(refine=4, scheme="bdf2", stick_slip="located").solve(D, V, slip=slip)
    err, power = r.power_W["balance_error"], r.power_W["input"]
    print("balance", err, "of", power, "F_x", r.longitudinal_force_N, "F_z", r.vertical_load_N)
    assert abs(err) < balance * power
    if slip == 1.0:
        assert abs(abs(r.longitudinal_force_N) / (r.mu * r.vertical_load_N) - 1) < 1e-7
        assert not np.any(r.state == "stick")
    else:
        assert np.any(r.state == "stick") and np.any(r.state == "slip")


@pytest.mark.slow
def test_located_stick_slip_makes_the_slip_curve_smooth(monkeypatch):
    """F_x(K) over K = 0.005 .. 0.035 (27 steps of 0.00115, refine 4): as the stick -> slip boundary passes a
    point, F_x's second differences jumped (the boundary resolved to one point); located, they follow the
    curve's own smooth trend. Measured (1000 Hz): largest third difference 1.14 N (0.24 N median) against 3.04 N
    (0.99 N) with the boundary resolved to one point; second differences -0.53 .. -3.57 N against -0.24 .. -3.79."""
    tyre = Tyre("tsotras2009", modes=1000.0)
    K = np.linspace(0.005, 0.05, 40)[:27]

    def sweep():
        solver = tyre.rolling_solver(refine=4, scheme="bdf2", stick_slip="located")
        return np.array([solver.solve(D, V, slip=float(k)).longitudinal_force_N for k in K])

    located = sweep()
    monkeypatch.setattr(rolling_system._System, "kinks", lambda self, out, par: (np.zeros((1, self.J)), []))
    node = sweep()
    third = [np.abs(np.diff(F, 3)).max() for F in (located, node)]
    print("largest third differences (N): located", third[0], "one point", third[1])
    assert third[0] < 0.6 * third[1]  # measured 0.38
    assert third[0] < 2.5  # measured 1.14
    assert np.all(np.diff(located, 2) < 0)  # concave (the brush model's F_x(K) below full sliding)


def test_driven_longitudinal_force_converges_at_second_order():
    # F_x at K = 0.05 over refine 1 / 2 / 4 (each halves the spacing), 1000 Hz: measured 7731.568 / 7760.447 /
    # 7766.323 N, order 2.30 (boundary resolved to one point: 7733.441 / 7760.488 / 7766.431, 2.19; refine 8 / 16:
    # 7767.089 / 7767.266, one point 7767.051 / 7767.258)
    tyre = Tyre("tsotras2009", modes=1000.0)
    F = [tyre.rolling_solver(refine=k, scheme="bdf2", stick_slip="located").solve(D, V, slip=0.05).longitudinal_force_N for k in (1, 2, 4)]
    d = np.diff(F)
    assert d[0] > 0 and d[1] > 0 and np.log2(d[0] / d[1]) > 2.0


def test_stick_slip_option_is_checked_and_the_default():
    # the default in both solvers since the transient has the matching device (tests/test_rolling_transient_stick_slip.py)
    from casadi_tyre.solvers.rolling_transient import TransientRollingOptions

    assert RollingOptions().stick_slip == "located" == TransientRollingOptions().stick_slip
    with pytest.raises(ParameterError, match="stick_slip = 'cut' is not valid"):
        RollingOptions(stick_slip="cut")
    # with the touch-down at one point (euler's default) the boundary is at one point too; asked for, an error
    assert RollingOptions(scheme="euler").stick_slip == "node" == TransientRollingOptions(scheme="euler").stick_slip
    with pytest.raises(ParameterError, match="stick_slip = 'located' needs edge = 'located'"):
        RollingOptions(stick_slip="located", edge="node")
    with pytest.raises(ParameterError, match="stick_slip = 'located' needs edge = 'located'"):
        TransientRollingOptions(stick_slip="located", scheme="euler")


@pytest.mark.slow
def test_reported_pressure_is_the_point_value_at_the_boundary_cells():
    """The reported pressures are the elements' own forces over their cell (the kink weights only in the
    integrals): the settled transient with its stick/slip resolved to one slot (``stick_slip="node"``: no
    weights; 600 Hz, refine 2, K = 0.05, 0.5 s) against the steady located solver. Measured: F_z 1.5e-6, F_x 1.4e-4 (the located quadrature's
    change), pressure / shear within 2.5e-4 / 9.6e-5 of their peaks (largest at the leading contact cell), the
    same state at every slot; with the weighted forces reported the pressure differed by 6.1 % of the peak at
    the boundary's cells."""
    tyre = Tyre("tsotras2009", modes=600.0)
    st = tyre.run_rolling(D, V, slip=0.05, refine=2, scheme="bdf2", stick_slip="located")
    assert st.force_weight is not None and np.count_nonzero(st.force_weight != 1) >= 4  # boundaries located
    r = tyre.run_rolling(D, V, slip=0.05, steady=False, duration=0.5, refine=2, stick_slip="node")
    assert r.solver["status"] == "settled"
    assert r.vertical_load_N == pytest.approx(st.vertical_load_N, rel=1e-5)
    assert r.longitudinal_force_N == pytest.approx(st.longitudinal_force_N, rel=7e-4)
    for a, b in ((r.pressure_vertical_Pa, st.pressure_vertical_Pa), (r.pressure_horizontal_Pa, st.pressure_horizontal_Pa)):
        assert np.max(np.abs(a - b)) <= 1.2e-3 * np.max(np.abs(b))
    assert np.all(r.state == st.state)
