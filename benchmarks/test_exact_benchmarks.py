"""Structured Newton with exact kinematics (solvers/newton_exact.py) against the linear-kinematics
Newton solver (solvers/newton.py): complete model, 400 nodes, 30 mm, mu = 0, warm, both sidewalls.
Issue 10 target: exact at most 2x the cost of linear in statics.

The two solves alternate (pairs), so that the shared machine's load affects both alike; the ratio
of their medians (and of their minima) of CPU time (time.process_time) is in extra_info.

Run: pytest benchmarks/test_exact_benchmarks.py --benchmark-json=exact.json
Measured results: docs/BENCHMARKS.md ("Exact kinematics: structured Newton").
"""

import time

import pytest

from casadi_tyre import Tyre


@pytest.fixture(scope="module", params=["linear", "string"])
def pair_of_tyres(request):
    out = {k: Tyre(sidewall=request.param, kinematics=k) for k in ("linear", "nonlinear")}
    for tyre in out.values():
        tyre.solve_static(0.03, mu=0.0, method="newton")  # build once: warm solves are timed
    return request.param, out


@pytest.mark.parametrize("kinematics", ["linear", "nonlinear"])
def test_static_newton_mu0_warm_by_kinematics(benchmark, pair_of_tyres, kinematics):
    """One warm frictionless Newton solve at 30 mm."""
    sidewall, tyres = pair_of_tyres
    result = benchmark.pedantic(tyres[kinematics].solve_static, args=(0.03,),
                                kwargs={"mu": 0.0, "method": "newton"}, rounds=15, iterations=1)
    benchmark.extra_info.update(sidewall=sidewall, vertical_load_N=result.vertical_load_N,
                                iterations=result.solver.iterations, method=result.solver.method,
                                cg_iterations=result.solver.extra.get("cg_iterations", 0))


def test_static_newton_exact_over_linear(benchmark, pair_of_tyres):
    """Target (issue 10): exact <= 2x linear, alternating solves (20 pairs)."""
    sidewall, tyres = pair_of_tyres
    times = {"linear": [], "nonlinear": []}

    def pair():
        for name, tyre in tyres.items():
            start = time.process_time()
            tyre.solve_static(0.03, mu=0.0, method="newton")
            times[name].append(time.process_time() - start)

    benchmark.pedantic(pair, rounds=20, iterations=1)
    lin, ex = (sorted(times[k])[len(times[k]) // 2] for k in ("linear", "nonlinear"))
    benchmark.extra_info.update(sidewall=sidewall, linear_median_s=lin, exact_median_s=ex, ratio=ex / lin,
                                linear_min_s=min(times["linear"]), exact_min_s=min(times["nonlinear"]),
                                ratio_of_minima=min(times["nonlinear"]) / min(times["linear"]))
