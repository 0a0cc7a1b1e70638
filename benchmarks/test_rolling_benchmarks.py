"""Steady rolling solved directly (issue 11): one free-rolling solve at d = 20 mm, V = 10 m/s, refine 4.

Run: pytest benchmarks/test_rolling_benchmarks.py --benchmark-json=rolling.json
The built window systems are kept; each round clears the solver's free-rolling cache, so every round is a
complete solve from the static start (static NLP, Newton through the smoothing stages).
"""

import pytest

from casadi_tyre import Tyre


def _solve(tyre, **kw):
    solver = tyre.rolling_solver()
    solver._free.clear()
    return solver.solve(0.02, 10.0, **kw)


def _record(benchmark, result):
    benchmark.extra_info.update(vertical_load_N=result.vertical_load_N,
                                longitudinal_force_N=result.longitudinal_force_N,
                                iterations=result.solver["iterations"], window_points=result.solver["window_points"])


@pytest.mark.parametrize("modes", [1000.0, "complete"])
def test_steady_free_rolling(benchmark, modes):
    """Measured (2 cores shared with other jobs, load ~6): 1000 Hz 0.76-1.1 s, complete 8.7-12 s per solve
    (the complete model: 16 Newton iterations, sparse LU 0.16 s each)."""
    tyre = Tyre(modes=modes)
    _solve(tyre)  # build once
    result = benchmark.pedantic(_solve, args=(tyre,), rounds=3, iterations=1)
    _record(benchmark, result)


def test_steady_slip_1000hz(benchmark):
    """Free rolling then K = 0.05 continued from it (1000 Hz model)."""
    tyre = Tyre(modes=1000.0)
    _solve(tyre, slip=0.05)
    result = benchmark.pedantic(_solve, args=(tyre,), kwargs={"slip": 0.05}, rounds=3, iterations=1)
    _record(benchmark, result)
