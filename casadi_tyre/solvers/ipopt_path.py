"""The IPOPT path of the static problem (MODEL.md section 6).

mu = 0: one NLP, minimum potential energy subject to no penetration; the contact complementarity
0 <= gap _|_ F_y >= 0 is in its KKT conditions (the normal force is the multiplier of the gap bound).

mu > 0: the quasi-static path: inflate, then deflect in increments. Each increment solves, by a
fixed point on the normal forces (Tresca iteration with Anderson acceleration), the NLP

    min  Pi(belt, c) + sum_i w_i (s+_i + s-_i)   s.t.  X_c,i - s+_i + s-_i = X_prev,i,  s+/- >= 0,  gap >= 0

whose KKT conditions are Coulomb's law with the frozen bound w_i = mu * F_n,i: s+ > 0 only where
F_t = -mu F_n, s- > 0 only where F_t = +mu F_n, stick (s = 0) where |F_t| <= mu F_n. At the fixed
point w_i = mu * F_n,i holds to round-off, so the increments satisfy Coulomb's law exactly.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .. import progress
from ..errors import ParameterError, SolverError
from ..model.tyre import TyreModel
from .options import StaticOptions
from .static_nlp import IPOPT_DEFAULTS, IpoptNLP
from .window import PathState, Window

#: An element in contact sticks when it moved less than this in the last increment (m).
STICK_SLIP = 1e-10
#: Convergence of the interpolated touch-down points (m): 1e-8 m moves a tread force by ~1e-3 N, far
#: below the O(increment^2) error of the interpolation itself; the vertical load changes by 5e-9.
TOUCH_DOWN_TOL = 1e-8


class IpoptPath:
    """Solves the static problem of one window with IPOPT: one NLP (mu = 0) or the incremental path."""

    def __init__(self, model: TyreModel, options: StaticOptions, nlps: IpoptNLP):
        self.model, self.options, self.nlps = model, options, nlps

    def path(self, w: Window, d: float, mu: float, increments: int, stats: "Stats", breakpoints=None) -> PathState:
        """The equilibrium at deflection d: one NLP (mu = 0), else ``increments`` increments (ending at
        ``breakpoints`` when given)."""
        model = self.model
        if mu == 0:
            return self._solve_nlp(w, PathState.geometric_guess(model, w, d), d, None, stats)
        state = before = PathState.inflated(model, w)
        shown = progress.bar(increments, f"static path ({model.sidewall}, +-{w.half} nodes)", "increments")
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
        solver = self.nlps.nlp(w, friction is not None, warm)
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
            solver = self.nlps.nlp(w, friction is not None, warm, fallback=True)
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


def check_breakpoints(breakpoints, d: float) -> list[float]:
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
class Stats:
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
