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
