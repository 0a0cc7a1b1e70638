"""Element kernel and linear algebra of the exact friction path (:mod:`.friction_path`).

:func:`path_kernel`: one tread element on the flat road in a given state (free, stick, slip) with its
derivatives, from the model's ``tread_element`` kernel (one copy of the physics); :func:`gmres`: the
right-preconditioned GMRES used with the string sidewall; LU helpers.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
from scipy.linalg import solve_triangular
from scipy.linalg.lapack import dgetrs as _getrs

from ..buffers import MappedCall
from ..codegen import compile_functions
from ..errors import SolverError
from ..lru import LRUDict
from ..model.symbols import N_P
from ..model.tyre import TyreModel

FREE, STICK, SLIP = 0, 1, 2
#: GMRES iteration limit (string sidewall).
GMRES_MAX = 80

_KERNELS = LRUDict(8)


def path_kernel(model: TyreModel) -> ca.Function:
    """Element kernel on the flat road for the path: inputs theta, z (3), X, level, mode (0 free,
    1 stick, 2 slip), sm = sigma * mu, p. Outputs the generalised force Q (3) on the node and its
    derivatives in z (3 x 3) and level (3); Y = (F (2), X_c, gap) with dY/dz (4 x 3) and dY/dlevel (4):
    the force F, the contact point x X_c and the gap tip_y - level; the free tip (2). Stick: X_c = X;
    slip: X_c solves F_x + sm F_y = 0 (linear in X_c, one exact Newton step from X); free: F = Q = 0,
    X_c = tip x. :func:`outputs` names the rows of Y."""

    def build() -> ca.Function:
        tread = model.tread
        theta, z, X, level, mode, sm = (ca.SX.sym(n, k) for n, k in
                                        (("theta", 1), ("z", 3), ("X", 1), ("level", 1), ("mode", 1), ("sm", 1)))
        p = ca.SX.sym("p", N_P)
        z3, z2 = ca.SX.zeros(3), ca.SX.zeros(2)
        tip = tread(theta, z, z3, z2, z2, p)[3]
        F_at = tread(theta, z, z3, ca.vertcat(X, level), z2, p)[0]
        r = F_at[0] + sm * F_at[1]
        dr = ca.jacobian(r, X)
        X_slip = X - r / dr
        Xc = ca.if_else(mode == SLIP, X_slip, ca.if_else(mode == STICK, X, tip[0]))
        out = tread(theta, z, z3, ca.vertcat(Xc, level), z2, p)
        on = mode > 0
        Q = ca.if_else(on, out[1], z3)
        F = ca.if_else(on, out[0], z2)
        gap = tip[1] - level
        Y = ca.vertcat(F, Xc, gap)  # the element quantities whose rates the path's events use
        outs = [Q, ca.jacobian(Q, z), ca.jacobian(Q, level), Y, ca.jacobian(Y, z), ca.jacobian(Y, level), tip]
        return ca.Function("path_contact", [theta, z, X, level, mode, sm, p], [ca.densify(o) for o in outs],
                           ["theta", "z", "X", "level", "mode", "sm", "p"], list(OUTPUTS))

    return _KERNELS.get_or_build(("path", model.params.n_nodes), build)


#: Outputs of :func:`path_kernel`.
OUTPUTS = ("Q", "dQdz", "dQdl", "Y", "dYdz", "dYdl", "tip")


def outputs(out: list[np.ndarray]) -> dict[str, np.ndarray]:
    """The element outputs of one call of the mapped :func:`path_kernel` by name, with the rows of Y
    and its derivatives as F, dFdz, dFdl, Xc, dXdz, dXdl, gap, dgdz (views)."""
    el = dict(zip(OUTPUTS, out))
    Y, dY, dYl = el["Y"], el["dYdz"], el["dYdl"]
    el.update(F=Y[0:2], dFdz=dY[0:2], dFdl=dYl[0:2], Xc=Y[2:3], dXdz=dY[2:3], dXdl=dYl[2:3], gap=Y[3:4],
              dgdz=dY[3:4])
    return el


class PathCall(MappedCall):
    """The path kernel mapped over ``n`` elements through numpy buffers (:class:`.buffers.MappedCall`,
    as the Newton solvers' calls) with one copy a call, the outputs views of it."""

    views = True


def compiled_path_kernel(model: TyreModel) -> ca.Function:
    """:func:`path_kernel` compiled (cached on disk by :mod:`casadi_tyre.codegen`)."""
    return _KERNELS.get_or_build(("compiled", model.params.n_nodes), lambda: compile_functions(
        f"friction_path_{model.params.n_nodes}", [path_kernel(model)]).functions["path_contact"])


def lu(S):
    import scipy.linalg as sla

    return sla.lu_factor(S, check_finite=False)


def lu_solve(lu, b):
    """The solve of :func:`lu`'s factors (LAPACK getrs directly: scipy's wrapper costs more than the
    solve at these sizes)."""
    x, info = _getrs(lu[0], lu[1], b)
    return x


def gmres(matvec, precondition, b, rtol):
    """Right-preconditioned GMRES (no restart) for J x = b; returns (x, iterations). The least-squares
    problem of the Hessenberg matrix is kept triangular by Givens rotations (its residual without a solve)."""
    beta = float(np.linalg.norm(b))
    if beta == 0:
        return np.zeros_like(b), 0
    if not math.isfinite(beta):
        raise SolverError("non-finite residual in the path's linear solve (a string left its domain?)",
                          status="NonFinite", iterations=0)
    m = GMRES_MAX
    # uninitialised: only the rows / upper triangle written are read (zeroing the 80-vector bases cost
    # ~5 % of the string's friction path, measured)
    V = np.empty((m + 1, b.size))
    Z = np.empty((m, b.size))
    R = np.empty((m + 1, m))  # the Hessenberg matrix, rotated to upper triangular
    # the rotations and the rotated right-hand side as Python floats (the same IEEE operations as on
    # numpy scalars, without their overhead: measured ~10 us of ~35 per iteration)
    cs, sn = [], []
    e = [beta]
    V[0] = b / beta
    res = beta
    for k in range(m):
        Z[k] = precondition(V[k])
        w = matvec(Z[k])
        Vk = V[:k + 1]
        h = Vk @ w
        w = w - h @ Vk
        c = Vk @ w  # re-orthogonalise once
        h += c
        w = w - c @ Vk
        hn = math.sqrt(float(w @ w))
        col = h.tolist()
        col.append(hn)
        for i in range(k):
            col[i], col[i + 1] = cs[i] * col[i] + sn[i] * col[i + 1], -sn[i] * col[i] + cs[i] * col[i + 1]
        r = math.hypot(col[k], col[k + 1])
        ck, sk = (col[k] / r, col[k + 1] / r) if r else (1.0, 0.0)
        cs.append(ck)
        sn.append(sk)
        col[k], col[k + 1] = r, 0.0
        R[:k + 2, k] = col
        ek = e[k]
        e[k] = ck * ek
        e.append(-sk * ek)
        res = abs(e[k + 1])
        if res <= rtol * beta or hn == 0:
            y = solve_triangular(R[:k + 1, :k + 1], np.array(e[:k + 1]), check_finite=False)
            return Z[:k + 1].T @ y, k + 1
        V[k + 1] = w / hn
    raise SolverError(f"GMRES did not converge in {m} iterations (relative residual {res / beta:.2e})",
                      status="GMRESNotConverged", iterations=m)


def kkt_residuals(ns, w, eta, contact, in_contact, mode, sigma, mu, level) -> tuple[dict[str, float], np.ndarray]:
    """KKT and Coulomb residuals of a path end point from the original kernels (``tread_element``,
    ``string_node``): modal stationarity (relative to the force scale), penetration of free tips and
    contact points off the road (m), negative normal force, the cone max(|F_x| - mu F_y) and the slip
    law |F_x + sigma mu F_y| of slipping elements with sigma opposite to F_x (relative to the peak
    normal force). Also returns the forces F (2 x n, zero off contact) from the original kernel."""
    model = ns.model
    f = ns.map.fields(eta)
    out = ns.window(w.half).tread(w.theta, f[:, w.nodes], np.zeros((3, w.n)), contact,
                                  np.zeros((2, w.n)), model.p)
    F, Q, tip = out[0], out[1], out[3]
    F = np.where(in_contact, F, 0.0)
    Wn = np.zeros_like(f)
    Wn[:, w.nodes] = np.where(in_contact, Q, 0.0)
    stationarity = ns.stationarity(eta, f, Wn, "at the friction path's end")
    return {"stationarity": stationarity, **coulomb_residuals(F, tip, contact, in_contact, mode, sigma, mu, level)}, F


def coulomb_residuals(F, tip, contact, in_contact, mode, sigma, mu, level) -> dict[str, float]:
    """The contact part of :func:`kkt_residuals` for the original kernel's forces F (zero off contact) and
    free tips: penetration and contact points off the road (m), negative normal force, the cone and the slip
    law (relative to the peak normal force)."""
    peak = max(float(F[1].max()), 1e-30)
    slip = mode == SLIP
    law = np.abs(F[0] + sigma * mu * F[1])[slip]
    direction = (sigma[slip] * F[0][slip] > 0) | (sigma[slip] == 0)
    return {"feasibility": max(0.0, -float(np.min(np.where(in_contact, 0.0, tip[1] - level))),
                               float(np.max(np.abs(np.where(in_contact, contact[1] - level, 0.0))))),
            "normal_sign": max(0.0, -float(F[1].min())) / peak,
            "cone": max(0.0, float(np.max(np.abs(F[0]) - mu * F[1]))) / peak,
            "slip_law": (float(law.max()) / peak if law.size else 0.0) + float(direction.any())}
