"""The tyre model: parameters + sidewall + modal basis + CasADi kernels + road, and the inflated state.

Solvers (static, transient, time-stepped) take a :class:`TyreModel`; none of them writes physics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property

import casadi as ca
import numpy as np

from ..errors import ModelDomainError, ParameterError
from ..lru import LRUDict
from ..parameters import Parameters
from ..ring import ModalBasis, ModeSelection, check_sidewall
from .belt import inflation_load, node_operator
from .correction import StaticCorrection
from .dynamics import tread_is_undamped
from .kinematics import (EXACT_COMPLETE_ONLY, EXACT_STATIC_ONLY, FieldBasis, check_kinematics, exact_belt_node, exact_tread_element,
                         inflated_growth)
from .road import Road
from .sidewall import string_growth, string_node
from .symbols import parameter_vector
from .tread import tread_element

#: mapped kernels kept per model (one per kernel and element count)
MAP_CACHE_SIZE = 64


@dataclass(frozen=True)
class InflatedState:
    """Equilibrium under inflation alone (MODEL.md 5.1): modal amplitudes and belt growth."""

    eta: np.ndarray = field(repr=False)  # modal amplitudes, m
    u_r0: float  # uniform radial growth of the belt, m
    string_length_ratio: float | None = None  # L / l_string (string sidewall)
    string_angle: float | None = None  # w, rad
    string_force: float | None = None  # F_s per node, N

    def with_eta(self, eta: np.ndarray) -> "InflatedState":
        """The same inflated state expressed in other modal coordinates (e.g. the kept columns)."""
        return replace(self, eta=np.asarray(eta, dtype=float))

    def to_dict(self) -> dict:
        out = {"u_r0_m": self.u_r0, "breathing_amplitude_m": self.u_r0}
        if self.string_angle is not None:
            out.update(string_chord_ratio=self.string_length_ratio, string_angle_rad=self.string_angle,
                       string_force_per_node_N=self.string_force)
        return out


#: Relative tolerance of the deflection limit (round-off of R - R_w and of its printed value).
DEFLECTION_RTOL = 1e-12


class TyreModel:
    """Everything a solver needs about one tyre: basis, kernels, inflation, road and node geometry."""

    def __init__(self, params: Parameters, sidewall: str = "linear", modes: ModeSelection = "complete",
                 road: Road | None = None, keep_breathing: bool = True, static_correction: bool = False,
                 kinematics: str = "linear"):
        self.params = params
        self.sidewall = check_sidewall(sidewall)
        #: "linear" (MODEL.md) or "nonlinear": geometrically exact belt strains (model/kinematics.py)
        self.kinematics = check_kinematics(kinematics)
        self.modes = modes
        self.keep_breathing = bool(keep_breathing)
        self.static_correction = bool(static_correction)
        self.basis = ModalBasis(params, sidewall, modes, keep_breathing)
        if self.basis.radial_problem:
            raise ParameterError(self.basis.radial_problem)
        if self.exact and len(self.basis.modes) < len(self.basis.all_modes):
            raise ParameterError(EXACT_COMPLETE_ONLY)
        self.road = road or Road()
        self._maps: LRUDict = LRUDict(MAP_CACHE_SIZE)
        #: the parameter values as the kernels' runtime input p (model/symbols.py)
        self.p = parameter_vector(params)
        self.tread = tread_element(params.n_nodes)
        self.string = string_node(params.n_nodes) if sidewall == "string" else None
        self.inflation_load = inflation_load(self.basis)
        #: the static correction (residual flexibility of the cut modes), or None (docs/MODEL.md 2.3)
        self.correction: StaticCorrection | None = None
        #: node states [u_r, u_theta, beta] (3 x n_nodes) that the cut modes add at inflation (correction only)
        self.static_offset = np.zeros((3, params.n_nodes))
        if self.static_correction:
            self.correction = StaticCorrection(self, TyreModel(params, sidewall, "complete", self.road))
            self.static_offset = self.correction.offset
            self.inflated = self.correction.complete.inflated.with_eta(self.correction.eta_kept_inflated)
        else:
            self.inflated = self._inflate()

    @cached_property
    def structure(self) -> tuple:
        """What built functions depend on besides the runtime parameter values: node count, sidewall,
        the basis columns (n, group, orientation), the road, whether the tread is undamped, the belt
        kinematics and (string sidewall) the static correction. Functions keyed by it serve every parameter
        set of the same structure."""
        columns = tuple((mode.n, mode.group, orientation) for mode, orientation in self.basis.columns)
        key = (self.params.n_nodes, self.sidewall, columns, self.road.key, tread_is_undamped(self.params),
               self.kinematics)
        # the static correction changes the built functions only for the string sidewall (its static NLP
        # carries residual variables); the linear sidewall's enters as data (window flexibility, stepper G_r)
        return key + (("static_correction",) if self.static_correction and self.string is not None else ())

    @property
    def exact(self) -> bool:
        """True for geometrically exact belt kinematics."""
        return self.kinematics == "nonlinear"

    @cached_property
    def fields(self) -> FieldBasis:
        """The node fields of the exact belt energy per unit modal amplitude (model/kinematics.py)."""
        return FieldBasis.of(self.basis)

    @cached_property
    def exact_belt(self) -> ca.Function:
        """Per-node kernel of the exact belt potential (model/kinematics.py)."""
        return exact_belt_node(self.params.n_nodes, self.sidewall)

    @cached_property
    def exact_tread(self) -> ca.Function:
        """The tread kernel on the exact normal e_r(theta + psi), static (model/kinematics.py)."""
        return exact_tread_element(self.tread, self.params.n_nodes)

    @property
    def theta(self) -> np.ndarray:
        return self.basis.theta

    @property
    def stiffness(self) -> np.ndarray:
        return self.basis.stiffness

    def road_level(self, deflection: float) -> float:
        """Flat-road height (m) for a deflection d (m): -(R + u_r0 + l_tread) + d."""
        return -(self.params.R + self.inflated.u_r0 + self.params.l_tread) + deflection

    @cached_property
    def max_deflection(self) -> float:
        """Largest accepted deflection (m): half the rim-to-belt gap (small-displacement validity)."""
        return 0.5 * (self.params.R - self.params.R_w)

    @property
    def max_deflection_text(self) -> str:
        """The limit as printed in messages (12 significant digits: 0.5 * (0.3 - 0.19) prints 0.055)."""
        return f"{self.max_deflection:.12g}"

    @property
    def deflection_limit(self) -> float:
        """The enforced limit (m): the larger of the printed limit (12 digits, within 5e-12 of the
        exact one) and the computed one plus a round-off tolerance, so that the printed bound itself
        is accepted and nothing physically different is."""
        return max(self.max_deflection * (1 + DEFLECTION_RTOL), float(self.max_deflection_text))

    def check_deflection(self, deflection: float, name: str = "deflection") -> float:
        """Validate a deflection (m) against [0, :attr:`deflection_limit`]."""
        try:
            d = float(deflection)
        except (TypeError, ValueError):
            d = math.nan
        if not math.isfinite(d) or d < 0 or d > self.deflection_limit:
            raise ParameterError(
                f"{name} = {deflection!r} m is out of range; valid range is [0, {self.max_deflection_text}] m "
                "(0 = first touch of the inflated tyre; at most half the rim-to-belt gap R - R_w)"
            )
        return d

    def window_half_width(self, deflection: float, margin: float = 1.0) -> int:
        """Half width (nodes) of a candidate contact window: the geometric contact half-angle at this
        deflection times ``margin``, plus 4 nodes, rounded up to a multiple of 4 (so that nearby
        deflections share one window and its compiled solvers)."""
        p = self.params
        radius = p.R + self.inflated.u_r0 + p.l_tread
        angle = math.acos(max(-1.0, 1.0 - deflection / radius))
        half = int(math.ceil(margin * angle / (2 * math.pi / p.n_nodes))) + 4
        return min(4 * int(math.ceil(half / 4)), (p.n_nodes - 1) // 2)

    # --- node geometry -------------------------------------------------------------------------
    def node_operator(self, nodes: np.ndarray) -> np.ndarray:
        return node_operator(self.basis, nodes)

    @cached_property
    def trig_map(self):
        """The mode <-> node maps as real FFTs (:class:`casadi_tyre.solvers.gram.TrigMap`): the same
        products as the dense mode shapes (an exact identity, round-off 1e-14 relative), O(N log N)."""
        from ..solvers.gram import TrigMap

        return TrigMap(self.basis)

    def node_states(self, eta: np.ndarray, nodes: np.ndarray | None = None) -> np.ndarray:
        """[u_r, u_theta, beta] (3 x n) at ``nodes`` (all if None) for modal amplitudes eta (with the
        static correction: plus the cut modes' inflated states, :attr:`static_offset`); with exact
        kinematics the third row is the exact tread angle psi = atan2(beta, 1 + eps) (rad), the state
        the tread kernel reads. Not for rates (the exact angle is not linear in eta)."""
        if self.exact:
            f = self.fields.fields(eta, nodes)
            return np.array([f[0], f[1], np.arctan2(f[3], 1.0 + f[2])])
        if nodes is None:
            return self.trig_map.fields(np.asarray(eta, dtype=float)) + self.static_offset
        b, nodes = self.basis, np.asarray(nodes)
        return np.array([b.phi_r[nodes] @ eta, b.phi_t[nodes] @ eta, b.phi_beta[nodes] @ eta]) + self.static_offset[:, nodes]

    def mapped(self, kernel: ca.Function, n: int) -> ca.Function:
        """``kernel.map(n)``, cached (building a map costs more than evaluating it).

        Keyed on the kernel object itself (CasADi Functions hash by identity; the cache holds the
        kernel, so its identity cannot be reused): two kernels with the same name never share a map.
        """
        return self._maps.get_or_build((kernel, n), lambda: kernel.map(n))

    def free_tips(self, eta: np.ndarray, nodes: np.ndarray | None = None) -> np.ndarray:
        """Free tread-tip positions p (2 x n, m) for modal amplitudes eta (from the tread kernel)."""
        nodes = np.arange(self.params.n_nodes) if nodes is None else np.asarray(nodes)
        return self.evaluate_tread(eta, nodes, np.zeros((2, len(nodes))))["tip"]

    # --- sidewall --------------------------------------------------------------------------------
    def string_forces(self, eta: np.ndarray) -> dict[str, np.ndarray]:
        """String sidewall at every node: generalised force Q (2 x n, N), chord L (m), angle w (rad)."""
        if self.string is None:
            raise ParameterError("string_forces needs the string sidewall")
        z = self.node_states(eta)
        out = self.mapped(self.string, self.params.n_nodes)(z[:2], self.p)
        L = np.asarray(out[2]).ravel()
        if not np.all(np.isfinite(L)):
            i = int(np.flatnonzero(~np.isfinite(L))[0])
            self.check_string_domain(eta, where=f"node {i}")
        return {"Q": np.asarray(out[1]), "L": L, "w": np.asarray(out[3]).ravel(), "F_s": np.asarray(out[4]).ravel()}

    def string_chords(self, eta: np.ndarray) -> np.ndarray:
        """Rim-to-belt chord L (m) of the string at every node, for modal amplitudes eta."""
        z = self.node_states(eta)
        return np.hypot(self.params.R + z[0], z[1]) - self.params.R_w

    def check_string_domain(self, eta: np.ndarray, where: str = "") -> None:
        """Raise ModelDomainError if some string chord L leaves (0, l_string)."""
        if self.string is None:
            return
        L = self.string_chords(eta)
        bad = np.flatnonzero(~((L > 0) & (L < self.params.l_string)))
        if bad.size:
            i = int(bad[0])
            raise ModelDomainError(
                f"string sidewall left its domain {where}: at node {i} (theta = {self.theta[i]:.4f} rad) the chord "
                f"L = {L[i]:.6g} m is outside (0, l_string = {self.params.l_string:g}) m "
                f"({bad.size} node(s) affected)"
            )

    def wheel_force(self, eta: np.ndarray, string_Q: np.ndarray | None = None) -> np.ndarray:
        """Force (N, [X, Y]) that the belt passes to the wheel through the sidewall foundation
        (``string_Q``: the string's node forces at ``eta`` if known, 2 x n_nodes, N)."""
        p = self.params
        z = self.node_states(eta)
        e_r = np.array([np.sin(self.theta), -np.cos(self.theta)])
        e_t = np.array([np.cos(self.theta), np.sin(self.theta)])
        force_on_belt = -p.k_theta * p.ds * z[1] * e_t
        if self.sidewall == "linear":
            force_on_belt += -p.k_r * p.ds * z[0] * e_r
        else:
            Q = self.string_forces(eta)["Q"] if string_Q is None else string_Q
            force_on_belt += Q[0] * e_r + Q[1] * e_t
        return -force_on_belt.sum(axis=1)

    # --- inflation ------------------------------------------------------------------------------
    def _inflate(self) -> InflatedState:
        basis, p = self.basis, self.params
        eta = np.zeros(basis.n_modes)
        j = basis.breathing_column
        if self.exact:
            return self._inflate_exact(eta, j)
        if self.sidewall == "linear":
            if j is not None:
                eta[j] = self.inflation_load[j] / basis.stiffness[j]
            return InflatedState(eta, float(eta[j]) if j is not None else 0.0)
        # string: k_b u - n_nodes * Q_r(u) = f_b for the uniform growth u (phi_breathing = 1)
        Qr = lambda u: float(self.string(ca.DM([u, 0.0]), self.p)[1][0])  # noqa: E731
        if j is not None:
            k_b, f_b = basis.stiffness[j], self.inflation_load[j]
            residual = lambda u: k_b * u - p.n_nodes * Qr(u) - f_b  # noqa: E731
            eta[j] = string_growth(p, residual)
        u0 = float(eta[j]) if j is not None else 0.0
        out = self.string(ca.DM([u0, 0.0]), self.p)
        return InflatedState(eta, u0, float(out[2]) / p.l_string, float(out[3]), float(out[4]))

    def _inflate_exact(self, eta: np.ndarray, j: int | None) -> InflatedState:
        """Inflated state of the exact belt: uniform growth u0 (KINEMATICS.md 2(ii)) in the breathing
        mode (phi_r = 1); without the breathing mode the reference circle is kept, as for linear kinematics."""
        p = self.params
        Qr = lambda u: float(self.string(ca.DM([u, 0.0]), self.p)[1][0])  # noqa: E731
        if j is not None:
            eta[j] = inflated_growth(p, self.sidewall, Qr if self.string is not None else None)
        u0 = float(eta[j]) if j is not None else 0.0
        if self.string is None:
            return InflatedState(eta, u0)
        out = self.string(ca.DM([u0, 0.0]), self.p)
        return InflatedState(eta, u0, float(out[2]) / p.l_string, float(out[3]), float(out[4]))

    # --- tread ----------------------------------------------------------------------------------
    def evaluate_tread(self, eta: np.ndarray, nodes: np.ndarray, contact: np.ndarray,
                       eta_dot: np.ndarray | None = None, contact_dot: np.ndarray | None = None) -> dict:
        """Tread kernel at ``nodes`` for contact points ``contact`` (2 x n): F, Q, E, tip, normal, delta."""
        nodes = np.asarray(nodes, dtype=int)
        n = len(nodes)
        if n == 0:  # e.g. the nodes outside a window that covers the whole belt (odd n_nodes)
            k = self.tread
            return {name: np.zeros((k.size1_out(i), 0)) for i, name in enumerate(k.name_out())}
        z = self.node_states(eta, nodes)
        if self.exact and eta_dot is not None:
            raise ParameterError(EXACT_STATIC_ONLY)
        zdot = np.zeros_like(z) if eta_dot is None else self.node_states(eta_dot, nodes)
        cdot = np.zeros((2, n)) if contact_dot is None else contact_dot
        out = self.mapped(self.tread, n)(self.theta[nodes][None, :], z, zdot, contact, cdot, self.p)
        names = self.tread.name_out()
        return {k: np.asarray(v) for k, v in zip(names, out)}


__all__ = ["TyreModel", "InflatedState"]
