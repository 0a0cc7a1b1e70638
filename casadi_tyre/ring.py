"""Modes of the extensible ring on an elastic foundation and the modal basis on the node grid.

MODEL.md section 2: for each harmonic order n the symmetric 2x2 problem (K_n - m w^2 I)[A, B] = 0
gives a low (radial) and a high (tangential/extensional) branch; n = 0 gives breathing (uniform u_r,
counted as tangential) and rigid rotation (uniform u_theta). Every n >= 1 mode appears twice,
orientation "cos" (u_r = A cos n theta, u_theta = B sin n theta) and "sin" (u_r = A sin n theta,
u_theta = -B cos n theta). Everything here is numpy; the CasADi model consumes the arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Literal, Sequence, Union

import numpy as np

from .errors import ParameterError
from .parameters import Parameters

Group = Literal["radial", "tangential", "rotation"]
GROUPS: tuple[str, ...] = ("radial", "tangential", "rotation")
Sidewall = Literal["linear", "string"]
SIDEWALLS: tuple[str, ...] = ("linear", "string")

#: A mode selection: "complete", a cut-off frequency in Hz (both groups), or explicit (n, group) pairs.
ModeSelection = Union[str, float, Sequence[tuple[int, str]], None]


@dataclass(frozen=True)
class Mode:
    """One (n, group) mode of the ring: natural angular frequency and normalised amplitudes."""

    n: int
    group: str
    omega: float  # rad/s
    A: float  # radial amplitude (A^2 + B^2 = 1)
    B: float  # tangential amplitude

    @property
    def frequency_hz(self) -> float:
        return self.omega / (2.0 * math.pi)

    @property
    def key(self) -> tuple[int, str]:
        return (self.n, self.group)

    @property
    def label(self) -> str:
        """What the user sees: "breathing" (n = 0, uniform u_r), "rotation" (n = 0, rigid), "radial",
        or "extensional" (the high, mostly tangential branch of n >= 1); ``group`` stays the model key."""
        if self.n == 0:
            return "breathing" if self.group == "tangential" else "rotation"
        return "extensional" if self.group == "tangential" else self.group


def check_sidewall(sidewall: str) -> str:
    if sidewall not in SIDEWALLS:
        raise ParameterError(f"sidewall must be one of {SIDEWALLS}, got {sidewall!r}")
    return sidewall


def foundation_k_r(params: Parameters, sidewall: str) -> float:
    """Radial foundation stiffness in the ring equations: k_r, or 0 for the string sidewall."""
    return params.k_r if check_sidewall(sidewall) == "linear" else 0.0


def harmonic_stiffness(params: Parameters, n: int, k_r: float) -> np.ndarray:
    """The 2x2 stiffness K_n of harmonic order n per unit length (N/m^2), MODEL.md 2.1."""
    R, D, K, N = params.R, params.D, params.K, params.N
    k00 = D * n**4 / R**4 + K / R**2 + N * n**2 / R**2 + k_r
    k01 = D * n**3 / R**4 + K * n / R**2 + N * n / R**2
    k11 = D * n**2 / R**4 + K * n**2 / R**2 + N * n**2 / R**2 + params.k_theta
    return np.array([[k00, k01], [k01, k11]])


def ring_modes(params: Parameters, sidewall: str = "linear") -> list[Mode]:
    """Every (n, group) mode with n = 0..n_max, sorted by n; radial before tangential."""
    k_r = foundation_k_r(params, sidewall)
    m = params.m
    K0 = harmonic_stiffness(params, 0, k_r)
    modes = [
        Mode(0, "rotation", math.sqrt(max(K0[1, 1], 0.0) / m), 0.0, 1.0),
        Mode(0, "tangential", math.sqrt(K0[0, 0] / m), 1.0, 0.0),  # breathing
    ]
    for n in range(1, params.n_max + 1):
        w2, vec = np.linalg.eigh(harmonic_stiffness(params, n, k_r) / m)
        for branch, group in enumerate(("radial", "tangential")):
            A, B = vec[:, branch]
            sign = np.sign(A if group == "radial" else B) or 1.0
            modes.append(Mode(n, group, math.sqrt(max(w2[branch], 0.0)), sign * A, sign * B))
    return modes


def bound_text(value: float, accept: str, digits: int = 4) -> str:
    """``value`` rounded to ``digits`` significant digits towards the accepted side and printed:
    ``accept="above"`` for a lower bound (rounded up: 64.404 -> "64.41"), "below" for an upper bound
    (rounded down). A user who types the printed bound is therefore accepted."""
    value = float(value)
    if not math.isfinite(value) or value == 0:
        return f"{value:g}"
    up = accept == "above"
    step = 10.0 ** (math.floor(math.log10(abs(value))) - digits + 1)
    for _ in range(4):  # round-off of the division may leave the rounded value on the wrong side
        rounded = (math.ceil(value / step) if up else math.floor(value / step)) * step
        text = f"{rounded:.{digits + 1}g}"
        if (float(text) >= value) if up else (float(text) <= value):
            return text
        value = math.nextafter(value, math.inf if up else -math.inf)
    return repr(value)


def radial_cut_off(modes: Sequence[Mode]) -> tuple[float, str]:
    """Frequency (Hz) of the n = 1 radial mode and the smallest printed cut-off that keeps it."""
    f1 = next(m.frequency_hz for m in modes if m.key == (1, "radial"))
    return f1, bound_text(f1, "above")


def select_modes(modes: Sequence[Mode], selection: ModeSelection = "complete",
                 keep_breathing: bool = True) -> list[Mode]:
    """Keep the modes of ``selection``: "complete"/None, a cut-off in Hz, or (n, group) pairs.

    A cut-off keeps every mode at or below ``f_cut`` and, with ``keep_breathing`` (default), the
    breathing mode (n = 0, tangential group) whatever its frequency, as the paper's reduced models do
    (its 130/180 Hz models keep breathing, 610 Hz for the default set): breathing carries the
    inflation growth and the mean radius change under load. ``keep_breathing=False`` is the strict
    frequency cut-off. An explicit list is taken as given (``keep_breathing`` does not apply)."""
    if selection is None or (isinstance(selection, str) and selection == "complete"):
        return list(modes)
    if isinstance(selection, str):
        raise ParameterError(f"mode selection must be 'complete', a cut-off in Hz or (n, group) pairs; got {selection!r}")
    if isinstance(selection, (int, float)):
        f_cut = float(selection)
        lowest = min(m.frequency_hz for m in modes)
        if not math.isfinite(f_cut) or f_cut < lowest:
            raise ParameterError(
                f"f_cut = {f_cut:g} Hz keeps no mode; valid range is f_cut >= {bound_text(lowest, 'above')} Hz "
                "(the lowest mode)"
            )
        return [m for m in modes if m.frequency_hz <= f_cut or (keep_breathing and m.key == (0, "tangential"))]
    by_key = {m.key: m for m in modes}
    chosen = []
    for item in selection:
        try:
            key = (int(item[0]), str(item[1]))
        except (TypeError, ValueError, IndexError):
            raise ParameterError(f"a mode is given as (n, group), got {item!r}") from None
        if key not in by_key:
            n_max = max(m.n for m in modes)
            raise ParameterError(
                f"no mode {key}: n must be in 0..{n_max}, group in {GROUPS[:2]} for n >= 1 and "
                "'tangential' (breathing) or 'rotation' for n = 0"
            )
        if by_key[key] not in chosen:
            chosen.append(by_key[key])
    if not chosen:
        raise ParameterError("the explicit mode list is empty")
    return sorted(chosen, key=lambda m: (m.n, GROUPS.index(m.group)))


@dataclass(frozen=True)
class Shapes:
    """Mode shapes sampled at angles ``theta`` (rows) for the columns (mode, orientation): u_r, u_theta
    and their analytic theta-derivatives, per unit modal amplitude (u_r in m/m, derivatives per rad)."""

    columns: list
    r: np.ndarray
    t: np.ndarray
    dr: np.ndarray  # d u_r / d theta
    dt: np.ndarray  # d u_theta / d theta
    ddr: np.ndarray  # d^2 u_r / d theta^2


def sample_shapes(modes: Sequence[Mode], theta: np.ndarray) -> Shapes:
    """The mode shapes of ``modes`` at angles ``theta`` (rad, from the downward vertical), both
    orientations of every n >= 1 mode: "cos" (u_r = A cos n theta, u_theta = B sin n theta) and "sin"
    (u_r = A sin n theta, u_theta = -B cos n theta); n = 0: one uniform column."""
    theta = np.asarray(theta, dtype=float)
    columns: list[tuple[Mode, str]] = [(m, o) for m in modes for o in (("cos",) if m.n == 0 else ("cos", "sin"))]
    n = np.array([m.n for m, _ in columns], dtype=float)
    A = np.array([m.A for m, _ in columns], dtype=float)
    B = np.array([m.B for m, _ in columns], dtype=float)
    sin = np.array([o == "sin" for _, o in columns])
    nt = np.outer(theta, n)
    c, s = np.cos(nt), np.sin(nt)
    # "cos": u_r = A cos, u_theta = B sin; "sin": u_r = A sin, u_theta = -B cos (n theta)
    first, second = np.where(sin, s, c), np.where(sin, -c, s)
    r, t = A * first, B * second
    dr = np.where(sin, A * n * c, -A * n * s)
    dt = np.where(sin, B * n * s, B * n * c)
    ddr = -A * n * n * first
    uniform = n == 0  # breathing (A = 1) or rotation (B = 1): uniform fields
    t[:, uniform] = B[uniform] * c[:, uniform]
    for a in (dr, dt, ddr):
        a[:, uniform] = 0.0
    arrays = [r, t, dr, dt, ddr]
    return Shapes(columns, *arrays)


class ModalBasis:
    """Mode shapes sampled on the node grid, with modal masses, stiffnesses and damping.

    Column j of every array belongs to ``columns[j] = (mode, orientation)``. Rows are nodes at
    ``theta`` (rad, from the downward vertical). Units: shapes are dimensionless per metre of
    modal amplitude eta (m); ``mass`` in kg, ``stiffness`` in N/m, ``omega`` in rad/s.
    """

    def __init__(self, params: Parameters, sidewall: str = "linear", selection: ModeSelection = "complete",
                 keep_breathing: bool = True):
        self.params = params
        self.sidewall = check_sidewall(sidewall)
        self.all_modes = ring_modes(params, sidewall)
        self.selection = selection
        self.keep_breathing = bool(keep_breathing)
        self.modes = select_modes(self.all_modes, selection, self.keep_breathing)
        n_nodes = params.n_nodes
        self.theta = 2.0 * np.pi * np.arange(n_nodes) / n_nodes
        shapes = sample_shapes(self.modes, self.theta)
        self.columns = shapes.columns
        self.phi_r = shapes.r  # u_r at nodes per unit eta
        self.phi_t = shapes.t  # u_theta at nodes per unit eta
        self.dphi_r = shapes.dr  # d u_r / d theta, analytic
        self.omega = np.array([m.omega for m, _ in self.columns])
        self.mass = params.m * params.ds * ((self.phi_r**2).sum(0) + (self.phi_t**2).sum(0))
        self.stiffness = self.omega**2 * self.mass
        self.zeta = params.beta * self.omega / 2.0

    @property
    def radial_problem(self) -> str:
        """Why this selection cannot carry a contact ("" if it keeps a radial mode).

        A road load is carried by the radial modes; a selection of only n = 0 modes (e.g. a cut-off
        between the rotation mode and the n = 1 radial mode) gives a rigid-body answer (a stiff ring
        pressed by its rotation and breathing modes alone), which is not the model."""
        if any(m.group == "radial" for m in self.modes):
            return ""
        kept = ", ".join(f"({m.n}, {m.group})" for m in self.modes)
        f1, cut = radial_cut_off(self.all_modes)
        if isinstance(self.selection, (int, float)):
            what = f"f_cut = {float(self.selection):g} Hz"
            fix = f"valid range for a contact solution is f_cut >= {cut} Hz (the n = 1 radial mode is at {f1:.2f} Hz)"
        else:
            what = "the explicit mode list"
            fix = "add at least (1, 'radial')"
        return (f"{what} keeps no radial mode (only {kept}); a contact solution needs the radial modes: {fix}, "
                "or use the complete model")

    @property
    def n_modes(self) -> int:
        """Number of basis columns (each n >= 1 mode counts twice: cos and sin)."""
        return len(self.columns)

    @cached_property
    def phi_beta(self) -> np.ndarray:
        """Rotation of the belt normal per unit eta, beta = (u_theta - du_r/dtheta) / R, rad/m."""
        return (self.phi_t - self.dphi_r) / self.params.R

    @cached_property
    def harmonics(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(n_j, alpha, gamma): every column's fields u_r, u_theta, beta (rows of the 3 x n_modes alpha
        and gamma) are alpha cos(n_j theta) + gamma sin(n_j theta), read off the mode's A, B (the
        orientations of :func:`sample_shapes`; beta = (u_theta - du_r/dtheta) / R)."""
        n = np.array([m.n for m, _ in self.columns], dtype=int)
        A = np.array([m.A for m, _ in self.columns], dtype=float)
        B = np.array([m.B for m, _ in self.columns], dtype=float)
        sin = np.array([o == "sin" for _, o in self.columns])
        uniform = n == 0
        R = self.params.R
        alpha = np.array([np.where(sin, 0.0, A), np.where(sin, -B, np.where(uniform, B, 0.0)),
                          np.where(sin, -(B + n * A) / R, np.where(uniform, B / R, 0.0))])
        gamma = np.array([np.where(sin, A, 0.0), np.where(sin | uniform, 0.0, B),
                          np.where(sin | uniform, 0.0, (B + n * A) / R)])
        return n, alpha, gamma

    @cached_property
    def breathing_column(self) -> int | None:
        """Column of the breathing mode, or None if the selection leaves it out."""
        return next((j for j, (m, _) in enumerate(self.columns) if m.key == (0, "tangential")), None)

    def displacement(self, eta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nodal (u_r, u_theta) in m for modal amplitudes ``eta`` (m), U = Phi eta."""
        eta = np.asarray(eta, dtype=float)
        return self.phi_r @ eta, self.phi_t @ eta

    def project(self, u_r: np.ndarray, u_t: np.ndarray) -> np.ndarray:
        """Modal amplitudes of a nodal field by mass-weighted projection (exact for fields in the basis)."""
        num = self.params.m * self.params.ds * (self.phi_r.T @ u_r + self.phi_t.T @ u_t)
        return num / self.mass

    def participation(self, eta: np.ndarray) -> list[tuple[int, str, float]]:
        """|eta| per (n, group), combined over the cos/sin pair: sqrt(eta_cos^2 + eta_sin^2), m.

        The n = 0 amplitudes keep their sign (breathing growth is positive outward).
        """
        eta = np.asarray(eta, dtype=float)
        mode_of, first = self._column_modes
        values = np.sqrt(np.bincount(mode_of, eta**2, len(self.modes)))
        signed = np.array([m.n == 0 for m in self.modes])
        values[signed] = eta[first[signed]]
        return [(m.n, m.group, float(v)) for m, v in zip(self.modes, values)]

    @cached_property
    def _column_modes(self) -> tuple[np.ndarray, np.ndarray]:
        """Index into ``modes`` of every column, and the first column of every mode."""
        index = {id(m): k for k, m in enumerate(self.modes)}
        mode_of = np.array([index[id(m)] for m, _ in self.columns], dtype=int)
        first = np.array([int(np.flatnonzero(mode_of == k)[0]) for k in range(len(self.modes))], dtype=int)
        return mode_of, first
