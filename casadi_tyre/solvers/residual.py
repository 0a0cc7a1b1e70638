"""The string sidewall's part of the static correction in the static NLP (docs/MODEL.md 2.3).

The residual flexibility G_r is exact for strings linearised about the inflated state. The strings'
nonlinear remainder R = S - S_lin (S_lin: their second-order expansion there) acts on the kept field
everywhere and, at the window nodes, on the residual displacement y as well: the NLP adds
sum_window [R(u_k + y) - R(u_k)], whose y-gradient (the remainder force) the residual flexibility then
carries besides the tread forces. The window data are a static NLP window's (``Window`` of ``solvers/window.py``, built by
``solvers/static_nlp.py``): ``T``, ``z_offset``, ``V_r`` and the strings' reference ``s_ref``
(:meth:`StaticCorrection.string_reference`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from ..model.tyre import TyreModel


def string_window(model: "TyreModel", w, d, belt: ca.MX) -> tuple[ca.MX, ca.MX]:
    """[u_r; u_theta] (2 x n) of the window nodes from the kept modes (with the cut modes' inflated
    offset) and from the residual flexibility, for the NLP's belt variables [eta; a]."""
    m, n = model.basis.n_modes, w.n
    kept = ca.reshape(ca.mtimes(d["T"], belt[:m]) + d["z_offset"], n, 3).T
    residual = ca.reshape(ca.mtimes(d["V_r"], belt[m:]), n, 3).T
    return kept[0:2, :], residual[0:2, :]


def string_remainder(model: "TyreModel", w, d, belt: ca.MX) -> ca.MX:
    """sum over the window of R(u_k + y) - R(u_k) (J), R = S - S_lin, for the NLP's belt variables."""
    u_k, y = string_window(model, w, d, belt)
    ref = d["s_ref"]
    string = model.mapped(model.string, w.n)
    du = u_k - ref[0:2, :]
    H_rr, H_rt, H_tt = ref[4, :], ref[5, :], ref[6, :]
    Hy_r, Hy_t = H_rr * y[0, :] + H_rt * y[1, :], H_rt * y[0, :] + H_tt * y[1, :]
    # S_lin(u_k + y) - S_lin(u_k) = g0 . y + y^T H0 (u_k - u0) + 1/2 y^T H0 y
    linear = ca.sum2(ref[2, :] * y[0, :] + ref[3, :] * y[1, :] + Hy_r * (du[0, :] + 0.5 * y[0, :])
                     + Hy_t * (du[1, :] + 0.5 * y[1, :]))
    return ca.sum2(string(u_k + y, d["p"])[0]) - ca.sum2(string(u_k, d["p"])[0]) - linear


def remainder_force(model: "TyreModel", w, belt: np.ndarray) -> np.ndarray:
    """The strings' remainder force at the window nodes (2 x n, N), -(dS/du - dS_lin/du) at u_k + y:
    the y-gradient of :func:`string_remainder` at a solution (numeric belt variables)."""
    u_k = w.states(np.r_[belt[:-w.n_residual], np.zeros(w.n_residual)])[:2]
    y = (w.V_r @ belt[-w.n_residual:]).reshape(3, -1)[:2]
    ref = model.correction.string_reference(w.nodes)
    grad_full = -np.asarray(model.mapped(model.string, w.n)(u_k + y, model.p)[1])  # dS/du at u_k + y
    H_rr, H_rt, H_tt = ref[4], ref[5], ref[6]
    u = u_k + y - ref[0:2]
    grad_lin = ref[2:4] + np.array([H_rr * u[0] + H_rt * u[1], H_rt * u[0] + H_tt * u[1]])
    return -(grad_full - grad_lin)


__all__ = ["remainder_force", "string_remainder", "string_window"]
