"""The steady rolling solver's equations on one window (docs/MODEL.md 9.4; the solver: solvers/rolling.py):
residual and Jacobian of ``_System``, assembled from the per-element kernel and the node operators."""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ..buffers import NumpyCall
from ..codegen import compile_functions
from .newton import string_kernel
from .rolling_edge import EDGE_MIN, edge_weights, extended_weight, kink_belt_column, kink_keys, kinks, touch_down, weigh_kinks

if TYPE_CHECKING:
    from ..model.tyre import TyreModel
    from .rolling import SteadyRollingSolver, _Grid


def _smin(a, b, eps):
    """Smoothed min(a, b): 1/2 (a + b - sqrt((a - b)^2 + eps^2)); exact for eps = 0."""
    return 0.5 * (a + b - ca.sqrt((a - b) ** 2 + eps**2))


def _smax(a, b, eps):
    return 0.5 * (a + b + ca.sqrt((a - b) ** 2 + eps**2))


def road_contact(F_t, F_n, gap, trial, k_e, mu, eps):
    """The tread tip's contact and Coulomb residuals in the road's (tangent, normal) axes, one copy for the
    steady and the transient kernel (docs/MODEL.md 9.3): min(F_n, k_e gap) = 0 and F_t = clip(trial, -mu F_n,
    mu F_n), ``trial`` the stick force (F_t minus the regularised slip term), both smoothed by eps."""
    return _smin(F_n, k_e * gap, eps), F_t - _smax(-mu * F_n, _smin(mu * F_n, trial, eps), eps)


class _System:
    """The steady rolling equations on one window: residual and its Jacobian, assembled from the
    per-element kernel (its 6 x 11 local Jacobian by AD) and the node operators (numpy).

    Unknowns x = [eta (m); delta_n (J); delta_t (J); Omega_z (free)]; residuals (N) = [belt (m); normal
    contact (J); Coulomb (J); drive torque / R (free)]. ``par`` = [V, Omega_z (imposed), M_target, road
    level, eps, mu]. The drive torque is the moment of the road forces about the axle,
    sum (q_x F_y - q_y F_x), the steady-state torque balance of the whole tyre (docs/MODEL.md 9.4)."""

    #: local inputs: z (3), dz (3), delta (2), delta upstream (2), delta two upstream (2), Omega_z (1),
    #: the rate's upwind weights a (3) and the force weight w (1) (both set by the edge treatment)
    N_LOCAL = 17

    def __init__(self, solver: "SteadyRollingSolver", g: "_Grid", free: bool, edge: str, coef):
        model, p = solver.model, solver.model.params
        self.model, self.grid, self.free = model, g, free
        self.m, self.J = model.basis.n_modes, g.J
        self.Tz3 = g.Tz.reshape(3, g.J, self.m)
        self.Tdz3 = g.Tdz.reshape(3, g.J, self.m)
        self.TJ = np.ascontiguousarray(self.Tz3.transpose(1, 2, 0))  # J x m x 3
        self.TTd = np.ascontiguousarray(np.concatenate([self.Tz3, self.Tdz3]).transpose(1, 0, 2))  # J x 6 x m
        # the tread rows' delta entries (element j on itself and the two upstream): Jacobian indices
        rows, cols, j, J, m = [], [], np.arange(g.J), g.J, self.m
        for a in range(2):
            for b in range(2):
                rows += [a * J + j, a * J + j[1:], a * J + j[2:]]
                cols += [b * J + j, b * J + j[1:] - 1, b * J + j[2:] - 2]
        self.band = (m + np.concatenate(rows), m + np.concatenate(cols))
        self.stiffness, self.CD, self.L = model.basis.stiffness, solver._CD, solver._L
        self.f_inflation, self.f_omega = model.inflation_load, solver._f_omega
        self.alpha, self.R = p.alpha, p.R
        area = p.b * p.ds / solver.options.refine
        k_e, r_f = p.k_tread_r * area, p.k_tread_t * area * g.dtheta

        theta, z, dz = ca.SX.sym("theta"), ca.SX.sym("z", 3), ca.SX.sym("dz", 3)
        d, dp, om = ca.SX.sym("delta", 2), ca.SX.sym("delta_up", 2), ca.SX.sym("omega_z")
        dpp = ca.SX.sym("delta_up2", 2)
        s, pp = ca.SX.sym("s", 4), ca.SX.sym("p", model.p.size)  # s = [V, level, eps, mu]
        V, level, eps, mu = s[0], s[1], s[2], s[3]
        a, wgt = ca.SX.sym("a", 3), ca.SX.sym("w")
        self.coef = np.array(coef, dtype=float)  # the scheme's upwind weights (rolling.SCHEMES)
        self.located = edge == "located"
        self.slip_located = self.located and solver.options.stick_slip == "located"  # stick/slip boundaries located
        self.lift_located = self.located and solver.options.lift_off == "located"  # the lift-off located
        self.kinked = self.slip_located or self.lift_located  # cut cells in the contact integrals
        self.held_kinks = None  # [(j, first point)] of the boundaries held in a Newton solve (None: searched)
        rate = (a[0] * d + a[1] * dp + a[2] * dpp) * (-om / g.dtheta)  # upwind along the characteristic (Omega_z < 0)
        F, Q, q, q_rate, power, E = solver.kernel(theta, z, dz, d, rate, om, pp)
        # the road (rig: flat track or drum, solvers/rolling_rig.py): gap and normal force along its normal,
        # Coulomb friction along its tangent, slip speed = the tip's ds/dt on the surface + V (the road's -V)
        rig = solver.rig
        gap = rig.coordinates(q, level)[1]
        F_t, F_n = rig.components(F, q, level)
        slip = rig.surface_rate(q, q_rate, level) + V
        normal, friction = road_contact(F_t, F_n, gap, F_t - (r_f / -om) * slip, k_e, mu, eps)
        # F_t, F_n: the stick/slip edge's forces
        out = ca.vertcat(normal, friction, wgt * Q, wgt * (q[0] * F[1] - q[1] * F[0]), F_t, F_n)
        inputs = ca.vertcat(z, dz, d, dp, dpp, om, a, wgt)
        args = [theta, z, dz, d, dp, dpp, om, a, wgt, s, pp]
        local = ca.Function("rolling_local", args, [out, ca.densify(ca.jacobian(out, inputs))])
        local_r = ca.Function("rolling_local_residual", args, [out])  # the line search's trials
        fields = ca.Function("rolling_fields", args, [wgt * F, q, q_rate, wgt * power, E, rate, slip, gap])
        tip = model.tread(theta, z, ca.SX.zeros(3), ca.SX.zeros(2), ca.SX.zeros(2), pp)[3]
        lev = ca.SX.sym("level")
        free_gap = rig.coordinates(tip, lev)[1]  # the free tip's (delta = 0) gap: the located touch-down
        free_tip = ca.Function("free_tip_gap", [theta, z, lev, pp], [free_gap, ca.densify(ca.jacobian(free_gap, z))])
        # the window kernels as generated C (compiled once per window, cached on disk), called through
        # preallocated numpy buffers (no DM conversion: ~2 ms per call before)
        maps = [f.map(g.J) for f in (local, local_r, fields, free_tip)]
        built = compile_functions(f"rolling_steady_{g.J}", maps).functions
        self.local, self.local_r, self.fields_fn, self.free_tip = (NumpyCall(built[f.name()]) for f in maps)
        self.p = model.p
        self.string = StringBelt(model) if model.string is not None else None

    def _split(self, x, par):
        m, J = self.m, self.J
        eta = x[:m]
        delta = np.vstack([x[m:m + J], x[m + J:m + 2 * J]])
        om = x[-1] if self.free else par[1]
        z = (self.grid.Tz @ eta).reshape(3, J)
        dz = (self.grid.Tdz @ eta).reshape(3, J)
        up = np.hstack([np.zeros((2, 1)), delta[:, :-1]])  # inflow: elements arrive relaxed
        up2 = np.hstack([np.zeros((2, 2)), delta[:, :-2]])
        s = np.array([par[0], par[3], par[4], par[5]])
        held = len(par) > 6 and par[6] >= 0
        a, w, edge = self.edge_coefficients(z, par[3], int(par[6]) if held else None)
        w = w.copy()
        if edge is not None:  # point j's own delta is sigma rho_j; rho_j is the upstream input of j, j + 1, j + 2
            j, sigma = edge[0], edge[1]
            rho = delta[:, j].copy() if held and par[7] else delta[:, j] / sigma
            delta[:, j] = sigma * rho
            up[:, j], up[:, j + 1] = rho, rho
            if j + 2 < J:
                up2[:, j + 2] = rho
            edge = edge + (rho,)
        args = (self.grid.theta[None, :], z, dz, delta, up, up2, np.full((1, J), om), a, w, s, self.p)
        return eta, om, args, edge

    def edge_point(self, x, par) -> int:
        """The located edge's point j at x (-1: none): where par holds it, else searched."""
        edge = self.edge_coefficients(self._z(x), par[3], None if par[6] < 0 else int(par[6]))[2]
        return -1 if edge is None else edge[0]

    def sigma(self, x, par) -> float:
        return self.edge_coefficients(self._z(x), par[3], int(par[6]))[2][1]

    def hold(self, x, par, j: int) -> np.ndarray:
        """x with delta_j replaced by the unknown rho_j = delta_j / sigma of the edge held at j (j < 0: x)."""
        if j < 0:
            return x
        x = x.copy()
        sigma = self.edge_coefficients(self._z(x), par[3], j)[2][1]
        x[[self.m + j, self.m + self.J + j]] /= max(sigma, EDGE_MIN)  # a start: sigma of a searched edge
        return x

    def release(self, x, par) -> np.ndarray:
        """x with rho_j at the held edge par[6] replaced by delta_j = sigma rho_j."""
        if par[6] < 0 or not par[7]:
            return x
        x = x.copy()
        j = int(par[6])
        x[[self.m + j, self.m + self.J + j]] *= self.sigma(x, par)
        return x

    def _z(self, x):
        return (self.grid.Tz @ x[:self.m]).reshape(3, self.J)

    def edge_coefficients(self, z, level, at: int | None = None):
        """Upwind weights a (3 x J) of the rate and force weights w (1 x J), and the located edge
        (j, sigma, d sigma / d eta, d (w_j, w_{j+1}) / d sigma, d a_{j+1,1} / d sigma) or None, searched, or
        held at point ``at`` (sigma then extrapolated beyond its interval, not clamped). The formulas:
        :func:`touch_down`, :func:`touch_down_rate`, :func:`edge_weights`, :func:`extended_weight`; the
        weights a here are those of rho_j = delta_j / sigma at point j (division-free, :meth:`_split`).

        ``edge="node"``: the scheme's weights everywhere, w = 1. ``edge="located"``: the touch-down is
        placed between the last free point j - 1 and the first point j whose free tip (delta = 0) is on or
        below the road, by linear interpolation of the free tip's gap: theta* = theta_j + sigma dtheta.
        Upstream of it the elements are relaxed (delta = 0, no force), so delta starts from 0 at theta*.
        Point j's rate is the difference from theta*, D delta/Dt = Omega delta_j / (sigma dtheta) (not over
        a whole spacing); with BDF2 point j + 1's stencil takes, in place of the relaxed delta_{j-1}, the
        linear extension of the contact's delta through 0 at theta*, delta_j (sigma - 1) / sigma (the
        stencil must not reach across the kink). The contact integrals (force and moment on the belt, the
        torque) are the midpoint rule, point j's cell [theta_j - dtheta/2, theta_j + dtheta/2] cut at theta*:
        the extra length (sigma - 1/2) dtheta is taken at the value extrapolated linearly from j and j + 1 to
        theta*, (1 + sigma) F_j - sigma F_{j+1}: w_j = 1 + (sigma - 1/2)(1 + sigma), w_{j+1} = 1 - (sigma - 1/2)
        sigma. Exact for a linear traction, and continuous when the edge passes a point (sigma 1 -> 0 at the
        next one), which the plain weight w_j = sigma + 1/2 is not (it jumps by the force's change over one
        spacing, and Newton's line search stalls on that jump). The complementarity rows are unchanged (exact)."""
        J = self.J
        a, w = np.repeat(self.coef[:, None], J, axis=1), np.ones((1, J))
        if not self.located:
            return a, w, None
        gap, dtip = self.free_tip(self.grid.theta[None, :], z, level, self.p)
        gap = np.asarray(gap).ravel()
        edge = touch_down(gap[:-1], gap[1:], at, clamp=at is None)
        if edge is None or edge[0] + 1 >= J:  # none, or at the window's end: the window grows (_window_problem)
            return a, w, None
        j, sigma, d_before, d_after = edge
        dtip = np.asarray(dtip).reshape(J, 3)
        dsigma = d_before * dtip[j - 1] @ self.Tz3[:, j - 1] + d_after * dtip[j] @ self.Tz3[:, j]
        # division-free in rho_j = delta_j / sigma (the upstream input of j, j + 1, j + 2; _split): point j's
        # rate rho_j = sigma x touch_down_rate, point j + 1's extended stencil extended_weight (first order: the
        # scheme's own weights), j + 2's two-step weight on delta_j = sigma rho_j
        a[:, j] = 0.0, 1.0, 0.0  # sigma x touch_down_rate on rho_j: D delta/Dt = Omega rho_j / dtheta
        (w[0, j], w[0, j + 1]), dw = edge_weights(sigma)
        a[1, j + 1], d_next = extended_weight(self.coef, sigma)
        if j + 2 < J:
            a[2, j + 2] = self.coef[2] * sigma
        return a, w, (j, sigma, dsigma, dw, d_next)

    def fields(self, x, par) -> tuple[list[np.ndarray], np.ndarray | None]:
        """([F, q, q_rate, power, E, rate, slip speed, gap] per window point, the stick/slip boundaries' weights
        or None). F is each element's own force (the located touch-down's cut cell weighted, as in the
        transient), a point value: the kink weights (w + dw) / w multiply it in the contact integrals only
        (forces, torque, sliding power; RollingResult.build); power carries them already."""
        args = self._split(x, par)[2]
        fields = [np.asarray(a) for a in self.fields_fn(*args)]
        weight = None
        if self.kinked:  # the stick/slip boundaries' weights on the contact integrals
            out, = self.local_r(*args)
            exact = np.r_[par[:4], 0.0, par[5:]]  # the boundaries of the exact complementarity (not par's eps)
            dw = self.kinks(out, exact)[0]
            if np.any(dw):
                weight = (args[8] + dw) / args[8]
                fields[3] = fields[3] * weight  # the damper power's integral, as in the transient
        return fields, weight

    def kinks(self, out, par):
        """The stick/slip boundaries on the unweighted forces out[6:8] (:func:`~.rolling_edge.kinks`), held at
        ``held_kinks`` or searched."""
        return kinks(out[6], out[7], par[5], par[4], self.held_kinks, self.slip_located, self.lift_located)

    def kink_keys(self, x, par, search: bool = False) -> list:
        """The stick/slip boundaries [(j, first point)] at x: held (``held_kinks``), else (or with ``search``)
        searched."""
        if self.held_kinks is not None and not search:
            return list(self.held_kinks)
        out, = self.local_r(*self._split(x, par)[2])
        return kink_keys(out[6], out[7], par[5], par[4], None, self.slip_located, self.lift_located)

    def kink_places(self, x, par) -> list:
        """s of each boundary at x (held: extrapolated beyond [0, 1])."""
        out, = self.local_r(*self._split(x, par)[2])
        return [k[5] for k in self.kinks(out, par)[1]]

    def belt_operator(self, om):
        A = np.diag(self.stiffness) + om * self.CD
        if self.L is not None:
            A = A - (1 - self.alpha) * om**2 * self.L
        return A

    def residual(self, x, par, jacobian: bool = False):
        m, J = self.m, self.J
        eta, om, args, edge = self._split(x, par)
        if jacobian:
            out, jl = self.local(*args)
        else:
            out, = self.local_r(*args)
        found = []
        if self.kinked:  # the stick/slip boundaries: weights w + dw on the contact integrals
            dw, found = self.kinks(out, par)
            if found:
                out, Qw = weigh_kinks(out, None, args[8], dw, 16)
        A = self.belt_operator(om)
        belt = A @ eta - self.f_inflation - om**2 * self.f_omega - self.grid.Tz.T @ out[2:5].ravel()
        if self.string is not None:
            f_string, H_string = self.string(eta, jacobian)
            belt = belt + f_string
        res = [belt, out[0], out[1]]
        if self.free:
            res.append(np.array([(out[5].sum() - par[2]) / self.R]))
        res = np.concatenate(res)
        if not jacobian:
            return res
        jl = np.asarray(jl).reshape(8, J, self.N_LOCAL)
        if found:  # d (w + dw) Q / d inputs at fixed dw (dw's own dependence below); d / d w stays Q
            weigh_kinks(out, jl, args[8], dw, 16)
        d_eta = (jl[:, :, :6].transpose(1, 0, 2) @ self.TTd).transpose(1, 0, 2)  # 6 x J x m: d out / d eta
        if edge is not None:  # the located touch-down moves with eta: through sigma in a and w of j, j + 1
            if not par[7]:
                raise ValueError("the located edge's Jacobian is in rho_j (par[7] = 1, _System.hold)")
            j, sigma, dsigma, dw, da1, rho = edge
            d_eta[:, j] += np.outer(jl[:, j, 6:8] @ rho + dw[0] * jl[:, j, 16], dsigma)  # delta_j = sigma rho_j
            d_eta[:, j + 1] += np.outer(dw[1] * jl[:, j + 1, 16] + da1 * jl[:, j + 1, 14], dsigma)
            if j + 2 < J:
                d_eta[:, j + 2] += np.outer(self.coef[2] * jl[:, j + 2, 15], dsigma)
            jl[:, j, 6:8] = sigma * jl[:, j, 6:8] + jl[:, j, 8:10]  # d out_j / d rho_j (own and upstream input)
            jl[:, j, 8:10] = 0.0  # point j no longer sees delta_{j-1}
        # d out_j / d delta_k: own state (k = j) and, through the upstream rate, elements j + 1 and j + 2
        d_own, d_up, d_up2 = jl[:, :, 6:8], jl[:, :, 8:10], jl[:, :, 10:12]
        n = m + 2 * J + (1 if self.free else 0)
        jac = np.zeros((n, n))  # dense: a few hundred unknowns, eta couples to everything (LU 2 ms vs superlu 7)
        jac[:m, :m] = A - self.grid.Tz.T @ d_eta[2:5].reshape(3 * J, m)
        if self.string is not None:
            jac[:m, :m] += H_string
        # belt rows, delta columns: sum_c T_c(theta_j)^T d out_{2+c, j} / d delta_k, batched over j
        TJ = self.TJ  # J x m x 3
        belt_delta = TJ @ d_own[2:5].transpose(1, 0, 2)  # J x m x 2
        belt_delta[:-1] += TJ[1:] @ d_up[2:5, 1:].transpose(1, 0, 2)
        belt_delta[:-2] += TJ[2:] @ d_up2[2:5, 2:].transpose(1, 0, 2)
        jac[:m, m:m + 2 * J] = -belt_delta.transpose(1, 2, 0).reshape(m, 2 * J)
        jac[m:m + 2 * J, :m] = d_eta[0:2].reshape(2 * J, m)
        rows, cols = self.band
        jac[rows, cols] = np.concatenate([v for a in range(2) for b in range(2)
                                          for v in (d_own[a, :, b], d_up[a, 1:, b], d_up2[a, 2:, b])])
        if self.free:
            d_delta = d_own.copy()  # of sums over elements (the torque row)
            d_delta[:, :-1] += d_up[:, 1:]
            d_delta[:, :-2] += d_up2[:, 2:]
            belt_om = self.CD @ eta - 2 * om * self.f_omega - np.einsum("cjm,cj->m", self.Tz3, jl[2:5, :, 12])
            if self.L is not None:
                belt_om -= 2 * (1 - self.alpha) * om * self.L @ eta
            jac[:m, -1] = belt_om
            jac[m:m + 2 * J, -1] = jl[0:2, :, 12].reshape(2 * J)
            jac[-1, :m] = d_eta[5].sum(0) / self.R
            jac[-1, m:m + 2 * J] = d_delta[5].T.reshape(2 * J) / self.R
            jac[-1, -1] = jl[5, :, 12].sum() / self.R
        for j, dk, points, ds_t, ds_n, _ in found:  # the weights dw move with s(F_t, F_n at three points)
            ds = sum(ds_t[i] * self._force_gradient(jl, d_eta, 6, k, n) + ds_n[i] * self._force_gradient(jl, d_eta, 7, k, n)
                     for i, k in enumerate(points))
            jac[:m] += np.outer(kink_belt_column(self.Tz3, Qw, j, dk), ds)
            if self.free:
                jac[-1] += (Qw[3, j - 1:j + 3] @ dk / self.R) * ds
        return res, jac

    def _force_gradient(self, jl, d_eta, row, k, n):
        """d F_row(point k) / d x (n) from the local Jacobian (after the touch-down's substitution of rho_j)."""
        m, J = self.m, self.J
        g = np.zeros(n)
        g[:m] = d_eta[row, k]
        for lag, cols in ((0, slice(6, 8)), (1, slice(8, 10)), (2, slice(10, 12))):
            if k - lag >= 0:
                g[[m + k - lag, m + J + k - lag]] += jl[row, k, cols]
        if self.free:
            g[-1] = jl[row, k, 12]
        return g


class StringBelt:
    """The string sidewall's pull on the belt in modal coordinates, for the rolling solvers (steady and
    transient): the static solvers' node kernel (``newton.string_kernel`` of ``sidewall.string_node``: one
    copy of the physics) at every belt node, u = (Phi_r eta, Phi_theta eta), projected on the modes.

    In the fixed frame the string at angle theta ties the material there to the rim point it is fixed to;
    the rim is rigid and axisymmetric and spins with the belt's reference, so the string sees exactly the
    space-fixed displacement u(theta, t) of the modal field, at any (also varying) spin."""

    def __init__(self, model: "TyreModel"):
        self.kernel = model.mapped(string_kernel(model), model.params.n_nodes)
        self.phi = (model.basis.phi_r, model.basis.phi_t)
        self.p = model.p

    def __call__(self, eta: np.ndarray, jacobian: bool = False):
        """(modal force -Phi^T Q_string (N), the belt residual's string term; with ``jacobian`` its
        tangent Phi^T (-dQ/du) Phi (N/m), else None). NaN outside the string's domain 0 < L < l_string."""
        Pr, Pt = self.phi
        _, grad, h = (np.asarray(a) for a in self.kernel(np.vstack([Pr @ eta, Pt @ eta]), self.p))
        force = Pr.T @ grad[0] + Pt.T @ grad[1]
        if not jacobian:
            return force, None
        rr, rt, tt = h[0][:, None], h[1][:, None], h[2][:, None]
        return force, Pr.T @ (rr * Pr + rt * Pt) + Pt.T @ (rt * Pr + tt * Pt)
