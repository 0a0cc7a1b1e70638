"""Static NLP speed, complete model (400 nodes, 402 modes), d = 30 mm (issue targets in the docstrings).

Run: pytest benchmarks/test_static_benchmarks.py --benchmark-json=static.json
"""

from casadi_tyre import Tyre


def _record(benchmark, result):
    benchmark.extra_info.update(
        vertical_load_N=result.vertical_load_N, iterations=result.solver.iterations,
        nlp_solves=result.solver.nlp_solves, increments=result.solver.increments,
    )


def test_static_linear_mu0_warm(benchmark, complete_linear):
    """Target: median <= 50 ms."""
    result = benchmark(complete_linear.solve_static, 0.03, mu=0.0)
    _record(benchmark, result)


def test_static_linear_mu0_first_call(benchmark):
    """Target: <= 5 s including the model and NLP build."""
    result = benchmark.pedantic(lambda: Tyre(sidewall="linear").solve_static(0.03, mu=0.0), rounds=3, iterations=1)
    _record(benchmark, result)


def test_static_string_mu0_warm(benchmark, complete_string):
    """Target: <= 3x the linear sidewall."""
    result = benchmark.pedantic(complete_string.solve_static, args=(0.03,), kwargs={"mu": 0.0}, rounds=5,
                                iterations=1)
    _record(benchmark, result)


def test_static_linear_mu1_default_increments(benchmark, complete_linear):
    """Target: <= 1 s with the default increments (12 at 30 mm)."""
    result = benchmark.pedantic(complete_linear.solve_static, args=(0.03,), kwargs={"mu": 1.0}, rounds=3,
                                iterations=1)
    _record(benchmark, result)
