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


# --- parameters as runtime inputs (issue 15): a new parameter set reuses the built NLPs -------------------
PRESSURES = [2.3e5, 2.1e5]  # alternate, so that every round is a parameter set the solver has not seen


def _changed(sidewall):
    """A new tyre (new parameter values, same structure) and its first solve, each round."""
    rounds = iter(range(1000))

    def run():
        k = next(rounds)
        return Tyre(sidewall=sidewall, overrides={"P": PRESSURES[k % 2] + k}).solve_static(0.03, mu=0.0)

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
    """Target (issue 15): <= warm solve + basis evaluation."""
    result = benchmark.pedantic(_changed("linear"), rounds=5, iterations=1)
    _record(benchmark, result)


def test_static_linear_basis_evaluation(benchmark, complete_linear):
    benchmark.pedantic(_basis("linear"), rounds=5, iterations=1)


def test_static_string_after_parameter_change(benchmark, complete_string):
    """Target (issue 15): <= warm solve + basis evaluation."""
    result = benchmark.pedantic(_changed("string"), rounds=3, iterations=1)
    _record(benchmark, result)


def test_static_string_basis_evaluation(benchmark, complete_string):
    benchmark.pedantic(_basis("string"), rounds=3, iterations=1)
