"""n_nodes convergence of the static solution with exact kinematics (issue 10; docs/MODEL.md section 10).

Complete model, linear sidewall, 30 mm, mu = 0, on the structured exact Newton solver (method "auto": 2 s
at 1600 nodes, where the IPOPT NLP took 830 s and 12.5 GB). The trend is asserted on 100-1600 nodes and the
400-node load against the independent solution of the shared KINEMATICS.md section 4 (13 287 N, printed to 1 N).
"""

import pytest

from casadi_tyre import Tyre, load_parameters


@pytest.mark.slow
def test_exact_load_and_pressure_converge_with_n_nodes():
    """Measured (load N, peak p_y kPa): 100: 13 222.50, 536.514; 200: 13 277.86, 535.990; 400: 13 287.77,
    535.958; 800: 13 288.74, 535.981; 1600: 13 288.35, 535.994. The load's increments fall by 5.6x and 10x per
    doubling up to 800 nodes (55.4, 9.9, 0.97 N; asserted at least 4x), the peak pressure's by 16x from 100 to
    400 nodes (0.52, 0.032 kPa; asserted at least 8x). From 400 nodes on, the load moves by 7.3e-5 and -2.9e-5
    per doubling (asserted 2.5e-4 and 1e-4) and the peak pressure by 4.3e-5 and 2.4e-5 (asserted 1e-4): the
    pressure then moves within the node spacing's discretisation of the contact edge."""
    base = load_parameters()
    results = [Tyre(base.with_overrides(n_nodes=n), kinematics="nonlinear").solve_static(0.03, mu=0.0)
               for n in (100, 200, 400, 800, 1600)]
    assert all(r.solver.method == "newton-exact" for r in results)
    F = [r.vertical_load_N for r in results]
    p = [r.peak_pressure_vertical_Pa for r in results]
    assert abs(F[2] - F[1]) <= abs(F[1] - F[0]) / 4 and abs(F[3] - F[2]) <= abs(F[2] - F[1]) / 4
    assert abs(p[2] - p[1]) <= abs(p[1] - p[0]) / 8
    assert abs(F[2] / F[1] - 1) <= 1e-3 and abs(p[2] / p[1] - 1) <= 1e-4
    assert abs(F[3] / F[2] - 1) <= 2.5e-4 and abs(F[4] / F[3] - 1) <= 1e-4
    assert abs(p[3] / p[2] - 1) <= 1e-4 and abs(p[4] / p[3] - 1) <= 1e-4
    # KINEMATICS.md 4 (independent numpy solve, vertical Winkler tread): 13 287 N; measured +5.8e-5
    assert F[2] == pytest.approx(13287.0, rel=1.5e-4)
