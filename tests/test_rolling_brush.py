"""Small-slip longitudinal slip stiffness of the rolling ring against the brush model, and why they differ
(issue 11; docs/MODEL.md 9.4, ROLLING.md 4).

Brush (rigid carcass, Pacejka 3.2): C = c_px L^2 / 2 + c_tread_t b V L with c_px = k_tread_t b per unit
contact length and L the contact length. The ring's ratio C / C_brush is predicted as a product of
three independent pieces:

- element density R / R_e (closed form): the model's tread is k_tread per unit area of the belt *centreline*
  (an element has the area b R dtheta), but on the road the stuck tips are spaced by R_e dtheta (they
  move with the road at V = Omega R_e): per unit contact length the tread is c_px R / R_e;
- carcass compliance in series (a linear integral equation with the belt's quasi-static compliance at the
  contact, written out here: modal stiffness plus the contact elements' normal springs, no rolling
  solver): the base of each element moves by u(x) = sum_j G(x, x_j) f_j, so the element deflection is
  delta(s) = sigma s - [u(x) - u(front)]. Closed form for an extensible belt (a bar of membrane stiffness K
  carrying -F/2 ahead of and +F/2 behind the contact): 1 - c_px L^2 / (6 K), for a damped tread too;
- sliding at the rear edge of the free-rolling contact (damped tread): those elements carry mu F_y, not
  stiffness; counted as carrying none, this bounds the ratio from below.
"""

import math

import numpy as np
import pytest

from casadi_tyre import Tyre
from casadi_tyre.solvers.rolling import _Grid

D, V, REFINE, H = 0.02, 10.0, 8, 1e-3


def contact_length(r):
    """Contact length of a sampled contact: the spread of the points in contact plus one spacing (each
    point stands for one element; the edges lie between the last point in and the first point out)."""
    x = np.sort(r.x_m[r.in_contact])
    return x[-1] - x[0] + np.median(np.diff(x))


def brush_stiffness(p, L):
    return p.k_tread_t * p.b * L**2 / 2 + p.c_tread_t * p.b * V * L


def series_prediction(tyre, r, refine, sliding_free: bool):
    """C (N) from the brush kinematics with the model's elements (area b R dtheta, spacing on the road the
    contact points' x) and its belt's quasi-static compliance at the contact in series; the elements
    sliding at free rolling carry no stiffness if ``sliding_free``. Returns (C_rigid, C_flexible)."""
    model, p = tyre.model, tyre.params
    g = _Grid(model, r.solver["window_half_nodes"], refine)
    c = r.in_contact
    theta, m = g.theta[c], model.basis.n_modes
    u_r, u_t, beta = g.Tz.reshape(3, g.J, m)[:, c]
    tip_t = u_t + p.l_tread * beta
    P_x = np.sin(theta)[:, None] * u_r + np.cos(theta)[:, None] * tip_t  # tip displacement along x / eta
    P_y = -np.cos(theta)[:, None] * u_r + np.sin(theta)[:, None] * tip_t
    area = p.b * p.R * 2 * math.pi / (p.n_nodes * refine)
    K = np.diag(model.basis.stiffness) + p.k_tread_r * area * P_y.T @ P_y  # belt + contact normal springs
    G = P_x @ np.linalg.solve(K, P_x.T)  # m/N: tip x displacement per tip x force
    x = r.x_m[c]
    dx = np.median(-np.diff(x))
    n = x.size
    s = x[0] - x + dx / 2  # distance from the leading edge
    active = np.ones(n) if not sliding_free else (r.state[c] != "slip").astype(float)
    rate = (np.eye(n) - np.eye(n, k=-1)) * (V / dx)  # d/dt along the element path (upwind)
    Fm = active[:, None] * (p.k_tread_t * area * np.eye(n) + p.c_tread_t * area * rate)
    B = G - G[0][None, :]  # u(x) - u(front)
    rigid = float(np.sum(Fm @ s))
    flexible = float(np.sum(Fm @ np.linalg.solve(np.eye(n) + B @ Fm, s)))
    return rigid, flexible


def slip_stiffness(tyre, refine):
    r0 = tyre.run_rolling(D, V, refine=refine)
    plus, minus = (tyre.run_rolling(D, V, slip=k, refine=refine).longitudinal_force_N for k in (H, -H))
    return r0, (plus - minus) / (2 * H)


@pytest.mark.parametrize("damped", [True, False])
def test_slip_stiffness_against_the_brush_model(damped):
    """C_Fk = dF_x/dK at free rolling (secant over K = +-0.001) against the brush model (1000 Hz model, refine 8).

    Measured: damped ratio 0.9788 (C = 2.146e5 N, L = 120.72 mm), elastic tread 0.9873 (L = 138.59 mm); at
    refine 4 / 16: 0.981 / 0.975 and 0.989 / 0.984. R / R_e = 0.9858 / 0.9818. The 1000 Hz basis keeps no
    tangential mode above n = 1, so its belt is nearly inextensible in the contact: the compliance in series
    is the bending and the tread lever only, and it stiffens slightly, x 1.0017 / 1.0037. Elastic: predicted
    0.9856 against 0.9873 (1.7e-3). Damped: two elements (1.2 mm) slide at the rear edge at free rolling;
    the prediction without them 0.9703, with them as sticking 0.9867 bracket the measured 0.9788."""
    over = {} if damped else {"c_tread_r": 0.0, "c_tread_t": 0.0}
    tyre = Tyre("tsotras2009", modes=1000.0, overrides=over)
    p = tyre.params
    r0, C = slip_stiffness(tyre, REFINE)
    brush = brush_stiffness(p, contact_length(r0))
    ratio = C / brush
    assert 0.95 < ratio < 1.0
    density = p.R / r0.effective_rolling_radius_m
    rigid, flexible = series_prediction(tyre, r0, REFINE, sliding_free=False)
    assert rigid / brush == pytest.approx(density, rel=2e-3)  # the element density alone; measured 1.2e-4 / -8.1e-4 (damped)
    if damped:
        low = series_prediction(tyre, r0, REFINE, sliding_free=True)[1] / brush
        assert (r0.state == "slip").sum() > 0 and low < ratio < flexible / brush
    else:
        assert not (r0.state == "slip").any()
        assert ratio == pytest.approx(flexible / brush, rel=5e-3)  # measured 1.7e-3
        assert ratio == pytest.approx(density, rel=1e-2)  # closed form alone; measured 5.6e-3


@pytest.mark.slow
def test_slip_stiffness_of_the_extensible_belt():
    """The complete basis (402 columns, tangential modes to n = 100) has the belt's membrane compliance: the
    slip stiffness drops by the closed form's 1 - c_px L^2/(6K) = 0.9859 (L = 139.78 mm; the carcass factor measured 0.9903). Measured (elastic
    tread, refine 8): ratio 0.9720; R / R_e = 0.9819; series prediction 0.9725 (4.6e-4; carcass factor 0.9903:
    membrane softening less the lever's stiffening); closed form R / R_e (1 - c_px L^2/(6K)) = 0.9680 (4.2e-3)."""
    tyre = Tyre("tsotras2009", modes="complete", overrides={"c_tread_r": 0.0, "c_tread_t": 0.0})
    p = tyre.params
    r0, C = slip_stiffness(tyre, REFINE)
    L = contact_length(r0)
    ratio = C / brush_stiffness(p, L)
    rigid, flexible = series_prediction(tyre, r0, REFINE, sliding_free=False)
    assert ratio == pytest.approx(flexible / brush_stiffness(p, L), rel=3e-3)
    membrane = 1 - p.k_tread_t * p.b * L**2 / (6 * p.K)
    assert ratio == pytest.approx(p.R / r0.effective_rolling_radius_m * membrane, rel=1.2e-2)
    assert flexible / rigid < 0.995  # the extensible belt softens (the 1000 Hz belt stiffens, x 1.0037)
