"""The static solver's window and state (used by :mod:`.static`).

:class:`Window`: the candidate contact nodes -h..h around theta = 0 and the belt parametrisation over
them (linear sidewall: the modal coordinates condensed exactly onto the window flexibility; string
sidewall or exact kinematics: all kept modal coordinates; with the static correction: plus the residual
window states), and the numeric data its NLP takes as input. :class:`PathState`: one solved (or initial)
configuration on a window: belt coordinates, contact points, tread forces, contact flags.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ..errors import ParameterError, SolverError
from ..model.tread import CONTACT_GAP
from ..model.tyre import TyreModel
from . import exact

#: Eigenvalues of the window flexibility kept by the condensation, relative to the largest.
CONDENSATION_TOL = 1e-13


def grown_half(half: int, n_nodes: int, case: str, **error) -> int:
    """The next window half-width when the contact reaches the window's edges: 1.5 x ``half`` rounded up
    to a multiple of 4, at most (n_nodes - 1) / 2 (the whole belt); a :class:`SolverError` (``case`` and
    ``error``'s fields) when the window already is the whole belt. Every static and transient solver's."""
    if half >= (n_nodes - 1) // 2:
        raise SolverError("contact reaches round the whole belt; deflection too large for the model", case=case,
                          **error)
    return min(int(math.ceil(1.5 * half / 4)) * 4, (n_nodes - 1) // 2)


class Window:
    """Candidate contact nodes -h..h around theta = 0 and the belt parametrisation over them."""

    def __init__(self, model: TyreModel, half: int, condense: bool = True, gram_values: np.ndarray | None = None):
        n = model.params.n_nodes
        self.half = half
        self.nodes = np.arange(-half, half + 1) % n
        self.n = len(self.nodes)
        self.T = model.node_operator(self.nodes)  # z = T eta, stacked (u_r; u_theta; beta)
        #: static correction on this window (docs/MODEL.md 2.3): z = T eta + z_cut + G_r f_w, or None
        self.correction = model.correction.window(self.nodes) if model.correction is not None else None
        self.z_offset = self.correction.z_cut if self.correction is not None else np.zeros(3 * self.n)
        self.z0 = self.T @ model.inflated.eta + self.z_offset
        tips = model.free_tips(model.inflated.eta, self.nodes)
        self.c_ref = tips  # contact-point variables are offsets from the inflated free tips
        # exact kinematics: nonlinear everywhere on the belt, so every modal coordinate is kept
        self.condensed = condense and model.string is None and not model.exact
        self.n_residual = 0  # belt variables of the residual flexibility (string sidewall with the correction)
        if self.condensed:
            k = model.stiffness
            if np.any(k <= 0):
                j = int(np.flatnonzero(k <= 0)[0])
                mode, _ = model.basis.columns[j]
                raise ParameterError(
                    f"static equilibrium with the linear sidewall needs every kept mode to have positive "
                    f"stiffness; mode (n={mode.n}, {mode.group}) has zero frequency (raise k_r or k_theta above 0)"
                )
            scale = np.concatenate([np.ones(2 * self.n), np.full(self.n, model.params.R)])
            Ts = self.T * scale[:, None]
            G = Ts @ (Ts.T / k[:, None])
            if self.correction is not None:  # complete flexibility = kept + residual
                G = G + self.correction.G_r * scale[:, None] * scale[None, :]
            self.lam, self.V = eigen(G, scale)  # z = z0 + V a
            self.n_belt = len(self.lam)
        else:
            self.n_belt = model.basis.n_modes
            if self.correction is not None:  # belt = [eta; a], residual window states V_r a
                scale = np.concatenate([np.ones(2 * self.n), np.full(self.n, model.params.R)])
                self.lam_r, self.V_r = eigen(self.correction.G_r * scale[:, None] * scale[None, :], scale)
                self.n_residual = len(self.lam_r)
                self.n_belt += self.n_residual
        self.data = self._data(model, gram_values)
        # The NLP's parameter input as a DM, kept: converting a large numpy array to a DM costs ~0.2 us
        # per entry (0.43 s for the 2.4 million entries of the complete string NLP) and ca.vertcat of
        # DMs 0.34 s (measured), per NLP call otherwise. The frictional NLPs take their friction weights
        # in the first n entries, written in place per call (:meth:`nlp_parameters`).
        self._p: dict[bool, ca.DM] = {}

    def states(self, belt: np.ndarray) -> np.ndarray:
        """Window node states z (3 x n) for the NLP's belt variables (numeric)."""
        if self.condensed:
            return (self.z0 + self.V @ belt).reshape(3, -1)
        m = len(belt) - self.n_residual
        z = self.T @ belt[:m] + self.z_offset
        if self.n_residual:
            z = z + self.V_r @ belt[m:]
        return z.reshape(3, -1)

    def nlp_parameters(self, weights: np.ndarray | None) -> ca.DM:
        """The parameter input of this window's NLP: [friction weights (frictional NLP); data]."""
        friction = weights is not None
        if friction not in self._p:
            self._p[friction] = ca.DM(np.concatenate([np.zeros(self.n), self.data]) if friction else self.data)
        p = self._p[friction]
        if friction:
            p[0:self.n] = weights
        return p

    def _data(self, model: TyreModel, gram_values: np.ndarray | None) -> np.ndarray:
        """The numeric inputs of this window's NLP (its ``p`` after the friction weights): parameters,
        contact-point reference and the belt parametrisation, in :meth:`.static_nlp.IpoptNLP.split_data` order."""
        parts = [model.p, self.c_ref.ravel(order="F")]
        if self.condensed:
            parts += [self.z0, self.V.ravel(order="F"), self.lam]
        elif model.exact:
            parts += exact.window_data(model, self.nodes) + [gram_values]
        else:
            b = model.basis
            parts += [self.T.ravel(order="F"), model.stiffness, model.inflation_load, gram_values]
            if model.string is not None:
                parts += [b.phi_r.ravel(order="F"), b.phi_t.ravel(order="F")]
            if self.correction is not None:
                parts += [self.z_offset, model.static_offset[:2].ravel(order="F"), self.V_r.ravel(order="F"),
                          self.lam_r]
                if model.string is not None:
                    parts.append(model.correction.string_reference(self.nodes).ravel(order="F"))
        return np.concatenate(parts)


def eigen(G: np.ndarray, scale: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigen-pairs of a scaled flexibility G (beta rows scaled by R) above CONDENSATION_TOL of the largest:
    eigenvalues and the unscaled shapes V, so that the flexibility is V diag(lam) V^T."""
    lam, V = np.linalg.eigh(G)
    keep = lam > CONDENSATION_TOL * lam.max()
    return lam[keep], V[:, keep] / scale[:, None]



class PathState:
    """One solved (or initial) configuration on a window: belt coordinates, contact points, forces."""

    def __init__(self, model, window, belt, contact, deflection):
        self.model, self.window, self.belt, self.deflection = model, window, belt, deflection
        level = model.road_level(deflection)
        gap = contact[1] - np.asarray(model.road.height(ca.DM(contact[0]), level)).ravel()
        self.in_contact = gap < CONTACT_GAP
        if not self.in_contact.all():
            # out of contact an element carries no force (MODEL.md 4): its contact point is its free tip
            # (the interior-point solution leaves it ~1e-9 m away, with a ~1e-5 N barrier force)
            contact = contact.copy()
            free = ~self.in_contact
            contact[:, free] = self._free_tips(belt)[:, free]
        self.contact = contact
        self.eta = self._modal(belt)
        # the tread at the window states the NLP saw (with the static correction they hold the residual part)
        out = dict(zip(model.tread.name_out(), (np.asarray(v) for v in self._tread(belt, contact))))
        self.force, self.Q, self.tip = out["F"], out["Q"], out["tip"]
        self.road_y = np.asarray(model.road.height(ca.DM(contact[0]), level)).ravel()
        self.gap = contact[1] - self.road_y
        slope = np.asarray(model.road.slope(ca.DM(contact[0]))).ravel()
        norm = self.arc_factor = np.sqrt(1.0 + slope**2)
        # components along the road normal (-h', 1) and tangent (1, h'); flat road: F_y and F_x
        self.normal_force = np.where(self.in_contact, (self.force[1] - slope * self.force[0]) / norm, 0.0)
        self.tangential_force = np.where(self.in_contact, (self.force[0] + slope * self.force[1]) / norm, 0.0)
        self.slip = np.zeros(window.n)
        self.lam_x = self.lam_g = None  # multipliers of the NLP solution that produced this state

    def _window_states(self, belt) -> np.ndarray:
        """Node states z (3 x n) of the window as the NLP sees them."""
        if self.model.exact:  # [u_r, u_theta, psi]: the exact tread angle
            return self.model.node_states(belt, self.window.nodes)
        return self.window.states(belt)

    def _tread(self, belt, contact):
        w, model = self.window, self.model
        return model.mapped(model.tread, w.n)(model.theta[w.nodes][None, :], self._window_states(belt),
                                              np.zeros((3, w.n)), contact, np.zeros((2, w.n)), model.p)

    def _free_tips(self, belt) -> np.ndarray:
        return np.asarray(self._tread(belt, np.zeros((2, self.window.n)))[3])

    def _modal(self, belt):
        model, w = self.model, self.window
        if not w.condensed:
            return belt[:model.basis.n_modes]
        # exact reconstruction from the condensed solution: K eta = f_inflation + T^T Q(z, c)
        Q = np.asarray(self._tread(belt, self.contact)[1])
        return model.inflated.eta + w.T.T @ Q.ravel() / model.stiffness

    @classmethod
    def geometric_guess(cls, model, window, deflection, x_contact=None):
        """Start point: belt pushed radially so that the inflated tips which would penetrate the
        road sit on it (the geometric intersection), projected onto the kept modes."""
        level = model.road_level(deflection)
        tips = model.free_tips(model.inflated.eta)
        road = np.asarray(model.road.height(ca.DM(tips[0]), level)).ravel()
        push = np.maximum(road - tips[1], 0.0) / np.maximum(np.cos(model.theta), 0.2)
        # exact kinematics: the push is made inextensible (u_theta' = -u_r), as the belt responds; a
        # purely radial push compresses the hoop, and the exact Hessian there is indefinite
        tangential = exact.inextensible_u_theta(-push) if model.exact else 0.0 * push
        eta = model.inflated.eta + model.basis.project(-push, tangential)
        if not window.condensed:
            belt = np.r_[eta, np.zeros(window.n_residual)]
        else:
            scale = np.concatenate([np.ones(2 * window.n), np.full(window.n, model.params.R)])
            dz = window.T @ eta + window.z_offset - window.z0
            belt = np.linalg.lstsq(window.V * scale[:, None], dz * scale, rcond=None)[0]
        tips_w = model.free_tips(eta, window.nodes)
        x = tips_w[0] if x_contact is None else x_contact
        y = np.maximum(tips_w[1], np.asarray(model.road.height(ca.DM(x), level)).ravel())
        return cls(model, window, belt, np.array([x, y]), deflection)

    @classmethod
    def inflated(cls, model, window):
        belt = np.zeros(window.n_belt) if window.condensed else np.r_[model.inflated.eta, np.zeros(window.n_residual)]
        return cls(model, window, belt, window.c_ref.copy(), 0.0)

    @classmethod
    def from_solution(cls, model, window, x, deflection):
        nb, n = window.n_belt, window.n
        contact = window.c_ref + x[nb:nb + 2 * n].reshape(2, n)
        return cls(model, window, x[:nb], contact, deflection)
