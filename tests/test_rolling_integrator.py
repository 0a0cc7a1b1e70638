"""Time integration of transient rolling (solvers/rolling_transient.py): BDF2 against closed forms (issue 11).

The scheme applied to the linear, undamped spinning belt (beta = 0, no contact) maps each continuous
eigenvalue lambda = i omega to the root z of a0 z^2 + a1 z + a2 = h lambda z^2 (implicit Euler: z = 1/(1 - h lambda)),
a closed form in h omega; omega is the closed-form n = 1 root of the spinning ring's quartic (ROLLING.md 1.2,
written out here from MODEL.md 2.1's K_n, independent of the modal code). The discrete free vibration is
marched with the solver's own step (the real kernels, the road 10 m below) and its per-step root is read off
the history by a two-term linear prediction (Prony), which is exact for one damped sinusoid.
"""

import math

import numpy as np
import pytest

from casadi_tyre import ParameterError, Tyre
from casadi_tyre.solvers.rolling_transient import EPS, bdf_weights

OMEGA_Z = -10.0 / 0.3042  # rad/s: 10 m/s on the tyre's effective radius (forward rolling)


@pytest.fixture(scope="module")
def undamped():
    return Tyre("tsotras2009", modes=[(0, "rotation"), (0, "tangential"), (1, "radial"), (1, "tangential")],
                overrides={"beta": 0.0})  # n = 0 and both n = 1 branches


def _quartic_n1(p, om):
    """Undamped fixed-frame n = 1 roots (rad/s) of the spinning extensible ring (ROLLING.md 1.2)."""
    n, R = 1, p.R
    K00 = p.D * n**4 / R**4 + p.K / R**2 + p.N * n**2 / R**2 + p.k_r
    K01 = p.D * n**3 / R**4 + p.K * n / R**2 + p.N * n / R**2
    K11 = p.D * n**2 / R**4 + p.K * n**2 / R**2 + p.N * n**2 / R**2 + p.k_theta
    w = np.polynomial.Polynomial([0, 1])
    a = K00 - p.m * w**2 - 2 * p.m * n * om * w
    c = K11 - p.m * w**2 - 2 * p.m * n * om * w
    e = K01 - 2 * p.m * om * w
    r = (a * c - e * e).roots()
    return np.sort(np.abs(r.real[np.abs(r.imag) < 1e-6]))


def _free_vibration(tyre, scheme, refine, steps, om=OMEGA_Z, amp=1e-3):
    """n = 1 radial cos amplitude (relative to the inflated, spinning equilibrium) after each step of the
    transient solver's own step function, started from rest at amp; the road far below (no contact)."""
    solver = tyre.transient_rolling_solver(refine=refine, scheme=scheme)
    b = tyre.model.basis
    g, local, _ = solver._local(3, None)  # a few slots: the tread carries no load here
    jc = next(j for j, (mode, o) in enumerate(b.columns) if mode.key == (1, "radial") and o == "cos")
    eq = np.linalg.solve(np.diag(b.stiffness) + om * solver._CD,
                         tyre.model.inflation_load + om**2 * solver._f_omega)
    eta, vel, delta, prev = eq.copy(), np.zeros(b.n_modes), np.zeros((2, g.J)), None
    eta[jc] += amp
    dt = g.dtheta / -om
    stats = {"steps": 0, "iterations": 0}
    out = [amp]
    for _ in range(steps):
        a = bdf_weights(dt, dt if (scheme == "bdf2" and prev is not None) else None)
        s = np.array([10.0, -10.0, EPS, 1.0, 0.0, *a, dt])  # road level 10 m below: no contact
        hist = (eta, vel, prev[0] if a[2] else None, prev[1] if a[2] else None)
        e, delta, v = solver._step(g, local, hist, delta, delta * 0, delta * 0, om, 0.0, s, stats, 0.0)
        prev, eta, vel = (eta, vel), e, v
        out.append(eta[jc] - eq[jc])
    return np.array(out), dt


def _prony_root(x):
    """Per-step root z (upper half plane) of x_{k+1} = c1 x_k + c2 x_{k-1} fitted by least squares."""
    A = np.c_[x[1:-1], x[:-2]]
    c, *_ = np.linalg.lstsq(A, x[2:], rcond=None)
    z = np.roots([1.0, -c[0], -c[1]])
    return z[np.argmax(z.imag)], float(np.abs(A @ c - x[2:]).max() / np.abs(x).max())


def _scheme_root(scheme, dt, omega):
    a = bdf_weights(dt, dt if scheme == "bdf2" else None)
    hl = 1j * omega * dt
    if not a[2]:
        return 1.0 / (1.0 - hl)
    z = np.roots([a[0] - hl, a[1], a[2]])
    return z[np.argmax(np.abs(z))]  # the principal root (the parasitic one is ~ 1/3 and dies out)


def _zeta(z):
    return -math.log(abs(z)) / np.angle(z)  # numerical damping ratio per step


@pytest.mark.parametrize("scheme", ["euler", "bdf2"])
def test_numerical_damping_of_an_undamped_free_vibration_is_the_schemes_closed_form(undamped, scheme):
    """The undamped n = 1 mode at 87.96 Hz (quartic; 10 m/s spin), step = one slot (refine 2, 4).
    Measured: Prony root against the closed form |dz| = 3.8e-7 / 1.9e-7 (the two travelling n = 1 waves 0.0005 Hz
    apart, which one root cannot hold), fit residual <= 2e-11; numerical damping ratio zeta at refine 2 / 4:
    implicit Euler 6.583e-2 / 3.299e-2 (= omega h / 2, first order), BDF2 5.547e-4 / 7.127e-5 (ratio 7.78: the
    decay rate is third order in h) -- agreement with the closed form to 1e-4 relative."""
    omega = _quartic_n1(undamped.model.params, OMEGA_Z)[0]
    assert omega / (2 * math.pi) == pytest.approx(87.96, abs=0.01)  # MODEL.md / ROLLING.md 1.4
    zetas = []
    for refine in (2, 4):
        x, dt = _free_vibration(undamped, scheme, refine, 250 * refine)  # 10 periods
        z, resid = _prony_root(x[30:])  # skip BDF2's start-up (implicit Euler first step, parasitic root)
        assert resid < 1e-10  # one damped sinusoid (measured <= 2e-11)
        zc = _scheme_root(scheme, dt, omega)
        assert abs(z - zc) < 2e-6  # measured 3.8e-7 (refine 2), 1.9e-7 (refine 4)
        assert _zeta(z) == pytest.approx(_zeta(zc), rel=2e-4)  # measured 2e-5
        zetas.append(_zeta(z))
    order = math.log2(zetas[0] / zetas[1])
    if scheme == "euler":
        assert zetas[0] == pytest.approx(omega * dt, rel=0.02)  # omega h / 2 at refine 2 (dt here is refine 4's)
        assert order == pytest.approx(1.0, abs=0.05)  # measured 1.00
    else:
        assert zetas[0] < 1e-3  # measured 5.5e-4: BDF2 keeps the 88 Hz mode (implicit Euler damps it by 6.6 %)
        assert order == pytest.approx(3.0, abs=0.1)  # measured 2.96


def test_bdf_weights_are_exact_for_quadratics():
    """Variable-step BDF2 weights differentiate t^0, t, t^2 exactly at the new point (any step ratio)."""
    for dt, dt_prev in ((1e-3, 1e-3), (1.3e-3, 0.7e-3), (2e-4, 5e-4)):
        a = bdf_weights(dt, dt_prev)
        t = np.array([dt, 0.0, -dt_prev])  # t_{n+1}, t_n, t_{n-1}
        for p, exact in ((0, 0.0), (1, 1.0), (2, 2 * dt)):
            assert np.dot(a, (t / dt)**p) == pytest.approx(exact / dt**(p - 1) if p else 0.0, abs=1e-12)
    assert bdf_weights(1e-3, None) == (1.0, -1.0, 0.0)


def test_bad_scheme_names_the_choices(undamped):
    with pytest.raises(ParameterError, match="scheme = 'rk4' is not valid.*'euler', 'bdf2'"):
        undamped.transient_rolling_solver(scheme="rk4")
    with pytest.raises(ParameterError, match="scheme"):
        undamped.rolling_solver(scheme="trapezoid")


def _bump_history(tyre, scheme, refine, **kw):
    r = tyre.run_rolling(0.02, 10.0, steady=False, cleat=(0.01, 0.1), duration=0.1, refine=refine, scheme=scheme,
                         **kw)
    return r.history


def _observed_orders(h):
    s = np.linspace(0.25, 0.9, 400)  # road travel (m): the bump's passage and the ring-down
    orders, errors = {}, {}
    for key in ("axle_longitudinal_N", "axle_vertical_N"):
        f = {k: np.interp(s, h[k]["road_travel_m"], h[k][key]) for k in h}
        errors[key] = (np.abs(f[2] - f[1]).max(), np.abs(f[4] - f[2]).max())
        orders[key] = math.log2(errors[key][0] / errors[key][1])
    return orders, errors


def _bump_orders(label, **kw):
    """Observed orders of the 600 Hz model's BDF2 smooth-bump histories at refine 1, 2, 4 (printed with
    the largest history differences, refine 1-2 and 2-4)."""
    tyre = Tyre("tsotras2009", modes=600.0)
    orders, errors = _observed_orders({k: _bump_history(tyre, "bdf2", k, **kw) for k in (1, 2, 4)})
    print(f"smooth bump, {label}: largest history differences and orders", errors, orders)
    return orders


@pytest.mark.slow
def test_observed_order_of_a_smooth_bump_history_under_step_halving():
    """A smooth bump (10 mm high, 100 mm long, edges rounded over 50 mm, so the slots resolve the road) at
    10 m/s, 600 Hz model; the axle F_x and F_z histories on a common road-travel grid at refine 1, 2, 4 (the
    step is one slot: halving it halves the slot spacing too). Observed order log2(e(1,2) / e(2,4)) of the
    largest history difference, measured: BDF2 F_z 1.71, F_x 0.74; implicit Euler F_z -0.02 (not yet in its
    asymptotic range), F_x 0.61 (refine 8 added: BDF2 F_z 1.88, F_x 0.87). BDF2's F_x stays near first
    order: not the integrator's error but the imposed spin's, whose R_e comes from the steady solver at each
    refinement (first order in R_e, docs/MODEL.md 9.5): with the spin free the same series is second order
    (next test). The touch-down at one slot (``edge="node"``, the default before the located one)."""
    orders = _bump_orders("BDF2, node", edge="node")
    assert orders["axle_vertical_N"] > 1.4  # measured 1.71
    assert orders["axle_longitudinal_N"] > 0.5  # measured 0.74


@pytest.mark.slow
def test_with_the_spin_free_the_smooth_bump_history_converges_at_second_order():
    """The same smooth bump with the spin a state (drive torque 0, wheel inertia I_wheel; started from steady
    free rolling), so no R_e from the steady solver enters the run: observed orders measured F_x 2.13, F_z 1.68
    (refine 1-2-4; 1.88 and 1.95 over 2-4-8) with the touch-down at one slot ("node"); with the located
    touch-down (the default) F_x 1.89, F_z 1.73 (largest differences F_x 155.4, 42.0 N; F_z 147.0, 44.2 N).
    The edge's error does not limit the order of the axle forces here."""
    orders = _bump_orders("BDF2, free spin", torque=0.0)
    assert orders["axle_longitudinal_N"] > 1.7  # measured 2.13
    assert orders["axle_vertical_N"] > 1.4  # measured 1.68


@pytest.mark.slow
def test_imposed_spin_with_the_located_touch_down_converges_faster():
    """The imposed-spin smooth-bump series again, with the located touch-down (``edge="located"``) in the
    steady solver (R_e and the steady start, docs/MODEL.md 9.4) and in the transient's conveyor (9.5).
    Measured F_x order 1.86 (refine 1-2-4; largest differences 100.2, 27.7 N) against 0.74 with "node" (first
    test) and 1.38 with the located touch-down in the steady solver only (the transient's at one slot); F_z 1.71
    (203.9, 62.2 N; "node" 1.71)."""
    orders = _bump_orders("BDF2, located", edge="located")
    assert orders["axle_longitudinal_N"] > 1.55  # measured 1.86 (above both 0.74 and 1.38)
    assert orders["axle_vertical_N"] > 1.4  # measured 1.71
