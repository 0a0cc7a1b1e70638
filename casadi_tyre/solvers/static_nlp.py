"""The static equilibrium NLPs for IPOPT (MODEL.md section 6): one per window, built from the model's
CasADi kernels with its exact Hessian, once per model structure and settings (every number that
depends on the parameters is a runtime input).

Belt parametrisation (the physics is the same model kernels either way):
- linear sidewall: the ring is linear, so its modal coordinates are condensed exactly onto the window
  (flexibility G = T K^-1 T^T of the window node states, eigen-basis with eigenvalues above 1e-13 of
  the largest; the dropped directions cost > 1e13 times more energy per unit than the kept ones);
- string sidewall: the strings act at every node, so the NLP keeps all modal coordinates.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..lru import LRUDict, freeze
from ..model.belt import node_displacements, ring_potential
from ..model.symbols import N_P
from ..model.tyre import TyreModel
from . import exact
from .gram import TrigGram
from .options import StaticOptions
from .residual import string_remainder, string_window
from .window import Window

#: IPOPT settings (measured on the 10-50 mm cases): bounds are hard (no relaxation), the start point is
#: moved only 1e-6 inside its bounds (tip variables are mm-scale; the default 1e-2 m start compresses
#: every tread element by a centimetre and sends the string NLP out of its domain), complementarity
#: to 1e-12 N*m; monotone barrier from 1e-4 took the fewest iterations.
IPOPT_DEFAULTS = {
    "sb": "yes",
    "bound_relax_factor": 0.0,
    "honor_original_bounds": "yes",
    "bound_push": 1e-6,
    "bound_frac": 1e-6,
    "mu_strategy": "monotone",
    "mu_init": 1e-4,
    "compl_inf_tol": 1e-12,
    "constr_viol_tol": 1e-12,
    "dual_inf_tol": 1e-8,
    # the string NLP's gradient carries round-off near 1e-10 (scaled): accept 1e-9 held for 2 iterations
    "acceptable_tol": 1e-9,
    "acceptable_iter": 2,
    "acceptable_compl_inf_tol": 1e-11,
    "acceptable_constr_viol_tol": 1e-11,
    "acceptable_dual_inf_tol": 1e-7,
}
#: Warm start from the previous fixed-point iterate or increment (primal and dual values).
IPOPT_WARM = {
    "warm_start_init_point": "yes",
    "warm_start_bound_push": 1e-9,
    "warm_start_bound_frac": 1e-9,
    "warm_start_mult_bound_push": 1e-9,
    "mu_init": 1e-7,
}
#: Built NLPs by (model structure, window, friction, warm start, belt size, IPOPT settings): the
#: parameters are runtime inputs, so every tyre of the same structure shares them.
_NLPS = LRUDict(32)
#: Gram assembly structures by the harmonic orders of the basis columns (the slow part to build).
_GRAMS = LRUDict(4)
GRAM_PAIRS = [(0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2)]


def gram(basis) -> TrigGram:
    orders = tuple(m.n for m, _ in basis.columns)
    return _GRAMS.get_or_build((orders, basis.params.n_nodes), lambda: TrigGram.of(basis, GRAM_PAIRS))


#: A failed solve is tried once more with IPOPT's adaptive barrier (reported in the status). Measured
#: (identification work, issue 13): a 120-node tyre (b = 0.205 m, R = 0.3029 m, d = 3.57 mm) where the
#: monotone barrier from 1e-4 hit its 500-iteration limit; the adaptive one converged in 10 iterations
#: to the same load within 3e-11. A change of R in the 12th digit made the default converge too: the
#: default start/barrier pair is fast but not robust everywhere.
IPOPT_FALLBACK = {"mu_strategy": "adaptive"}


class IpoptNLP:
    """The static NLPs of one :class:`TyreModel` (IPOPT settings from its :class:`StaticOptions`)."""

    def __init__(self, model: TyreModel, options: StaticOptions):
        self.model, self.options = model, options
        self._kernels: LRUDict = LRUDict(16)

    def nlp(self, w: Window, friction: bool, warm: bool = False, fallback: bool = False) -> ca.Function:
        """The NLP of window ``w``: built once per model structure and settings, for every parameter set
        (the window's numeric data is the NLP's parameter input). ``fallback``: the same NLP with
        IPOPT's adaptive barrier (:data:`IPOPT_FALLBACK`)."""
        o = self.options
        key = (self.model.structure, w.half, friction, warm, fallback, w.condensed, w.n_belt, o.tol, o.max_iter,
               o.verbose >= 2, freeze(o.ipopt))
        return _NLPS.get_or_build(key, lambda: self._build(w, friction, warm, fallback))

    def split_data(self, w: Window, data):
        """Named parts of a window's NLP data (symbolic or numeric), as :meth:`Window._data` packs them."""
        model, n = self.model, w.n
        N, m = model.params.n_nodes, model.basis.n_modes
        names, sizes = ["p", "c_ref"], [N_P, 2 * n]
        if w.condensed:
            names += ["z0", "V", "lam"]
            sizes += [3 * n, 3 * n * w.n_belt, w.n_belt]
        elif model.exact:
            more, more_sizes = exact.data_layout(model, n)
            names += more
            sizes += more_sizes
        else:
            names += ["T", "stiffness", "inflation", "gram"]
            sizes += [3 * n * m, m, m, gram(model.basis).assembly_sparsity.nnz()]
            if model.string is not None:
                names += ["phi_r", "phi_t"]
                sizes += [N * m, N * m]
            if w.correction is not None:
                names += ["z_offset", "u_offset", "V_r", "lam_r"]
                sizes += [3 * n, 2 * N, 3 * n * w.n_residual, w.n_residual]
                if model.string is not None:
                    names.append("s_ref")
                    sizes.append(7 * n)
        # slices, not one vertsplit: each function then copies only the parts it reads (the objective
        # and gradient never touch the Gram values, ~15 MB for the complete model)
        offsets = np.cumsum([0] + sizes).tolist()
        parts = {name: data[offsets[k]:offsets[k + 1]] for k, name in enumerate(names)}
        parts["c_ref"] = ca.reshape(parts["c_ref"], 2, n)
        for name, rows in (("V", 3 * n), ("T", 3 * n), ("phi_r", N), ("phi_t", N), ("V_r", 3 * n), ("u_offset", 2),
                           ("s_ref", 7)):
            if name in parts:
                parts[name] = ca.reshape(parts[name], rows, -1)
        if model.exact:
            exact.reshape_data(model, parts, n)
        elif "gram" in parts:
            parts["gram"] = ca.MX(gram(model.basis).assembly_sparsity, parts["gram"])
        return parts

    def _build(self, w: Window, friction: bool, warm: bool, fallback: bool = False) -> ca.Function:
        """The NLP of one window, with its exact Hessian assembled from per-element kernels; every
        number that depends on the parameters is a runtime input (``p`` = [friction weights; data])."""
        model, n = self.model, w.n
        N = model.params.n_nodes
        data = ca.MX.sym("data", w.data.size)
        d = self.split_data(w, data)
        belt = ca.MX.sym("belt", w.n_belt)
        dc = ca.MX.sym("dc", 2 * n)  # contact-point offsets from the inflated free tips [dX; dY]
        c = d["c_ref"] + ca.reshape(dc, n, 2).T
        theta_w = ca.DM(model.theta[w.nodes]).T
        if model.exact:
            z = None
            energy = exact.energy(model, d, belt, c, theta_w, n)
        elif w.condensed:
            z = ca.reshape(d["z0"] + ca.mtimes(d["V"], belt), n, 3).T
            energy = 0.5 * ca.sumsqr(belt / ca.sqrt(d["lam"]))
        else:
            eta = belt[:model.basis.n_modes]
            zf = ca.mtimes(d["T"], eta)
            energy = ring_potential(eta, d["stiffness"], d["inflation"])
            if w.n_residual:  # static correction: residual window states V_r a with energy 1/2 a^T Lambda_r^-1 a
                a = belt[model.basis.n_modes:]
                zf = zf + d["z_offset"] + ca.mtimes(d["V_r"], a)
                energy += 0.5 * ca.sumsqr(a / ca.sqrt(d["lam_r"]))
            z = ca.reshape(zf, n, 3).T
            if model.string is not None:
                u_all = self._all_nodes_u(d, eta) + (d["u_offset"] if w.n_residual else 0)
                energy += ca.sum2(model.mapped(model.string, N)(u_all, d["p"])[0])
                if w.n_residual:
                    energy += string_remainder(self.model, w, d, belt)
        if not model.exact:
            energy += ca.sum2(model.mapped(model.tread, n)(theta_w, z, ca.DM.zeros(3, n), c, ca.DM.zeros(2, n),
                                                           d["p"])[2])
        x, g, p = [belt, dc], [], []
        if not model.road.is_flat:
            g.append(c[1, :].T - model.road.height(c[0, :].T, 0.0))
        if friction:
            slip = ca.MX.sym("slip", 2 * n)  # [s+; s-]
            weight = ca.MX.sym("weight", n)
            energy += ca.dot(weight, slip[:n] + slip[n:])
            g.append(dc[:n] - slip[:n] + slip[n:])
            x.append(slip)
            p.append(weight)
        p.append(data)
        x, g, p = ca.vertcat(*x), ca.vertcat(*g), ca.vertcat(*p)
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.numel())
        hess = self._hessian(w, d, belt, z, c, lam_f, lam_g, x.numel())
        hess_lag = ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [hess], ["x", "p", "lam_f", "lam_g"],
                               ["hess_gamma_x_x"])
        opts = {
            "print_time": False,
            "show_eval_warnings": False,
            "calc_lam_p": False,  # multipliers of the (large) data input are never used
            "hess_lag": hess_lag,
            "ipopt": {**IPOPT_DEFAULTS, **(IPOPT_WARM if warm else {}), **(IPOPT_FALLBACK if fallback else {}),
                      "print_level": 5 if self.options.verbose >= 2 else 0,
                      "tol": self.options.tol, "max_iter": self.options.max_iter, **self.options.ipopt},
        }
        name = (f"static_{model.sidewall}{'_exact' * model.exact}_{w.half}_{int(friction)}{'_warm' * warm}"
                f"{'_fallback' * fallback}")
        return ca.nlpsol(name, "ipopt",
                         {"x": x, "f": energy, "g": g, "p": p}, opts)

    def _hessian(self, w, d, belt, z, c, lam_f, lam_g, n_x) -> ca.MX:
        """Upper triangle of the Lagrangian Hessian: belt block + tread element blocks + road curvature.

        Element Hessians (5 x 5 in [u_r, u_theta, beta, X, Y]) come from the tread kernel by AD; the
        belt block is Lambda^-1 + V^T H_zz V (linear, dense BLAS product) or K + Gram(string + tread)
        (string, via :class:`TrigGram`)."""
        model, n = self.model, w.n
        N = model.params.n_nodes
        if model.exact:
            H_bb, H_bX, H_bY, h_XX, h_XY, h_YY = exact.hessian(model, d, belt, c, ca.DM(model.theta[w.nodes]).T,
                                                               lam_f, n, w.nodes)
            return self._assemble(w, H_bb, H_bX, H_bY, h_XX, h_XY, h_YY, c, lam_g, n_x)
        He = lam_f * self._element_hessians(n)(ca.DM(model.theta[w.nodes]).T, z, c, d["p"])  # 5 x 5n
        h = {(a, b): He[a, b::5] for a in range(5) for b in range(5)}  # 1 x n rows
        if w.condensed:
            V = [d["V"][f * n:(f + 1) * n, :] for f in range(3)]
            rows = [sum(ca.mtimes(ca.diag(h[(f, g)]), V[g]) for g in range(3)) for f in range(3)]
            H_bb = ca.triu(ca.diag(lam_f / d["lam"]) + ca.mtimes(d["V"].T, ca.vertcat(*rows), "classic"))
            T = V
        else:
            tg = gram(model.basis)
            weights = [(ca.vertcat(*[h[pq] for pq in tg.pairs]), w.nodes)]
            m = model.basis.n_modes
            if model.string is not None:
                u_all = self._all_nodes_u(d, belt[:m]) + (d["u_offset"] if w.n_residual else 0)
                Hs = lam_f * self._string_hessians(N)(u_all, d["p"])  # 2 x 2N, [u_r, u_theta]
                zero = ca.MX(1, N)
                weights.append((ca.vertcat(*[Hs[a, b::2] if b < 2 else zero for a, b in tg.pairs]), np.arange(N)))
            h_a = dict(h)  # second derivatives in the residual states: tread (+ string remainder)
            if w.n_residual and model.string is not None:
                # remainder R(u_k + y) - R(u_k): d2/du_k2 = H(u_k + y) - H(u_k), d2/du_k dy = d2/dy2 = H(u_k + y) - H0
                u_k, y = string_window(self.model, w, d, belt)
                H_full = lam_f * self._string_hessians(n)(u_k + y, d["p"])
                H_kept = lam_f * self._string_hessians(n)(u_k, d["p"])
                zero = ca.MX(1, n)
                diff = H_full - H_kept
                weights.append((ca.vertcat(*[diff[a, b::2] if b < 2 else zero for a, b in tg.pairs]), w.nodes))
                ref = d["s_ref"]
                H0 = {(0, 0): ref[4, :], (0, 1): ref[5, :], (1, 0): ref[5, :], (1, 1): ref[6, :]}
                for (a, b), h0 in H0.items():
                    h_a[(a, b)] = h[(a, b)] + H_full[a, b::2] - lam_f * h0
            H_bb = ca.diag(lam_f * d["stiffness"]) + tg.expr(weights, d["gram"])
            T = [d["T"][f * n:(f + 1) * n, :] for f in range(3)]
            if w.n_residual:  # belt = [eta; a]: dense tread blocks of the residual states z_r = V_r a
                Vr = [d["V_r"][f * n:(f + 1) * n, :] for f in range(3)]
                rows = [sum(ca.mtimes(ca.diag(h_a[(f, g)]), Vr[g]) for g in range(3)) for f in range(3)]
                H_ea = sum(ca.mtimes(T[f].T, rows[f]) for f in range(3))
                H_aa = ca.triu(ca.diag(lam_f / d["lam_r"]) + sum(ca.mtimes(Vr[f].T, rows[f]) for f in range(3)))
                H_bb = ca.vertcat(ca.horzcat(H_bb, H_ea), ca.horzcat(ca.MX(w.n_residual, m), H_aa))
                T = [ca.horzcat(T[f], Vr[f]) for f in range(3)]
        H_bX = sum(ca.mtimes(T[f].T, ca.diag(h[(f, 3)])) for f in range(3))
        H_bY = sum(ca.mtimes(T[f].T, ca.diag(h[(f, 4)])) for f in range(3))
        return self._assemble(w, H_bb, H_bX, H_bY, h[(3, 3)], h[(3, 4)], h[(4, 4)], c, lam_g, n_x)

    def _assemble(self, w, H_bb, H_bX, H_bY, h_XX, h_XY, h_YY, c, lam_g, n_x) -> ca.MX:
        """Upper triangle of the Lagrangian Hessian from its belt/contact-point blocks (h_*: 1 x n
        diagonals) and the road curvature."""
        model, n = self.model, w.n
        H_XX = ca.diag(h_XX)
        if not model.road.is_flat:
            H_XX -= ca.diag(lam_g[:n] * model.road.curvature(c[0, :].T))
        top = ca.horzcat(H_bb, H_bX, H_bY)
        mid = ca.horzcat(ca.MX(n, w.n_belt), H_XX, ca.diag(h_XY))
        bot = ca.horzcat(ca.MX(n, w.n_belt + n), ca.diag(h_YY))
        H = ca.vertcat(top, mid, bot)
        extra = n_x - H.size1()
        if extra:
            H = ca.diagcat(H, ca.MX(extra, extra))
        return H

    @staticmethod
    def _all_nodes_u(d, eta: ca.MX) -> ca.MX:
        """[u_r; u_theta] (2 x N) at every node for modal amplitudes eta."""
        return node_displacements(d["phi_r"], d["phi_t"], eta)

    def _element_hessians(self, n: int) -> ca.Function:
        """Map over n elements of the 5 x 5 Hessian of the tread energy in [u_r, u_theta, beta, X, Y]."""
        key = ("tread_hessian", n)
        if key not in self._kernels:
            theta, z, c, p = ca.SX.sym("theta"), ca.SX.sym("z", 3), ca.SX.sym("c", 2), ca.SX.sym("p", N_P)
            E = self.model.tread(theta, z, ca.SX.zeros(3), c, ca.SX.zeros(2), p)[2]
            H = ca.hessian(E, ca.vertcat(z, c))[0]
            self._kernels[key] = ca.Function("tread_hessian", [theta, z, c, p], [ca.densify(H)]).map(n)
        return self._kernels[key]

    def _string_hessians(self, n: int) -> ca.Function:
        """Map over n nodes of the 2 x 2 Hessian of the string potential in [u_r, u_theta]."""
        key = ("string_hessian", n)
        if key not in self._kernels:
            u, p = ca.SX.sym("u", 2), ca.SX.sym("p", N_P)
            H = ca.hessian(self.model.string(u, p)[0], u)[0]
            self._kernels[key] = ca.Function("string_hessian", [u, p], [ca.densify(H)]).map(n)
        return self._kernels[key]
