"""The lift-off (trailing contact edge) located between two window points in the steady rolling solver
(``lift_off="located"``, docs/MODEL.md 9.4; ``solvers/rolling_edge.py`` ``lift_offs``, ``lift_off_weights``).

Checks against independent facts: the midpoint rule of a traction falling linearly to zero (closed form), its
continuity as the lift-off passes a point, the location's derivatives and the assembled Jacobian against
central differences, the option's validation. Measured: tsotras2009, d = 20 mm, V = 10 m/s, scheme "bdf2".
"""

import numpy as np
import pytest

from casadi_tyre import ParameterError, Tyre
from casadi_tyre.solvers.rolling import RollingOptions, SteadyRollingSolver
from casadi_tyre.solvers import rolling_edge
from casadi_tyre.solvers.rolling_edge import kinks, lift_off_weights, lift_offs

D, V = 0.02, 10.0


def _linear_to_zero(s, L=6, slope=2.3, n=12):
    """Point values of a traction a (theta_L + s - theta) falling to 0 at theta_L + s (unit spacing), 0 behind;
    linear over every point ahead of the lift-off, so L - 1, L are on it; and the exact integral over the cells
    [-1/2, n - 1/2]."""
    k = np.arange(float(n))
    edge = L + s
    f = np.maximum(slope * (edge - k), 0.0)
    exact = slope * (edge + 0.5) ** 2 / 2
    return f, exact


@pytest.mark.parametrize("s", [0.02, 0.3, 0.5, 0.71, 0.97])
def test_lift_off_weights_make_the_midpoint_rule_exact_for_a_linear_fall_to_zero(s):
    f, exact = _linear_to_zero(s)
    found = lift_offs(f, 1e-9)
    assert [L for L, *_ in found] == [6]
    assert found[0][1] == pytest.approx(s, rel=1e-12)  # the located zero of the linear extension
    w = np.ones(f.size)
    w[5:9] += lift_off_weights(s)[0]
    assert abs(w @ f - exact) < 1e-12 * exact
    # the plain midpoint rule's error, a (s - 1/2)^2 / 2 (a the fall per spacing), zero only at s = 1/2
    assert exact - f.sum() == pytest.approx(2.3 * (s - 0.5) ** 2 / 2, abs=1e-12)


def test_lift_off_weights_are_continuous_as_the_lift_off_passes_a_point():
    # the lift-off exactly at point 7: behind point 6 at s = 1 and behind point 7 at s = 0 (held there) give the
    # same weighted sum (F_6 (1 + 1/8) + the rest), and just either side of the switch the search takes L = 6 / 7
    f, exact = _linear_to_zero(1.0)
    sums = [float((1 + kinks(np.zeros_like(f), f, 0.8, 1e-12, held, slip=False, lift=True)[0][0]) @ f)
            for held in (None, [(7, -1)])]
    assert sums[0] == pytest.approx(exact, rel=1e-14) and sums[1] == pytest.approx(exact, rel=1e-14)
    for s, L in ((1 - 1e-4, 6), (1 + 1e-4, 7)):
        f, exact = _linear_to_zero(s)
        dw, found = kinks(np.zeros_like(f), f, 0.8, 1e-12, slip=False, lift=True)
        assert [k[0] for k in found] == [L]
        assert float((1 + dw[0]) @ f) == pytest.approx(exact, rel=1e-13)  # 2.3 (7.5 -+ 1e-4)^2 / 2


def test_lift_off_location_derivatives_match_central_differences():
    rng = np.random.default_rng(1)
    f = np.r_[40.0, 35.0, 29.0, 22.0 + rng.uniform(), 8.0 + rng.uniform(), 0.0, 0.0]  # L = 4, s = 0.6
    (L, s, ds), = lift_offs(f, 1e-6)
    assert L == 4 and 0 < s < 1
    for i, p in enumerate((L - 1, L)):
        e = np.zeros(f.size)
        e[p] = 1e-6
        fd = (lift_offs(f + e, 1e-6)[0][1] - lift_offs(f - e, 1e-6)[0][1]) / 2e-6
        assert ds[i] == pytest.approx(fd, rel=1e-7)
    # held one point ahead (a Newton solve with it frozen at L = 3, the search's L = 4 at s = 1/11): the line
    # through points 2, 3 extrapolated beyond the cell, s = 12 / 8 = 1.5, not clamped, with derivatives
    g = np.array([40.0, 30.0, 20.0, 12.0, 1.0, 0.0, 0.0])
    assert lift_offs(g, 1e-6)[0][:2] == (4, pytest.approx(1 / 11, rel=1e-12))
    (L3, s3, ds3), = lift_offs(g, 1e-6, held=[3])
    assert L3 == 3 and s3 == pytest.approx(1.5, rel=1e-12)
    assert ds3 == pytest.approx([-12 / 64, 20 / 64], rel=1e-12)


def test_lift_off_option_is_checked():
    with pytest.raises(ParameterError, match="lift_off"):
        RollingOptions(lift_off="exact")
    with pytest.raises(ParameterError, match="edge = 'located'"):
        RollingOptions(lift_off="located", scheme="euler")
    assert RollingOptions().lift_off == "node"  # opt-in: the 1 kHz F_z order over refine 1-2-4 falls (MODEL.md 9.4)


def test_jacobian_with_a_located_lift_off_matches_finite_differences(monkeypatch):
    """The assembled Jacobian at a converged free-rolling state (600 Hz, refine 1, exact complementarity) with
    the lift-off held inside its interval, against central differences; without the location's own terms
    (d s / d x) it does not match."""
    solver = SteadyRollingSolver(Tyre("tsotras2009", modes=600.0).model, RollingOptions(refine=1, lift_off="located"))
    r = solver.solve(D, V)
    half = r.solver["window_half_nodes"]
    x, _ = solver._free_rolling(half, D, V, 1.0, {"iterations": 0, "stages": 0})
    system = solver._function(half, True)
    j = solver._last_edge
    par = solver._par(V, x[-1], 0.0, D, 1.0)
    par[4], par[6], par[7] = 1e-9, j, 1
    x = system.hold(x, par, j)
    system.held_kinks = solver._last_kinks
    out, = system.local_r(*system._split(x, par)[2])
    found = system.kinks(out, par)[1]
    assert solver._last_kinks == [(56, -1)] and len(found) == 1  # measured: lift-off behind point 56, s = 0.142
    assert 0.05 < found[0][5] < 0.95 and np.abs(found[0][4]).max() > 0
    x = x + 1e-7 * np.random.default_rng(0).normal(size=x.size) * np.r_[np.ones(x.size - 1), 1e3]
    steps = 1e-9 * np.r_[np.ones(x.size - 1), 1e3]  # m (delta, rho, eta) and rad/s (Omega_z)
    fd = np.column_stack([(system.residual(x + e, par) - system.residual(x - e, par)) / (2 * h)
                          for h, e in zip(steps, np.diag(steps))])
    _, A = system.residual(x, par, jacobian=True)
    # measured: largest error 0.028 of entries up to 1.06e8 (2.6e-10); refine 2 (s = 0.256): 4.5e-10
    assert np.abs(A - fd).max() < 2e-9 * np.abs(A).max()
    real = rolling_edge.lift_offs
    monkeypatch.setattr(rolling_edge, "lift_offs", lambda *a, **k: [(L, s, 0 * ds) for L, s, ds in real(*a, **k)])
    _, A0 = system.residual(x, par, jacobian=True)
    assert np.abs(A0 - fd).max() > 100 * np.abs(A - fd).max()  # the location's own terms matter


@pytest.mark.slow
def test_settled_transient_with_the_located_lift_off_is_the_steady_solver():
    """The transient's counterpart (the same weights on its slots at a step's end, TransientRollingOptions(
    lift_off="located")) settles on the steady located lift-off: 600 Hz, refine 2, K = 0, 0.5 s. Measured: F_z
    8775.6447 vs 8775.6452 N (6.1e-8), F_x -132.4595 vs -132.4394 N (1.5e-4: BDF2's unfinished ring-down, as with
    "node"), pressure / shear within 1.1e-5 / 8.2e-5 of their peaks, every slot in the same state. The device's
    own change of F_x, +0.0476 N steady, is reproduced by the transient (+0.0479 N, "node" settling at
    -132.5074 N): the settling error cancels in the difference."""
    tyre = Tyre("tsotras2009", modes=600.0)
    runs = {lift: (tyre.run_rolling(D, V, slip=0.0, steady=False, duration=0.5, refine=2, lift_off=lift),
                   tyre.run_rolling(D, V, slip=0.0, refine=2, lift_off=lift)) for lift in ("node", "located")}
    r, st = runs["located"]
    assert r.solver["status"] == "settled" and (r.state == st.state).all()
    assert r.vertical_load_N == pytest.approx(st.vertical_load_N, rel=3e-7)  # measured 6.1e-8
    assert r.longitudinal_force_N == pytest.approx(st.longitudinal_force_N, rel=1e-3)  # measured 1.5e-4
    for a, b, tol in ((r.pressure_vertical_Pa, st.pressure_vertical_Pa, 1e-4),  # measured 1.1e-5
                      (r.pressure_horizontal_Pa, st.pressure_horizontal_Pa, 4e-4)):  # measured 8.2e-5
        assert np.max(np.abs(a - b)) <= tol * np.max(np.abs(b))
    change = [runs["located"][i].longitudinal_force_N - runs["node"][i].longitudinal_force_N for i in (0, 1)]
    assert abs(change[1]) > 0.02  # measured 0.0476 N (3.6e-4 of F_x)
    assert change[0] == pytest.approx(change[1], rel=0.05)  # measured 0.0479 against 0.0476 N (6e-3)


@pytest.mark.slow
def test_located_lift_off_measured_orders_and_power_balance():
    """1000 Hz, flat track (docs/MODEL.md 9.4 table). Free rolling R_e (m), refine 2 / 4 / 8: located 0.304300078 /
    0.304305671 / 0.304305665 (4 -> 8: 6e-9), "node" 0.304300561 / 0.304305518 / 0.304305616 (9.8e-8). K = 0.05 at
    refine 4: power balance error -1.41 W located, -1.98 W "node" (of 5.2 kW input); F_z (free rolling) refine 4
    8732.457 against 8732.447 N (the converged 8732.18: both 0.28 N off)."""
    tyre = Tyre("tsotras2009", modes=1000.0)
    R = {lift: [tyre.rolling_solver(refine=k, lift_off=lift).solve(D, V).effective_rolling_radius_m for k in (4, 8)]
         for lift in ("node", "located")}
    assert abs(R["located"][1] - R["located"][0]) < 3e-8  # measured 6e-9
    assert abs(R["node"][1] - R["node"][0]) > 5e-8  # measured 9.8e-8: the lift-off resolved to one point
    bal = {lift: tyre.rolling_solver(refine=4, lift_off=lift).solve(D, V, slip=0.05).power_W["balance_error"]
           for lift in ("node", "located")}
    assert bal["located"] == pytest.approx(-1.414, abs=0.05) and bal["node"] == pytest.approx(-1.980, abs=0.05)
