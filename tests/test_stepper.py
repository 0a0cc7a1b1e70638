"""The exponential event stepper of the complete model (issue 9, item 3): buffered kernel calls, the
chord Newton iteration and the history taken from the kernel evaluations, checked against independent
paths (the hybrid model's output Functions, the time-stepped numpy reference) and against itself with
smaller steps."""

import numpy as np
import pytest

from casadi_tyre import Tyre, load_parameters
from casadi_tyre.results import participation_history
from casadi_tyre.solvers import stepper


@pytest.fixture(scope="module")
def small():
    """Complete model (122 modes) of a 120-node belt: stiff, so the transient runs on the stepper."""
    return Tyre(load_parameters().with_overrides(n_nodes=120), modes="complete")


def _run(tyre, **options):
    return tyre.run_transient(0.03, ramp_time=0.02, hold_time=0.02, mu=1.0, progress=False, **options)


def test_history_equals_the_hybrid_output_functions(small, capture_build):
    """Contact points, forces and energy from the kernel evaluations at the output states equal the
    hybrid model's output and energy Functions (the integrator path's post-processing) on those states."""
    seen = capture_build(stepper)
    run = _run(small, method="stepper", step_control="fixed", snapshots=(0.01, 0.04))
    ref = seen["build"]
    peak = ref.vertical_load_N.max()
    assert np.abs(run.vertical_load_N - ref.vertical_load_N).max() <= 1e-12 * peak
    assert np.abs(run.horizontal_force_N - ref.horizontal_force_N).max() <= 1e-12 * peak
    assert np.abs(run.energy_J - ref.energy_J).max() <= 1e-12 * np.abs(ref.energy_J).max()
    assert np.array_equal(run.participation_m, ref.participation_m) and run.events == ref.events
    for t in run.snapshots:
        for key in ("x_m", "pressure_vertical_Pa"):
            assert np.allclose(run.snapshots[t][key], ref.snapshots[t][key], rtol=1e-12, atol=1e-12 * peak)


def test_participation_history_equals_per_time(small):
    basis = small.model.basis
    eta = np.random.default_rng(1).normal(size=(basis.n_modes, 7))
    labels, amp = participation_history(basis, eta)
    for k in range(eta.shape[1]):
        one = basis.participation(eta[:, k])
        assert labels == [(n, g) for n, g, _ in one]
        assert np.array_equal(amp[:, k], [a for _, _, a in one])


def test_kernel_and_newton_accounting(small):
    run = _run(small, method="stepper")
    e = run.solver.extra
    assert e["method"] == "stepper" and e["kernel_calls"] > e["steps"]
    assert 0 < e["kernel_time_s"] < e["step_time_s"] <= run.solver.time_s
    assert e["kernel_fraction"] == pytest.approx(e["kernel_time_s"] / e["step_time_s"])
    # the chord iteration keeps its factorisation while the contact set holds
    assert 0 < e["newton_factorisations"] < e["newton_iterations"] / 4
    assert e["postprocess_time_s"] >= 0


def test_chord_iteration_equals_full_newton(small, monkeypatch):
    """A fresh Jacobian at every iteration (the former full Newton) and the chord iteration meet the
    same convergence test: histories agree to round-off of the Newton tolerances."""
    chord = _run(small, method="stepper")
    monkeypatch.setattr(stepper, "CONTRACTION", 0.0)  # every iteration takes a fresh Jacobian
    full = _run(small, method="stepper")
    assert full.solver.extra["newton_factorisations"] == full.solver.extra["newton_iterations"]
    peak = full.vertical_load_N.max()
    assert np.abs(chord.vertical_load_N - full.vertical_load_N).max() <= 1e-9 * peak
    assert np.abs(chord.eta - full.eta).max() <= 1e-9 * np.abs(full.eta).max()
    assert chord.events == full.events and np.array_equal(chord.element_mode, full.element_mode)


def test_repeated_runs_are_identical(small):
    """The Newton cache is reset per run: a run does not depend on the runs before it."""
    a = _run(small, method="stepper")
    small.run_transient(0.02, ramp_time=0.01, hold_time=0.01, mu=0.0, method="stepper", progress=False)
    b = _run(small, method="stepper")
    assert np.array_equal(a.vertical_load_N, b.vertical_load_N) and np.array_equal(a.eta, b.eta)


def test_stepper_agrees_with_time_stepped_reference(small):
    """Independent implementation (numpy, zero-order hold, explicit contact forces), at its automatic
    step and at half of it: the final load and events of test_timestep.test_independent_implementations_agree
    and the history to the first-order error of the reference. The largest sample difference sits at a
    touch-down (the damped tread's force jumps there) and is not monotone in the step (2.9e-3 of the
    peak at the automatic step, 8.9e-3 at half of it), so it is bounded loosely and the RMS tightly."""
    a = _run(small, method="stepper")
    peak = a.vertical_load_N.max()
    h = None
    for div in (1, 2):
        b = _run(small, method="timestep", step=h / div if h else None)
        h = h or b.solver.extra["step_s"]
        d = a.vertical_load_N - b.vertical_load_N
        assert np.abs(d).max() <= 2e-2 * peak and np.sqrt(np.mean(d**2)) <= 2e-3 * peak
        assert abs(a.final.vertical_load_N / b.final.vertical_load_N - 1) <= 1e-5
        assert a.events == b.events


def test_stepper_converges_with_the_step(small):
    """Halving the fixed step: the load-history error against a run at 1/8 of the default step falls."""
    ref = _run(small, method="stepper", step_control="fixed", step=stepper.STEP / 8)
    peak = ref.vertical_load_N.max()
    errors = [np.sqrt(np.mean((_run(small, method="stepper", step_control="fixed", step=stepper.STEP / d).vertical_load_N
                               - ref.vertical_load_N) ** 2)) / peak for d in (1, 2)]
    assert errors[1] < 0.7 * errors[0] and errors[0] <= 1e-3
