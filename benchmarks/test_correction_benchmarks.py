"""Static correction (issue 10): cost of the corrected 200 Hz model against the complete model.

Target: the corrected 200 Hz transient within 0.3 % load and 3 % of the peak pressure of the complete
model at <= 1/3 of its cost. Both run the exponential event stepper at the fixed 1e-4 s step: the
corrected model's cut modes answer inside the implicit window step, so it cannot take the integrator
path, and each step's cost is the window's (contact Newton iteration, window operators), which the two
models share. ``extra_info`` records the final load and the steps, so the ratio and the accuracy come
from one run. ``test_transient_adaptive_complete_vs_corrected``: both with error-controlled steps at one
tolerance (the comparison at equal accuracy), events located on the dense output. Run: pytest benchmarks/test_correction_benchmarks.py --benchmark-json=correction.json
"""

import pytest

from casadi_tyre import Tyre

CASE = dict(ramp_time=0.05, hold_time=0.15, mu=1.0, progress=False)


@pytest.fixture(scope="module")
def models():
    return {"complete": Tyre(), "corrected 200 Hz": Tyre(modes=200.0, static_correction=True),
            "plain 200 Hz": Tyre(modes=200.0)}


@pytest.mark.parametrize("name", ["complete", "corrected 200 Hz", "plain 200 Hz"])
def test_transient_complete_vs_corrected(benchmark, models, name):
    tyre = models[name]
    options = dict(method="stepper", step_control="fixed") if name != "plain 200 Hz" else dict(method="auto")
    tyre.run_transient(0.03, **options, **CASE)
    r = benchmark.pedantic(tyre.run_transient, args=(0.03,), kwargs={**options, **CASE}, rounds=3, iterations=1)
    benchmark.extra_info.update(model=name, method=r.solver.extra["method"], steps=r.solver.extra["steps"],
                                vertical_load_N=r.final.vertical_load_N,
                                peak_pressure_vertical_Pa=r.final.peak_pressure_vertical_Pa)


#: error-controlled steps (solvers/adaptive.py) at one tolerance for both models: the loosest of the
#: measured series, where both are within 9.2e-7 of the load and 1.2e-4 of the peak pressure of the
#: tight-tolerance complete model (docs/BENCHMARKS.md, "Adaptive steps")
ADAPTIVE = dict(method="stepper", step_control="adaptive", step_rtol=1e-1, step_atol=1e-5)


@pytest.mark.parametrize("name", ["complete", "corrected 200 Hz"])
def test_transient_adaptive_complete_vs_corrected(benchmark, models, name):
    tyre = models[name]
    tyre.run_transient(0.03, **ADAPTIVE, **CASE)
    r = benchmark.pedantic(tyre.run_transient, args=(0.03,), kwargs={**ADAPTIVE, **CASE}, rounds=3, iterations=1)
    e = r.solver.extra
    benchmark.extra_info.update(model=name, step_control=e["step_control"], steps=e["steps"],
                                accepted_steps=e["accepted_steps"], rejected_steps=e["rejected_steps"],
                                vertical_load_N=r.final.vertical_load_N,
                                peak_pressure_vertical_Pa=r.final.peak_pressure_vertical_Pa)


@pytest.mark.parametrize("name", ["complete", "corrected 200 Hz"])
@pytest.mark.parametrize("sidewall", ["linear", "string"])
def test_static_complete_vs_corrected(benchmark, name, sidewall):
    tyre = Tyre(sidewall=sidewall) if name == "complete" else Tyre(sidewall=sidewall, modes=200.0, static_correction=True)
    tyre.solve_static(0.03, mu=0.0)
    r = benchmark.pedantic(tyre.solve_static, args=(0.03,), kwargs={"mu": 0.0}, rounds=5, iterations=1)
    benchmark.extra_info.update(model=name, method=r.solver.method, vertical_load_N=r.vertical_load_N,
                                force_balance_relative=r.force_balance_relative)


def _interleaved(benchmark, cases: dict, mu: float, rounds: int = 10):
    """CPU times (time.process_time) of the warm solves ``cases`` (name: (tyre, solve kwargs)) at 30 mm,
    alternating within each round; their medians in extra_info."""
    import time

    for tyre, kwargs in cases.values():
        tyre.solve_static(0.03, mu=mu, **kwargs)
    times = {k: [] for k in cases}

    def one_round():
        for name, (tyre, kwargs) in cases.items():
            start = time.process_time()
            tyre.solve_static(0.03, mu=mu, **kwargs)
            times[name].append(time.process_time() - start)

    benchmark.pedantic(one_round, rounds=rounds, iterations=1)
    med = {k: sorted(v)[len(v) // 2] for k, v in times.items()}
    benchmark.extra_info.update(**{f"{k}_median_cpu_s": v for k, v in med.items()})
    return med


def test_static_corrected_newton_vs_ipopt_vs_complete(benchmark):
    """Corrected 200 Hz model on its structured Newton solver (solvers/newton_corrected.py) against IPOPT on
    the same corrected NLP and the complete model's Newton solver: linear sidewall, 30 mm, mu = 0, warm,
    CPU time (time.process_time), the three solves alternating (10 rounds); medians in extra_info."""
    corrected, complete = Tyre(modes=200.0, static_correction=True), Tyre()
    med = _interleaved(benchmark, {"corrected_newton": (corrected, {"method": "newton"}),
                                   "corrected_ipopt": (corrected, {"method": "ipopt"}),
                                   "complete_newton": (complete, {"method": "newton"})}, 0.0)
    benchmark.extra_info.update(newton_over_ipopt=med["corrected_newton"] / med["corrected_ipopt"],
                                newton_over_complete=med["corrected_newton"] / med["complete_newton"])


def test_static_corrected_string_newton_vs_ipopt_vs_complete(benchmark):
    """The string sidewall's corrected 200 Hz model on its structured Newton solver
    (solvers/newton_corrected.py, newton_corrected_string.py) against IPOPT on the same corrected NLP and
    the complete string model's Newton solver: 30 mm, mu = 0, warm, CPU time alternating (10 rounds)."""
    corrected, complete = Tyre(sidewall="string", modes=200.0, static_correction=True), Tyre(sidewall="string")
    med = _interleaved(benchmark, {"corrected_newton": (corrected, {"method": "newton"}),
                                   "corrected_ipopt": (corrected, {"method": "ipopt"}),
                                   "complete_newton": (complete, {"method": "newton"})}, 0.0)
    benchmark.extra_info.update(newton_over_ipopt=med["corrected_newton"] / med["corrected_ipopt"],
                                newton_over_complete=med["corrected_newton"] / med["complete_newton"])


def test_static_corrected_string_path_vs_complete(benchmark):
    """The string sidewall's corrected 200 Hz model on the exact friction path (solvers/friction_corrected.py)
    against the complete string model's exact path: 30 mm, mu = 1, warm, CPU time alternating (5 rounds)."""
    corrected, complete = Tyre(sidewall="string", modes=200.0, static_correction=True), Tyre(sidewall="string")
    med = _interleaved(benchmark, {"corrected_path": (corrected, {"method": "newton"}),
                                   "complete_path": (complete, {"method": "newton"})}, 1.0, rounds=5)
    benchmark.extra_info.update(path_over_complete=med["corrected_path"] / med["complete_path"])
