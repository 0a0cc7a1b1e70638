"""Sensitivities of every static output to 10 parameters (issue 13 target: <= 2x one solve) and a
4-parameter fit to 20 points (target: <= 30 s).

Run: pytest benchmarks/test_sensitivity_benchmarks.py --benchmark-json=sens.json; the ratio is in
extra_info["ratio_to_solve"] (median sensitivity time / median warm solve time, measured alongside).
"""

import time

import numpy as np

from casadi_tyre.identification import static_sensitivities

TEN = ["E", "d", "R", "b", "P", "k_r", "k_theta", "l_tread", "k_tread_r", "deflection"]


def _solve_median(tyre, rounds=5):
    times = []
    for _ in range(rounds):
        start = time.perf_counter()
        tyre.solve_static(0.03, mu=0.0)
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def _bench(benchmark, tyre):
    result = tyre.solve_static(0.03, mu=0.0)
    static_sensitivities(tyre.model, result, TEN)  # kernels built once
    benchmark.pedantic(static_sensitivities, args=(tyre.model, result, TEN), rounds=5, iterations=1)
    solve = _solve_median(tyre)
    benchmark.extra_info.update(solve_median_s=solve, ratio_to_solve=benchmark.stats.stats.median / solve)


def test_sensitivities_linear_10_parameters(benchmark, complete_linear):
    """Target: <= 2x one warm solve (400 nodes, 402 modes, d = 30 mm)."""
    _bench(benchmark, complete_linear)


def test_sensitivities_string_10_parameters(benchmark, complete_string):
    """Target: <= 2x one warm solve."""
    _bench(benchmark, complete_string)
