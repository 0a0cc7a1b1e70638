"""Static solver speed, complete model (400 nodes, 402 modes), d = 30 mm (issue targets in the docstrings).

IPOPT cases pin ``method="ipopt"``; the ``newton`` cases time the structured Newton solver
(solvers/newton.py, what ``method="auto"`` takes at mu = 0 on a flat road) in the same run.

Run: pytest benchmarks/test_static_benchmarks.py --benchmark-only -q --benchmark-json=static.json
"""

import json
import os
import subprocess
import sys

import pytest

from casadi_tyre import Tyre, load_parameters


def _record(benchmark, result):
    benchmark.extra_info.update(
        vertical_load_N=result.vertical_load_N, iterations=result.solver.iterations,
        nlp_solves=result.solver.nlp_solves, increments=result.solver.increments, method=result.solver.method,
    )


def test_static_linear_mu0_warm(benchmark, complete_linear):
    """IPOPT. Target: median <= 50 ms."""
    result = benchmark(complete_linear.solve_static, 0.03, mu=0.0, method="ipopt")
    _record(benchmark, result)


def test_static_linear_mu0_first_call(benchmark):
    """IPOPT. Target: <= 5 s including the model and NLP build."""
    result = benchmark.pedantic(lambda: Tyre(sidewall="linear").solve_static(0.03, mu=0.0, method="ipopt"),
                                rounds=3, iterations=1)
    _record(benchmark, result)


def test_static_string_mu0_warm(benchmark, complete_string):
    """IPOPT. Target: <= 3x the linear sidewall."""
    result = benchmark.pedantic(complete_string.solve_static, args=(0.03,), kwargs={"mu": 0.0, "method": "ipopt"},
                                rounds=5, iterations=1)
    _record(benchmark, result)


# --- the structured Newton solver (issue 9, item 1) ----------------------------------------------------

def test_static_newton_linear_mu0_warm(benchmark, complete_linear):
    """Target (issue 9): <= 15 ms warm."""
    result = benchmark(complete_linear.solve_static, 0.03, mu=0.0, method="newton")
    _record(benchmark, result)


def test_static_newton_string_mu0_warm(benchmark, complete_string):
    """Target (issue 9): <= 2x the linear Newton solve."""
    result = benchmark(complete_string.solve_static, 0.03, mu=0.0, method="newton")
    _record(benchmark, result)


def test_static_newton_string_over_linear(benchmark, complete_linear, complete_string):
    """Target (issue 9): string <= 2x linear. The two solves alternate (30 pairs), so that the shared
    machine's load affects both alike; the ratio of their medians is in extra_info."""
    import time

    times = {"linear": [], "string": []}

    def pair():
        for name, tyre in (("linear", complete_linear), ("string", complete_string)):
            start = time.perf_counter()
            tyre.solve_static(0.03, mu=0.0, method="newton")
            times[name].append(time.perf_counter() - start)

    benchmark.pedantic(pair, rounds=30, iterations=1)
    lin, st = (sorted(times[k])[len(times[k]) // 2] for k in ("linear", "string"))
    benchmark.extra_info.update(linear_median_s=lin, string_median_s=st, ratio=st / lin)


def test_static_newton_linear_mu0_first_call(benchmark, complete_linear):
    """A new Tyre in this process (kernels already compiled): model build + first solve."""
    result = benchmark.pedantic(lambda: Tyre(sidewall="linear").solve_static(0.03, mu=0.0, method="newton"),
                                rounds=3, iterations=1)
    _record(benchmark, result)


_FRESH = """
import json, time
t0 = time.perf_counter()
from casadi_tyre import Tyre
t1 = time.perf_counter()
r = Tyre(sidewall="linear").solve_static(0.03, mu=0.0)
t2 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "build_and_solve_s": t2 - t1, "method": r.solver.method}))
"""


def test_static_newton_first_call_fresh_process(benchmark, complete_linear):
    """Target (issue 9): first call in a fresh process, model build included, <= 0.5 s. The timed
    value is the whole subprocess (interpreter, imports, build, solve); the build + solve part alone is
    in extra_info. The compiled Newton kernels are on disk (this session's cache) already."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    seen = []

    def run():
        out = subprocess.run([sys.executable, "-c", _FRESH], capture_output=True, text=True, env=env, check=True)
        seen.append(json.loads(out.stdout.strip().splitlines()[-1]))

    benchmark.pedantic(run, rounds=3, iterations=1)
    benchmark.extra_info.update(build_and_solve_s=sorted(s["build_and_solve_s"] for s in seen),
                                import_s=sorted(s["import_s"] for s in seen), method=seen[-1]["method"])


@pytest.mark.parametrize("sidewall", ["linear", "string"])
@pytest.mark.parametrize("n_nodes", [400, 800, 1600])
def test_static_newton_scaling(benchmark, sidewall, n_nodes):
    """Target (issue 9): cost exponent <= 1.5 from 400 to 1600 nodes (complete model, 30 mm)."""
    tyre = Tyre(load_parameters().with_overrides(n_nodes=n_nodes), sidewall=sidewall)
    tyre.solve_static(0.03, mu=0.0, method="newton")
    result = benchmark.pedantic(tyre.solve_static, args=(0.03,), kwargs={"mu": 0.0, "method": "newton"}, rounds=15,
                                iterations=1)
    _record(benchmark, result)
    benchmark.extra_info.update(kind="scaling", n_nodes=n_nodes, n_modes=tyre.model.basis.n_modes)


def test_static_linear_mu1_default_increments(benchmark, complete_linear):
    """IPOPT, the uniform path with the former default increments (12 at 30 mm). Target: <= 1 s."""
    result = benchmark.pedantic(complete_linear.solve_static, args=(0.03,), kwargs={"mu": 1.0, "increments": 12},
                                rounds=3, iterations=1)
    _record(benchmark, result)


# --- the exact friction path (issue 9, item 2) ----------------------------------------------------------

def _record_path(benchmark, result):
    _record(benchmark, result)
    ex = result.solver.extra
    benchmark.extra_info.update({k: ex.get(k) for k in ("events", "steps", "factorisations", "corrector_iterations",
                                                        "gmres_iterations", "refinements", "bordered", "border_updates",
                                                        "touch_down", "stick_slip", "slip_stick")})


@pytest.mark.parametrize("sidewall", ["linear", "string"])
def test_static_path_mu1(benchmark, sidewall, complete_linear, complete_string):
    """The exact event-driven path, mu = 1 (what ``auto`` takes). Targets (issue 9): <= 5x the
    frictionless Newton solve; string <= 0.5 s."""
    tyre = complete_linear if sidewall == "linear" else complete_string
    tyre.solve_static(0.03, mu=1.0)
    result = benchmark.pedantic(tyre.solve_static, args=(0.03,), kwargs={"mu": 1.0}, rounds=5, iterations=1)
    assert result.solver.method == "newton-path"
    _record_path(benchmark, result)


@pytest.mark.parametrize("n_nodes", [400, 800, 1600])
def test_static_path_scaling(benchmark, n_nodes):
    """The exact path (mu = 1, linear sidewall, complete model, 30 mm) against n_nodes. Target (issue 9):
    cost exponent <= 1.5 from 400 to 1600 nodes."""
    tyre = Tyre(load_parameters().with_overrides(n_nodes=n_nodes), sidewall="linear")
    tyre.solve_static(0.03, mu=1.0)
    result = benchmark.pedantic(tyre.solve_static, args=(0.03,), kwargs={"mu": 1.0}, rounds=7, iterations=1)
    assert result.solver.method == "newton-path"
    _record_path(benchmark, result)
    benchmark.extra_info.update(kind="scaling", what="path", n_nodes=n_nodes, n_modes=tyre.model.basis.n_modes)


@pytest.mark.parametrize("sidewall", ["linear", "string"])
def test_static_path_over_frictionless(benchmark, sidewall, complete_linear, complete_string):
    """Ratio of the exact path (mu = 1) to the frictionless Newton solve, alternating (10 pairs) so that
    the shared machine's load affects both alike; medians and their ratio in extra_info. The p_x error
    of the uniform IPOPT path (12 increments) against the exact one is recorded beside it."""
    import time

    import numpy as np

    tyre = complete_linear if sidewall == "linear" else complete_string
    times = {"path": [], "newton": []}
    cpu_times = {"path": [], "newton": []}

    def pair():
        for name, mu in (("path", 1.0), ("newton", 0.0)):
            start, cpu = time.perf_counter(), time.process_time()
            tyre.solve_static(0.03, mu=mu)
            times[name].append(time.perf_counter() - start)
            cpu_times[name].append(time.process_time() - cpu)

    benchmark.pedantic(pair, rounds=10, iterations=1)
    path, newton = (sorted(times[k])[len(times[k]) // 2] for k in ("path", "newton"))
    path_cpu, newton_cpu = (sorted(cpu_times[k])[len(cpu_times[k]) // 2] for k in ("path", "newton"))
    exact = tyre.solve_static(0.03, mu=1.0)
    start = time.perf_counter()
    uniform = tyre.solve_static(0.03, mu=1.0, increments=12)
    ipopt12 = time.perf_counter() - start
    a, b = (np.argsort(r.contact.node) for r in (exact, uniform))
    px = exact.contact.force_x_N[a]
    error = float(np.abs(px - uniform.contact.force_x_N[b]).max() / np.abs(px).max())
    benchmark.extra_info.update(path_median_s=path, newton_median_s=newton, ratio=path / newton,
                                path_cpu_median_s=path_cpu, newton_cpu_median_s=newton_cpu,
                                ratio_cpu=path_cpu / newton_cpu,
                                ipopt12_s=ipopt12, ipopt12_over_path=ipopt12 / path, ipopt12_px_error=error)


# --- parameters as runtime inputs (issue 15): a new parameter set reuses the built NLPs -------------------
PRESSURES = [2.3e5, 2.1e5]  # alternate, so that every round is a parameter set the solver has not seen


def _changed(sidewall, method="ipopt"):
    """A new tyre (new parameter values, same structure) and its first solve, each round."""
    rounds = iter(range(1000))

    def run():
        k = next(rounds)
        return Tyre(sidewall=sidewall, overrides={"P": PRESSURES[k % 2] + k}).solve_static(0.03, mu=0.0,
                                                                                          method=method)

    return run


def _basis(sidewall):
    """The parameter-dependent numeric work of a new set alone: model (modal basis, inflation) and the
    window data that the NLP takes as input."""
    rounds = iter(range(1000))

    def run():
        k = next(rounds)
        tyre = Tyre(sidewall=sidewall, overrides={"P": PRESSURES[k % 2] + k})
        solver = tyre.static_solver()
        window = solver.window(solver.initial_half_width(0.03))
        return window.nlp_parameters(None)  # the data as the NLP's input

    return run


def test_static_linear_after_parameter_change(benchmark, complete_linear):
    """IPOPT. Target (issue 15): <= warm solve + basis evaluation."""
    result = benchmark.pedantic(_changed("linear"), rounds=5, iterations=1)
    _record(benchmark, result)


def test_static_newton_linear_after_parameter_change(benchmark, complete_linear):
    """Newton: a new parameter set (new model, blocks and window flexibility; kernels reused)."""
    result = benchmark.pedantic(_changed("linear", "newton"), rounds=5, iterations=1)
    _record(benchmark, result)


def test_static_linear_basis_evaluation(benchmark, complete_linear):
    benchmark.pedantic(_basis("linear"), rounds=5, iterations=1)


def test_static_string_after_parameter_change(benchmark, complete_string):
    """IPOPT. Target (issue 15): <= warm solve + basis evaluation."""
    result = benchmark.pedantic(_changed("string"), rounds=3, iterations=1)
    _record(benchmark, result)


def test_static_newton_string_after_parameter_change(benchmark, complete_string):
    """Newton: a new parameter set (kernels reused)."""
    result = benchmark.pedantic(_changed("string", "newton"), rounds=3, iterations=1)
    _record(benchmark, result)


def test_static_string_basis_evaluation(benchmark, complete_string):
    benchmark.pedantic(_basis("string"), rounds=3, iterations=1)
