"""The tread element kernels (model/tread.py, model/rolling.py) element by element, against facts written
out here in numpy from docs/MODEL.md 4 and 9.3: the Kelvin-Voigt force law in the element axes, its
energy and dissipation, the moment (lever x F) about the node, the virtual work Q = -dE/dz, the rolling
element's limit without spin (the standing element) and the rigid rotation of an undeformed ring.
"""

import math

import numpy as np
import pytest

from casadi_tyre import load_parameters
from casadi_tyre.model.rolling import rolling_tread_element
from casadi_tyre.model.symbols import bind, parameter_vector
from casadi_tyre.model.tread import tread_element

#: round-off agreement, relative to the output's scale: the hand-written closed forms measured 0 (the
#: same operations in the same order) and the rigid rotation 3.9e-16 over the random states below; a few
#: ulps allowed
RTOL = 2e-15
#: the limit without spin rebuilds delta = q - p from q ~ R: measured 3.7e-14 (eps R / |delta|)
RTOL_REBUILT = 2e-13


@pytest.fixture(scope="module")
def params():
    # damping large enough that the damper terms are comparable to the elastic ones at the rates below
    return load_parameters("tsotras2009").with_overrides(c_tread_r=4e5, c_tread_t=2e5)


@pytest.fixture(scope="module")
def kernels(params):
    p = parameter_vector(params)
    tread = tread_element(params.n_nodes)
    return bind(tread, p), bind(rolling_tread_element(params.n_nodes, tread), p)


def _axes(angle):
    """e_r and e_theta at ``angle`` from the downward vertical (MODEL.md 1), by hand."""
    return np.array([math.sin(angle), -math.cos(angle)]), np.array([math.cos(angle), math.sin(angle)])


def _coefficients(params):
    """Per-element stiffness and damping: the per-area values times b ds, ds = 2 pi R / n_nodes."""
    area = params.b * 2 * math.pi * params.R / params.n_nodes
    return (params.k_tread_r * area, params.k_tread_t * area, params.c_tread_r * area, params.c_tread_t * area)


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def _check_load(out, F, e_r, e_t, arm, l_tread):
    """The kernel's F against ``F`` and its Q against [F.e_r, F.e_theta, arm x F] by hand; the force scale."""
    scale = np.abs(F).max()
    _close(out["F"], F, scale)
    _close(out["Q"][:2], [F @ e_r, F @ e_t], scale)
    _close(out["Q"][2], _cross(arm, F), scale * l_tread)
    return scale


def _states(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng, rng.uniform(-math.pi, math.pi), rng.normal(size=3) * [3e-3, 2e-3, 0.05]


def _close(actual, expected, scale, rtol=RTOL):
    err = np.abs(np.asarray(actual, dtype=float).ravel() - np.asarray(expected, dtype=float).ravel()).max()
    assert err <= rtol * scale, (err, scale)


def _outputs(kernel, *args):
    return dict(zip(kernel.name_out(), (np.asarray(v, dtype=float).ravel() for v in kernel.call(list(args)))))


def test_standing_element_is_the_kelvin_voigt_law(params, kernels):
    """F = K_r (delta.n) n + K_t (delta.t) t + C_r (delta_dot.n) n + C_t (delta_dot.t) t with K = k b ds
    (MODEL.md 4), Q = [F.e_r, F.e_theta, (c - r) x F], E = (K_r (delta.n)^2 + K_t (delta.t)^2) / 2."""
    tread, _ = kernels
    K_r, K_t, C_r, C_t = _coefficients(params)
    for rng, theta, z in _states(6, 0):
        zdot, cdot = rng.normal(size=3) * [0.1, 0.1, 2.0], rng.normal(size=2) * 0.3
        e_r, e_t = _axes(theta)
        n, t = _axes(theta + z[2])
        r = (params.R + z[0]) * e_r + z[1] * e_t
        tip = r + params.l_tread * n
        c = tip + rng.normal(size=2) * 2e-3
        delta, delta_dot = c - tip, cdot - (zdot[0] * e_r + zdot[1] * e_t + params.l_tread * zdot[2] * t)
        F = (K_r * (delta @ n) + C_r * (delta_dot @ n)) * n + (K_t * (delta @ t) + C_t * (delta_dot @ t)) * t
        out = _outputs(tread, theta, z, zdot, c, cdot)
        scale = _check_load(out, F, e_r, e_t, c - r, params.l_tread)
        _close(out["E"], 0.5 * K_r * (delta @ n) ** 2 + 0.5 * K_t * (delta @ t) ** 2, scale * 2e-3)
        _close(out["tip"], tip, params.R)
        _close(out["normal"], n, 1.0)
        _close(out["delta"], delta, 2e-3)


def test_standing_element_passes_the_virtual_work_of_its_energy(params, kernels):
    """For the elastic part the generalised force is Q = -dE/dz (MODEL.md 4, the reason for the moment):
    central differences of the kernel's E against its Q. Measured relative error 2.6e-10 (h = 1e-7, the
    round-off of the differences); tolerance 1e-9."""
    tread, _ = kernels
    for rng, theta, z in _states(4, 1):
        c = _outputs(tread, theta, z, np.zeros(3), np.zeros(2), np.zeros(2))["tip"] + rng.normal(size=2) * 2e-3
        Q = _outputs(tread, theta, z, np.zeros(3), c, np.zeros(2))["Q"]
        grad = np.zeros(3)
        for k in range(3):
            h = 1e-7
            e = np.zeros(3)
            e[k] = h
            grad[k] = (_outputs(tread, theta, z + e, np.zeros(3), c, np.zeros(2))["E"][0]
                       - _outputs(tread, theta, z - e, np.zeros(3), c, np.zeros(2))["E"][0]) / (2 * h)
        assert np.abs(Q + grad).max() < 1e-9 * np.abs(Q).max()


def test_rolling_element_is_the_law_in_its_own_axes(params, kernels):
    """MODEL.md 9.3 by hand: F = (K_r d_n + C_r Dd_n/Dt) n + (K_t d_t + C_t Dd_t/Dt) t, q = p + d_n n + d_t t,
    Dq/Dt = v_b + l w t + (Dd_n/Dt - w d_t) n + (Dd_t/Dt + w d_n) t with w = Omega_z (1 + beta') and
    v_b = Omega_z [(u_r' - u_theta) e_r + (R + u_r + u_theta') e_theta], Q[2] = (q - r) x F,
    power = C_r (Dd_n/Dt)^2 + C_t (Dd_t/Dt)^2, E = (K_r d_n^2 + K_t d_t^2) / 2."""
    _, rolling = kernels
    K_r, K_t, C_r, C_t = _coefficients(params)
    for rng, theta, z in _states(6, 2):
        dz, d, rate = rng.normal(size=3) * [1e-2, 1e-2, 0.2], rng.normal(size=2) * 2e-3, rng.normal(size=2) * 0.3
        omega_z = rng.uniform(-100, 100)
        e_r, e_t = _axes(theta)
        n, t = _axes(theta + z[2])
        r = (params.R + z[0]) * e_r + z[1] * e_t
        w = omega_z * (1 + dz[2])
        v_b = omega_z * ((dz[0] - z[1]) * e_r + (params.R + z[0] + dz[1]) * e_t)
        q = r + params.l_tread * n + d[0] * n + d[1] * t
        q_rate = v_b + params.l_tread * w * t + (rate[0] - w * d[1]) * n + (rate[1] + w * d[0]) * t
        F = (K_r * d[0] + C_r * rate[0]) * n + (K_t * d[1] + C_t * rate[1]) * t
        out = _outputs(rolling, theta, z, dz, d, rate, omega_z)
        scale = _check_load(out, F, e_r, e_t, q - r, params.l_tread)
        _close(out["q"], q, params.R)
        _close(out["q_rate"], q_rate, np.abs(q_rate).max())
        _close(out["power"], C_r * rate[0] ** 2 + C_t * rate[1] ** 2, scale * 0.3)
        _close(out["E"], 0.5 * (K_r * d[0] ** 2 + K_t * d[1] ** 2), scale * 2e-3)


def test_rolling_element_without_spin_is_the_standing_element(params, kernels):
    """At Omega_z = 0 the co-rotational rates are the projections of d(delta)/dt, so the rolling element
    with (delta, rate) equals the standing element with its tip at c = q, moving at cdot = Dq/Dt, on a
    resting belt: same F, Q, E, and the standing element's deformation c - p is d_n n + d_t t."""
    tread, rolling = kernels
    for rng, theta, z in _states(6, 3):
        dz, d, rate = rng.normal(size=3) * [1e-2, 1e-2, 0.2], rng.normal(size=2) * 2e-3, rng.normal(size=2) * 0.3
        roll = _outputs(rolling, theta, z, dz, d, rate, 0.0)
        stand = _outputs(tread, theta, z, np.zeros(3), roll["q"], roll["q_rate"])
        scale = np.abs(roll["F"]).max()
        _close(stand["F"], roll["F"], scale, RTOL_REBUILT)
        _close(stand["Q"][:2], roll["Q"][:2], scale, RTOL_REBUILT)
        _close(stand["Q"][2], roll["Q"][2], scale * params.l_tread, RTOL_REBUILT)
        _close(stand["E"], roll["E"], scale * 2e-3, RTOL_REBUILT)
        normal = stand["normal"]
        _close(stand["delta"], d[0] * normal + d[1] * np.array([-normal[1], normal[0]]), 2e-3, RTOL_REBUILT)


def test_rolling_tip_of_a_rigidly_spinning_ring_moves_with_the_ring(params, kernels):
    """A uniformly expanded ring (u_r constant, u_theta = beta = 0, no theta-derivatives) with a frozen
    deformation (rates 0) turns rigidly: Dq/Dt = Omega_z Z x q, whatever the deformation; and F is the
    elastic force alone."""
    _, rolling = kernels
    for rng, theta, z in _states(4, 4):
        z = np.array([z[0], 0.0, 0.0])
        d, omega_z = rng.normal(size=2) * 2e-3, rng.uniform(-100, 100)
        out = _outputs(rolling, theta, z, np.zeros(3), d, np.zeros(2), omega_z)
        q = out["q"]
        _close(out["q_rate"], omega_z * np.array([-q[1], q[0]]), abs(omega_z) * params.R)
        assert out["power"][0] == 0.0
