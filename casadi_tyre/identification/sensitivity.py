"""Exact sensitivities of a frictionless static equilibrium (issue 13, item 1).

The equilibrium minimises the potential energy (MODEL.md 6) subject to no penetration. At a solution
with a strict active set (elements with F_n > 0 held on the road, the others free and carrying no
force) the implicit function theorem on the KKT conditions gives the derivatives of the solution
with respect to every continuous parameter and the deflection.

Coordinates: the complete model keeps, for every harmonic order n <= n_max, both branches of the 2x2
eigenproblem, so its displacement space is the span of {cos n theta, sin n theta} for u_r and u_theta,
n = 0..n_max, whatever the parameters are. We therefore write the ring in these fixed *harmonic*
coordinates q (u_r = a cos n theta, u_theta = b sin n theta and the sin orientation u_r = a sin n theta,
u_theta = -b cos n theta; n = 0: uniform u_r and u_theta), where its energy is closed form,
1/2 c_n [a, b] K_n(p) [a, b]^T with c_n = pi R (n >= 1) or 2 pi R (n = 0) — the modal stiffness
omega_j^2 M_j of the basis summed over the two branches. Nothing about the basis has to be
differentiated, and the result is the derivative of the model the solver solves (same kernels: the
tread and string energies are the model's own CasADi functions of p). The belt rotation
beta = (u_theta - du_r/dtheta) / R carries R explicitly.

Unknowns: q (all harmonic coordinates) and the contact-point abscissae X_c,i of the active elements
(their ordinates sit on the road, Y = level(p, d) = -(R + u_r0(p) + l_tread) + d, with u_r0 the inflated
growth, itself an implicit function of p for the string sidewall). Residual: the energy gradient in
these unknowns; its Jacobian is the reduced KKT matrix at the active set.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, field
from typing import Iterable, Sequence

import casadi as ca
import numpy as np

from ..buffers import NumpyCall
from ..errors import ParameterError
from ..lru import LRUDict
from ..model.symbols import CONTINUOUS, N_P, symbolic
from ..solvers.blas import single_threaded_blas

#: the extra "parameter": the imposed road deflection d (m); its load derivative is the tangent stiffness
DEFLECTION = "deflection"
#: names accepted by ``sensitivities=[...]``
SENSITIVITY_PARAMETERS: tuple[str, ...] = (*CONTINUOUS, DEFLECTION)
#: an active element whose normal force is below this fraction of the largest is weakly active
WEAK_FORCE_RTOL = 1e-6
#: a free element closer than this to the road (m) is weakly inactive (gap ~ 0 with zero force)
WEAK_GAP = 1e-8
#: outputs in the result's JSON names
OUTPUTS = ("vertical_load_N", "horizontal_force_N", "wheel_force_N", "contact_length_m",
           "peak_pressure_vertical_Pa", "pressure_vertical_Pa", "pressure_horizontal_Pa", "x_m",
           "u_r_m", "u_theta_m", "u_r0_m")

_KERNELS = LRUDict(8)


@dataclass
class Sensitivities:
    """d(output)/d(parameter) at one static solution (SI units: output unit per parameter unit).

    ``values[output][parameter]`` is a float or an array (profiles: one entry per contact element in
    the result's order, ``contact.in_contact_only()``; belt fields: one per node; wheel force: [X, Y]).
    ``warnings`` lists degenerate contact (strict complementarity fails there: the derivative is then
    one-sided, valid for the contact set shown); ``residual_N`` is the largest equilibrium residual of
    the solution in the harmonic coordinates (a consistency check of the formulation, ~solver tolerance).
    """

    parameters: list[str]
    values: dict[str, dict[str, object]]
    warnings: list[str] = field(default_factory=list)
    residual_N: float = 0.0
    active_nodes: list[int] = field(default_factory=list)

    def __getitem__(self, output: str) -> dict[str, object]:
        return self.values[output]

    def to_dict(self) -> dict:
        def conv(v):
            return v.tolist() if isinstance(v, np.ndarray) else float(v)
        out = {o: {p: conv(v) for p, v in d.items()} for o, d in self.values.items()}
        return out

    def matrix(self, output: str) -> np.ndarray:
        """The Jacobian of ``output`` as an array (rows: output entries, columns: ``parameters``)."""
        cols = [np.atleast_1d(np.asarray(self.values[output][p], dtype=float)) for p in self.parameters]
        return np.column_stack(cols)


def check_parameters(names: Iterable[str]) -> list[str]:
    """Validate the names of ``sensitivities=[...]``; mu and n_nodes are refused with the reason."""
    if isinstance(names, str):
        names = [n for n in names.split(",")]
    out = []
    for raw in names:
        name = str(raw).strip()
        if name == "mu":
            raise ParameterError("sensitivity to 'mu' is not defined: with friction the static equilibrium depends "
                                 "on the loading path (MODEL.md 6); sensitivities are exact for mu = 0 only, with "
                                 f"respect to {', '.join(n for n in SENSITIVITY_PARAMETERS if n != 'mu')}")
        if name == "n_nodes":
            raise ParameterError("sensitivity to 'n_nodes' is not defined: it is an integer (structural) parameter; "
                                 "valid names are the continuous parameters and 'deflection'")
        if name not in SENSITIVITY_PARAMETERS:
            raise ParameterError(f"unknown sensitivity parameter {name!r}; valid names are "
                                 f"{', '.join(n for n in SENSITIVITY_PARAMETERS if n != 'mu')}")
        if name not in out:
            out.append(name)
    if not out:
        raise ParameterError("sensitivities: give at least one parameter name, e.g. k_r,P,deflection")
    return out


# --- fixed harmonic coordinates --------------------------------------------------------------------
def harmonic_layout(n_max: int) -> list[tuple[int, str, str]]:
    """(n, field, orientation) of every harmonic coordinate: a0, b0, then per n a_cos, b_cos, a_sin, b_sin."""
    out = [(0, "a", "cos"), (0, "b", "cos")]
    for n in range(1, n_max + 1):
        out += [(n, "a", "cos"), (n, "b", "cos"), (n, "a", "sin"), (n, "b", "sin")]
    return out


def harmonic_shapes(theta: np.ndarray, n_max: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """u_r, u_theta and R*beta = u_theta - du_r/dtheta at the nodes per unit harmonic coordinate."""
    layout = harmonic_layout(n_max)
    Pr = np.zeros((theta.size, len(layout)))
    Pt, Pw = np.zeros_like(Pr), np.zeros_like(Pr)
    for k, (n, f, o) in enumerate(layout):
        c, s = np.cos(n * theta), np.sin(n * theta)
        if f == "a":
            Pr[:, k] = c if o == "cos" else s
            Pw[:, k] = -(-n * s if o == "cos" else n * c)
        else:
            Pt[:, k] = s if o == "cos" else -c
            if n == 0:
                Pt[:, k] = 1.0
            Pw[:, k] = Pt[:, k]
    return Pr, Pt, Pw


_HARMONIC_ROWS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def modal_to_harmonic(basis, eta: np.ndarray) -> np.ndarray:
    """The harmonic coordinates q of the modal amplitudes eta of the complete basis (q = S eta, S sparse:
    each column has the mode's A and B in its harmonic's two rows; the rows are kept per basis)."""
    if basis not in _HARMONIC_ROWS:
        index = {key: k for k, key in enumerate(harmonic_layout(basis.params.n_max))}
        rows, weights = [], []
        for mode, orient in basis.columns:
            o = "cos" if mode.n == 0 else orient
            rows.append((index[(mode.n, "a", o)], index[(mode.n, "b", o)]))
            weights.append((mode.A, mode.B))
        _HARMONIC_ROWS[basis] = (np.array(rows).T, np.array(weights).T, len(index))
    rows, weights, n = _HARMONIC_ROWS[basis]
    eta = np.asarray(eta, dtype=float)
    return np.bincount(rows[0], weights[0] * eta, n) + np.bincount(rows[1], weights[1] * eta, n)


def _ring_kernel(n_nodes: int, sidewall: str):
    """SX functions of (q, p): ring energy gradient (Kc q - f) and its Jacobians in q and p; inflation
    residual r(u0, p) and its derivatives."""
    p, v = symbolic(n_nodes)
    n_max = n_nodes // 4
    q = ca.SX.sym("q", 2 + 4 * n_max)
    R, D, K, N = v.R, v.D, v.K, v.N
    k_r = v.k_r if sidewall == "linear" else 0
    energy = 0
    # n = 0: breathing a0 and rotation b0, c_0 = 2 pi R
    c0 = 2 * math.pi * R
    energy += 0.5 * c0 * ((K / R**2 + k_r) * q[0] ** 2 + v.k_theta * q[1] ** 2) - v.P * v.b * 2 * math.pi * R * q[0]
    for n in range(1, n_max + 1):
        k00 = D * n**4 / R**4 + K / R**2 + N * n**2 / R**2 + k_r
        k01 = D * n**3 / R**4 + K * n / R**2 + N * n / R**2
        k11 = D * n**2 / R**4 + K * n**2 / R**2 + N * n**2 / R**2 + v.k_theta
        for o in range(2):
            a, b = q[2 + 4 * (n - 1) + 2 * o], q[3 + 4 * (n - 1) + 2 * o]
            energy += 0.5 * math.pi * R * (k00 * a * a + 2 * k01 * a * b + k11 * b * b)
    g = ca.gradient(energy, q)
    ring = ca.Function("ring", [q, p], [g, ca.jacobian(g, q), ca.jacobian(g, p)])
    return ring


def _tread_kernel(model) -> ca.Function:
    """Per active element: energy derivatives in v = [u_r, u_theta, R*beta, X_c] with Y_c = yc given."""
    p, v = symbolic(model.params.n_nodes)
    theta, zt, cx, yc = ca.SX.sym("theta"), ca.SX.sym("zt", 3), ca.SX.sym("cx"), ca.SX.sym("yc")
    z = ca.vertcat(zt[0], zt[1], zt[2] / v.R)
    out = model.tread(theta, z, ca.SX.zeros(3), ca.vertcat(cx, yc), ca.SX.zeros(2), p)
    F, E = out[0], out[2]
    x = ca.vertcat(zt, cx)
    g = ca.gradient(E, x)
    pe = ca.vertcat(p, yc)
    f = ca.Function("tread_sens", [theta, zt, cx, yc, p],
                    [g, ca.densify(ca.jacobian(g, x)), ca.densify(ca.jacobian(g, pe)), F,
                     ca.densify(ca.jacobian(F, x)), ca.densify(ca.jacobian(F, pe))])
    return f


def _string_kernel(model) -> ca.Function:
    p, _ = symbolic(model.params.n_nodes)
    u = ca.SX.sym("u", 2)
    out = model.string(u, p)
    V, Q = out[0], out[1]
    g = ca.gradient(V, u)
    return ca.Function("string_sens", [u, p], [g, ca.densify(ca.jacobian(g, u)), ca.densify(ca.jacobian(g, p)),
                                               Q, ca.densify(ca.jacobian(Q, u)), ca.densify(ca.jacobian(Q, p))])


def _inflation_kernel(model) -> ca.Function:
    """r(u0, p) = 0 of the inflated growth per unit length and its derivatives."""
    p, v = symbolic(model.params.n_nodes)
    u = ca.SX.sym("u")
    k_r = v.k_r if model.sidewall == "linear" else 0
    r = (v.K / v.R**2 + k_r) * u - v.P * v.b
    if model.string is not None:
        Qr = model.string(ca.vertcat(u, 0), p)[1][0]
        r = r - v.n_nodes * Qr / (2 * math.pi * v.R)
    return ca.Function("inflation_sens", [u, p], [r, ca.jacobian(r, u), ca.jacobian(r, p)])


def _kernels(model):
    key = (model.params.n_nodes, model.sidewall)

    def build():
        # numpy in and out through buffers (a DM -> numpy conversion of the dense ring Hessian alone cost
        # a third of the sensitivity time)
        k = {"ring": NumpyCall(_ring_kernel(model.params.n_nodes, model.sidewall)), "tread": _tread_kernel(model),
             "inflation": NumpyCall(_inflation_kernel(model)), "maps": LRUDict(16)}
        Pr, Pt, Pw = harmonic_shapes(model.theta, model.params.n_max)
        k.update(Pr=Pr, Pt=Pt, Pw=Pw)
        if model.string is not None:
            k["string"] = NumpyCall(_string_kernel(model).map(model.params.n_nodes))
        return k
    return _KERNELS.get_or_build(key, build)


def _solve_linear(H_ring: np.ndarray, Tz: list, Hv: np.ndarray | None, B: np.ndarray) -> np.ndarray:
    """X with H X = B for the linear sidewall's IFT matrix H = [[A + sum Tz_f^T Hv_fh Tz_h, W], [W^T, D]]
    (A the ring's 2 x 2 block-diagonal Hessian, Hv the active elements' 4 x 4 Hessians in [z; X_c],
    W = sum Tz_f^T Hv_f3, D = diag Hv_33): X_c is eliminated element by element, then the reduced matrix
    A + U C U^T (U = [Tz_0^T Tz_1^T Tz_2^T], C the elements' Schur complements, rank 2 each) by the
    Woodbury form A^-1 - A^-1 U C (I + U^T A^-1 U C)^-1 U^T A^-1, which needs no C^-1."""
    nq = H_ring.shape[0]
    a, b, d = H_ring[0::2, 0::2].diagonal(), H_ring[0::2, 1::2].diagonal(), H_ring[1::2, 1::2].diagonal()
    det = a * d - b * b
    if np.any(det <= 0) or np.any(a <= 0):
        raise np.linalg.LinAlgError("ring Hessian not positive definite")

    def A_inv(X):  # X: nq x k
        x0, x1 = X[0::2], X[1::2]
        out = np.empty_like(X)
        out[0::2] = (d[:, None] * x0 - b[:, None] * x1) / det[:, None]
        out[1::2] = (a[:, None] * x1 - b[:, None] * x0) / det[:, None]
        return out

    if Hv is None:
        return A_inv(B)
    na = Hv.shape[0]
    Dc = Hv[:, 3, 3]
    if np.any(Dc <= 0):
        raise np.linalg.LinAlgError("contact-point Hessian not positive")
    w = Hv[:, :3, 3] / Dc[:, None]  # na x 3
    Bq, Bc = B[:nq], B[nq:]
    rhs = Bq - sum(Tz[f].T @ (w[:, f, None] * Bc) for f in range(3))
    U = np.hstack([Tz[f].T for f in range(3)])  # nq x 3na
    C = np.zeros((3 * na, 3 * na))
    idx = np.arange(na)
    for f in range(3):
        for h in range(3):
            C[f * na + idx, h * na + idx] = Hv[:, f, h] - Hv[:, f, 3] * Hv[:, 3, h] / Dc
    AiU = A_inv(U)
    Air = A_inv(rhs)
    cap = np.eye(3 * na) + U.T @ AiU @ C
    dq = Air - AiU @ (C @ np.linalg.solve(cap, U.T @ Air))
    dc = (Bc - sum(Hv[:, 3, f, None] * (Tz[f] @ dq) for f in range(3))) / Dc[:, None]
    return np.vstack([dq, dc])


def check_model_for_sensitivities(model, mu: float) -> None:
    """Raise ParameterError (before any solve) if sensitivities of ``model`` at ``mu`` are undefined."""
    if mu != 0:
        raise ParameterError(f"sensitivities need mu = 0 (got mu = {mu:g}): with friction the static "
                             "equilibrium depends on the loading path (MODEL.md 6) and its derivative is not "
                             "that of a single energy minimum; solve with mu=0")
    if not (model.modes is None or model.modes == "complete"):
        raise ParameterError(f"sensitivities need the complete model (modes='complete'), got modes={model.modes!r}: "
                             "a reduced selection's subspace changes with the parameters (and so does which modes a "
                             "cut-off keeps)")
    if not model.road.is_flat:
        raise ParameterError("sensitivities are implemented for the flat road only")


def static_sensitivities(model, result, parameters: Sequence[str]) -> Sensitivities:
    """Exact derivatives of ``result`` (a frictionless static solution of ``model``) with respect to
    ``parameters`` (schema names and/or ``"deflection"``)."""
    with single_threaded_blas():  # small dense algebra: threads only contend (as in the solver)
        return _sensitivities(model, result, parameters)


def _sensitivities(model, result, parameters: Sequence[str]) -> Sensitivities:
    names = check_parameters(parameters)
    check_model_for_sensitivities(model, result.mu)
    prm, ker = model.params, _kernels(model)
    N, theta = prm.n_nodes, model.theta
    Pr, Pt, Pw = ker["Pr"], ker["Pt"], ker["Pw"]
    p = model.p
    nq = Pr.shape[1]
    q = modal_to_harmonic(model.basis, result.eta)
    c = result.contact
    act = np.flatnonzero(c.in_contact)  # indices into the result's (x-sorted) element arrays
    nodes = c.node[act].astype(int)
    na = nodes.size
    ncol = N_P + 1  # [p; d]

    # inflated growth and road level as functions of (p, d)
    u0 = model.inflated.u_r0
    _, r_u, r_p = (np.asarray(x, dtype=float) for x in ker["inflation"](u0, p))
    du0 = np.r_[-r_p.ravel() / float(r_u.ravel()[0]), 0.0]
    dlevel = -du0
    dlevel[CONTINUOUS.index("R")] -= 1.0
    dlevel[CONTINUOUS.index("l_tread")] -= 1.0
    dlevel[N_P] = 1.0
    level = model.road_level(result.deflection_m)

    # ring
    g_ring, H_ring, B_ring = (np.asarray(x, dtype=float) for x in ker["ring"](q, p))
    # linear sidewall: the ring Hessian is 2 x 2 block-diagonal in the harmonic coordinates and the tread
    # a low-rank update on the contact elements, so the IFT system is solved by Woodbury (_solve_linear);
    # the string's Hessian couples every harmonic: dense assembly and solve
    dense = model.string is not None
    H = np.zeros((nq + na, nq + na)) if dense else None
    B = np.zeros((nq + na, ncol))
    res = np.zeros(nq + na)
    if dense:
        H[:nq, :nq] = H_ring
    B[:nq, :N_P] = B_ring
    res[:nq] = g_ring.ravel()
    u_r, u_t = Pr @ q, Pt @ q
    string_out = None
    if model.string is not None:
        gs, Hs, Bs, Qs, JQu, JQp = (np.asarray(x, dtype=float) for x in ker["string"](np.vstack([u_r, u_t]), p))
        string_out = (Qs, JQu, JQp)
        res[:nq] += Pr.T @ gs[0] + Pt.T @ gs[1]
        Hrr, Hrt, Htt = Hs[0, 0::2], Hs[0, 1::2], Hs[1, 1::2]
        PrH = Pr.T * Hrr + Pt.T * Hrt
        PtH = Pr.T * Hrt + Pt.T * Htt
        H[:nq, :nq] += PrH @ Pr + PtH @ Pt
        B[:nq, :N_P] += Pr.T @ Bs[0].reshape(N, N_P) + Pt.T @ Bs[1].reshape(N, N_P)
    # tread elements in contact
    tread = None
    if na:
        fmap = ker["maps"].get_or_build(na, lambda: NumpyCall(ker["tread"].map(na)))
        Tz = [Pr[nodes], Pt[nodes], Pw[nodes]]  # each na x nq
        zt = np.vstack([T @ q for T in Tz])
        out = [np.asarray(x, dtype=float) for x in fmap(theta[nodes][None, :], zt, c.x_m[act][None, :],
                                                        np.full((1, na), level), p)]
        g, Hv, Bv, F, JFv, JFp = out
        Hv = Hv.reshape(4, na, 4).transpose(1, 0, 2)  # element, row, col
        Bv = Bv.reshape(4, na, N_P + 1).transpose(1, 0, 2)
        JFv = JFv.reshape(2, na, 4).transpose(1, 0, 2)
        JFp = JFp.reshape(2, na, N_P + 1).transpose(1, 0, 2)
        tread = (Tz, F, JFv, JFp)
        for f in range(3):
            res[:nq] += Tz[f].T @ g[f]
            if dense:
                for h in range(3):
                    H[:nq, :nq] += (Tz[f].T * Hv[:, f, h]) @ Tz[h]
                H[:nq, nq:] += Tz[f].T * Hv[:, f, 3]
                H[nq:, :nq] += (Tz[f].T * Hv[:, 3, f]).T
        if dense:
            H[nq:, nq:] = np.diag(Hv[:, 3, 3])
        res[nq:] = g[3]
        # mixed: direct p dependence plus the road level yc(p, d)
        Bfull = Bv[:, :, :N_P]
        Byc = Bv[:, :, N_P]
        for f in range(3):
            B[:nq, :N_P] += Tz[f].T @ Bfull[:, f, :]
            B[:nq, :] += np.outer(Tz[f].T @ Byc[:, f], dlevel)
        B[nq:, :N_P] += Bfull[:, 3, :]
        B[nq:, :] += np.outer(Byc[:, 3], dlevel)
    try:
        dX = -np.linalg.solve(H, B) if dense else -_solve_linear(H_ring, tread[0] if na else [], Hv if na else None, B)
    except np.linalg.LinAlgError:
        raise ParameterError("the reduced KKT matrix of this solution is singular: the equilibrium is not "
                             "isolated (e.g. a zero-stiffness mode); sensitivities are undefined") from None
    dq, dcx = dX[:nq], dX[nq:]
    force_scale = max(float(np.max(np.abs(c.force_y_N))) if c.force_y_N.size else 0.0, 1.0)

    # --- outputs -------------------------------------------------------------------------------
    cols = {n: (CONTINUOUS.index(n) if n != DEFLECTION else N_P) for n in names}
    area = prm.b * prm.ds
    darea = np.zeros(ncol)
    darea[CONTINUOUS.index("b")] = prm.ds
    darea[CONTINUOUS.index("R")] = prm.b * 2 * math.pi / N
    n_el = c.node.size
    dFx, dFy = np.zeros((n_el, ncol)), np.zeros((n_el, ncol))
    if na:
        Tz, F, JFv, JFp = tread
        dv = np.stack([Tz[0] @ dq, Tz[1] @ dq, Tz[2] @ dq, dcx], axis=1)  # na x 4 x ncol
        JFfull = JFp[:, :, :N_P]
        dF = np.einsum("eij,ejk->eik", JFv, dv)
        dF[:, :, :N_P] += JFfull
        dF += JFp[:, :, N_P][:, :, None] * dlevel[None, None, :]
        dFx[act], dFy[act] = dF[:, 0], dF[:, 1]
    dload = dFy.sum(0)
    dhoriz = dFx.sum(0)
    # wheel force: -sum of the sidewall foundation force on the belt (model.wheel_force)
    e_r = np.array([np.sin(theta), -np.cos(theta)])
    e_t = np.array([np.cos(theta), np.sin(theta)])
    du_r, du_t = Pr @ dq, Pt @ dq
    dds = np.zeros(ncol)
    dds[CONTINUOUS.index("R")] = 2 * math.pi / N
    ik = CONTINUOUS.index("k_theta")
    dW = prm.k_theta * prm.ds * (e_t @ du_t) + np.outer(e_t @ u_t, prm.k_theta * dds)
    dW[:, ik] += prm.ds * (e_t @ u_t)
    if model.sidewall == "linear":
        ikr = CONTINUOUS.index("k_r")
        dW += prm.k_r * prm.ds * (e_r @ du_r) + np.outer(e_r @ u_r, prm.k_r * dds)
        dW[:, ikr] += prm.ds * (e_r @ u_r)
    else:
        Qs, JQu, JQp = string_out
        # dQ_a = JQ[a, u_r] du_r + JQ[a, u_t] du_t + JQp[a, p]
        dQ = []
        for a in range(2):
            Jr, Jt = JQu[a, 0::2], JQu[a, 1::2]
            dQa = Jr[:, None] * du_r + Jt[:, None] * du_t
            dQa[:, :N_P] += JQp[a].reshape(N, N_P)
            dQ.append(dQa)
        dW -= e_r @ dQ[0] + e_t @ dQ[1]
    sel = c.in_contact
    order = np.flatnonzero(sel)
    dx = np.zeros((n_el, ncol))
    if na:
        dx[act] = dcx
    pv = c.pressure_vertical_Pa
    dpv = dFy / area - np.outer(c.force_y_N / area**2, darea)
    dph = dFx / area - np.outer(c.force_x_N / area**2, darea)
    values: dict[str, dict[str, object]] = {o: {} for o in OUTPUTS}
    if na:
        i_peak = int(np.argmax(pv))
        dpeak = dpv[i_peak]
        x_act = c.x_m[sel]
        dlen = dx[order[int(np.argmax(x_act))]] - dx[order[int(np.argmin(x_act))]]
    else:
        dpeak = dlen = np.zeros(ncol)
    for name, j in cols.items():
        v = values
        v["vertical_load_N"][name] = float(dload[j])
        v["horizontal_force_N"][name] = float(dhoriz[j])
        v["wheel_force_N"][name] = dW[:, j].copy()
        v["contact_length_m"][name] = float(dlen[j])
        v["peak_pressure_vertical_Pa"][name] = float(dpeak[j])
        v["pressure_vertical_Pa"][name] = dpv[sel, j].copy()
        v["pressure_horizontal_Pa"][name] = dph[sel, j].copy()
        v["x_m"][name] = dx[sel, j].copy()
        v["u_r_m"][name] = du_r[:, j].copy()
        v["u_theta_m"][name] = du_t[:, j].copy()
        v["u_r0_m"][name] = float(du0[j])
    warn = []
    if na:
        weak = act[c.force_y_N[act] < WEAK_FORCE_RTOL * force_scale]
        if weak.size:
            warn.append(f"weakly active contact at node(s) {c.node[weak].tolist()}: F_n ~ 0 while on the road, "
                        "strict complementarity fails; derivatives hold for the contact set as solved (one-sided)")
        free = np.flatnonzero(~c.in_contact)
        near = free[c.gap_m[free] < WEAK_GAP]
        if near.size:
            warn.append(f"weakly inactive element(s) at node(s) {c.node[near].tolist()}: gap < {WEAK_GAP:g} m with "
                        "zero force, strict complementarity fails; derivatives hold for the contact set as solved "
                        "(one-sided)")
        i_sorted = np.sort(pv[sel])[::-1]
        if i_sorted.size > 1 and i_sorted[0] - i_sorted[1] <= 1e-9 * max(abs(i_sorted[0]), 1.0):
            warn.append("peak_pressure_vertical_Pa is attained at two elements (symmetric contact): its derivative "
                        "is that of one of them (the peak is not differentiable there)")
    warn.append("contact_length_m: derivative of the outermost contact points' distance at a fixed contact set; "
                "the length itself jumps by one element spacing when an element enters")
    return Sensitivities(names, values, warn, float(np.max(np.abs(res))), nodes.tolist())


__all__ = ["Sensitivities", "static_sensitivities", "check_parameters", "SENSITIVITY_PARAMETERS", "DEFLECTION"]
