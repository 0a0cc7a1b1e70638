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


@pytest.mark.parametrize("kinematics", ["linear", "nonlinear"])
def test_transient_integrator_by_kinematics(benchmark, kinematics):
    """The integrator path (virtual machine) on a 100-node complete model: 10 mm ramp in 10 ms, 10 ms hold,
    mu = 0. Measured (load 3.4-3.7): exact 32.1 s, linear 11.3 s (linear on the stepper: 0.5 s); the exact
    kinematics are integrator-only (docs/MODEL.md section 10)."""
    from casadi_tyre import load_parameters

    tyre = Tyre(load_parameters().with_overrides(n_nodes=100), kinematics=kinematics)
    run = benchmark.pedantic(tyre.run_transient, args=(0.01,), kwargs={
        "ramp_time": 0.01, "hold_time": 0.01, "mu": 0.0, "method": "integrator", "compile": False},
        rounds=1, iterations=1)
    benchmark.extra_info.update(vertical_load_N=run.final.vertical_load_N, kinematics=run.final.kinematics)
