"""The driver of the exact friction path (:mod:`.friction_path`): the steps in d from first touch to the
target deflection, the events between them, the element switches and their cascades, the window growth
and the checked result. The equilibrium on a fixed element set (corrector, tangent, the bordered Newton
onto a predicted event) is :class:`.friction_path.FrictionPath`'s; the event functions and their
location are :mod:`.path_events`.

Events (the element's event function crosses zero; located in d by Newton/secant on the event function
with the path tangent dEta/dd = -J^-1 dR/dd, and Illinois when a step overshoots):
- touch-down (free -> stick): gap_i = tip_y,i - level; the anchor is the free tip's x there; an element
  whose friction demand at touch-down exceeds the cone (mu dF_y/dd < |dF_x/dd|) slips from the start;
- stick -> slip: mu F_y,i - |F_x,i|; sigma_i = -sign(F_x,i);
- slip -> stick: the slip rate sigma_i dX_i/dd (implicit function theorem) reaches 0; re-anchored there;
- lift-off (slip -> free): F_y,i (a sticking element whose F_y falls reaches the cone first).
Elements whose event function vanishes at the located point switch together (the symmetric pairs).

Between events the corrector is exact whatever the step (the path is smooth there); the steps only find
the events. After the path the Coulomb/KKT conditions are checked with the original tread kernel
(:func:`.friction_kernels.kkt_residuals`); an answer that fails is never returned
(:class:`SolverError`; ``method="auto"`` then solves the uniform IPOPT path).
"""

from __future__ import annotations

import sys
import time
from typing import TYPE_CHECKING

import numpy as np

from ..errors import SolverError
from ..results import SolverStats, StaticResult
from .friction_kernels import FREE, SLIP, STICK, kkt_residuals
from .path_events import FORCE_RTOL, GAP_TOL, locate
from .window import grown_half

if TYPE_CHECKING:
    from .friction_path import _Point, _Win

#: Largest path step as a fraction of the target deflection (events are predicted from the tangent;
#: the bound only keeps a slip-rate sign change, predicted by secant, from hiding inside a step).
MAX_STEP_FRACTION = 0.125
MAX_STEPS = 20000
#: Accepted residuals of the returned point (relative to the force scale / peak normal force).
KKT_RTOL = 1e-9
STATUS = "Path_Converged"


class PathDriver:
    """Mixin of :class:`.friction_path.FrictionPath`: the path in d, its events and its result."""

    # --- the path ----------------------------------------------------------------------------------
    def solve(self, deflection: float, mu: float, half: int, breakpoints_only: bool = False):
        """The path from first touch (d = 0) to ``deflection``. Returns a dict of the final state and
        the event list; grows the window (restarting the path) when the contact reaches its edges."""
        model = self.model
        start = time.perf_counter()
        while True:
            w = self.window(half)
            self._guess = None  # the string's last tangent (:meth:`_solve_tangent`)
            out = self._path(w, deflection, mu)
            why = self._too_small(w, out)
            if not why:
                break
            half = grown_half(half, model.params.n_nodes, f"d = {deflection} m", status="WindowTooSmall")
        out["window"] = w
        out["time_s"] = time.perf_counter() - start
        return out

    def result(self, deflection: float, mu: float, half: int, start: float) -> StaticResult:
        """:meth:`solve` checked (:func:`.friction_kernels.kkt_residuals`) and returned as a
        :class:`StaticResult`; ``start`` is the perf_counter time at which the caller began.
        ``solver.extra``: events by type, path steps,
        corrector iterations and the event breakpoints (m), the IPOPT path's comparison points."""
        model = self.model
        out = self.solve(deflection, mu, half)
        w, pt, mode = out["window"], out["point"], out["mode"]
        level = model.road_level(pt.d)
        in_contact = mode > 0
        tip = pt.el["tip"]
        contact = np.where(in_contact, np.vstack([pt.el["Xc"].ravel(), np.full(w.n, level)]), tip)
        kkt, force = self._kkt(w, pt, contact, in_contact, mode, out["sigma"], mu, level)
        bad = {k: v for k, v in kkt.items() if not v <= KKT_RTOL}
        st = out["stats"]
        if bad:
            raise SolverError(f"friction path fails its KKT/Coulomb check at d = {deflection:.6g} m: "
                              + ", ".join(f"{k} = {v:.2e}" for k, v in bad.items()) + f" (limit {KKT_RTOL:g})",
                              status="KKTCheckFailed", iterations=st["corrector_iterations"],
                              case=f"d = {deflection:.6g} m")
        gap = np.where(in_contact, 0.0, tip[1] - level)
        states = np.where(mode == FREE, "free", np.where(mode == STICK, "stick", "slip"))
        events = sum(st[k] for k in ("touch_down", "stick_slip", "slip_stick", "lift_off"))
        extra = {**st, "events": events, "breakpoints_m": list(out["breakpoints"]),
                 **{f"kkt_{k}": v for k, v in kkt.items()}}
        solver = SolverStats(STATUS, st["corrector_iterations"], time.perf_counter() - start, nlp_solves=0,
                             fixed_point_iterations=0, increments=len(out["breakpoints"]), extra=extra,
                             method="newton-path")
        return StaticResult.build(model, pt.eta, w.nodes, contact, force, gap, in_contact, states, out["slip"],
                                  deflection, mu, solver, complete_eta=self._complete_eta(w, pt, contact, in_contact))

    def _start(self, w: _Win) -> np.ndarray:
        """The path's state at first touch (d = 0, no contact): the inflated one (a hook: the corrected
        string model adds its residual coordinates, friction_corrected.py)."""
        return w.z0.copy() if self.condensed else self.model.inflated.eta.copy()

    def _kkt(self, w: _Win, pt: _Point, contact, in_contact, mode, sigma, mu, level):
        """KKT/Coulomb residuals of the end point and its forces (a hook, as :meth:`_end_point`)."""
        return kkt_residuals(self.ns, w, pt.eta, contact, in_contact, mode, sigma, mu, level)

    def _complete_eta(self, w: _Win, pt: _Point, contact, in_contact):
        """The state in the complete basis (static correction only, a hook): None."""
        return None

    def _too_small(self, w: _Win, out) -> str:
        edge = np.r_[0:2, w.n - 2:w.n]
        if np.any(out["touched"][edge]):
            return "edge"
        if w.outside.size:
            model = self.model
            gap = w.base.contact_outside(model.theta[w.outside], out["point"].fields[:, w.outside],
                                         model.road_level(out["point"].d), model.p)[5]
            if np.any(gap < -1e-9):
                return "outside"
        return ""

    def _path(self, w: _Win, target: float, mu: float) -> dict:
        model = self.model
        n = w.n
        mode = np.zeros(n, int)
        X = np.zeros(n)
        sigma = np.zeros(n)
        x_start = np.zeros(n)  # contact point x where the current slip phase began
        touched = np.zeros(n, bool)
        version = [0]  # of the element set: bumped at every switch
        stats = {"steps": 0, "factorisations": 0, "corrector_iterations": 0, "gmres_iterations": 0, "locate_solves": 0,
                 "refinements": 0, "bordered": 0,
                 "touch_down": 0, "stick_slip": 0, "slip_stick": 0, "lift_off": 0}
        names = {1: "touch_down", 2: "stick_slip", 3: "slip_stick", 4: "lift_off"}
        breakpoints: list[float] = []
        sm = lambda: sigma * mu  # noqa: E731
        self._level0, self._p = model.road_level(0.0), model.p  # road level(d) = level(0) + d (flat road)
        if self.condensed:
            w.inverse.reset()
            w.inverse.stats = dict.fromkeys(w.inverse.stats, 0)
        pt = self._correct(w, self._start(w), 0.0, mode, X, sm(), stats)
        self._tangent(w, pt, mode, stats)
        pt.version = 0
        fscale = 1.0  # element force scale (N), updated along the path
        prev = None  # the last accepted point on the current set (secant rates of slip-rate events)
        h_max = MAX_STEP_FRACTION * target

        def evaluate(d, base):
            # the string reuses the last point's preconditioner for GMRES; the condensed (linear)
            # path's window inverse lives on the window (updated at the events, refined per point)
            pre = base.pre if base.version == version[0] and (base.h_string is not None or self.condensed) else None
            p = self._correct(w, base.eta + (d - base.d) * base.tangent, d, mode, X, sm(), stats, pre)
            self._tangent(w, p, mode, stats)
            p.version = version[0]
            return p

        def due(p, prev_p):
            g, gr, tol, kind = self.event_functions.all(p, mode, sigma, mu, fscale)
            if prev_p is not None:
                gp = self.event_functions.all(prev_p, mode, sigma, mu, fscale)[0]
                sec = (g - gp) / max(p.d - prev_p.d, 1e-300)
                gr = np.where(np.isnan(gr), sec, gr)
            flagged = (g <= tol) & ((g < -tol) | (gr < 0) | np.isnan(gr))
            return g, gr, tol, kind, flagged

        def switch(p, flagged, kind):
            changed = []
            g_now, _, tol_now, _ = self.event_functions.all(p, mode, sigma, mu, fscale)
            ftol = FORCE_RTOL * fscale + self.k_element * GAP_TOL
            F = p.el["F"]
            for i in np.flatnonzero(flagged):
                k = kind[i]
                if k == 1:  # touch-down: stick at the free tip's x
                    mode[i], X[i], touched[i] = STICK, p.el["tip"][0, i], True
                elif k == 2:  # stick -> slip opposite to the friction force (its rate's sign at touch-down)
                    s0 = np.sign(F[0, i]) if abs(F[0, i]) > ftol else np.sign(p.rate_F[0, i])
                    mode[i], sigma[i], x_start[i] = SLIP, -s0, X[i]
                elif k == 3:  # slip -> stick at the current point
                    mode[i], X[i], sigma[i] = STICK, float(p.el["Xc"][0, i]), 0.0
                elif k == 4:
                    mode[i], sigma[i] = FREE, 0.0
                stats[names[int(k)]] += 1
                version[0] += 1
                changed.append((int(i), int(k)))
                if self.verbose:
                    node = int(w.nodes[i]) - (w.n_nodes if w.nodes[i] > w.half else 0)
                    print(f"  path event at d = {p.d:.9g} m: element {node} "
                          f"{names[int(k)]}, g = {g_now[i]:.3e}, F = ({F[0, i]:.4g}, {F[1, i]:.4g}) N", file=sys.stderr)
            return changed

        def settle(p, flagged, kind):
            """Switch the flagged elements and re-solve on the new set at the same d, then switch the
            elements whose events the new set makes due there (a cascade: e.g. a slipping element whose
            slip rate turns negative when its neighbour touches down sticks at that d; a touched-down
            element whose friction demand exceeds the cone slips from the start)."""
            counts = np.zeros(n, int)
            for _ in range(4 * n + 4):
                switch(p, flagged, kind)
                counts += flagged
                if counts.max() > 6:
                    i = int(np.argmax(counts))
                    raise SolverError(f"friction path: no consistent state of element {int(w.nodes[i])} at "
                                      f"d = {p.d:.9g} m (its event switches back and forth)",
                                      status="InconsistentEvent", case=f"d = {p.d:.9g} m")
                p = evaluate(p.d, p)
                _, _, _, kind, flagged = due(p, None)
                if not flagged.any():
                    return p
            raise SolverError("friction path: event cascade did not end", status="InconsistentEvent")

        g, gr, tol, kind, flagged = due(pt, None)
        if flagged.any():
            pt = settle(pt, flagged, kind)
            breakpoints.append(pt.d)
        while pt.d < target:
            stats["steps"] += 1
            if stats["steps"] > MAX_STEPS:
                raise SolverError(f"friction path: more than {MAX_STEPS} steps", status="PathMaxSteps")
            fscale = max(fscale, float(np.abs(pt.el["F"]).max()))
            g, gr, tol, kind, _ = due(pt, prev)
            approach = (gr < 0) & np.isfinite(g) & (g > tol)
            d_cap = min(target, pt.d + h_max)
            d_next, trial = d_cap, None
            if approach.any():
                ahead = np.where(approach, -g / np.where(approach, gr, -1.0), np.inf)
                j = int(np.argmin(ahead))
                d_next = min(d_next, pt.d + float(ahead[j]))
                if d_next < d_cap and kind[j] in (1, 2, 4):
                    # the predicted event in this step: Newton on the bordered system (equilibrium and
                    # the event function of element j) lands on it (None: did not, step as usual)
                    trial = self._to_event(w, pt, j, int(kind[j]), d_next, d_cap, mode, X, sigma, mu, sm(), fscale,
                                           version[0], stats)
            d_next = max(d_next, pt.d + 1e-15)
            if trial is None:
                trial = evaluate(d_next, pt)
            g1, gr1, tol1, kind1, flagged = due(trial, pt)
            if self.verbose >= 2:
                j = int(np.argmin(np.where(approach, -g / np.where(gr < 0, gr, -1), np.inf))) if approach.any() else -1
                print(f"  path step {pt.d:.12g} -> {d_next:.12g} m: next element {j} kind {kind[j]} g {g[j]:.3e} "
                      f"-> {g1[j]:.3e} (tol {tol[j]:.1e}), rate {gr[j]:.3e}", file=sys.stderr)
            crossed = flagged & (g1 < -tol1)
            if crossed.any():  # an event inside the step: locate the earliest by Illinois
                frac = np.where(crossed, g / np.where(g - g1 != 0, g - g1, 1), np.inf)
                i = int(np.argmin(frac))
                trial, forced = locate(evaluate, i, pt, trial, lambda p: due(p, None), stats)
                g1, gr1, tol1, kind1, flagged = due(trial, pt)
                if forced >= 0:
                    flagged[forced] = True
            if flagged.any():
                fscale = max(fscale, float(np.abs(trial.el["F"]).max()))
                pt = settle(trial, flagged, kind1)
                breakpoints.append(pt.d)
                prev = None
            else:
                if getattr(trial, "approx", False):  # a bordered end point that stays on the set
                    self._tangent(w, trial, mode, stats)
                    trial.events = None
                prev, pt = pt, trial
        if self.condensed:
            pt = self._modal(w, pt, mode, X, sm())
            for k, v in w.inverse.stats.items():
                stats[k] = stats.get(k, 0) + v
        in_contact = mode > 0
        slip = np.where(mode == SLIP, pt.el["Xc"].ravel() - x_start, 0.0)
        return {"point": pt, "mode": mode.copy(), "sigma": sigma.copy(), "slip": slip, "touched": touched | in_contact,
                "breakpoints": breakpoints, "stats": stats, "in_contact": in_contact}
