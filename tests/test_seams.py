"""Shared pieces: options (validation, build/run split, dict-valued options), bounded caches, the
transition counting (CasADi and numpy alike) and the transient state layout."""

import casadi as ca
import numpy as np
import pytest

from casadi_tyre import ParameterError, Scenario, Tyre
from casadi_tyre.lru import LRUDict, freeze
from casadi_tyre.model.dynamics import (EVENT_TYPES, FREE, SLIP_BWD, SLIP_FWD, STICK, StateLayout,
                                        transition_counts)
from casadi_tyre.solvers.options import StaticOptions, TransientOptions


@pytest.fixture(scope="module")
def reduced():
    return Tyre(modes=200.0)


# --- options ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("cls, options, match", [
    (TransientOptions, {"method": "magic"}, r"method must be one of \('integrator', 'stepper', 'timestep', 'auto'\)"),
    (TransientOptions, {"plugin": "cvodes"}, r"plugin must be one of \('rosenbrock', 'erk', 'auto'\)"),
    (TransientOptions, {"output_dt": 0.0}, r"option output_dt = 0.0 is out of range; valid range is \(0, inf\)"),
    (TransientOptions, {"abstol": float("nan")}, "option abstol = nan is out of range"),
    (TransientOptions, {"max_events": 2.5}, "option max_events = 2.5 is out of range; valid values are integers >= 1"),
    (TransientOptions, {"compile": "yes"}, "option compile = 'yes' is invalid; valid values are True or False"),
    (TransientOptions, {"snapshots": (0.1, -1.0)}, "option snapshots = .* every time must be in"),
    (TransientOptions, {"step": -1e-4}, r"option step = -0.0001 is out of range; valid range is \(0, inf\) or None"),
    (TransientOptions, {"extra": ["a"]}, "option extra = .* valid values are dicts with str keys"),
    (TransientOptions, {"snapshot": (0.1,)}, "unknown TransientOptions option 'snapshot' \\(did you mean 'snapshots'"),
    (StaticOptions, {"verbose": 3}, "option verbose = 3 is invalid; valid values are 0, 1, 2"),
    (StaticOptions, {"max_iter": 0}, "option max_iter = 0 is out of range"),
    (StaticOptions, {"ipopt": {"tol": np.zeros(2)}}, "option ipopt = .* its values must be"),
    (StaticOptions, {"tolerance": 1e-9}, "unknown StaticOptions option 'tolerance'"),
])
def test_options_are_validated_once(cls, options, match):
    with pytest.raises(ParameterError, match=match):
        cls.create(**options)


def test_build_and_run_options():
    assert TransientOptions.run_fields() == ("snapshots", "progress")
    assert "snapshots" not in TransientOptions.build_fields() and "method" in TransientOptions.build_fields()
    a = TransientOptions(snapshots=[0.1, 0.2], progress=False)
    assert a.snapshots == (0.1, 0.2) and a.build_key() == TransientOptions().build_key()
    assert TransientOptions(extra={"b": [1, 2], "a": {"c": 1}}).build_key()[-1] == (
        "extra", (("a", (("c", 1),)), ("b", (1, 2))))
    assert hash(StaticOptions(ipopt={"linear_solver": "mumps"}).build_key())


def test_dict_valued_options_work(reduced):
    """Used to raise TypeError: unhashable type: 'dict'."""
    solver = reduced.static_solver(ipopt={"print_timing_statistics": "no"})
    assert solver is reduced.static_solver(ipopt={"print_timing_statistics": "no"})
    assert solver.options.ipopt == {"print_timing_statistics": "no"}
    assert solver.solve(0.02, mu=0.0).vertical_load_N == pytest.approx(reduced.solve_static(0.02, mu=0.0).vertical_load_N,
                                                                       rel=1e-9)
    transient = reduced.transient_solver(extra={"max_num_steps": 100_000})
    assert transient is reduced.transient_solver(extra={"max_num_steps": 100_000})


def test_run_options_reuse_the_built_solver(reduced):
    """A new snapshot list or progress setting does not rebuild the hybrid model or recompile."""
    first = reduced.run_transient(0.01, ramp_time=0.01, hold_time=0.01, mu=0.0, method="stepper", progress=False,
                                  snapshots=(0.01,))
    solver = reduced.transient_solver(method="stepper")
    hybrid = solver.hybrid(reduced.model.window_half_width(0.01, solver.options.window_margin),
                           Scenario(0.01, 0.01, 0.01))
    other = reduced.transient_solver(method="stepper", snapshots=(0.005, 0.02), progress=False)
    assert other is not solver and other.options.snapshots == (0.005, 0.02)
    assert other._cache is solver._cache  # shared: nothing is rebuilt
    second = other.run(Scenario(0.01, 0.01, 0.01), 0.0)
    assert sorted(second.snapshots) == pytest.approx([0.005, 0.02])
    assert solver.hybrid(hybrid.half, Scenario(0.01, 0.01, 0.01)) is hybrid
    np.testing.assert_array_equal(first.vertical_load_N, second.vertical_load_N)
    third = solver.run(Scenario(0.01, 0.01, 0.01), 0.0, snapshots=(0.015,), progress=False)
    assert list(third.snapshots) == pytest.approx([0.015])
    with pytest.raises(ParameterError, match="option snapshots"):
        solver.run(Scenario(0.01, 0.01, 0.01), 0.0, snapshots=(-1.0,))
    with pytest.raises(ParameterError, match="build options need a new TransientSolver"):
        solver.with_options(TransientOptions(method="integrator"))


# --- caches -------------------------------------------------------------------------------------------

def test_lru_dict_is_bounded_and_keeps_the_recent():
    d = LRUDict(2)
    d["a"], d["b"] = 1, 2
    assert d["a"] == 1  # a is now the most recent
    d["c"] = 3
    assert list(d) == ["a", "c"]
    assert d.get_or_build("d", lambda: 4) == 4 and list(d) == ["c", "d"]
    assert d.get_or_build("d", lambda: pytest.fail("rebuilt")) == 4
    with pytest.raises(ValueError):
        LRUDict(0)
    assert freeze({"b": [1, {"x": 2}], "a": 1}) == (("a", 1), ("b", (1, (("x", 2),))))


def test_in_process_caches_are_bounded(reduced):
    from casadi_tyre.solvers import static_nlp, stepper, transient

    model = reduced.model
    for cache in (reduced._static, reduced._transient, reduced.static_solver()._windows, model._maps,
                  reduced.transient_solver()._cache, static_nlp._NLPS, static_nlp._GRAMS, transient._FUNCTIONS,
                  transient._INTEGRATORS, stepper._KERNELS):
        assert isinstance(cache, LRUDict)


def test_mapped_is_keyed_on_the_kernel_not_its_name(reduced):
    x = ca.SX.sym("x")
    square = ca.Function("kernel", [x], [x**2])
    cube = ca.Function("kernel", [x], [x**3])  # same name, other function
    model = reduced.model
    assert model.mapped(square, 3) is model.mapped(square, 3)
    out = np.asarray(model.mapped(cube, 3)(ca.DM([[1, 2, 3]]))).ravel()
    np.testing.assert_array_equal(out, [1, 8, 27])


# --- events and layout --------------------------------------------------------------------------------

def test_transition_counts_numpy_and_casadi_agree():
    old = np.array([FREE, FREE, STICK, STICK, SLIP_FWD, SLIP_BWD, STICK, SLIP_FWD, FREE])
    new = np.array([STICK, FREE, SLIP_BWD, FREE, STICK, STICK, STICK, FREE, SLIP_FWD])
    expected = [2, 2, 1, 2]  # touch-down, lift-off, stick -> slip, slip -> stick
    np.testing.assert_array_equal(transition_counts(old, new), expected)
    a, b = ca.MX.sym("a", 1, len(old)), ca.MX.sym("b", 1, len(old))
    f = ca.Function("counts", [a, b], [transition_counts(a, b)])
    np.testing.assert_array_equal(np.asarray(f(old[None, :], new[None, :])).ravel(), expected)
    assert len(EVENT_TYPES) == 4


def test_state_layout_tiles_the_state(reduced):
    L = StateLayout(3, 5)
    parts = [L.eta, L.eta_dot, L.X, L.delta_n, L.delta_t, L.mode, L.events]
    index = np.concatenate([np.arange(L.size)[p] for p in parts] + [[L.t]])
    np.testing.assert_array_equal(index, np.arange(L.size))
    assert [p.stop - p.start for p in parts] == [3, 3, 5, 5, 5, 5, 4] and L.size == 31
    h = reduced.transient_solver().hybrid(8, Scenario(0.01))
    x0 = h.initial_state()
    assert len(x0) == h.layout.size == h.n_x and np.all(x0[h.layout.mode] == FREE)
    eta, *_ = h.split(x0)
    np.testing.assert_array_equal(eta, reduced.model.inflated.eta)


def test_the_solver_grows_a_too_small_window(reduced):
    """The window decision lives in the solver: a run whose first window is too small is repeated on a
    wider one; the returned run passes the check, the too-small one fails it."""
    solver = reduced.transient_solver(method="stepper", window_margin=0.15, progress=False)
    scenario = Scenario(0.03, ramp_time=0.02, hold_time=0.02)
    first = reduced.model.window_half_width(0.03, 0.15)
    run = solver.run(scenario, 1.0)
    assert len(run.window_nodes) > 2 * first + 1 and solver.window_problem(run) == ""
    assert run.element_mode.shape == (len(run.window_nodes), len(run.t_s)) and run.road_level_m.shape == run.t_s.shape
    small = solver._run_window(first, scenario, 1.0, solver.options.run_options())
    assert solver.window_problem(small) != ""


def _closed_form_tips(model, eta, nodes):
    """Free tread tips p = (R + u_r) e_r + u_theta e_theta + l_tread n(theta + beta) (MODEL.md 4), numpy."""
    z, th, p = model.node_states(eta, nodes), model.theta[nodes], model.params
    e_r, e_t = np.array([np.sin(th), -np.cos(th)]), np.array([np.cos(th), np.sin(th)])
    n = np.array([np.sin(th + z[2]), -np.cos(th + z[2])])
    return (p.R + z[0]) * e_r + z[1] * e_t + p.l_tread * n


def test_window_check_tips_and_first_penetration(reduced):
    """The window check's compiled tips of the whole belt (one buffered call a time) are the tread kernel's
    (TyreModel.free_tips on the virtual machine) and the closed form; with a window made too narrow, it
    reports the first checked time at which a tip outside it is below the road (found here by a loop)."""
    import types

    solver = reduced.transient_solver(method="stepper", progress=False)
    run = solver.run(Scenario(0.03, ramp_time=0.02, hold_time=0.01), 1.0)
    model, tips_of = reduced.model, solver._free_tips()
    nodes = np.arange(model.params.n_nodes)
    for k in (0, len(run.t_s) // 2, len(run.t_s) - 1):
        tips = tips_of(run.eta[:, k])
        # measured: 1.1e-16 m from both (the tips are ~0.3 m: rounding)
        np.testing.assert_allclose(tips, model.free_tips(run.eta[:, k], nodes), rtol=0, atol=1e-15)
        np.testing.assert_allclose(tips, _closed_form_tips(model, run.eta[:, k], nodes), rtol=0, atol=1e-15)
    narrow = run.window_nodes[len(run.window_nodes) // 2 + 3:len(run.window_nodes) // 2 + 6]  # beside the centre
    fake = types.SimpleNamespace(t_s=run.t_s, element_mode=np.full((len(narrow), len(run.t_s)), FREE), eta=run.eta,
                                 window_nodes=narrow, road_level_m=run.road_level_m)
    outside = np.setdiff1d(nodes, narrow)
    first = next(k for k in range(0, len(run.t_s), max(1, len(run.t_s) // 50))
                 if np.any(_closed_form_tips(model, run.eta[:, k], outside)[1] < run.road_level_m[k]))
    assert first > 0
    assert solver.window_problem(fake) == f"a tread tip outside the window penetrated the road at t = {run.t_s[first]:.4g} s"
    assert solver.window_problem(run) == ""
