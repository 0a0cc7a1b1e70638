"""Error-controlled steps of the event stepper (issue 10, item 2; solvers/adaptive.py): the error
follows the scheme's order as the tolerance tightens, and the dense output between the steps is the
closed-form free vibration of the modes."""

import numpy as np
import pytest

from casadi_tyre import ParameterError, Scenario, Tyre, load_parameters
from casadi_tyre.solvers import stepper


@pytest.fixture(scope="module")
def small():
    """Complete model (122 modes) of a 120-node belt (as tests/test_stepper.py)."""
    return Tyre(load_parameters().with_overrides(n_nodes=120), modes="complete")


@pytest.fixture(scope="module")
def reference(small):
    """The fixed-step stepper at 1/32 of its default step (events bisected to 3e-9 s)."""
    return _run(small, step=stepper.STEP / 32, step_control="fixed")


def _run(tyre, **options):
    return tyre.run_transient(0.03, ramp_time=0.02, hold_time=0.02, mu=1.0, progress=False, method="stepper",
                              **options)


def test_error_falls_with_the_tolerance_as_the_order_predicts(small, reference):
    """Local error O(h^3) per step (second-order scheme) held at the tolerance: h ~ tol^(1/3), global
    error ~ h^2 ~ tol^(2/3). Error: RMS of the modal amplitudes over the history against the fixed-step
    stepper at 1/32 of its default step (it differs from the 1/16 step by 3.6e-8 of the largest
    amplitude). Largest step 2.5e-4 s, so that events are located to 1.5e-8 s."""
    ref = reference
    scale = np.abs(ref.eta).max()
    errors, steps = [], []
    for tol in (1e-1, 1e-2, 1e-3):
        run = _run(small, step_control="adaptive", step_rtol=tol, step_atol=tol * 1e-6, step=2.5e-4)
        assert run.events == ref.events
        errors.append(np.sqrt(np.mean((run.eta - ref.eta) ** 2)) / scale)
        steps.append(run.solver.extra["accepted_steps"])
    # measured 4.7e-7, 1.1e-7, 1.7e-8: slope 0.73 (predicted 2/3); the series is not smooth in between
    # (3e-2: 1.5e-7, 3e-3: 2.3e-8), so the check is on the two decades
    assert errors[0] > errors[1] > errors[2]
    slope = np.polyfit(np.log10([1e-1, 1e-2, 1e-3]), np.log10(errors), 1)[0]
    assert abs(slope - 2 / 3) <= 0.2
    assert errors[0] <= 1.5e-6
    # the steps grow as tol^(-1/3): 10^(2/3) = 4.6x over two decades; measured 391 -> 3424 (8.8x: the
    # steps after events and the rejected ones grow too)
    assert 3.0 <= steps[-1] / steps[0] <= 20.0


def test_dense_output_is_the_free_vibration(small):
    """beta = 0, no contact (the belt moves away from the road for 5 ms): every mode is a free undamped
    oscillator, eta(t) = eta(0) + eta'(0) / omega sin(omega t), and the outputs between the (long)
    steps come from the dense output."""
    p = load_parameters().with_overrides(n_nodes=120, beta=0.0)
    tyre = Tyre(p, modes="complete")
    b, th, v = tyre.model.basis, tyre.model.theta, -0.3  # drop velocity away from the road
    rate0 = b.project(v * np.cos(th), -v * np.sin(th))
    solver = tyre.transient_solver(method="stepper", step_control="adaptive", output_dt=1e-4, progress=False)
    run = solver.run(Scenario(0.0, ramp_time=0.0025, hold_time=0.0025, drop_velocity=v), mu=0.0)
    assert sum(run.events.values()) == 0
    e = run.solver.extra
    assert e["accepted_steps"] < len(run.t_s) / 4 and e["max_step_s"] >= 1e-3  # outputs inside steps
    exact = run.eta[:, :1] + (rate0 / b.omega)[:, None] * np.sin(b.omega[:, None] * run.t_s[None, :])
    amplitude = np.abs(exact - run.eta[:, :1]).max()
    assert amplitude > 5e-4  # it moved (0.77 mm)
    # measured 1.4e-15 m (round-off of the propagators)
    assert np.abs(run.eta - exact).max() <= 1e-14


def test_adaptive_options_are_validated():
    with pytest.raises(ParameterError, match="step_control"):
        Tyre().transient_solver(step_control="variable")
    for name in ("step_rtol", "step_atol"):
        with pytest.raises(ParameterError, match=name):
            Tyre().transient_solver(**{name: 0.0})


def test_dense_history_equals_the_hybrid_output_functions(small, capture_build):
    """The contact points, forces and energy of the dense outputs (kernel at the interpolated states)
    equal the hybrid model's output and energy Functions (the integrator path's post-processing) on
    those states."""
    from casadi_tyre.solvers import adaptive

    seen = capture_build(adaptive)
    run = _run(small, step_control="adaptive", step_rtol=1e-2, step_atol=1e-8)
    assert run.solver.extra["dense_outputs"] >= len(run.t_s) // 2  # most outputs fall inside steps
    ref = seen["build"]
    peak = ref.vertical_load_N.max()
    # measured 7.7e-15, 1.3e-15 of the peak load and 1.5e-15 of the energy (79 of 81 outputs dense)
    assert np.abs(run.vertical_load_N - ref.vertical_load_N).max() <= 5e-14 * peak
    assert np.abs(run.horizontal_force_N - ref.horizontal_force_N).max() <= 1e-14 * peak
    assert np.abs(run.energy_J - ref.energy_J).max() <= 1e-14 * np.abs(ref.energy_J).max()


def test_events_located_on_the_dense_output(small, reference, monkeypatch):
    """Events located by regula falsi (Illinois) on the step's dense output: the touch-down times converge
    to the fine fixed step's (bisection with real steps) as the tolerance tightens, equal those of the
    bisection of the adaptive step to a tick, and cost a few interpolations per event instead of one
    step per level."""
    from casadi_tyre.solvers import adaptive

    t_ref = np.array(reference.solver.extra["event_times_s"])
    assert len(t_ref) == 6  # 11 touch-downs at 6 times (pairs of elements)
    tick = 2.5e-4 / 2**adaptive.LEVELS  # 1.5e-8 s
    errors = []
    for tol in (1e-1, 1e-3):
        run = _run(small, step_control="adaptive", step_rtol=tol, step_atol=tol * 1e-6, step=2.5e-4)
        e = run.solver.extra
        assert e["event_location"] == "illinois" and run.events == reference.events
        t = np.array(e["event_times_s"])
        errors.append(np.abs(t - t_ref).max())
        # measured 3.0-3.8 interpolations per event (23 and 18 for the 6)
        assert e["location_evaluations"] <= 6 * len(t)
        assert e["steps"] - e["accepted_steps"] - e["rejected_steps"] == 0  # no bisection steps
        monkeypatch.setattr(adaptive, "EVENT_LOCATION", "bisection")
        bisected = _run(small, step_control="adaptive", step_rtol=tol, step_atol=tol * 1e-6, step=2.5e-4)
        monkeypatch.setattr(adaptive, "EVENT_LOCATION", "illinois")
        # measured: the same ticks; the bisection takes 83 and 70 extra steps
        assert np.abs(np.array(bisected.solver.extra["event_times_s"]) - t).max() <= 2 * tick
        b = bisected.solver.extra
        assert b["steps"] - b["accepted_steps"] - b["rejected_steps"] >= 8 * len(t)
        # the histories agree to the scheme's error (measured 4.8e-8 / 2.1e-9 of the largest amplitude)
        assert np.abs(bisected.eta - run.eta).max() <= (3e-7 if tol > 1e-2 else 1e-8) * np.abs(reference.eta).max()
    # measured 1.2e-6 and 1.8e-8 s (65x over two decades: the trajectory's error, not the location's)
    assert errors[1] <= 5e-8 and errors[0] / errors[1] >= 10


def test_undamped_frictionless_bounce_energy_converges():
    """beta = 0, undamped tread, mu = 0: a belt dropped at 0.3 m/s bounces elastically (6 touch-downs and
    lift-offs), so the total energy is constant; the stepper's drift (its local error, the contact force
    being linear over each step) falls as the tolerance tightens, and the default tolerances drift less
    than the default fixed step (measured 6.1e-4 of the kinetic energy in 699 steps)."""
    p = load_parameters().with_overrides(n_nodes=120, beta=0.0, c_tread_r=0.0, c_tread_t=0.0)
    tyre = Tyre(p, modes="complete")
    b, th, v = tyre.model.basis, tyre.model.theta, 0.3
    kinetic0 = 0.5 * np.sum(b.mass * b.project(v * np.cos(th), -v * np.sin(th)) ** 2)
    drift = []
    for rtol, atol in ((1e-1, 1e-5), (1e-3, 1e-6), (1e-3, 1e-9)):  # the middle one: the defaults
        solver = tyre.transient_solver(method="stepper", step_control="adaptive", step_rtol=rtol, step_atol=atol,
                                       progress=False)
        run = solver.run(Scenario(0.0, ramp_time=0.01, hold_time=0.04, drop_velocity=v), mu=0.0)
        assert run.events["touch_down"] >= 5 and run.events["lift_off"] >= 5  # it did bounce
        drift.append(np.abs(run.energy_J - run.energy_J[0]).max() / kinetic0)
    # measured 1.24e-3, 1.43e-4, 4.06e-5 (190, 524, 1706 steps)
    assert drift[0] > drift[1] > drift[2]
    assert drift[2] <= 1.2e-4 and drift[0] / drift[2] >= 10
    assert drift[1] <= 6.1e-4  # the default tolerances: below the default fixed step's drift


def test_string_sidewall_error_control():
    """The string forces are extrapolated linearly over a step (explicit); their defect at the step end
    is part of the local error. At the default tolerances the history and the final load follow the
    fixed step at 1/16 of its default (an independent reference); without the defect term the errors
    were 10x larger (measured 7.1e-6 RMS of the modal amplitudes and 2.7e-5 of the final load)."""
    tyre = Tyre(load_parameters().with_overrides(n_nodes=120), modes="complete", sidewall="string")
    ref = _run(tyre, step_control="fixed", step=stepper.STEP / 16)
    run = _run(tyre)  # the defaults: step_control="adaptive", 1e-3 / 1e-6
    assert run.solver.extra["step_control"] == "adaptive" and run.events == ref.events
    # measured 7.0e-7 and 2.5e-6
    assert np.sqrt(np.mean((run.eta - ref.eta) ** 2)) <= 2e-6 * np.abs(ref.eta).max()
    assert abs(run.final.vertical_load_N / ref.final.vertical_load_N - 1) <= 7e-6


def test_outputs_of_a_step_together_equal_each_alone(small, monkeypatch):
    """The history's outputs inside one step are evaluated together (the exponentials of their lengths
    formed as products and kept, one window projection for all); each one alone, with the dyadic levels'
    exponentials applied to the state one after the other (the event location's path), is the same point
    to rounding: state, contact points, forces and energy."""
    from casadi_tyre.solvers import adaptive

    seen = []
    together = adaptive.dense_outputs

    def record(st, ctl, s, new, k, times):
        out = together(st, ctl, s, new, k, times)
        seen.append((len(times), [(adaptive._interpolate(st, ctl, s, new, k, t), o) for t, o in zip(times, out)]))
        return out

    monkeypatch.setattr(adaptive, "dense_outputs", record)
    _run(small, step_control="adaptive", step_rtol=1e-1, step_atol=1e-7, output_dt=5e-5)
    assert max(n for n, _ in seen) >= 2  # measured: up to 10 in a step, 799 in all  # some steps hold several outputs
    worst = 0.0
    for _, pairs in seen:
        for (x, kernel, _), (x_b, c_b, F_b, _, _) in pairs:
            scale = np.abs(x).max()
            worst = max(worst, np.abs(x - x_b).max() / scale, np.abs(kernel[5] - c_b).max() / np.abs(c_b).max(),
                        np.abs(kernel[6] - F_b).max() / max(np.abs(F_b).max(), 1.0))
    assert worst <= 5e-13  # measured 8.5e-14 (relative to the largest of each)
