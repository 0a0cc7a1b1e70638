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
    # (0.95 over 2-4-8); located 0.3042883, 0.3043024, 0.3043056 (0.3043060), order 2.11 (3.09 over 2-4-8)
    R = {e: [r.effective_rolling_radius_m for r in series[e]] for e in series}
    assert _order(R["located"]) > 1.7
    assert _order(R["node"]) < 1.2  # the device is what makes the difference
    assert abs(R["located"][2] - R["located"][1]) < 1e-5  # measured 3.3e-6 (node 5.3e-5)


def test_located_touch_down_rolling_resistance_converges_faster(series):
    # measured F_r (N): node 121.161, 123.103, 123.617 (order 1.92); located 122.634, 123.576, 123.724 (2.66)
    F = {e: [r.rolling_resistance_N for r in series[e]] for e in series}
    assert _order(F["located"]) > 2.2
    assert abs(F["located"][2] - F["located"][1]) < 0.5 * abs(F["node"][2] - F["node"][1])  # measured 0.29


def test_located_touch_down_closes_the_power_balance_better(series):
    # measured balance error (W, of 1211-1237 W input): node -143.9, -45.9, -9.40; located -24.3, -6.64, -1.80
    err = {e: [r.power_W["balance_error"] for r in series[e]] for e in series}
    for k in range(3):
        assert abs(err["located"][k]) < 0.3 * abs(err["node"][k])  # measured 0.17, 0.14, 0.19
    assert abs(err["located"][2]) < 5e-3 * series["located"][2].power_W["input"]  # measured 1.5e-3


def test_located_touch_down_keeps_complementarity_exact(series):
    # measured: F_y >= -1e-12 N, gap >= -2e-16 m, min(F_y, 1e9 N/m * gap) within 1.7e-7 N at every point
    for r in series["located"]:
        assert r.force_y_N.min() > -1e-9 and r.gap_m.min() > -1e-12
        assert np.abs(np.minimum(r.force_y_N, 1e9 * r.gap_m)).max() < 1e-6
        assert abs(r.wheel_torque_Nm) < 1e-9  # free rolling: the torque row, measured 3e-12 N*m


def test_bad_edge_names_the_choices():
    with pytest.raises(ParameterError, match="edge = 'exact' is not valid.*'node', 'located'"):
        Tyre("tsotras2009", modes=600.0).rolling_solver(edge="exact")
