"""Transient speed: 30 mm load case (ramp 0.05 s, hold 0.15 s), mu = 1, linear sidewall.

Targets: f_cut = 200 Hz <= 1 s wall; complete model (exponential event stepper) <= 2 s (issue 9).
The complete model's stepper spends most of each step in numpy and Python, not in the generated
kernels, so instead of a compiled / VM ratio it reports the time inside the kernel calls against the
whole-step time (``kernel_time_s``, ``step_time_s``, per step and as a fraction), with its Newton
counts. Compilation happens in the first (untimed) call; the timed runs load the cache.
Run: pytest benchmarks/test_transient_benchmarks.py --benchmark-json=transient.json
"""

import pytest

from casadi_tyre import Tyre

#: what the stepper reports of its time and Newton iterations (solver.extra)
STEPPER_KEYS = ("kernel_calls", "kernel_time_s", "step_time_s", "kernel_time_per_step_s", "step_time_per_step_s",
                "kernel_fraction", "newton_iterations", "newton_factorisations", "postprocess_time_s")


def _run(tyre, **options):
    return tyre.run_transient(0.03, ramp_time=0.05, hold_time=0.15, mu=1.0, progress=False, **options)


def _record(benchmark, result):
    s = result.solver
    benchmark.extra_info.update(method=s.extra["method"], plugin=s.extra["plugin"], steps=s.extra["steps"],
                                compiled=s.extra["compiled"], vertical_load_N=result.final.vertical_load_N,
                                events=sum(result.events.values()),
                                **{k: s.extra[k] for k in STEPPER_KEYS if k in s.extra})


@pytest.mark.parametrize("compile", [True, False], ids=["compiled", "vm"])
def test_transient_f_cut_200(benchmark, compile):
    tyre = Tyre(modes=200.0)
    _run(tyre, compile=compile)
    result = benchmark.pedantic(_run, args=(tyre,), kwargs={"compile": compile}, rounds=3, iterations=1)
    _record(benchmark, result)


@pytest.mark.parametrize("compile", [True, False], ids=["compiled", "vm"])
def test_transient_complete(benchmark, compile):
    """Target (compiled): <= 2 s. Records kernel time against whole-step time."""
    tyre = Tyre(modes="complete")
    result = benchmark.pedantic(_run, args=(tyre,), kwargs={"compile": compile}, rounds=3, iterations=1,
                                warmup_rounds=1)
    _record(benchmark, result)


def test_transient_f_cut_200_after_parameter_change(benchmark):
    """Issue 15: a new parameter set of the same structure reuses the compiled integrator (no compile);
    target: the same wall time as a warm run of test_transient_f_cut_200[compiled]."""
    _run(Tyre(modes=200.0))  # compile once
    rounds = iter(range(1000))

    def changed():
        k = next(rounds)
        return _run(Tyre(modes=200.0, overrides={"k_tread_r": 4.0e8 + 1e6 * k, "c_tread_t": 3.4e5 + 1e3 * k}))

    result = benchmark.pedantic(changed, rounds=3, iterations=1)
    assert result.solver.extra["compile_time_s"] == 0.0
    _record(benchmark, result)
