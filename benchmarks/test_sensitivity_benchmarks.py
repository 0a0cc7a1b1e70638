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


def test_fit_4_parameters_20_points(benchmark):
    """Target: <= 30 s. Default set (400 nodes, complete model, linear sidewall) as the start; data: 10
    deflections 5..40 mm at 1.5 and 2.5 bar from a set with k_r x1.3, k_tread_r x0.8, E x1.2, b x1.1
    (noise-free). Records the recovery error. (l_tread instead of b is nearly unidentifiable from load
    curves: its load elasticity is ~1e-3, and from the default start the fit ends in a local minimum near
    its bound, rms residual 8e-4 — so it is not a fair speed case.)"""
    from casadi_tyre import Tyre, load_parameters
    from casadi_tyre.identification.fit import FitData, fit

    base = load_parameters()
    truth = base.with_overrides(k_r=base.k_r * 1.3, k_tread_r=base.k_tread_r * 0.8, E=base.E * 1.2, b=base.b * 1.1)
    d, F, P = [], [], []
    for pressure in (1.5e5, 2.5e5):
        tyre = Tyre(truth.with_overrides(P=pressure))
        for x in np.linspace(0.005, 0.04, 10):
            d.append(x)
            F.append(tyre.solve_static(float(x), mu=0.0).vertical_load_N)
            P.append(pressure)
    data = FitData(np.array(d), np.array(F), inflation_pressure_Pa=np.array(P))
    names = ["k_r", "k_tread_r", "E", "b"]
    result = benchmark.pedantic(fit, args=(data, base, names), rounds=1, iterations=1)
    benchmark.extra_info.update(iterations=result.iterations, max_relative_error=max(
        abs(result.params[n] / truth[n] - 1) for n in names))
