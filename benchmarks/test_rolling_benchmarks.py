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


def _fresh_steady(tyre, **options):
    solver = tyre.rolling_solver(**options)
    solver._free.clear()
    return solver.solve(0.02, 10.0)


def test_steady_direct_vs_settling_the_transient(benchmark):
    """Issue 11 target: steady rolling solved directly >= 20x faster than settling the rolling transient, same
    model (1000 Hz, refine 2, d = 20 mm, V = 10 m/s, free-rolling spin). The transient starts from the static
    solution with the 20 ms speed ramp and runs 0.5 s (settled: its forces vary by < 1e-4 F_z over the last
    window transit). Both timed after their functions are built. Also the time to reach the steady forces
    within 0.5 % for good (t_settle_s, from the history; the marching cost per step is uniform).

    Measured 2026-12-18 08:44-08:46 UTC, load average 1.2-2.0, three runs (branch steady-speed: compiled window
    kernels through numpy buffers, dense Jacobian filled in place, dense LU, single-threaded BLAS): steady
    0.049 / 0.047 / 0.049 s; transient 2.80 / 3.15 / 3.06 s for 0.5 s (2060 steps; ratio 57 / 66 / 63); the forces
    stay within 0.5 % of the steady ones from t = 0.354 s on: ratio to settle **40 / 47 / 44**. Before (the
    same tree at ddcc629, load 2.0): steady 0.92 s (0.35 s quiet: threaded superlu, DM conversions, COO
    assembly), ratio to settle 2.2 (8.2 quiet). Both sides are single-threaded now, so the ratio no longer
    collapses when the other core is busy.
    """
    import time

    import numpy as np

    tyre = Tyre(modes=1000.0)
    # the transient settles to the steady discrete problem of its own scheme (BDF2 transport)
    _fresh_steady(tyre, refine=2, scheme="bdf2")  # build
    t0 = time.perf_counter()
    steady = _fresh_steady(tyre, refine=2, scheme="bdf2")
    t_steady = time.perf_counter() - t0
    solver = tyre.transient_rolling_solver(refine=2)
    solver.run(0.02, 10.0, duration=0.15)  # build (ParameterError-free minimum is ~0.146 s)

    def settle():
        return solver.run(0.02, 10.0, duration=0.5)

    r = benchmark.pedantic(settle, rounds=1, iterations=1)
    t_transient = r.solver["time_s"]
    h = r.history
    off = (np.abs(h["longitudinal_force_N"] / steady.longitudinal_force_N - 1) > 5e-3) | (
        np.abs(h["vertical_load_N"] / steady.vertical_load_N - 1) > 5e-3)
    t_settle = float(h["t_s"][np.nonzero(off)[0][-1] + 1]) if off.any() else float(h["t_s"][0])
    t_to_settle = t_transient * t_settle / h["t_s"][-1]
    benchmark.extra_info.update(steady_time_s=t_steady, transient_time_s=t_transient, ratio=t_transient / t_steady,
                                t_settle_s=t_settle, ratio_to_settle=t_to_settle / t_steady,
                                transient_steps=r.solver["steps"], status=r.solver["status"],
                                dFz_rel=r.vertical_load_N / steady.vertical_load_N - 1,
                                dFx_rel=r.longitudinal_force_N / steady.longitudinal_force_N - 1)
    assert r.solver["status"] == "settled"
    assert abs(r.longitudinal_force_N / steady.longitudinal_force_N - 1) < 5e-3
    assert t_to_settle >= 20 * t_steady  # issue 11's target (measured 40-47x, see above)


@pytest.mark.parametrize("modes, limit", [(1000.0, 10.0), ("complete", 60.0)])
def test_cleat_at_10_m_s_over_1_m(benchmark, modes, limit):
    """Issue 11 target: a cleat (10 mm x 20 mm) at 10 m/s over 1 m of road: 1 kHz model <= 10 s, complete
    <= 60 s (refine 2, d = 20 mm, free-rolling spin, started from the steady flat-road state; the built
    step functions are kept, the time is the marching only: solver["time_s"]). Measured 2026-12-18 (load 5-7,
    condensed step Jacobian): 1 kHz 3.72 s, complete 18.4 s wall (CPU 1.48 s / 7.38 s)."""
    tyre = Tyre(modes=modes)
    solver = tyre.transient_rolling_solver(refine=2)

    def run():
        return solver.run(0.02, 10.0, cleat=(0.01, 0.02), duration=0.1)

    run()  # build
    r = benchmark.pedantic(run, rounds=1, iterations=1)
    benchmark.extra_info.update(time_s=r.solver["time_s"], steps=r.solver["steps"],
                                peak_vertical_load_N=float(r.history["vertical_load_N"].max()))
    assert r.solver["time_s"] <= limit
