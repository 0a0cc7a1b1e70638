"""Transient runs (MODEL.md sections 4-5): event-driven contact switching against independent references."""

import math

import casadi as ca
import numpy as np
import pytest

from casadi_tyre import ModelDomainError, ParameterError, Scenario, Tyre
from casadi_tyre.model.dynamics import FREE, STICK, ElementDynamics, tread_is_undamped
from casadi_tyre.model.symbols import parameter_vector

brentq = pytest.importorskip("scipy.optimize").brentq
solve_ivp = pytest.importorskip("scipy.integrate").solve_ivp


# --- one element, prescribed belt-node motion --------------------------------------------------------

def run_element(params, motion, x0, mu, level, t_end, slots=12, tol=1e-12):
    """Integrate one element's hybrid dynamics (library kernels) with CasADi erk and events; the
    transition writes the event times into slot states. ``motion(t) -> (z, zdot)``."""
    el = ElementDynamics(params.n_nodes, undamped=tread_is_undamped(params))
    p = parameter_vector(params)
    x = ca.SX.sym("x", 6 + slots)  # X, delta_n, delta_t, mode, time, event count, event-time slots
    z, zdot = motion(x[4])
    out = dict(zip(el.rates.name_out(), el.rates(0.0, z, zdot, x[0], x[1:3], x[3], level, 0.0, mu, p)))
    ode = ca.vertcat(out["Xdot"], out["dfree_dot"], 0, 1, ca.SX.zeros(1 + slots))
    idx = ca.SX.sym("index")
    fire = ca.logic_or(out["ind"] <= out["ind_tol"], ca.fabs(ca.DM([0, 1]) - idx) < 0.5)
    new = el.transition(0.0, z, zdot, x[0], x[1:3], x[3], level, 0.0, mu, p, fire)
    count = x[5]
    slot_values = [ca.if_else(ca.fabs(count - k) < 0.5, x[4], x[6 + k]) for k in range(slots)]
    post = ca.vertcat(new[0], new[1], new[2], x[4], count + 1, *slot_values)
    trans = ca.Function("trans", [idx, ca.SX.sym("t"), x, ca.SX(0, 1), ca.SX(0, 1), ca.SX(0, 1)],
                        [post, ca.SX(0, 1)], ca.event_in(), ca.event_out())
    integ = ca.integrator("I", "erk", {"x": x, "ode": ode, "zero": out["ind"]}, 0.0, [t_end],
                          {"transition": trans, "max_events": 100, "abstol": tol, "reltol": tol,
                           "max_step_size": 1e-3})
    start = np.zeros(6 + slots)
    start[:4] = x0
    xf = np.asarray(integ(x0=start)["xf"]).ravel()
    return xf, xf[6:6 + int(round(xf[5]))]


def test_single_element_drop_against_closed_form(params):
    """A vertical element whose node oscillates towards a flat road: touch-down where the free tip
    (relaxing) meets the road, lift-off where K_r p + C_r p' = 0, relaxation K delta + C delta' = 0."""
    area = params.b * params.ds
    K, C = params.k_tread_r * area, params.c_tread_r * area
    tau = C / K
    R, l = params.R, params.l_tread
    U, g0, w = 2e-3, 1e-3, 2 * math.pi * 20  # node amplitude, initial gap, 20 Hz
    level = -(R + l) - g0

    def motion(t):
        return ca.vertcat(U * ca.sin(w * t), 0, 0), ca.vertcat(U * w * ca.cos(w * t), 0, 0)

    t_end = 0.14  # three contact cycles
    xf, events = run_element(params, motion, [0.0, 0.0, 0.0, FREE], 0.0, level, t_end)
    # closed form: gap = g0 - u_r - delta_n out of contact, F_n = K p + C p' in contact (p = u_r - g0)
    ref, t, delta_n0, t_lo = [], 0.0, 0.0, 0.0
    u = lambda s: U * math.sin(w * s)  # noqa: E731
    while True:
        gap = lambda s: g0 - u(s) - delta_n0 * math.exp(-(s - t_lo) / tau)  # noqa: E731
        grid = np.linspace(t + 1e-6, t_end, 20001)
        neg = np.flatnonzero(np.array([gap(s) for s in grid]) < 0)
        if not neg.size:
            break
        t_td = brentq(gap, grid[neg[0] - 1], grid[neg[0]], xtol=1e-15)
        Fn = lambda s: K * (u(s) - g0) + C * U * w * math.cos(w * s)  # noqa: E731
        grid = np.linspace(t_td + 1e-6, t_end, 20001)
        neg = np.flatnonzero(np.array([Fn(s) for s in grid]) < 0)
        ref.append(t_td)
        if not neg.size:
            break
        t_lo = brentq(Fn, grid[neg[0] - 1], grid[neg[0]], xtol=1e-15)
        delta_n0 = -(u(t_lo) - g0)  # delta . n with n = (0, -1)
        ref.append(t_lo)
        t = t_lo
    assert len(ref) >= 5  # contact on and off several times
    assert len(events) == len(ref)
    assert np.abs(events - np.array(ref)).max() < 1.5e-11  # measured 4.6e-12 s
    # the state at the end: free, relaxing from the last lift-off as the closed form says
    if len(ref) % 2 == 0:
        assert xf[3] == FREE
        assert xf[1] == pytest.approx(delta_n0 * math.exp(-(t_end - t_lo) / tau), rel=3e-6, abs=0)  # measured 1.3e-6


def test_stick_slip_oscillator_against_scipy(params):
    """Node pressed 1 mm into the road and driven tangentially: stick, slip, re-stick, against an
    independent solution (scipy, DOP853 with events) of K_t (X - u) + C_t (X' - u') = -s mu F_n."""
    area = params.b * params.ds
    Kr, Kt, Ct = params.k_tread_r * area, params.k_tread_t * area, params.c_tread_t * area
    R, l = params.R, params.l_tread
    g0, p0, V, w, mu = 1e-3, 1e-3, 2e-3, 2 * math.pi * 10, 0.5
    level = -(R + l) - g0
    Fn = Kr * p0

    def motion(t):
        return ca.vertcat(g0 + p0, V * ca.sin(w * t), 0), ca.vertcat(0, V * w * ca.cos(w * t), 0)

    t_end = 0.25
    xf, events = run_element(params, motion, [0.0, 0.0, 0.0, STICK], mu, level, t_end, slots=16)

    u = lambda t: V * np.sin(w * t)  # noqa: E731
    du = lambda t: V * w * np.cos(w * t)  # noqa: E731
    t0, X, mode, ref = 0.0, 0.0, 0, []  # mode: 0 stick, +1 / -1 slip direction
    while t0 < t_end:
        if mode == 0:
            def rhs(t, y):
                return [0.0]

            def ev(t, y):
                return mu * Fn - abs(Kt * (y[0] - u(t)) - Ct * du(t))
        else:
            def rhs(t, y, s=mode):
                return [du(t) - (Kt * (y[0] - u(t)) + s * mu * Fn) / Ct]

            def ev(t, y, s=mode):
                return s * rhs(t, y)[0]
        ev.terminal, ev.direction = True, -1
        sol = solve_ivp(rhs, (t0, t_end), [X], method="DOP853", rtol=1e-13, atol=1e-16, events=ev, max_step=1e-4)
        X = sol.y[0, -1]
        if sol.status != 1:
            break
        t0 = sol.t_events[0][0]
        ref.append(t0)
        if mode == 0:
            Ft = Kt * (X - u(t0)) - Ct * du(t0)
            mode = -1 if Ft > 0 else 1
        else:
            mode = 0
        t0 += 1e-13  # step past the crossing
    assert len(ref) >= 6
    assert len(events) == len(ref)
    assert np.abs(events - np.array(ref)).max() < 1e-10  # measured 3.3e-11 s
    assert xf[0] == pytest.approx(X, abs=1e-12)  # measured 3.7e-13 m


# --- the whole tyre --------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def reduced():
    return {sw: Tyre(sidewall=sw, modes=200.0) for sw in ("linear", "string")}


def compare_with_static(tyre, mu, ramp_time, **options):
    run = tyre.run_transient(0.03, ramp_time=ramp_time, hold_time=0.15, mu=mu, **options)
    static = tyre.solve_static(0.03, mu=mu)
    assert run.settling["settled"]

    def by_node(r):
        c = r.contact
        return {int(k): (pv, ph) for k, pv, ph in zip(c.node, c.pressure_vertical_Pa, c.pressure_horizontal_Pa)}

    a, b = by_node(run.final), by_node(static)
    nodes = set(a) | set(b)
    peak_v = static.peak_pressure_vertical_Pa
    peak_h = max(static.peak_pressure_horizontal_Pa, 1e-3 * peak_v)
    dv = max(abs(a.get(k, (0, 0))[0] - b.get(k, (0, 0))[0]) for k in nodes) / peak_v
    dh = max(abs(a.get(k, (0, 0))[1] - b.get(k, (0, 0))[1]) for k in nodes) / peak_h
    dz = abs(run.final.vertical_load_N / static.vertical_load_N - 1)
    return dz, dv, dh, run


@pytest.mark.parametrize("sidewall", ["linear", "string"])
@pytest.mark.parametrize("mu", [0.0, 1.0])
def test_settled_transient_equals_static(reduced, sidewall, mu):
    """f_cut = 200 Hz. mu = 1 follows a 0.3 s ramp: the quasi-static load path of the static solver
    (with the default 0.05 s ramp the tread damping and belt inertia shift the touch-down points and the
    horizontal pressure differs by ~13 % of its peak; see the convergence with ramp time in the notes)."""
    dz, dv, dh, run = compare_with_static(reduced[sidewall], mu, 0.3 if mu else 0.05)
    # measured (linear / string): dz 7.8e-6 / 2.3e-5 (mu = 0), 1.1e-5 / 2.1e-5 (mu = 1); dv 2.8e-5 / 1.3e-4,
    # 6.1e-5 / 8.2e-5; dh 2.2e-2 / 1.5e-2 at mu = 1 and 6e-11 / 3e-12 frictionless (no horizontal force at all)
    assert dz <= 6e-5 and dv <= 3e-4
    assert dh <= (0.05 if mu else 1e-9)
    assert run.events["touch_down"] - run.events["lift_off"] == int(run.final.contact.in_contact.sum())


@pytest.mark.slow
@pytest.mark.parametrize("sidewall", ["linear", "string"])
@pytest.mark.parametrize("mu", [0.0, 1.0])
def test_settled_transient_equals_static_complete(sidewall, mu):
    dz, dv, dh, run = compare_with_static(Tyre(sidewall=sidewall), mu, 0.3 if mu else 0.05)
    assert run.solver.extra["method"] == "stepper"
    # (dz, dv, dh) bounds at ~2.5x the measured agreement: linear mu = 0 / 1: dz 8.6e-6 / 2.3e-5,
    # dv 3.6e-5 / 5.7e-4, dh 2.7e-10 / 2.26e-2; string mu = 0: 1.3e-5, 9.0e-5, 2e-11. The string mu = 1 case
    # keeps the former bounds: its measuring process was killed out of memory (23.7 GB RSS), not measured yet
    bounds = {("linear", 0.0): (3e-5, 1e-4, 1e-9), ("linear", 1.0): (6e-5, 1.5e-3, 0.05),
              ("string", 0.0): (3e-5, 2.5e-4, 1e-9), ("string", 1.0): (0.005, 0.02, 0.05)}[(sidewall, mu)]
    assert dz <= bounds[0] and dv <= bounds[1] and dh <= bounds[2]


def test_compiled_and_virtual_machine_agree(reduced):
    tyre = reduced["linear"]
    a = tyre.run_transient(0.03, mu=1.0, compile=True)
    b = tyre.run_transient(0.03, mu=1.0, compile=False)
    assert a.solver.extra["compiled"] and not b.solver.extra["compiled"]
    assert np.abs(a.vertical_load_N - b.vertical_load_N).max() <= 1e-9 * np.abs(b.vertical_load_N).max()
    assert np.abs(a.eta - b.eta).max() <= 1e-9 * np.abs(b.eta).max()
    assert a.events == b.events


def test_stepper_agrees_with_integrator(reduced):
    tyre = reduced["linear"]
    a = tyre.run_transient(0.03, mu=1.0, method="integrator")
    b = tyre.run_transient(0.03, mu=1.0, method="stepper")
    assert a.events == b.events
    # measured 2.2e-4 of the peak load along the history, 3.5e-8 at the end
    assert np.abs(a.vertical_load_N - b.vertical_load_N).max() <= 5e-4 * a.vertical_load_N.max()
    assert b.final.vertical_load_N == pytest.approx(a.final.vertical_load_N, rel=1e-7)


def test_undamped_frictionless_bounce_conserves_energy(params):
    """beta = 0, undamped tread, mu = 0: a belt dropped at 0.3 m/s onto the road bounces elastically."""
    elastic = params.with_overrides(beta=0.0, c_tread_r=0.0, c_tread_t=0.0)
    tyre = Tyre(elastic, modes=200.0)
    solver = tyre.transient_solver(abstol=1e-11, reltol=1e-11)
    run = solver.run(Scenario(0.0, ramp_time=0.01, hold_time=0.04, drop_velocity=0.3), mu=0.0)
    assert run.events["touch_down"] >= 5 and run.events["lift_off"] >= 5  # it did bounce
    E = run.energy_J
    kinetic0 = 0.5 * np.sum(tyre.model.basis.mass * run_initial_velocity(tyre, 0.3) ** 2)
    assert np.abs(E - E[0]).max() <= 1e-6 * kinetic0


def run_initial_velocity(tyre, v):
    th = tyre.model.theta
    return tyre.model.basis.project(v * np.cos(th), -v * np.sin(th))


def test_energy_is_dissipated_with_damping(reduced):
    run = reduced["linear"].transient_solver().run(Scenario(0.0, ramp_time=0.01, hold_time=0.04, drop_velocity=0.3),
                                                   mu=1.0)
    E = run.energy_J
    assert np.all(np.diff(E) <= 1e-9 * E[0] + 1e-9)  # never gains energy
    assert E[-1] < E[0]


def test_result_and_event_log(reduced, tmp_path):
    run = reduced["linear"].run_transient(0.03, mu=1.0, snapshots=(0.025, 0.2))
    assert run.t_s[0] == 0 and run.t_s[-1] >= 0.2
    assert run.deflection_m[-1] == pytest.approx(0.03) and run.deflection_m[0] == 0
    assert np.all(np.diff(run.vertical_load_N[run.t_s <= 0.05]) >= -1.0)  # load grows during the ramp
    assert set(run.snapshots) == {0.025, 0.2}
    assert len(run.snapshots[0.025]["x_m"]) < len(run.snapshots[0.2]["x_m"])
    assert set(run.events) == {"touch_down", "lift_off", "stick_to_slip", "slip_to_stick"}
    data = run.to_dict()
    for key in ("vertical_load_N", "contact", "history", "events", "integrator", "settling"):
        assert key in data
    assert set(data["integrator"]) >= {"plugin", "steps", "time_s", "compiled", "compile_time_s"}
    assert run.to_csv(tmp_path / "h.csv").read_text().startswith("t_s,deflection_m,vertical_load_N")
    assert np.load(run.to_npz(tmp_path / "h.npz"))["vertical_load_N"].shape == run.t_s.shape
    # Fig. 12: the n = 3 and n = 5 radial participation grow during loading and settle at the static
    # equilibrium of the same path (the IPOPT NLP, an independent algorithm). p[0] = 0 by construction
    # (inflation excites only the breathing mode), so growth is checked along the ramp, not against p[0].
    static = reduced["linear"].solve_static(0.03, mu=1.0)
    settled = {(n, g): a for n, g, a in static.participation}
    ramp = run.t_s <= 0.05
    for n in (3, 5):
        p = run.participation(n, "radial")
        assert p[0] == 0.0
        quarters = np.interp([0.0125, 0.025, 0.0375, 0.05], run.t_s, p)
        assert np.all(np.diff(quarters) > 0.05 * p[-1])  # grows through the whole ramp
        assert np.all(np.diff(p[ramp]) > 0)  # strictly, step by step (measured: smallest step 1e-6 p[-1])
        # measured: 6.0e-5 (n = 3), 3.2e-4 (n = 5) from the static one; settled to 3.5e-6, 4.1e-6 over 10 ms
        assert p[-1] == pytest.approx(settled[(n, "radial")], rel=1e-3)
        assert abs(p[-1] - p[-20]) <= 1e-5 * p[-1]


# --- bad input --------------------------------------------------------------------------------------

def test_bad_scenario_inputs(reduced):
    with pytest.raises(ParameterError, match=r"ramp_time = -0.1 s is out of range; valid range is \[0, 100\] s"):
        Scenario(0.03, ramp_time=-0.1)
    with pytest.raises(ParameterError, match="deflection = 0.07 m is out of range"):
        reduced["linear"].run_transient(0.07)
    with pytest.raises(ParameterError, match="method must be"):
        reduced["linear"].run_transient(0.01, method="magic")


def test_string_out_of_domain_during_the_run(reduced):
    """A belt dropped at 10 m/s: the strings on the top straighten (L -> l_string) within a step."""
    with pytest.raises(ModelDomainError) as err:
        reduced["string"].transient_solver().run(Scenario(0.0, ramp_time=0.01, hold_time=0.03, drop_velocity=10.0))
    text = str(err.value)
    assert "string sidewall left its domain" in text and "between t = " in text and "at node " in text
