"""Result objects with units in their names, ``to_dict()`` for JSON and CSV export."""

from __future__ import annotations

import math
import csv
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from .model.dynamics import EVENT_TYPES, FREE, STICK

if TYPE_CHECKING:  # pragma: no cover
    from .model.tyre import InflatedState, TyreModel
    from .parameters import Parameters


class _Pressures:
    """Pressures of per-element forces (force_x_N, force_y_N) over the element's contact area."""

    @property
    def pressure_vertical_Pa(self) -> np.ndarray:
        return self.force_y_N / self.element_area_m2

    @property
    def pressure_horizontal_Pa(self) -> np.ndarray:
        return self.force_x_N / self.element_area_m2


@dataclass
class ContactDistribution(_Pressures):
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
    #: static solves: the solver that produced the result, "newton" or "ipopt" ("none" without contact)
    method: str | None = None

    def to_dict(self) -> dict[str, Any]:
        out = {"status": self.status, "iterations": self.iterations, "time_s": self.time_s,
               "nlp_solves": self.nlp_solves, "fixed_point_iterations": self.fixed_point_iterations,
               "increments": self.increments}
        if self.method is not None:
            out["method"] = self.method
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
    #: exact derivatives (identification.Sensitivities) when solve_static(..., sensitivities=[...]) asked
    sensitivities: Any = field(default=None, repr=False)
    keep_breathing: bool = True  # a cut-off selection kept the breathing mode
    static_correction: bool = False  # the cut modes respond quasi-statically (docs/MODEL.md 2.3)
    kinematics: str = "linear"  # belt kinematics: "linear" (MODEL.md) or "nonlinear" (geometrically exact)

    @property
    def vertical_load_N(self) -> float:
        return float(self.contact.force_y_N.sum())

    @property
    def horizontal_force_N(self) -> float:
        return float(self.contact.force_x_N.sum())

    @property
    def contact_force_N(self) -> np.ndarray:
        """Sum of the road's forces on the tread elements, [X, Y] (N)."""
        return np.array([self.contact.force_x_N.sum(), self.contact.force_y_N.sum()])

    @property
    def force_balance_N(self) -> np.ndarray:
        """Wheel force minus the summed contact forces, [X, Y] (N): zero in equilibrium of the complete
        (or statically corrected) model; a truncated basis only balances the loads' projection on its modes."""
        return np.asarray(self.wheel_force_N, dtype=float) - self.contact_force_N

    @property
    def force_balance_relative(self) -> float:
        """|force balance| / |summed contact force| (0 without contact force)."""
        total = float(np.hypot(*self.contact_force_N))
        return float(np.hypot(*self.force_balance_N)) / total if total > 0 else 0.0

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
    def build(cls, model: "TyreModel", eta: np.ndarray, nodes: np.ndarray, contact: np.ndarray,
              force: np.ndarray, gap: np.ndarray, in_contact: np.ndarray, states: np.ndarray,
              slip: np.ndarray, deflection: float, mu: float, solver: "SolverStats | None",
              complete_eta: np.ndarray | None = None, string_Q: np.ndarray | None = None) -> "StaticResult":
        """Result from per-element arrays of a window (any order); elements are sorted by x.

        ``complete_eta`` (static correction only): the state in the complete basis, from which the belt
        field, the wheel force and the participation (kept modes and the cut modes' quasi-static
        amplitudes) are taken; ``eta`` stays the kept amplitudes. ``string_Q``: the string's node forces at
        ``eta`` when the solver has them (2 x n_nodes, N; the wheel force needs no second evaluation)."""
        order = np.argsort(contact[0])
        distribution = ContactDistribution(
            node=np.asarray(nodes)[order], x_m=contact[0][order], y_m=contact[1][order],
            force_x_N=force[0][order], force_y_N=force[1][order], gap_m=gap[order],
            in_contact=np.asarray(in_contact, bool)[order], state=np.asarray(states)[order], slip_m=slip[order],
            element_area_m2=model.params.b * model.params.ds,
        )
        shape, amplitudes = model, eta
        if complete_eta is not None:
            shape, amplitudes = model.correction.complete, complete_eta
        u = shape.node_states(amplitudes)
        if complete_eta is not None and model.string is not None:  # the corrected strings' own reaction
            wheel = model.correction.wheel_force(eta, complete_eta, nodes)
        else:
            wheel = shape.wheel_force(amplitudes, string_Q if complete_eta is None else None)
        j = shape.basis.breathing_column
        return cls(
            params=model.params, sidewall=model.sidewall,
            modes=_describe_modes(model.modes, model.keep_breathing),
            road=model.road.name, deflection_m=deflection, mu=mu, inflation=model.inflated,
            eta=eta, theta_rad=model.theta, u_r_m=u[0], u_theta_m=u[1], contact=distribution,
            wheel_force_N=wheel, participation=shape.basis.participation(amplitudes),
            breathing_participation_m=float(amplitudes[j]) if j is not None else 0.0, solver=solver,
            keep_breathing=model.keep_breathing,
            static_correction=model.static_correction,
            kinematics=model.kinematics,
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "deflection_m": self.deflection_m,
            "mu": self.mu,
            "sidewall": self.sidewall,
            "kinematics": self.kinematics,
            "modes": self.modes,
            "road": self.road,
            "vertical_load_N": self.vertical_load_N,
            "horizontal_force_N": self.horizontal_force_N,
            "wheel_force_N": self.wheel_force_N.tolist(),
            "force_balance_N": self.force_balance_N.tolist(),
            "force_balance_relative": self.force_balance_relative,
            "static_correction": self.static_correction,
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
            **({"sensitivities": self.sensitivities.to_dict(),
                "sensitivity_warnings": list(self.sensitivities.warnings)} if self.sensitivities is not None else {}),
        }

    def to_xarray(self):
        """The result as an :class:`xarray.Dataset`.

        Dimensions: ``element`` (the window's tread elements sorted by x; index = the element's belt
        node, so results with different windows align under an outer join), ``node`` (every belt node),
        ``mode`` (labels "n_group" with coordinates ``n`` and ``group``), ``column`` (modal basis
        columns) and ``axis`` (x, y). Scalars are 0-d variables. Units in ``attrs["units"]`` (from the
        SI suffixes; "1" dimensionless), descriptions in ``attrs["long_name"]``; the dataset's attrs
        hold the parameter values (``param_<name>``), sidewall, modes, road, mu, deflection and the
        package version.
        """
        import xarray as xr

        c = self.contact
        elem = ("element",)
        labels = [(n, g) for n, g, _ in self.participation]
        data = {
            "y_m": (elem, c.y_m), "force_x_N": (elem, c.force_x_N), "force_y_N": (elem, c.force_y_N),
            "gap_m": (elem, c.gap_m), "in_contact": (elem, np.asarray(c.in_contact, bool)),
            "state": (elem, np.asarray(c.state, dtype=str)), "slip_m": (elem, c.slip_m),
            "pressure_vertical_Pa": (elem, c.pressure_vertical_Pa),
            "pressure_horizontal_Pa": (elem, c.pressure_horizontal_Pa),
            "u_r_m": (("node",), self.u_r_m), "u_theta_m": (("node",), self.u_theta_m),
            "eta_m": (("column",), np.asarray(self.eta)),
            "participation_m": (("mode",), np.array([a for _, _, a in self.participation], dtype=float)),
            "wheel_force_N": (("axis",), np.asarray(self.wheel_force_N, dtype=float)),
            "force_balance_N": (("axis",), self.force_balance_N),
            "vertical_load_N": ((), self.vertical_load_N), "horizontal_force_N": ((), self.horizontal_force_N),
            "contact_length_m": ((), self.contact_length_m),
            "peak_pressure_vertical_Pa": ((), self.peak_pressure_vertical_Pa),
            "peak_pressure_horizontal_Pa": ((), self.peak_pressure_horizontal_Pa),
            "deflection_m": ((), float(self.deflection_m)), "mu": ((), float(self.mu)),
            "breathing_participation_m": ((), self.breathing_participation_m),
            "element_area_m2": ((), float(c.element_area_m2)),
            "u_r0_m": ((), float(self.inflation.u_r0)),
        }
        coords = {
            "element": np.asarray(c.node, dtype=int), "x_m": (elem, c.x_m),
            "element_theta_rad": (elem, np.asarray(self.theta_rad)[np.asarray(c.node, dtype=int)]),
            "node": np.arange(len(self.theta_rad)), "theta_rad": (("node",), np.asarray(self.theta_rad)),
            "column": np.arange(len(self.eta)), "axis": ["x", "y"], **_mode_coords(labels),
        }
        return _label(xr.Dataset(data, coords, attrs=self._dataset_attrs()))

    def _dataset_attrs(self) -> dict[str, Any]:
        attrs = {"title": "casadi_tyre static contact equilibrium", "casadi_tyre_version": _version(),
                 "sidewall": self.sidewall, "kinematics": self.kinematics, "modes": self.modes, "road": self.road,
                 "mu": float(self.mu), "deflection_m": float(self.deflection_m),
                 "static_correction": int(self.static_correction)}
        if self.params.source:
            attrs["parameter_source"] = str(self.params.source)
        attrs.update({f"param_{k}": v for k, v in self.params.to_dict().items()})
        return attrs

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


# --- labelled datasets (xarray) ---------------------------------------------------------------------

#: SI suffix of a name -> unit (longest suffix first: "_m2" before "_m")
UNIT_SUFFIXES = (("_m2", "m2"), ("_rad", "rad"), ("_Pa", "Pa"), ("_N", "N"), ("_J", "J"), ("_m", "m"),
                 ("_s", "s"))
#: descriptions of the dataset variables (CF long_name)
LONG_NAMES = {
    "x_m": "contact point x (free tip x out of contact)", "y_m": "contact point y",
    "force_x_N": "horizontal force of the road on the tread element",
    "force_y_N": "vertical force of the road on the tread element",
    "gap_m": "gap of the contact point above the road", "in_contact": "element in contact",
    "state": "element state (free, stick, slip)", "slip_m": "contact point movement in the last increment",
    "pressure_vertical_Pa": "vertical contact pressure", "pressure_horizontal_Pa": "horizontal contact pressure",
    "element": "belt node of the tread element", "element_theta_rad": "angle of the element's node",
    "node": "belt node", "theta_rad": "node angle from the downward vertical",
    "u_r_m": "radial belt displacement", "u_theta_m": "tangential belt displacement",
    "mode": "ring mode (n, group)", "n": "circumferential wave number", "group": "mode group",
    "column": "modal basis column", "eta_m": "modal amplitude", "participation_m":
    "mode participation (|eta| over the cos/sin pair; n = 0 signed)",
    "vertical_load_N": "vertical load", "horizontal_force_N": "horizontal force",
    "contact_length_m": "contact length", "peak_pressure_vertical_Pa": "peak vertical pressure",
    "peak_pressure_horizontal_Pa": "peak |horizontal pressure|", "wheel_force_N": "force of the belt on the wheel",
    "force_balance_N": "wheel force minus the summed contact forces",
    "axis": "force component", "deflection_m": "road deflection", "mu": "friction coefficient",
    "breathing_participation_m": "breathing (n = 0 tangential) amplitude", "element_area_m2": "tread element area",
    "time": "time", "energy_J": "kinetic + potential energy", "event": "transition type",
    "events": "number of transitions", "u_r0_m": "radial growth under inflation",
}


def unit_of(name: str) -> str:
    """The unit of a result name from its SI suffix (``force_y_N`` -> "N"); "1" (dimensionless) else."""
    for suffix, unit in UNIT_SUFFIXES:
        if name.endswith(suffix):
            return unit
    return "1"


def _label(ds):
    """Units on every variable and coordinate (an explicit entry wins), long names where known."""
    for name in list(ds.variables):
        var = ds[name].variable if name in ds.data_vars else ds.coords[name].variable
        base = name[len("final_"):] if name.startswith("final_") else name
        var.attrs.setdefault("units", unit_of(base))
        if base in LONG_NAMES:
            var.attrs.setdefault("long_name", LONG_NAMES[base])
    return ds


def _version() -> str:
    from ._version import __version__

    return __version__


def _mode_coords(labels):
    return {"mode": [f"{n}_{g}" for n, g in labels], "n": ("mode", np.array([n for n, _ in labels], dtype=int)),
            "group": ("mode", np.array([g for _, g in labels], dtype=str))}


def _describe_modes(selection, keep_breathing: bool = True) -> str:
    if selection is None or selection == "complete":
        return "complete"
    if isinstance(selection, (int, float)):
        return f"f_cut={float(selection):g}Hz" + ("" if keep_breathing else ",no-breathing")
    return "list:" + ",".join(f"{n}{g[0]}" for n, g in selection)


def participation_history(basis, eta: np.ndarray) -> tuple[list[tuple[int, str]], np.ndarray]:
    """:meth:`ModalBasis.participation` of every column of ``eta`` (modes x t) at once: the (n, group)
    labels and their amplitudes (labels x t), the same numbers (sums of squares in column order)."""
    eta = np.asarray(eta, dtype=float).reshape(len(basis.columns), -1)
    labels = [(mode.n, mode.group) for mode in basis.modes]
    row = {key: i for i, key in enumerate(labels)}
    acc = np.zeros((len(labels), eta.shape[1]))
    for j, (mode, _) in enumerate(basis.columns):
        acc[row[mode.key]] += eta[j] ** 2
    amp = np.sqrt(acc)
    for i, mode in enumerate(basis.modes):
        if mode.n == 0:
            amp[i] = eta[next(j for j, (m, _) in enumerate(basis.columns) if m is mode)]
    return labels, amp


@dataclass
class TransientResult:
    """A transient run: histories on the output grid, pressure snapshots, final state, event log."""

    scenario: Any
    mu: float
    t_s: np.ndarray = field(repr=False)
    deflection_m: np.ndarray = field(repr=False)
    vertical_load_N: np.ndarray = field(repr=False)
    horizontal_force_N: np.ndarray = field(repr=False)
    energy_J: np.ndarray = field(repr=False)  # kinetic + potential (belt, inflation, sidewall, tread)
    eta: np.ndarray = field(repr=False)  # modal amplitudes (n_modes x n_t), m
    participation_labels: list[tuple[int, str]] = field(repr=False)
    participation_m: np.ndarray = field(repr=False)  # per (n, group) x n_t
    snapshots: dict[float, dict[str, list]] = field(repr=False)
    final: StaticResult = field(repr=False)
    events: dict[str, int] = field(default_factory=dict)
    solver: SolverStats | None = None
    settling: dict[str, float] = field(default_factory=dict)
    # the run's window: its nodes (window order), their element modes (n x n_t: FREE, STICK, SLIP_FWD,
    # SLIP_BWD of casadi_tyre.model.dynamics) and the flat-road height history (m, tyre frame)
    window_nodes: np.ndarray = field(default=None, repr=False)
    element_mode: np.ndarray = field(default=None, repr=False)
    road_level_m: np.ndarray = field(default=None, repr=False)

    @classmethod
    def build(cls, model, hybrid, grid, states, par, stats, scenario, mu, snapshot_times=()) -> "TransientResult":
        """Result from the state history of a :class:`HybridModel` (integrator and stepper paths)."""
        n_t, n, L = len(grid), hybrid.n, hybrid.layout
        # the parameter vector is shared by every time (not repeated: it holds the window's mode shapes)
        out = hybrid.outputs.map(n_t, [False, True], [False] * hybrid.outputs.n_out())(states, par)
        c = np.asarray(out[0]).reshape(2, n_t, n)
        F = np.asarray(out[1]).reshape(2, n_t, n)
        energy = np.asarray(hybrid.energy.map(n_t, [False, True], [False])(states, par)).ravel()
        return cls.from_arrays(model, hybrid.nodes, grid, states[L.eta], states[L.mode], states[L.X], c, F,
                               np.asarray(out[5]).ravel(), energy, states[L.events, -1], stats, scenario, mu,
                               snapshot_times)

    @classmethod
    def from_arrays(cls, model, nodes, grid, eta, modes, X, c, F, level, energy, counts, stats, scenario, mu,
                    snapshot_times=(), complete_eta=None) -> "TransientResult":
        """Result from histories: eta (modes x t), element modes and contact points X (n x t), contact
        points c and forces F (2 x t x n), road level (t), energy (t), event counts (4); ``complete_eta``:
        the final state in the complete basis (static correction, see :meth:`StaticResult.build`)."""
        n_t, n = len(grid), len(nodes)
        cx, cy = c
        Fx, Fy = F
        # participation combined over cos/sin pairs (n = 0 keeps its sign)
        labels, amp = participation_history(model.basis, eta)
        area = model.params.b * model.params.ds
        snapshots = {}
        for ts in snapshot_times:
            k = int(np.argmin(np.abs(grid - ts)))
            on = np.abs(modes[:, k] - FREE) > 0.5
            order = np.argsort(cx[k][on])
            snapshots[float(grid[k])] = {"x_m": cx[k][on][order].tolist(),
                                         "pressure_vertical_Pa": (Fy[k][on][order] / area).tolist(),
                                         "pressure_horizontal_Pa": (Fx[k][on][order] / area).tolist()}
        mode_end = modes[:, -1]
        in_contact = np.abs(mode_end - FREE) > 0.5
        labels_state = np.where(~in_contact, "free", np.where(np.abs(mode_end - STICK) < 0.5, "stick", "slip"))
        slip = np.where(in_contact, X[:, -1] - X[:, -2], 0.0) if n_t > 1 else np.zeros(n)
        gap = cy[-1] - np.asarray(model.road.height(ca.DM(cx[-1]), level[-1])).ravel()
        final = StaticResult.build(model, eta[:, -1], nodes, np.array([cx[-1], cy[-1]]),
                                   np.array([Fx[-1], Fy[-1]]), np.where(in_contact, 0.0, gap), in_contact,
                                   labels_state, slip, float(scenario.deflection), mu, stats, complete_eta)
        Fz = Fy.sum(axis=1)
        hold = grid >= scenario.ramp_start + scenario.ramp_time + 0.9 * scenario.hold_time
        variation = float(np.max(np.abs(Fz[hold] - Fz[-1])) / max(abs(Fz[-1]), 1e-12)) if hold.any() else float("nan")
        return cls(
            scenario=scenario, mu=mu, t_s=grid, deflection_m=level - model.road_level(0.0), vertical_load_N=Fz,
            horizontal_force_N=Fx.sum(axis=1), energy_J=energy, eta=eta, participation_labels=labels,
            participation_m=amp, snapshots=snapshots, final=final,
            events={k: int(round(v)) for k, v in zip(EVENT_TYPES, counts)}, solver=stats,
            settling={"criterion": "max |F_z(t) - F_z(end)| / F_z(end) over the last 10 % of the hold",
                      "value": variation, "settled": bool(variation <= 1e-3)},
            window_nodes=np.asarray(nodes), element_mode=modes, road_level_m=level,
        )

    def to_xarray(self):
        """The run as an :class:`xarray.Dataset`: histories over ``time`` (vertical_load_N,
        horizontal_force_N, deflection_m, energy_J; participation_m over (mode, time), eta_m over
        (column, time)), the event counts over ``event``, and the final state (the static result's
        variables, prefixed ``final_``, on the same element/node/mode/column dimensions). Units and
        attrs as in :meth:`StaticResult.to_xarray`, plus the scenario."""
        final = self.final.to_xarray()
        final = final.rename({k: f"final_{k}" for k in final.data_vars})
        ds = final.assign({
            "vertical_load_N": (("time",), self.vertical_load_N),
            "horizontal_force_N": (("time",), self.horizontal_force_N),
            "deflection_m": (("time",), self.deflection_m), "energy_J": (("time",), self.energy_J),
            "participation_m": (("mode", "time"), self.participation_m), "eta_m": (("column", "time"), self.eta),
            "events": (("event",), np.array([self.events.get(k, 0) for k in EVENT_TYPES], dtype=int)),
        })
        ds = ds.assign_coords(time=("time", self.t_s), t_s=("time", self.t_s), event=list(EVENT_TYPES))
        ds.coords["time"].attrs.update(units="s")
        s = self.scenario
        ds.attrs.update(title="casadi_tyre transient run", mu=float(self.mu),
                        deflection_m=float(s.deflection), ramp_time_s=float(s.ramp_time),
                        hold_time_s=float(s.hold_time), ramp_start_s=float(s.ramp_start),
                        drop_velocity_m_s=float(s.drop_velocity), inflation=str(s.inflation), settled=int(bool(self.settling.get("settled", False))))
        if self.solver is not None:
            ds.attrs["method"] = str(self.solver.extra.get("method", ""))
        return _label(ds)

    @property
    def kinematics(self) -> str:
        """Belt kinematics of the run ("linear" or "nonlinear"), as its final state records it."""
        return self.final.kinematics

    def participation(self, n: int, group: str) -> np.ndarray:
        """History of one (n, group) participation (m)."""
        return self.participation_m[self.participation_labels.index((n, group))]

    def to_dict(self) -> dict[str, Any]:
        out = self.final.to_dict()
        out.update({
            "scenario": {"deflection_m": self.scenario.deflection, "ramp_time_s": self.scenario.ramp_time,
                         "hold_time_s": self.scenario.hold_time, "inflation": self.scenario.inflation},
            "history": {"t_s": self.t_s.tolist(), "vertical_load_N": self.vertical_load_N.tolist(),
                        "deflection_m": self.deflection_m.tolist()},
            "events": dict(self.events, total=sum(self.events.values())),
            "integrator": self.solver.to_dict() if self.solver else None,
            "settling": self.settling,
            "snapshots": {f"{t:.6g}": s for t, s in self.snapshots.items()},
        })
        return out

    def to_csv(self, path: str | Path) -> Path:
        """History: t, deflection, vertical load, horizontal force and every (n, group) participation."""
        path = Path(path)
        with path.open("w", newline="") as fh:
            out = csv.writer(fh)
            out.writerow(["t_s", "deflection_m", "vertical_load_N", "horizontal_force_N"]
                         + [f"participation_{n}_{g}_m" for n, g in self.participation_labels])
            for k in range(len(self.t_s)):
                out.writerow([self.t_s[k], self.deflection_m[k], self.vertical_load_N[k],
                              self.horizontal_force_N[k], *self.participation_m[:, k]])
        return path

    def to_npz(self, path: str | Path) -> Path:
        path = Path(path)
        np.savez_compressed(path, t_s=self.t_s, deflection_m=self.deflection_m, vertical_load_N=self.vertical_load_N,
                            horizontal_force_N=self.horizontal_force_N, eta=self.eta,
                            participation_m=self.participation_m,
                            participation_labels=np.array([f"{n}:{g}" for n, g in self.participation_labels]))
        return path



@dataclass
class RollingResult(_Pressures):
    """Steady rolling on a flat track (docs/MODEL.md 9.4): forces, the contact along the window (sorted
    front to rear), the slip ratio, the effective rolling radius and the power balance (SI units)."""

    params: "Parameters"
    sidewall: str
    modes: str
    deflection_m: float
    speed_m_s: float
    spin_rad_s: float  # Omega = -Omega_z > 0
    effective_rolling_radius_m: float  # R_e = V / Omega at free rolling
    slip_ratio: float  # K = (Omega R_e - V) / V
    free_rolling: bool  # zero drive torque (no slip or torque imposed)
    mu: float
    eta: np.ndarray = field(repr=False)
    x_m: np.ndarray = field(repr=False)  # deformed tip (contact point) x per window point
    y_m: np.ndarray = field(repr=False)
    force_x_N: np.ndarray = field(repr=False)
    force_y_N: np.ndarray = field(repr=False)
    gap_m: np.ndarray = field(repr=False)
    slip_speed_m_s: np.ndarray = field(repr=False)  # dxi/dt: tip speed on the road
    state: np.ndarray = field(repr=False)  # "free" | "stick" | "slip"
    element_area_m2: float = 0.0
    wheel_torque_Nm: float = 0.0  # drive torque M = sum (x F_y - y F_x), the road forces' moment about the axle
    rim_torque_Nm: float = 0.0  # the linear belt's rim-side value 2 pi R^2 k_theta eta_rotation
    power_W: dict = field(default_factory=dict)
    solver: dict = field(default_factory=dict)
    history: dict | None = field(default=None, repr=False)  # transient: arrays per step (t_s, forces, ...)
    # the contact integrals' weight of each element's force (1, but at a located stick/slip boundary's cells,
    # docs/MODEL.md 9.4: the kink weights); force_*_N and the pressures are the elements' own (point) values
    force_weight: np.ndarray | None = field(default=None, repr=False)
    snapshots: list = field(default_factory=list, repr=False)  # transient: contact fields at requested times
    rig: str = "flat"  # "flat" (track) or "drum" (steady or transient rolling on a drum, solvers/rolling_rig.py)
    drum_radius_m: float | None = None
    # per window point: the road coordinate s (arc length along the surface, m) and the force along the road's
    # tangent (N); None: the flat track's x and force_x
    road_s_m: np.ndarray | None = field(default=None, repr=False)
    force_tangential_N: np.ndarray | None = field(default=None, repr=False)

    @property
    def in_contact(self) -> np.ndarray:
        return self.state != "free"

    @property
    def vertical_load_N(self) -> float:
        return float(self.force_y_N.sum() if self.force_weight is None else self.force_y_N @ self.force_weight)

    @property
    def longitudinal_force_N(self) -> float:
        return float(self.force_x_N.sum() if self.force_weight is None else self.force_x_N @ self.force_weight)

    @property
    def surface_force_N(self) -> float:
        """The road's force on the tyre along its surface (N): F_x on the flat track; on a drum the sum of the
        tangential components, F_x (1 + r_L / R_d) at zero torque (r_L the axle-to-surface distance), whose
        power -F V is what the drum delivers (ISO 28580's F_r = F_t (1 + r_L / R))."""
        if self.force_tangential_N is None:
            return self.longitudinal_force_N
        t = self.force_tangential_N
        return float(t.sum() if self.force_weight is None else t @ self.force_weight)

    @property
    def rolling_resistance_N(self) -> float | None:
        """-F_x at free rolling on the flat track, minus the surface force (:attr:`surface_force_N`) on a drum
        (so that F_r V is the power the road delivers); None otherwise."""
        return -self.surface_force_N if self.free_rolling else None

    @property
    def contact_length_m(self) -> float:
        """Distance between the outermost contact points along the road (on a drum: the arc length)."""
        x = (self.x_m if self.road_s_m is None else self.road_s_m)[self.in_contact]
        return float(x.max() - x.min()) if x.size else 0.0

    @classmethod
    def build(cls, model: "TyreModel", grid, eta, fields, deflection, speed, spin, R_e, slip, mu, D_theta,
              solver, refine, free_rolling: bool, contact_gap: float, slip_speed: float,
              weight: np.ndarray | None = None, rig=None) -> "RollingResult":
        """Result from the solver's window fields [F, q, q_rate, power, E, rate, slip speed, gap]; a point is
        in contact when its gap is below ``contact_gap`` (m) and slips above ``slip_speed`` (m/s). F: the
        elements' own forces; ``weight`` (1 x J or None): their weights in the contact integrals (power carries
        them already). ``rig``: (rig, road level) of a drum (solvers/rolling_rig.py; None or a flat rig: the
        flat track)."""
        p = model.params
        F, q, _, power, E, _, v, gap = fields
        v, gap, power, E = v.ravel(), gap.ravel(), power.ravel(), E.ravel()
        contact = gap < contact_gap
        state = np.where(~contact, "free", np.where(np.abs(v) > slip_speed, "slip", "stick"))
        j = next(j for j, (mode, _) in enumerate(model.basis.columns) if mode.key == (0, "rotation"))
        rim = 2 * math.pi * p.R**2 * p.k_theta * float(eta[j])
        Fx, Fy = F[0], F[1]
        weight = None if weight is None else np.asarray(weight, dtype=float).ravel()
        Wx, Wy = (Fx, Fy) if weight is None else (Fx * weight, Fy * weight)  # in the integrals
        torque = float(np.sum(q[0] * Wy - q[1] * Wx))
        drum = rig is not None and rig[0].radius is not None
        Ft = rig[0].components(F, q, rig[1])[0] if drum else Fx  # along the road's surface
        Wt = Ft if weight is None else Ft * weight
        K = (spin * R_e - speed) / speed if slip is None else slip
        Deta = D_theta @ eta
        flow = spin / grid.dtheta  # elements per second through a window point
        power_W = {
            "input": torque * spin - float(Wt.sum()) * speed,
            "tread_damping": float(power.sum()),
            "belt_damping": spin**2 * float(np.sum(p.beta * model.basis.stiffness * Deta**2)),
            "sliding": float(np.sum(np.abs(Wt * v)[contact])),
            "relaxation_outflow": float(E[-1]) * flow,
        }
        power_W["dissipation"] = sum(power_W[k] for k in ("tread_damping", "belt_damping", "sliding",
                                                           "relaxation_outflow"))
        power_W["balance_error"] = power_W["input"] - power_W["dissipation"]
        return cls(params=p, sidewall=model.sidewall, modes=_describe_modes(model.modes), deflection_m=deflection,
                   speed_m_s=speed, spin_rad_s=spin, effective_rolling_radius_m=R_e, slip_ratio=float(K),
                   free_rolling=free_rolling, mu=mu,
                   eta=eta, x_m=q[0], y_m=q[1], force_x_N=Fx, force_y_N=Fy, gap_m=gap, slip_speed_m_s=v,
                   state=state, element_area_m2=p.b * p.ds / refine, wheel_torque_Nm=torque, rim_torque_Nm=rim,
                   power_W=power_W, solver=solver, force_weight=weight,
                   **({"rig": "drum", "drum_radius_m": rig[0].radius, "road_s_m": rig[0].coordinates(q, rig[1])[0],
                       "force_tangential_N": Ft} if drum else {}))

    def to_dict(self) -> dict[str, Any]:
        m = self.in_contact
        return {
            "deflection_m": self.deflection_m, "speed_m_s": self.speed_m_s, "spin_rad_s": self.spin_rad_s,
            "slip_ratio": self.slip_ratio, "mu": self.mu, "sidewall": self.sidewall, "modes": self.modes,
            "vertical_load_N": self.vertical_load_N, "longitudinal_force_N": self.longitudinal_force_N,
            "wheel_torque_Nm": self.wheel_torque_Nm, "rim_torque_Nm": self.rim_torque_Nm,
            "effective_rolling_radius_m": self.effective_rolling_radius_m,
            "rolling_resistance_N": self.rolling_resistance_N, "contact_length_m": self.contact_length_m,
            "rig": self.rig, "drum_radius_m": self.drum_radius_m,
            **({} if self.force_tangential_N is None else {"surface_force_N": self.surface_force_N}),
            "contact": {"x_m": self.x_m[m].tolist(), "pressure_vertical_Pa": self.pressure_vertical_Pa[m].tolist(),
                        "pressure_horizontal_Pa": self.pressure_horizontal_Pa[m].tolist(),
                        "state": self.state[m].tolist()},
            "power_W": dict(self.power_W), "solver": dict(self.solver), "parameters": self.params.to_dict(),
            **({} if self.history is None else
               {"history": {k: np.asarray(v).tolist() for k, v in self.history.items()},
                "snapshots": list(self.snapshots)}),
        }
