"""Benchmark suite: symbolic (static NLP, event-driven transient) against the time-stepped reference.

30 mm load case (ramp 0.05 s, hold 0.15 s), linear and string sidewall, mu = 0 and 1, modes
f_cut = 200 Hz, 1 kHz and complete. Every case records its wall time and its error against the
complete-model static solution (vertical load, vertical and horizontal pressure). Plus a scaling series
over n_nodes and an equal-accuracy comparison of the transient methods.

Run (one command, ~15 min on 2 cores):
    pytest benchmarks/test_suite.py --benchmark-json=bench.json && casadi-tyre bench bench.json
"""

from functools import lru_cache

import numpy as np
import pytest

from casadi_tyre import Tyre, load_parameters

D = 0.03
MODES = {"200Hz": 200.0, "1kHz": 1000.0, "complete": "complete"}
CASES = [(sw, mu, m) for sw in ("linear", "string") for mu in (0.0, 1.0) for m in MODES]


@lru_cache(maxsize=None)
def tyre(sidewall, modes, n_nodes=400):
    params = load_parameters().with_overrides(n_nodes=n_nodes)
    return Tyre(params, sidewall=sidewall, modes=MODES.get(modes, modes))


@lru_cache(maxsize=None)
def reference(sidewall, mu):
    """The complete-model static solution that every case is measured against."""
    return tyre(sidewall, "complete").solve_static(D, mu=mu)


def errors(result, ref):
    def by_node(r):
        c = r.contact
        return {int(k): (v, h) for k, v, h, on in
                zip(c.node, c.pressure_vertical_Pa, c.pressure_horizontal_Pa, c.in_contact) if on}

    a, b = by_node(result), by_node(ref)
    nodes = set(a) | set(b)
    pv = max(abs(a.get(k, (0, 0))[0] - b.get(k, (0, 0))[0]) for k in nodes) / ref.peak_pressure_vertical_Pa
    scale = max(ref.peak_pressure_horizontal_Pa, 1e-9)
    ph = max(abs(a.get(k, (0, 0))[1] - b.get(k, (0, 0))[1]) for k in nodes) / scale
    return {"load_error": abs(result.vertical_load_N / ref.vertical_load_N - 1), "pressure_error": pv,
            "horizontal_pressure_error": ph if ref.peak_pressure_horizontal_Pa > 1.0 else None}


def record(benchmark, sidewall, mu, modes, method, final, **extra):
    benchmark.extra_info.update(kind="compare", sidewall=sidewall, mu=mu, modes=modes, method=method,
                                vertical_load_N=final.vertical_load_N, **errors(final, reference(sidewall, mu)),
                                **extra)


def transient(t, mu, **options):
    return t.run_transient(D, ramp_time=0.05, hold_time=0.15, mu=mu, progress=False, **options)


@pytest.mark.parametrize("sidewall, mu, modes", CASES)
def test_static(benchmark, sidewall, mu, modes):
    t = tyre(sidewall, modes)
    t.solve_static(D, mu=mu)
    result = benchmark.pedantic(t.solve_static, args=(D,), kwargs={"mu": mu}, rounds=3, iterations=1)
    record(benchmark, sidewall, mu, modes, "static", result, iterations=result.solver.iterations,
           solver=result.solver.method)


@pytest.mark.parametrize("compile", [True, False], ids=["compiled", "vm"])
@pytest.mark.parametrize("sidewall, mu, modes", CASES)
def test_event_driven(benchmark, sidewall, mu, modes, compile):
    t = tyre(sidewall, modes)
    run = benchmark.pedantic(transient, args=(t, mu), kwargs={"compile": compile}, rounds=1, iterations=1,
                             warmup_rounds=1)
    record(benchmark, sidewall, mu, modes, "event_compiled" if compile else "event_vm", run.final,
           solver=run.solver.extra["method"], plugin=run.solver.extra["plugin"], events=sum(run.events.values()))


@pytest.mark.parametrize("sidewall, mu, modes", CASES)
def test_time_stepped(benchmark, sidewall, mu, modes):
    t = tyre(sidewall, modes)
    run = benchmark.pedantic(transient, args=(t, mu), kwargs={"method": "timestep"}, rounds=1, iterations=1)
    record(benchmark, sidewall, mu, modes, "timestep", run.final, step_s=run.solver.extra["step_s"],
           settled=run.settling["value"])


@pytest.mark.parametrize("n_nodes", [100, 200, 400, 800, 1600])
def test_scaling_static(benchmark, n_nodes):
    t = tyre("linear", "complete", n_nodes)
    t.solve_static(D, mu=0.0)
    result = benchmark.pedantic(t.solve_static, args=(D,), kwargs={"mu": 0.0}, rounds=3, iterations=1)
    benchmark.extra_info.update(kind="scaling", what="static", n_nodes=n_nodes, n_modes=t.model.basis.n_modes,
                                vertical_load_N=result.vertical_load_N)


@pytest.mark.parametrize("n_nodes", [100, 200, 400, 800])
def test_scaling_transient(benchmark, n_nodes):
    t = tyre("linear", "complete", n_nodes)
    run = benchmark.pedantic(transient, args=(t, 1.0), kwargs={"method": "stepper"}, rounds=1, iterations=1,
                             warmup_rounds=1)
    benchmark.extra_info.update(kind="scaling", what="transient", n_nodes=n_nodes, n_modes=t.model.basis.n_modes,
                                vertical_load_N=run.final.vertical_load_N)


def history_errors(run, fine, scenario_end_of_ramp=0.05, hold=0.15):
    """Errors of a run's load history against a fine reference, relative to the peak load:

    * ``rms``: RMS over the output samples (dominated by the touch-down instants: the damped tread's
      force jumps at each touch-down, so the samples near an event measure where the estimates of the
      event time fall, and the series over the step is not monotone);
    * ``max``: the largest sample difference (the same, worse);
    * ``settled``: the difference of the mean load over the second half of the hold. The settled load
      depends on the path only through the stick anchors (touch-down positions), whose error is smooth
      in the step, and the time average removes the residual oscillation: this is the measure the
      equal-accuracy comparison uses.
    """
    peak = fine.vertical_load_N.max()
    d = run.vertical_load_N - fine.vertical_load_N
    late = run.t_s >= scenario_end_of_ramp + 0.5 * hold
    return {"rms": float(np.sqrt(np.mean(d**2)) / peak), "max": float(np.abs(d).max() / peak),
            "settled": float(abs(d[late].mean()) / peak)}


@pytest.mark.parametrize("modes", ["200Hz", "complete"])
def test_equal_accuracy(benchmark, modes):
    """Load error against a fine event-driven reference, for the event-driven run and for the
    time-stepped reference at its automatic step and 2x, 4x, 8x smaller (steps halving): the report
    interpolates the time-stepped cost at the event-driven error (log-log). The error is the settled
    load error of :func:`history_errors` (smooth in the step); the RMS and maximum over the history are
    recorded beside it."""
    t = tyre("linear", modes)
    fine = (transient(t, 1.0, abstol=1e-11, reltol=1e-10) if modes != "complete"
            else transient(t, 1.0, method="stepper", step_control="fixed", step=2.5e-5))
    event = benchmark.pedantic(transient, args=(t, 1.0), rounds=1, iterations=1, warmup_rounds=1)
    ev = history_errors(event, fine)
    series, h = [], None
    for div in (1, 2, 4, 8):
        run = transient(t, 1.0, method="timestep", step=h / div if h else None)
        h = h or run.solver.extra["step_s"]
        e = history_errors(run, fine)
        series.append({"step_s": run.solver.extra["step_s"], "time_s": run.solver.time_s, "error": e["settled"],
                       "rms_error": e["rms"], "max_error": e["max"]})
    extra = event.solver.extra
    benchmark.extra_info.update(kind="accuracy", modes=modes, error_measure="settled load (mean over the second "
                                "half of the hold)", event_error=ev["settled"], event_rms_error=ev["rms"],
                                event_max_error=ev["max"], event_method=extra["method"], timestep=series,
                                **{k: extra[k] for k in ("kernel_time_s", "step_time_s", "kernel_fraction")
                                   if k in extra})
