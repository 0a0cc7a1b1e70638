"""The located touch-down of the steady rolling solver (``RollingOptions(edge="located")``, docs/MODEL.md 9.4).

Checks against convergence in the window spacing (refine 1, 2, 4: each halves it) and the power balance,
which the edge treatment does not enter (dissipation summed from the element dampers, the belt's damping and
sliding, against the input power of the torque and the road force). Measured: tsotras2009, 1000 Hz model,
d = 20 mm, V = 10 m/s, free rolling, second-order transport (scheme "bdf2").
"""

import math

import numpy as np
import pytest

from casadi_tyre import ParameterError, Tyre

D, V = 0.02, 10.0


@pytest.fixture(scope="module")
def series():
    tyre = Tyre("tsotras2009", modes=1000.0)
    return {edge: [tyre.rolling_solver(refine=k, scheme="bdf2", edge=edge).solve(D, V) for k in (1, 2, 4)]
            for edge in ("node", "located")}


def _order(values):
    d = np.diff(values)
    return math.log2(abs(d[0] / d[1]))


def test_located_touch_down_makes_the_rolling_radius_second_order(series):
    # measured R_e (m), refine 1 / 2 / 4 (/ 8): node 0.3041452, 0.3042424, 0.3042956 (0.3043230), order 0.87
    # (0.95 over 2-4-8); located 0.3042791, 0.3043006, 0.3043055 (0.3043060, 0.3043057 at 16), order 2.11
    # (3.22 over 2-4-8)
    R = {e: [r.effective_rolling_radius_m for r in series[e]] for e in series}
    assert _order(R["located"]) > 1.7
    assert _order(R["node"]) < 1.2  # the device is what makes the difference
    assert abs(R["located"][2] - R["located"][1]) < 1.5e-5  # measured 5.0e-6 (node 5.3e-5)


def test_located_touch_down_rolling_resistance_and_load_converge_faster(series):
    # measured F_r (N): node 121.161, 123.103, 123.617 (123.769 at 8); located 124.317, 123.930, 123.748
    # (123.735 at 8: orders 1.08, 3.82). F_z (N): node 8729.698, 8731.513, 8732.122 (8732.339; orders 1.57,
    # 1.49); located 8738.057, 8733.677, 8732.447 (8732.216; 1.83, 2.41)
    F = {e: [r.rolling_resistance_N for r in series[e]] for e in series}
    assert abs(F["located"][2] - F["located"][1]) < 0.6 * abs(F["node"][2] - F["node"][1])  # measured 0.35
    Z = {e: [r.vertical_load_N for r in series[e]] for e in series}
    assert _order(Z["located"]) > 1.65


def test_located_touch_down_closes_the_power_balance_better(series):
    # measured balance error (W, of 1211-1243 W input): node -143.9, -45.9, -9.40; located -35.2, -9.45, -2.00
    err = {e: [r.power_W["balance_error"] for r in series[e]] for e in series}
    for k in range(3):
        assert abs(err["located"][k]) < 0.35 * abs(err["node"][k])  # measured 0.24, 0.21, 0.21
    assert abs(err["located"][2]) < 5e-3 * series["located"][2].power_W["input"]  # measured 1.6e-3


def test_located_touch_down_keeps_complementarity_exact(series):
    # measured: F_y >= -1e-12 N, gap >= -2e-16 m, min(F_y, 1e9 N/m * gap) within 1.7e-7 N at every point
    for r in series["located"]:
        assert r.force_y_N.min() > -1e-9 and r.gap_m.min() > -1e-12
        assert np.abs(np.minimum(r.force_y_N, 1e9 * r.gap_m)).max() < 1e-6
        assert abs(r.wheel_torque_Nm) < 1e-9  # free rolling: the torque row, measured 3e-12 N*m


@pytest.mark.parametrize("damped", [True, False])
def test_located_touch_down_converges_at_every_refine(damped):
    """refine 1, 2, 4, 8 all converge, damped and undamped (c_tread_r = c_tread_t = 0: elastic touch-down).
    The undamped refine-2 solve used to stall (line search at 0.07 N): the solution's edge falls on a point,
    and the two neighbouring points' residuals differ by O(p'' dtheta^2) there. The edge is now held at a point
    in each Newton solve with rho_j = delta_j / sigma as the unknown (division-free, smooth in sigma) and moved
    to where the solution puts it; at refine 2 neither point has a root inside its interval, and the one
    extrapolated least (sigma = 1.103 at point 60) is taken. Measured R_e (m), 1000 Hz, free rolling: damped
    0.3042791 / 0.3043006 / 0.3043055 / 0.3043060 (unchanged); undamped 0.3055231 / 0.3054492 / 0.3055419 /
    0.3055419 ("node": 0.3055143 / 0.3056522 / 0.3055832 / 0.3055499): refine 2 is 9.3e-5 m off refine 8, like
    "node" there (1.1e-4), while refine 4 and 8 agree to 8.7e-8. Newton iterations damped 13 / 14 / 18 / 27
    (before: the same), undamped 7 / 26 (3 edge moves) / 11 / 10; undamped power balance error 1.1 / 3.5 /
    -0.05 / 0.37 W of ~228 W (refine 2: 1.5 %, the extrapolated edge)."""
    overrides = {} if damped else {"c_tread_r": 0.0, "c_tread_t": 0.0}
    tyre = Tyre("tsotras2009", modes=1000.0, overrides=overrides)
    runs = [tyre.rolling_solver(refine=k, scheme="bdf2", edge="located").solve(D, V) for k in (1, 2, 4, 8)]
    R = [r.effective_rolling_radius_m for r in runs]
    print("R_e", R, "iterations", [r.solver["iterations"] for r in runs], "edge moves",
          [r.solver["edge_moves"] for r in runs], "balance", [r.power_W["balance_error"] for r in runs])
    assert all(r.solver["status"] == "converged" for r in runs)
    assert all(abs(r.wheel_torque_Nm) < 1e-9 for r in runs)  # free rolling
    if damped:
        assert abs(R[3] - R[2]) < 0.3 * abs(R[2] - R[1]) < 0.3 * abs(R[1] - R[0])  # measured 0.10, 0.23
    else:
        assert abs(R[3] - R[2]) < 5e-7  # measured 8.7e-8
        assert abs(R[0] - R[3]) < 5e-5 and abs(R[1] - R[3]) < 2e-4  # measured 1.9e-5, 9.3e-5


def test_bad_edge_names_the_choices():
    with pytest.raises(ParameterError, match="edge = 'exact' is not valid.*'node', 'located'"):
        Tyre("tsotras2009", modes=600.0).rolling_solver(edge="exact")


def test_unknown_rolling_option_lists_every_valid_one():
    """An unknown option names itself and every valid option, read from the options classes (so a new
    option such as ``edge`` is listed)."""
    import dataclasses

    from casadi_tyre.solvers.rolling import RollingOptions
    from casadi_tyre.solvers.rolling_transient import TransientRollingOptions

    tyre = Tyre("tsotras2009", modes=200.0)
    for build, options in ((tyre.rolling_solver, RollingOptions), (tyre.transient_rolling_solver, TransientRollingOptions)):
        with pytest.raises(ParameterError, match="bogus") as err:
            build(bogus=1)
        assert all(f.name in str(err.value) for f in dataclasses.fields(options))
    with pytest.raises(ParameterError, match="edge"):
        tyre.rolling_solver(bogus=1)
