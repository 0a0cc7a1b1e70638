"""Static contact equilibrium as IPOPT NLPs (MODEL.md section 6).

mu = 0: one NLP, minimum potential energy subject to no penetration; the contact complementarity
0 <= gap _|_ F_y >= 0 is in its KKT conditions (the normal force is the multiplier of the gap bound).

mu > 0: the quasi-static path: inflate, then deflect in increments. Each increment solves, by a
fixed point on the normal forces (Tresca iteration with Anderson acceleration), the NLP

    min  Pi(belt, c) + sum_i w_i (s+_i + s-_i)   s.t.  X_c,i - s+_i + s-_i = X_prev,i,  s+/- >= 0,  gap >= 0

whose KKT conditions are Coulomb's law with the frozen bound w_i = mu * F_n,i: s+ > 0 only where
F_t = -mu F_n, s- > 0 only where F_t = +mu F_n, stick (s = 0) where |F_t| <= mu F_n. At the fixed
point w_i = mu * F_n,i holds to round-off, so the increments satisfy Coulomb's law exactly.

No contact (d = 0 on a flat road: the inflated tyre just touches; or any road that no free tread tip
of the inflated tyre reaches): the inflated state is the equilibrium and is returned without an NLP,
with zero contact force, every element free and status "no contact" (0 increments, 0 iterations).

Only the nodes of a candidate window around the contact carry tread variables; the window grows
until its edges are out of contact and no node outside it penetrates the road.

Belt parametrisation (the physics is the same model kernels either way):
- linear sidewall: the ring is linear, so its modal coordinates are condensed exactly onto the window
  (flexibility G = T K^-1 T^T of the window node states, eigen-basis with eigenvalues above 1e-13 of
  the largest; the dropped directions cost > 1e13 times more energy per unit than the kept ones);
- string sidewall: the strings act at every node, so the NLP keeps all modal coordinates.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from .. import progress
from ..errors import ParameterError, SolverError
from ..lru import LRUDict, freeze
from ..model.belt import node_displacements, ring_potential
from ..model.symbols import N_P
from ..model.tread import CONTACT_GAP
from ..model.tyre import TyreModel
from ..results import SolverStats, StaticResult
from . import exact
from .blas import single_threaded_blas
from .gram import TrigGram
from .load_control import check_load, find_deflection
from .options import StaticOptions
from .residual import remainder_force, string_remainder, string_window
from .window import PathState, Window

__all__ = ["StaticOptions", "StaticSolver", "default_increments"]
#: windows and kernels kept per solver
CACHE_SIZE = 16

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


def _gram(basis) -> TrigGram:
    orders = tuple(m.n for m, _ in basis.columns)
    return _GRAMS.get_or_build((orders, basis.params.n_nodes), lambda: TrigGram.of(basis, GRAM_PAIRS))


#: A failed solve is tried once more with IPOPT's adaptive barrier (reported in the status). Measured
#: (identification work, issue 13): a 120-node tyre (b = 0.205 m, R = 0.3029 m, d = 3.57 mm) where the
#: monotone barrier from 1e-4 hit its 500-iteration limit; the adaptive one converged in 10 iterations
#: to the same load within 3e-11. A change of R in the 12th digit made the default converge too: the
#: default start/barrier pair is fast but not robust everywhere.
IPOPT_FALLBACK = {"mu_strategy": "adaptive"}
#: An element in contact sticks when it moved less than this in the last increment (m).
STICK_SLIP = 1e-10
#: Convergence of the interpolated touch-down points (m): 1e-8 m moves a tread force by ~1e-3 N, far
#: below the O(increment^2) error of the interpolation itself; the vertical load changes by 5e-9.
TOUCH_DOWN_TOL = 1e-8
#: The inflated state is the equilibrium (no NLP) when no free tip is more than this below the road (m):
#: d = 0 puts the tip of the lowest element on the road up to round-off (~1e-17 m).
NO_CONTACT_TOL = 1e-12
#: Solver status of a load case without contact (the inflated state, e.g. d = 0).
NO_CONTACT = "no contact"


class StaticSolver:
    """Builds (once per window size) and solves the static NLPs of one :class:`TyreModel`."""

    def __init__(self, model: TyreModel, options: StaticOptions | None = None):
        self.model = model
        self.options = options if options is not None else StaticOptions()
        if not isinstance(self.options, StaticOptions):
            raise ParameterError(f"options must be StaticOptions, got {type(self.options).__name__}")
        self._windows: LRUDict = LRUDict(CACHE_SIZE)
        self._kernels: LRUDict = LRUDict(CACHE_SIZE)
        self._newton = None  # the structured Newton solver (solvers/newton.py), built on first use
        self._friction_path = None  # the exact friction path (solvers/friction_path.py), built on first use

    # --- building ----------------------------------------------------------------------------
    def window(self, half: int) -> Window:
        if half not in self._windows:
            self._windows[half] = Window(self.model, half, self.options.condense, self._gram_values)
        return self._windows[half]

    @cached_property
    def _gram_values(self) -> np.ndarray | None:
        """The parameter-dependent values of the Gram assembly (all-mode NLPs only)."""
        if self.model.exact:
            return exact.gram_values(self.model)
        if self.options.condense and self.model.string is None:
            return None  # the condensed NLP needs no Gram matrix
        return _gram(self.model.basis).values(self.model.basis)

    def initial_half_width(self, deflection: float) -> int:
        return self.model.window_half_width(deflection, self.options.window_margin)

    def nlp(self, half: int, friction: bool, warm: bool = False, fallback: bool = False) -> ca.Function:
        """The NLP of a window: built once per model structure and settings, for every parameter set
        (the window's numeric data is the NLP's parameter input). ``fallback``: the same NLP with
        IPOPT's adaptive barrier (:data:`IPOPT_FALLBACK`)."""
        w, o = self.window(half), self.options
        key = (self.model.structure, half, friction, warm, fallback, w.condensed, w.n_belt, o.tol, o.max_iter,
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
            sizes += [3 * n * m, m, m, _gram(model.basis).assembly_sparsity.nnz()]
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
            parts["gram"] = ca.MX(_gram(model.basis).assembly_sparsity, parts["gram"])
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
            gram = _gram(model.basis)
            weights = [(ca.vertcat(*[h[pq] for pq in gram.pairs]), w.nodes)]
            m = model.basis.n_modes
            if model.string is not None:
                u_all = self._all_nodes_u(d, belt[:m]) + (d["u_offset"] if w.n_residual else 0)
                Hs = lam_f * self._string_hessians(N)(u_all, d["p"])  # 2 x 2N, [u_r, u_theta]
                zero = ca.MX(1, N)
                weights.append((ca.vertcat(*[Hs[a, b::2] if b < 2 else zero for a, b in gram.pairs]), np.arange(N)))
            h_a = dict(h)  # second derivatives in the residual states: tread (+ string remainder)
            if w.n_residual and model.string is not None:
                # remainder R(u_k + y) - R(u_k): d2/du_k2 = H(u_k + y) - H(u_k), d2/du_k dy = d2/dy2 = H(u_k + y) - H0
                u_k, y = string_window(self.model, w, d, belt)
                H_full = lam_f * self._string_hessians(n)(u_k + y, d["p"])
                H_kept = lam_f * self._string_hessians(n)(u_k, d["p"])
                zero = ca.MX(1, n)
                diff = H_full - H_kept
                weights.append((ca.vertcat(*[diff[a, b::2] if b < 2 else zero for a, b in gram.pairs]), w.nodes))
                ref = d["s_ref"]
                H0 = {(0, 0): ref[4, :], (0, 1): ref[5, :], (1, 0): ref[5, :], (1, 1): ref[6, :]}
                for (a, b), h0 in H0.items():
                    h_a[(a, b)] = h[(a, b)] + H_full[a, b::2] - lam_f * h0
            H_bb = ca.diag(lam_f * d["stiffness"]) + gram.expr(weights, d["gram"])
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

    # --- solving -------------------------------------------------------------------------------
    def solve(self, deflection: float, mu: float | None = None, increments: int | None = None,
              breakpoints=None) -> StaticResult:
        """Static equilibrium at road deflection ``deflection`` (m); see the module docstring.

        With friction (mu > 0), ``increments=None`` and ``method`` "auto" or "newton" follow the exact
        event-driven path (:mod:`.friction_path`) where it applies; ``increments=k`` takes k uniform
        IPOPT increments. ``breakpoints`` (internal, for comparisons): the IPOPT path's increments end
        at these deflections (m, sorted, in (0, deflection]; ``deflection`` is appended if missing)."""
        with single_threaded_blas():
            return self._solve(deflection, mu, increments, breakpoints)

    def solve_load(self, load: float, mu: float | None = None, increments: int | None = None,
                   rtol: float = 1e-8) -> StaticResult:
        """Static equilibrium at the vertical load ``load`` (N): the deflection is found by a secant on
        log F_z(log d) (:mod:`.load_control`) to ``rtol``, on the frictionless curve first; with friction the
        load path to each trial deflection is then solved. ``result.solver.extra["deflection_solves"]``."""
        F = check_load(load)
        model, mu = self.model, self.model.params.mu if mu is None else mu

        def solve(m):
            def evaluate(d):
                r = self.solve(d, m, increments)
                return r.vertical_load_N, r
            return evaluate

        text = model.max_deflection_text
        d, result, k = find_deflection(solve(0.0), F, 0.02, model.max_deflection, rtol if mu == 0 else 1e-3, text)
        if mu != 0:
            d, result, k2 = find_deflection(solve(mu), F, d, model.max_deflection, rtol, text, "frictional path solves")
            k += k2
        result.solver.extra["deflection_solves"] = k
        return result

    def _solve(self, deflection: float, mu: float | None, increments: int | None, breakpoints=None) -> StaticResult:
        model = self.model
        d = model.check_deflection(deflection)
        mu = model.params.mu if mu is None else float(mu)
        if not math.isfinite(mu) or mu < 0 or mu > 5:
            raise ParameterError(f"mu = {mu!r} is out of range; valid range is [0, 5]")
        uniform = increments is not None or breakpoints is not None
        if breakpoints is not None:
            breakpoints = _check_breakpoints(breakpoints, d)
            increments = len(breakpoints)
        if increments is None:
            increments = 1 if mu == 0 else default_increments(d)
        if int(increments) != increments or increments < 1 or increments > 1000:
            raise ParameterError(f"increments = {increments!r} is out of range; valid range is integers [1, 1000]")
        increments = int(increments)
        start = time.perf_counter()
        half = self.initial_half_width(d)
        if self._no_contact(d):
            return self._inflated_result(half, d, mu, start)
        fallback = ""
        structured = (("the friction path", self._path_result) if mu > 0 and not uniform and self._use_path(mu)
                      else ("Newton", self._newton_result) if mu == 0 and self._use_newton(mu) else None)
        if structured is not None:
            name, run = structured
            try:
                return run(half, d, mu, start)
            except SolverError as exc:
                if self.options.method == "newton":
                    raise
                fallback = f" (IPOPT after {name} failed: {exc.status})"
                if self.options.verbose:
                    print(f"  {name} failed ({exc}); solving with IPOPT", file=sys.stderr)
        while True:
            stats = _Stats()
            state = self._path(half, d, mu, increments, stats, breakpoints)
            grow = self._window_too_small(state)
            if not grow:
                break
            if half >= (model.params.n_nodes - 1) // 2:
                raise SolverError("contact reaches round the whole belt; deflection too large for the model",
                                  case=f"d = {d} m")
            half = min(int(math.ceil(1.5 * half / 4)) * 4, (model.params.n_nodes - 1) // 2)
            if self.options.verbose:
                print(f"  window too small ({grow}); growing to +-{half} nodes", file=sys.stderr)
        stats.time_s = time.perf_counter() - start
        moved = np.abs(state.slip) > STICK_SLIP
        states = np.where(~state.in_contact, "free", np.where(moved | (mu == 0), "slip", "stick"))
        solver = SolverStats(stats.status + fallback, stats.iterations, stats.time_s, stats.nlp_solves,
                             stats.fixed_point_iterations, increments if mu > 0 else 1, method="ipopt")
        return StaticResult.build(model, state.eta, state.window.nodes, state.contact, state.force, state.gap,
                                  state.in_contact, states, state.slip, d, mu, solver,
                                  complete_eta=self._complete_eta(state.window, state.eta, state.Q, state.belt))

    def _use_newton(self, mu: float) -> bool:
        """Whether this solve goes to the structured Newton solver (:mod:`.newton`): ``method="newton"``
        where it applies (else a ParameterError naming why), ``"auto"`` where it applies."""
        if self.options.method == "ipopt":
            return False
        from . import newton, newton_corrected, newton_exact  # exact kinematics; the static correction

        model = self.model
        why = (newton_exact if model.exact else newton_corrected if model.static_correction else newton).unsupported(
            model, mu)
        if why and self.options.method == "newton":
            raise ParameterError(f"method = 'newton' does not apply: {why}; use method = 'ipopt' or 'auto'")
        return not why

    def _use_path(self, mu: float) -> bool:
        """Whether a frictional solve follows the exact event-driven path (:mod:`.friction_path`):
        ``method="newton"`` where it applies (else a ParameterError naming why), ``"auto"`` where it applies."""
        if self.options.method == "ipopt":
            return False
        from . import friction_corrected, friction_path  # the corrected model's window equations

        why = (friction_corrected if self.model.static_correction else friction_path).unsupported(self.model, mu)
        if why and self.options.method == "newton":
            raise ParameterError(f"method = 'newton' (the exact friction path) does not apply: {why}; "
                                 "use method = 'ipopt' or 'auto'")
        return not why

    def _path_result(self, half: int, d: float, mu: float, start: float) -> StaticResult:
        if self._friction_path is None and self.model.static_correction:
            from .friction_corrected import CorrectedFrictionPath
            from .newton import NewtonSolver

            ns = NewtonSolver(self.model, self.options.window_margin, self.options.verbose)
            self._friction_path = CorrectedFrictionPath(ns, self, self.options.verbose)
        if self._friction_path is None:
            from .friction_path import FrictionPath

            self._newton_solver()
            self._friction_path = FrictionPath(self._newton, self.options.verbose)
        return self._friction_path.result(d, mu, half, start)

    def _newton_solver(self):
        if self._newton is None and self.model.static_correction:
            from .newton_corrected import CorrectedNewtonSolver

            self._newton = CorrectedNewtonSolver(self)
        if self._newton is None:
            from .newton import NewtonSolver
            from .newton_exact import ExactNewtonSolver

            solver = ExactNewtonSolver if self.model.exact else NewtonSolver
            self._newton = solver(self.model, self.options.window_margin, self.options.verbose)
        return self._newton

    def _newton_result(self, half: int, d: float, mu: float, start: float) -> StaticResult:
        return self._newton_solver().result(d, mu, half, start)

    def _no_contact(self, d: float) -> bool:
        """True when no free tread tip of the inflated tyre reaches below the road at deflection d
        (d = 0 on a flat road: the first touch, MODEL.md 4)."""
        model = self.model
        if "inflated_tips" not in self._kernels:
            self._kernels["inflated_tips"] = model.free_tips(model.inflated.eta)
        tips = self._kernels["inflated_tips"]
        road = np.asarray(model.road.height(ca.DM(tips[0]), model.road_level(d))).ravel()
        return bool(np.all(tips[1] - road >= -NO_CONTACT_TOL))

    def _inflated_result(self, half: int, d: float, mu: float, start: float) -> StaticResult:
        """The equilibrium without contact is the inflated state itself: no NLP, zero contact force,
        every element free, status "no contact" with zero increments and iterations."""
        model = self.model
        nodes = np.arange(-half, half + 1) % model.params.n_nodes
        eta = model.inflated.eta.copy()
        tips = model.free_tips(eta, nodes)
        road = np.asarray(model.road.height(ca.DM(tips[0]), model.road_level(d))).ravel()
        n = len(nodes)
        solver = SolverStats(NO_CONTACT, 0, time.perf_counter() - start, nlp_solves=0, fixed_point_iterations=0,
                             increments=0, method="none")
        return StaticResult.build(model, eta, nodes, tips, np.zeros((2, n)), np.maximum(tips[1] - road, 0.0),
                                  np.zeros(n, bool), np.full(n, "free"), np.zeros(n), d, mu, solver,
                                  complete_eta=self._complete_eta(self.window(half), eta, np.zeros(3 * n)))

    def _complete_eta(self, w: Window, eta: np.ndarray, Q: np.ndarray, belt: np.ndarray | None = None
                      ) -> np.ndarray | None:
        """With the static correction: the state in the complete basis (kept amplitudes and the cut
        modes' quasi-static response to the window's generalised forces Q, with the string sidewall
        plus the strings' remainder force at the window nodes); None without it."""
        if w.correction is None:
            return None
        Q = np.asarray(Q, dtype=float).reshape(3, -1).copy()
        if self.model.string is not None and belt is not None and w.n_residual:
            Q[:2] += remainder_force(self.model, w, belt)
        return self.model.correction.complete_eta(eta, Q.ravel(), w.correction)

    def _window_too_small(self, state: PathState) -> str:
        w = state.window
        edge = np.r_[0:2, w.n - 2:w.n]
        if np.any(state.in_contact[edge]):
            return "an edge element of the window is in contact"
        outside = np.setdiff1d(np.arange(self.model.params.n_nodes), w.nodes)
        if outside.size == 0:  # the window covers the whole belt (small odd n_nodes)
            return ""
        if w.correction is None:
            tips = self.model.free_tips(state.eta, outside)
        else:  # the corrected belt outside the window: kept modes and the cut modes' quasi-static response
            eta = self._complete_eta(w, state.eta, state.Q, state.belt)
            tips = self.model.correction.complete.free_tips(eta, outside)
        level = self.model.road_level(state.deflection)
        if np.any(tips[1] < np.asarray(self.model.road.height(ca.DM(tips[0]), level)).ravel() - CONTACT_GAP):
            return "a tread tip outside the window penetrates the road"
        return ""

    def _path(self, half: int, d: float, mu: float, increments: int, stats: "_Stats", breakpoints=None) -> PathState:
        model = self.model
        w = self.window(half)
        if mu == 0:
            return self._solve_nlp(w, PathState.geometric_guess(model, w, d), d, None, stats)
        state = before = PathState.inflated(model, w)
        shown = progress.bar(increments, f"static path ({model.sidewall}, +-{half} nodes)", "increments")
        for k in range(1, increments + 1):
            d_k = d * k / increments if breakpoints is None else breakpoints[k - 1]
            if k == 1:
                guess = PathState.geometric_guess(model, w, d_k, state.contact[0])
            else:  # secant predictor from the last two increments, warm-started with the last multipliers
                guess = PathState(model, w, 2 * state.belt - before.belt, 2 * state.contact - before.contact, d_k)
                guess.lam_x, guess.lam_g = state.lam_x, state.lam_g
            before, state = state, self._increment(w, state, guess, d_k, mu, stats,
                                                   f"d = {d_k:.6g} m, increment {k}/{increments}")
            shown.update(1)
        shown.close()
        return state

    def _increment(self, w, previous, guess, d_k, mu, stats, case) -> PathState:
        """One load increment: Tresca fixed point on the friction bounds w_i = mu F_n,i (Anderson-
        accelerated) and on the stick reference X_ref of the elements that touch down in it.

        X_ref is the contact point at the end of the previous increment; an element that touches down
        during the increment sticks from the point where its free tip met the road, interpolated
        linearly in its gap between the previous state (gap > 0) and the current one (gap < 0). This
        makes the path error second order in the increment (see the convergence test)."""
        opts = self.options
        level = self.model.road_level(d_k)
        x_prev = previous.contact[0]

        def targets(st: PathState) -> tuple[np.ndarray, np.ndarray]:
            """Friction bounds and stick references that the state ``st`` implies."""
            new = st.in_contact & ~previous.in_contact
            tip_gap = st.tip[1] - np.asarray(self.model.road.height(ca.DM(st.tip[0]), level)).ravel()
            frac = np.clip(previous.gap / np.maximum(previous.gap - tip_gap, 1e-300), 0.0, 1.0)
            return mu * st.normal_force * st.arc_factor, np.where(new, x_prev + frac * (st.tip[0] - x_prev), x_prev)

        bound, x_ref = targets(guess)
        history: list = []
        state = guess
        for it in range(1, opts.max_fixed_point + 1):
            trial = self._solve_nlp(w, state, d_k, (bound, x_ref), stats, case)
            target, x_target = targets(trial)
            # Only the bounds of slipping elements shape the solution; a sticking element is right as
            # soon as its true cone holds, |F_t| <= mu F_n.
            scale = max(float(np.max(target)), 1e-12)
            tol = opts.friction_tol * scale + 1e-12
            slipping = np.abs(trial.contact[0] - x_ref) > STICK_SLIP
            tangential = np.abs(trial.tangential_force)
            error = np.where(slipping, np.abs(target - bound),
                             np.maximum(tangential - mu * trial.normal_force, 0.0) * trial.arc_factor)
            change = float(np.max(error * (trial.in_contact | (bound > 0))))
            moved = float(np.max(np.abs(x_target - x_ref)))
            if opts.verbose:
                print(f"  {case}: fixed point {it}: friction error {change:.3e} N, "
                      f"touch-down shift {moved:.2e} m, {int(trial.in_contact.sum())} in contact, "
                      f"{int((slipping & trial.in_contact).sum())} slipping", file=sys.stderr)
            if change <= tol and moved <= TOUCH_DOWN_TOL:
                stats.fixed_point_iterations += it
                trial.slip = trial.contact[0] - x_ref
                return trial
            active = (target > 0) | (bound > 0)
            if history and not np.array_equal(history[-1][2], active):
                history.clear()
            history.append((bound.copy(), target.copy(), active))
            bound = _anderson(history[-opts.anderson_depth:])
            x_ref = x_target
            state = trial
        raise SolverError(
            f"friction fixed point did not converge in {opts.max_fixed_point} iterations at {case} "
            f"(last change {change:.3e} N); try more increments",
            status="FixedPointNotConverged", iterations=opts.max_fixed_point, case=case,
        )

    def _solve_nlp(self, w, state, d, friction, stats, case=None) -> PathState:
        model = self.model
        case = case or f"d = {d:.6g} m"
        warm = friction is not None and state.lam_x is not None
        solver = self.nlp(w.half, friction is not None, warm)
        n = w.n
        level = model.road_level(d)
        lbx = np.full(w.n_belt + 2 * n, -np.inf)
        ubx = np.full(w.n_belt + 2 * n, np.inf)
        lbg, ubg = [], []
        if model.road.is_flat:
            lbx[w.n_belt + n:] = level - w.c_ref[1]
        else:
            lbg.append(np.full(n, level))
            ubg.append(np.full(n, np.inf))
        x0 = np.concatenate([state.belt, state.contact[0] - w.c_ref[0], np.maximum(state.contact[1], level) - w.c_ref[1]])
        args = {}
        if friction is not None:
            bound, x_prev = friction
            sticky = bound > 0
            slip_lb, slip_ub = np.zeros(2 * n), np.where(np.r_[sticky, sticky], np.inf, 0.0)
            lbx, ubx = np.r_[lbx, slip_lb], np.r_[ubx, slip_ub]
            target = x_prev - w.c_ref[0]
            lbg.append(np.where(sticky, target, -np.inf))
            ubg.append(np.where(sticky, target, np.inf))
            ds = state.contact[0] - x_prev
            x0 = np.r_[x0, np.where(sticky, np.maximum(ds, 0), 0), np.where(sticky, np.maximum(-ds, 0), 0)]
            args["p"] = bound
        lbg = np.concatenate(lbg) if lbg else np.zeros(0)
        ubg = np.concatenate(ubg) if ubg else np.zeros(0)
        args["p"] = w.nlp_parameters(args.get("p"))
        x0 = np.clip(x0, lbx, ubx)
        if warm:
            args.update(lam_x0=state.lam_x, lam_g0=state.lam_g)
        sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **args)
        st = solver.stats()
        stats.add(st)
        if not st["success"] and not self._stalled_at_solution(st) and "mu_strategy" not in self.options.ipopt:
            if model.sidewall == "string":  # out of the model's domain is an answer, not a solver failure
                model.check_string_domain(PathState.from_solution(model, w, np.asarray(sol["x"]).ravel(), d).eta,
                                          where=f"at {case}")
            first = st["return_status"]
            solver = self.nlp(w.half, friction is not None, warm, fallback=True)
            sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **args)
            st = solver.stats()
            stats.add(st)
            stats.fallbacks += 1
            if st["success"]:
                stats.status = f"{st['return_status']} (adaptive barrier after {first})"
        if not st["success"] and self._stalled_at_solution(st):
            stats.status = f"{st['return_status']} (at an acceptable KKT point)"
        elif not st["success"]:
            if model.sidewall == "string":
                trial_eta = PathState.from_solution(model, w, np.asarray(sol["x"]).ravel(), d).eta
                model.check_string_domain(trial_eta, where=f"at {case}")
            raise SolverError(
                f"IPOPT did not converge at {case}: status {st['return_status']} after {st['iter_count']} iterations"
                + (" (also with the adaptive barrier)" if stats.fallbacks else ""),
                status=st["return_status"], iterations=st["iter_count"], case=case,
            )
        out = PathState.from_solution(model, w, np.asarray(sol["x"]).ravel(), d)
        out.lam_x, out.lam_g = np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel()
        if model.sidewall == "string":
            model.check_string_domain(out.eta, where=f"at {case}")
        return out


    def _stalled_at_solution(self, st: dict) -> bool:
        """IPOPT's "Search_Direction_Becomes_Too_Small" at a point that meets the acceptable KKT
        tolerances is a solution: the step has shrunk to round-off, so the iterate cannot improve, and
        the remaining dual infeasibility is the round-off of the gradient (it grows with the stiffness
        of the parameter set). Accepted: constraint violation <= acceptable_constr_viol_tol, barrier
        <= acceptable_compl_inf_tol and the scaled dual infeasibility <= acceptable_dual_inf_tol
        (1e-7: a residual force of at most 1e-9 of the largest starting gradient). Found by the
        property-based test: string sidewall, 9 to 40 nodes, stiff treads (scaled dual infeasibility
        3.8e-12 to 1.3e-9, barrier < 1e-14, reported as failures before). The physics checks
        (balance, no tension, Coulomb cone) hold at these points."""
        if st.get("return_status") != "Search_Direction_Becomes_Too_Small":
            return False
        opts = {**IPOPT_DEFAULTS, **self.options.ipopt}
        try:
            it = st["iterations"]
            inf_pr, inf_du, barrier = (float(it[k][-1]) for k in ("inf_pr", "inf_du", "mu"))
        except (KeyError, IndexError, TypeError, ValueError):
            return False
        return (inf_du <= opts["acceptable_dual_inf_tol"] and inf_pr <= opts["acceptable_constr_viol_tol"]
                and barrier <= opts["acceptable_compl_inf_tol"])


def _check_breakpoints(breakpoints, d: float) -> list[float]:
    """Validated IPOPT path breakpoints: finite, increasing, in (0, d]; d appended when missing."""
    try:
        b = [float(x) for x in breakpoints]
    except (TypeError, ValueError):
        raise ParameterError(f"breakpoints = {breakpoints!r} is invalid; valid values are increasing "
                             f"deflections (m) in (0, {d:g}]") from None
    b = [x for x in b if x > 0]
    if not all(math.isfinite(x) for x in b) or any(y <= x for x, y in zip(b, b[1:])) or (b and b[-1] > d * (1 + 1e-12)):
        raise ParameterError(f"breakpoints = {breakpoints!r} is out of range; valid values are increasing "
                             f"deflections (m) in (0, {d:g}]")
    if not b or b[-1] < d * (1 - 1e-12):
        b.append(d)
    else:
        b[-1] = d
    if len(b) > 1000:
        raise ParameterError(f"{len(b)} breakpoints is out of range; valid range is at most 1000")
    return b


def default_increments(deflection: float) -> int:
    """Load increments of the frictional path: one per 2.5 mm of deflection, at least 4 (see tests)."""
    return max(4, int(math.ceil(deflection / 2.5e-3)))


def _anderson(history) -> np.ndarray:
    """Anderson mixing of a fixed point x = G(x) from (x_k, G(x_k)) pairs; returns the next x >= 0."""
    xs = np.array([h[0] for h in history])
    gs = np.array([h[1] for h in history])
    if len(history) == 1:
        return np.maximum(gs[-1], 0.0)
    res = gs - xs
    dr = np.diff(res, axis=0)
    gamma, *_ = np.linalg.lstsq(dr.T, res[-1], rcond=None)
    nxt = gs[-1] - np.diff(gs, axis=0).T @ gamma
    return np.maximum(nxt, 0.0)


@dataclass
class _Stats:
    status: str = "not run"
    iterations: int = 0
    nlp_solves: int = 0
    fixed_point_iterations: int = 0
    time_s: float = 0.0
    fallbacks: int = 0  # NLP solves retried with the adaptive barrier

    def add(self, st: dict) -> None:
        self.status = st["return_status"]
        self.iterations += int(st["iter_count"])
        self.nlp_solves += 1
