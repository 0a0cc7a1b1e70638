"""Result objects with units in their names, ``to_dict()`` for JSON and CSV export."""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from .model.tyre import InflatedState, TyreModel
    from .parameters import Parameters


@dataclass
class ContactDistribution:
    """Per tread element of the solver's window, sorted by the contact point x (SI units)."""

    node: np.ndarray  # node index
    x_m: np.ndarray  # contact point X_c (free tip x when out of contact)
    y_m: np.ndarray
    force_x_N: np.ndarray  # force of the road on the tyre
    force_y_N: np.ndarray
    gap_m: np.ndarray  # distance of the contact point above the road
    in_contact: np.ndarray  # bool
    state: np.ndarray  # "free" | "stick" | "slip"
    slip_m: np.ndarray  # X_c movement in the last load increment
    element_area_m2: float

    @property
    def pressure_vertical_Pa(self) -> np.ndarray:
        return self.force_y_N / self.element_area_m2

    @property
    def pressure_horizontal_Pa(self) -> np.ndarray:
        return self.force_x_N / self.element_area_m2

    def in_contact_only(self) -> dict[str, list]:
        m = self.in_contact
        return {
            "x_m": self.x_m[m].tolist(),
            "pressure_vertical_Pa": self.pressure_vertical_Pa[m].tolist(),
            "pressure_horizontal_Pa": self.pressure_horizontal_Pa[m].tolist(),
            "state": self.state[m].tolist(),
            "node": self.node[m].tolist(),
        }


@dataclass
class SolverStats:
    status: str
    iterations: int
    time_s: float
    nlp_solves: int = 1
    fixed_point_iterations: int = 0
    increments: int = 1
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        out = {"status": self.status, "iterations": self.iterations, "time_s": self.time_s,
               "nlp_solves": self.nlp_solves, "fixed_point_iterations": self.fixed_point_iterations,
               "increments": self.increments}
        out.update(self.extra)
        return out


@dataclass
class StaticResult:
    """Static contact equilibrium for one load case (MODEL.md sections 4 and 6)."""

    params: "Parameters"
    sidewall: str
    modes: str
    road: str
    deflection_m: float
    mu: float
    inflation: "InflatedState"
    eta: np.ndarray = field(repr=False)  # modal amplitudes, m
    theta_rad: np.ndarray = field(repr=False)  # every node
    u_r_m: np.ndarray = field(repr=False)
    u_theta_m: np.ndarray = field(repr=False)
    contact: ContactDistribution = field(repr=False)
    wheel_force_N: np.ndarray = field(repr=False)  # force the belt passes to the wheel [X, Y]
    participation: list[tuple[int, str, float]] = field(repr=False)
    breathing_participation_m: float = 0.0
    solver: SolverStats | None = None

    @property
    def vertical_load_N(self) -> float:
        return float(self.contact.force_y_N.sum())

    @property
    def horizontal_force_N(self) -> float:
        return float(self.contact.force_x_N.sum())

    @property
    def contact_length_m(self) -> float:
        x = self.contact.x_m[self.contact.in_contact]
        return float(x.max() - x.min()) if x.size else 0.0

    @property
    def peak_pressure_vertical_Pa(self) -> float:
        return float(self.contact.pressure_vertical_Pa.max())

    @property
    def peak_pressure_horizontal_Pa(self) -> float:
        return float(np.abs(self.contact.pressure_horizontal_Pa).max())

    @classmethod
    def from_state(cls, model: "TyreModel", state, deflection: float, mu: float, stats) -> "StaticResult":
        w = state.window
        order = np.argsort(state.contact[0])
        moved = np.abs(state.slip) > 1e-10
        label = np.where(~state.in_contact, "free", np.where(moved & (mu > 0), "slip", "stick"))
        if mu == 0:
            label = np.where(state.in_contact, "slip", "free")  # frictionless: contact slides freely
        contact = ContactDistribution(
            node=w.nodes[order], x_m=state.contact[0][order], y_m=state.contact[1][order],
            force_x_N=state.force[0][order], force_y_N=state.force[1][order], gap_m=state.gap[order],
            in_contact=state.in_contact[order], state=label[order], slip_m=state.slip[order],
            element_area_m2=model.params.b * model.params.ds,
        )
        u = model.node_states(state.eta)
        j = model.basis.breathing_column
        return cls(
            params=model.params, sidewall=model.sidewall, modes=_describe_modes(model.modes),
            road=model.road.name, deflection_m=deflection, mu=mu, inflation=model.inflated,
            eta=state.eta, theta_rad=model.theta, u_r_m=u[0], u_theta_m=u[1], contact=contact,
            wheel_force_N=model.wheel_force(state.eta), participation=model.basis.participation(state.eta),
            breathing_participation_m=float(state.eta[j]) if j is not None else 0.0,
            solver=SolverStats(stats.status, stats.iterations, stats.time_s, stats.nlp_solves,
                               stats.fixed_point_iterations, stats.increments),
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "deflection_m": self.deflection_m,
            "mu": self.mu,
            "sidewall": self.sidewall,
            "modes": self.modes,
            "road": self.road,
            "vertical_load_N": self.vertical_load_N,
            "horizontal_force_N": self.horizontal_force_N,
            "wheel_force_N": self.wheel_force_N.tolist(),
            "contact_length_m": self.contact_length_m,
            "peak_pressure_vertical_Pa": self.peak_pressure_vertical_Pa,
            "peak_pressure_horizontal_Pa": self.peak_pressure_horizontal_Pa,
            "contact": self.contact.in_contact_only(),
            "belt": {"theta_rad": self.theta_rad.tolist(), "u_r_m": self.u_r_m.tolist(),
                     "u_theta_m": self.u_theta_m.tolist()},
            "participation": [{"n": n, "group": g, "amplitude_m": a} for n, g, a in self.participation],
            "breathing_participation_m": self.breathing_participation_m,
            "inflation": self.inflation.to_dict(),
            "solver": self.solver.to_dict() if self.solver else None,
            "parameters": self.params.to_dict(),
        }

    def to_csv(self, path: str | Path) -> Path:
        """Write the in-contact distribution: x, vertical and horizontal pressure, state, node."""
        path = Path(path)
        rows = self.contact.in_contact_only()
        with path.open("w", newline="") as fh:
            out = csv.writer(fh)
            out.writerow(["x_m", "pressure_vertical_Pa", "pressure_horizontal_Pa", "state", "node"])
            out.writerows(zip(*(rows[k] for k in ("x_m", "pressure_vertical_Pa", "pressure_horizontal_Pa",
                                                   "state", "node"))))
        return path


def _describe_modes(selection) -> str:
    if selection is None or selection == "complete":
        return "complete"
    if isinstance(selection, (int, float)):
        return f"f_cut={float(selection):g}Hz"
    return "list:" + ",".join(f"{n}{g[0]}" for n, g in selection)
