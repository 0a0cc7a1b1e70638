"""The static NLP's belt with geometrically exact kinematics (``kinematics="nonlinear"``).

Like the string sidewall, the NLP keeps every kept modal coordinate eta. The potential is a sum of
per-node kernels (model/kinematics.py) of node fields that are linear in eta,

    Pi(eta, c) = sum_{all nodes} E_belt(F_i eta) [+ string V(u_i)] + sum_{window} E_tread(theta_i, F4_i eta, c_i),

so its exact Hessian is sum_i F_i^T H_i F_i plus the tread's coupling to the contact points, assembled
with the trigonometric Gram structure (:class:`~casadi_tyre.solvers.gram.TrigGram`) on the pairs of
fields that the per-node Hessians actually couple.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..lru import LRUDict
from ..model.kinematics import FIELDS, TREAD_FIELDS
from ..model.symbols import N_P
from ..model.tyre import TyreModel
from .gram import TrigGram

_GRAMS = LRUDict(4)
_KERNELS = LRUDict(16)
NF = len(FIELDS)
#: the tread Hessian's variables: the tread fields, then the contact point X, Y
NT = TREAD_FIELDS + 2


def node_potential(model: TyreModel) -> ca.Function:
    """(f, p) -> the whole belt potential at one node: exact belt terms, plus the string sidewall's
    potential of (u_r, u_theta) for the string sidewall."""
    def build():
        f, p = ca.SX.sym("f", NF), ca.SX.sym("p", N_P)
        E = model.exact_belt(f, p)[0]
        if model.string is not None:
            E += model.string(f[:2], p)[0]
        return ca.Function("exact_node", [f, p], [E], ["f", "p"], ["E"])
    return _KERNELS.get_or_build(("node", model.structure), build)


def node_hessian(model: TyreModel) -> ca.Function:
    """(f, p) -> NF x NF Hessian of :func:`node_potential`."""
    def build():
        f, p = ca.SX.sym("f", NF), ca.SX.sym("p", N_P)
        H = ca.hessian(node_potential(model)(f, p), f)[0]
        return ca.Function("exact_node_hess", [f, p], [ca.densify(H)])
    return _KERNELS.get_or_build(("node_hess", model.structure), build)


def tread_energy(model: TyreModel) -> ca.Function:
    """(theta, v, p) -> tread energy with v = [u_r, u_theta, eps, beta, X, Y]."""
    def build():
        theta, v, p = ca.SX.sym("theta"), ca.SX.sym("v", NT), ca.SX.sym("p", N_P)
        E = model.exact_tread(theta, v[:TREAD_FIELDS], v[TREAD_FIELDS:], p)[0]
        return ca.Function("exact_tread_v", [theta, v, p], [E])
    return _KERNELS.get_or_build(("tread_v", model.structure), build)


def tread_hessian(model: TyreModel) -> ca.Function:
    """(theta, v, p) -> NT x NT Hessian of :func:`tread_energy`."""
    def build():
        theta, v, p = ca.SX.sym("theta"), ca.SX.sym("v", NT), ca.SX.sym("p", N_P)
        H = ca.hessian(tread_energy(model)(theta, v, p), v)[0]
        return ca.Function("exact_tread_hess", [theta, v, p], [ca.densify(H)])
    return _KERNELS.get_or_build(("tread_hess", model.structure), build)


def field_pairs(model: TyreModel) -> list[tuple[int, int]]:
    """Field pairs (f <= g) that the node and tread Hessians couple (structural nonzeros)."""
    f, p = ca.SX.sym("f", NF), ca.SX.sym("p", N_P)
    node = ca.hessian(node_potential(model)(f, p), f)[0].sparsity()
    theta, v = ca.SX.sym("theta"), ca.SX.sym("v", NT)
    tread = ca.hessian(tread_energy(model)(theta, v, p), v)[0].sparsity()
    pairs = {(a, b) for a in range(NF) for b in range(a, NF) if node.has_nz(a, b) or node.has_nz(b, a)}
    pairs |= {(a, b) for a in range(TREAD_FIELDS) for b in range(a, TREAD_FIELDS) if tread.has_nz(a, b)}
    return sorted(pairs)


def gram(model: TyreModel) -> TrigGram:
    """Gram assembly of the exact fields for this model's basis structure (cached)."""
    orders = tuple(m.n for m, _ in model.basis.columns)
    key = (orders, model.params.n_nodes, model.sidewall)
    return _GRAMS.get_or_build(key, lambda: TrigGram(np.array(orders), model.theta, field_pairs(model)))


def gram_values(model: TyreModel) -> np.ndarray:
    """The parameter-dependent nonzeros of :func:`gram` for this model."""
    f = model.fields
    return gram(model).values(model.basis, (f.alpha, f.gamma))


def window_data(model: TyreModel, nodes: np.ndarray) -> list[np.ndarray]:
    """The exact-kinematics parts of a window's NLP data: tread-field operator at the window nodes
    (TREAD_FIELDS*n x m) and field operator at every node (NF*N x m), column-major."""
    f = model.fields
    return [f.operator(nodes, TREAD_FIELDS).ravel(order="F"), f.operator().ravel(order="F")]


def data_layout(model: TyreModel, n: int) -> tuple[list[str], list[int]]:
    """Names and sizes of :func:`window_data` and the Gram values, in order."""
    N, m = model.params.n_nodes, model.basis.n_modes
    return ["Tw", "Phi", "gram"], [TREAD_FIELDS * n * m, NF * N * m, gram(model).assembly_sparsity.nnz()]


def reshape_data(model: TyreModel, parts: dict, n: int) -> None:
    """Matrices and the sparse Gram assembly from the flat slices of :func:`data_layout` (in place)."""
    parts["Tw"] = ca.reshape(parts["Tw"], TREAD_FIELDS * n, -1)
    parts["Phi"] = ca.reshape(parts["Phi"], NF * model.params.n_nodes, -1)
    parts["gram"] = ca.MX(gram(model).assembly_sparsity, parts["gram"])


def node_fields(d: dict, eta, rows: int, key: str):
    """Fields (k x rows) of eta from the stacked operator d[key]."""
    return ca.reshape(ca.mtimes(d[key], eta), rows, -1).T


def energy(model: TyreModel, d: dict, eta, c, theta_w, n: int):
    """The NLP objective: total potential (J) of belt, sidewall and tread elements."""
    N = model.params.n_nodes
    F = node_fields(d, eta, N, "Phi")
    Fw = node_fields(d, eta, n, "Tw")
    E = ca.sum2(model.mapped(node_potential(model), N)(F, d["p"]))
    E += ca.sum2(model.mapped(tread_energy(model), n)(theta_w, ca.vertcat(Fw, c), d["p"]))
    return E


def hessian(model: TyreModel, d: dict, eta, c, theta_w, lam_f, n: int, nodes: np.ndarray) -> tuple:
    """Blocks of the objective's Hessian in (eta, X, Y): upper-triangular H_ee and H_eX, H_eY (m x n),
    and the diagonals h_XX, h_XY, h_YY (1 x n)."""
    N = model.params.n_nodes
    F = node_fields(d, eta, N, "Phi")
    Fw = node_fields(d, eta, n, "Tw")
    Hn = lam_f * model.mapped(node_hessian(model), N)(F, d["p"])  # NF x NF*N
    Ht = lam_f * model.mapped(tread_hessian(model), n)(theta_w, ca.vertcat(Fw, c), d["p"])  # NT x NT*n
    g = gram(model)
    zero_n = ca.MX(1, n)
    w_node = ca.vertcat(*[Hn[a, b::NF] for a, b in g.pairs])
    w_tread = ca.vertcat(*[Ht[a, b::NT] if b < TREAD_FIELDS else zero_n for a, b in g.pairs])
    H_ee = g.expr([(w_node, np.arange(N)), (w_tread, nodes)], d["gram"])
    T = [d["Tw"][f * n:(f + 1) * n, :] for f in range(TREAD_FIELDS)]
    X, Y = TREAD_FIELDS, TREAD_FIELDS + 1
    H_eX = sum(ca.mtimes(T[f].T, ca.diag(Ht[f, X::NT])) for f in range(TREAD_FIELDS))
    H_eY = sum(ca.mtimes(T[f].T, ca.diag(Ht[f, Y::NT])) for f in range(TREAD_FIELDS))
    return H_ee, H_eX, H_eY, Ht[X, X::NT], Ht[X, Y::NT], Ht[Y, Y::NT]


def inextensible_u_theta(u_r: np.ndarray) -> np.ndarray:
    """The tangential field (m) with u_theta' = -u_r at the nodes (zero membrane strain to first order)
    for a radial field u_r (m) on equally spaced nodes: spectrally, u_theta_k = -u_r_k / (i k); the
    uniform part of u_r (k = 0) cannot be inextensible and is left alone."""
    n = len(u_r)
    k = np.fft.fftfreq(n, 1.0 / n)
    spec = np.fft.fft(u_r)
    out = np.zeros_like(spec)
    nz = k != 0
    out[nz] = -spec[nz] / (1j * k[nz])
    return np.real(np.fft.ifft(out))


def belt_energy_terms(model: TyreModel, eta: np.ndarray) -> dict[str, float]:
    """Numeric belt potential terms (J) summed over the nodes at modal amplitudes ``eta`` (and, for
    the string sidewall, ``string``): for results and tests."""
    F = model.fields.fields(eta)
    out = model.mapped(model.exact_belt, model.params.n_nodes)(F, model.p)
    names = model.exact_belt.name_out()
    terms = {name: float(np.sum(np.asarray(out[k]))) for k, name in enumerate(names[:5])}
    if model.string is not None:
        s = model.mapped(model.string, model.params.n_nodes)(F[:2], model.p)[0]
        terms["string"] = float(np.sum(np.asarray(s)))
    return terms
