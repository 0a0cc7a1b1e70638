"""Static solve with exact belt kinematics against linear kinematics: complete model (400 nodes, 402
modes), d = 30 mm, mu = 0, warm (NLP built). Issue 10 target: exact at most 2x the cost of linear.

Run: pytest benchmarks/test_kinematics_benchmarks.py --benchmark-json=kinematics.json
Measured results: docs/MODEL.md section 10.
"""

import pytest

from casadi_tyre import Tyre


def _record(benchmark, result):
    benchmark.extra_info.update(vertical_load_N=result.vertical_load_N, iterations=result.solver.iterations,
                                status=result.solver.status, kinematics=result.kinematics)


@pytest.fixture(scope="module", params=["linear", "string"])
def tyres(request):
    out = {k: Tyre(sidewall=request.param, kinematics=k) for k in ("linear", "nonlinear")}
    for tyre in out.values():
        tyre.solve_static(0.03, mu=0.0)  # build once: the benchmarks time warm solves
    return out


@pytest.mark.parametrize("kinematics", ["linear", "nonlinear"])
def test_static_mu0_warm_by_kinematics(benchmark, tyres, kinematics):
    """Warm frictionless solve at 30 mm; compare the two kinematics of one sidewall."""
    result = benchmark.pedantic(tyres[kinematics].solve_static, args=(0.03,), kwargs={"mu": 0.0}, rounds=3,
                                iterations=1)
    _record(benchmark, result)
