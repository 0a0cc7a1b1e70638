"""Regenerate the calibrated parameter sets shipped in ``casadi_tyre/data`` (issue 13, item 4).

    python studies/calibrate_sets.py [NAME ...]      # all sets by default; about 5 minutes on 2 cores

Each set starts from the paper's set (``tsotras2009``) with the tyre's dimensions and inflation
pressure from its source, then fits, at the nominal pressure only, the recommended sidewall's
parameters to the source's vertical characteristic (``casadi_tyre/data/calibration/*.csv``, values with
their provenance); the other sidewall's own parameter is fitted next with everything else held, so
that one set serves both sidewall models. The belt radius R is solved so that the inflated free
radius R + u_r0 + l_tread equals the source's unloaded radius (recommended sidewall). How well the
other pressures are predicted is the study ``fig22_calibrated_sets.py``.
"""

from __future__ import annotations

import csv
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from casadi_tyre import Tyre  # noqa: E402
from casadi_tyre.identification.fit import FitData, fit  # noqa: E402
from casadi_tyre.io.tir import VerticalCurve, curve_data, with_free_radius  # noqa: E402
from casadi_tyre.parameters import SCHEMA, load_parameters  # noqa: E402

DATA = ROOT / "casadi_tyre" / "data"
CALIBRATION = DATA / "calibration"
#: fit passes at most, and the change of R (m) below which the radius has settled
MAX_PASSES = 3
R_TOL = 1e-6


@dataclass
class Source:
    """What a calibrated set is made from: dimensions and pressure (with provenance), its data file and
    the parameters fitted for each sidewall (the recommended one first)."""

    title: str
    csv: str
    provenance: str
    dimensions: dict[str, tuple[float, str]]  # name -> (value, where it comes from)
    unloaded_radius: tuple[float, str]
    fits: dict[str, list[str]]  # sidewall -> names, recommended sidewall first
    why: str  # why the recommended sidewall
    notes: list[str] = field(default_factory=list)

    @property
    def recommended(self) -> str:
        return next(iter(self.fits))


CHRONO = "projectchrono/chrono (BSD-3-Clause)"
SOURCES = {
    "truck_335_65r22_5": Source(
        title="Goodyear G275 MSA 335/65R22.5 truck tyre",
        csv="truck_335_65R22_5.csv",
        provenance=f"{CHRONO}, data/vehicle/feda/tires/335_65R22_5_G275MSA_60psi.tir (and the 40/70/95 psi files "
                   "for the pressure check): MF-Tyre 5.0 / PAC2002 export of 10-JUN-2010, test device CALSPAN",
        dimensions={"b": (0.335, "[DIMENSION] WIDTH (section width taken as the belt width)"),
                    "R_w": (0.2858, "[DIMENSION] RIM_RADIUS"),
                    "P": (4.14e5, "[GOODYEAR] INFLATION_PRESSURE = 4.14 bar (the 60 psi file)"),
                    "I_wheel": (3.5, "rim + hub + brake drum about the axle (estimate: 22.5-inch steel rim ~38 kg, "
                                     "radius of gyration ~0.24 m, 2.2; hub and drum ~1.3)")},
        unloaded_radius=(0.4987, "[DIMENSION] UNLOADED_RADIUS"),
        fits={"string": ["l_string", "k_tread_r"], "linear": ["k_r"]},
        why="normalised at the fit pressure, the string sidewall predicts the other files' stiffness at 2.7-6.5 bar "
            "within about 11 % (too soft at 6.5 bar), the linear one only within about 23 % (its k_r does not grow "
            "with the pressure), see fig22_calibrated_sets",
        notes=["k_tread_r is an effective value: it also carries the growth of the contact width with the load, "
               "which a plane model lacks (the source curve is soft at small deflections), so it is not a rubber "
               "property"],
    ),
    "passenger_185_80r14": Source(
        title="185/80 R14 passenger car tyre",
        csv="passenger_185_80R14.csv",
        provenance=f"{CHRONO}, data/vehicle/VW_microbus/json/mf_185_80R14.tir (PAC2002; inflation pressure "
                   "190000 Pa and test speed 16.7 m/s from its header comments; manufacturer not named)",
        dimensions={"b": (0.185, "[DIMENSION] WIDTH (section width taken as the belt width)"),
                    "R_w": (0.1778, "[DIMENSION] RIM_RADIUS"),
                    "P": (1.9e5, "header comment 'Infl. pressure (Pa) 190000'"),
                    "I_wheel": (0.25, "rim + hub + brake disc about the axle (estimate: 14-inch steel rim ~7.5 kg, "
                                      "radius of gyration ~0.14 m, 0.15; hub and disc ~0.1)")},
        unloaded_radius=(0.376, "[DIMENSION] UNLOADED_RADIUS"),
        fits={"string": ["l_string"], "linear": ["k_r"]},
        why="the source has one pressure only, so the pressure prediction cannot be checked on this tyre; "
            "the string sidewall is recommended because it carried the pressure effect of the truck tyre "
            "(fig22_calibrated_sets) while fitting this tyre's stiffness as well as the linear one",
        notes=["the source's characteristic is linear (F_z = VERTICAL_STIFFNESS * deflection, sampled at 8 loads "
               "up to 1.5 FNOMIN as casadi-tyre import-tir does); the model's is progressive, which sets the "
               "rms residual"],
    ),
}


def read_calibration(name: str) -> dict[str, np.ndarray]:
    """The columns of a calibration CSV (comment lines start with #); empty cells are NaN."""
    with (CALIBRATION / name).open(newline="") as fh:
        rows = list(csv.DictReader(line for line in fh if not line.startswith("#")))
    out = {"kind": np.array([r["kind"] for r in rows])}
    for key in rows[0]:
        if key != "kind":
            out[key] = np.array([float(r[key]) if r[key] else np.nan for r in rows])
    return out


def fit_data(src: Source, pressure: float) -> FitData:
    """The points the set is fitted to: the source's curve points at the fit pressure, or, when it gives
    only a nominal load and a linear stiffness, that line sampled like ``casadi-tyre import-tir``."""
    data = read_calibration(src.csv)
    curve = (data["kind"] == "curve") & (data["inflation_pressure_Pa"] == pressure)
    if curve.any():
        return FitData(data["deflection_m"][curve], data["vertical_load_N"][curve], source=src.csv)
    nominal = np.flatnonzero((data["kind"] == "nominal") & (data["inflation_pressure_Pa"] == pressure))[0]
    F0, kz = data["vertical_load_N"][nominal], data["vertical_stiffness_N_per_m"][nominal]
    r0 = src.unloaded_radius[0]
    line = VerticalCurve(R0=r0, F0=F0, q1=kz * r0 / F0, q2=0.0, pfz1=0.0, p_nom=pressure)
    sampled = curve_data(line, [pressure])
    return FitData(sampled.deflection_m, sampled.vertical_load_N, source=f"{src.csv} (linear, sampled)")


def calibrate(name: str) -> str:
    src = SOURCES[name]
    dims = {k: v for k, (v, _) in src.dimensions.items()}
    r0 = src.unloaded_radius[0]
    start = load_parameters("tsotras2009")
    params = with_free_radius(start.with_overrides(dims), r0, src.recommended)
    data = fit_data(src, dims["P"])
    # the fit holds R, but the fitted values move the inflated growth u_r0 and with it the free radius:
    # R is solved again after each pass and the fits repeated until R settles
    for sweep in range(1, MAX_PASSES + 1):
        results, R_before = {}, params.R
        for sidewall, names in src.fits.items():
            print(f"{name}, pass {sweep}: fitting {', '.join(names)} ({sidewall} sidewall) to {data.size} points",
                  flush=True)
            res = fit(data, params, names, sidewall)
            print(res.report(), flush=True)
            if not res.converged:
                raise SystemExit(f"{name}: the {sidewall} fit did not converge: {res.message}")
            results[sidewall] = res
            params = res.params
            if sidewall == src.recommended:
                params = with_free_radius(params, r0, sidewall)
        if abs(params.R - R_before) <= R_TOL:
            break
    # the shipped set's own residuals (after the last radius update)
    rms = {}
    for sidewall in src.fits:
        tyre = Tyre(params, sidewall=sidewall)
        load = np.array([tyre.solve_static(float(d), mu=0.0).vertical_load_N for d in data.deflection_m])
        rms[sidewall] = float(np.sqrt(np.mean((load / data.vertical_load_N - 1) ** 2)))
    text = _toml(name, src, params, results, rms, data)
    (DATA / f"{name}.toml").write_text(text, encoding="utf-8")
    return text


def _toml(name, src: Source, params, results, rms, data) -> str:
    lines = [f"# {src.title}: calibrated parameter set ({name}). SI units.",
             f"# Written by studies/calibrate_sets.py; source: {src.provenance}.",
             f"# Data: casadi_tyre/data/calibration/{src.csv} ({data.size} points at the nominal pressure only).",
             f"# Recommended sidewall: {src.recommended}; {src.why}."]
    for sidewall, res in results.items():
        lines.append(f"# {sidewall} sidewall: fitted {', '.join(res.names)} ({res.iterations} iterations, {res.message}); "
                     f"rms relative load residual of this set on the data {rms[sidewall]:.2%}.")
    lines += [f"# Note: {n}." for n in src.notes]
    lines.append("# Every other value is the paper's set (tsotras2009): not identified by vertical data.")
    lines.append("")
    fitted = {n: (sw, res) for sw, res in results.items() for n in res.names}
    for s in SCHEMA.values():
        value = params[s.name]
        text = str(value) if isinstance(value, int) else repr(float(value))
        if s.name in fitted:
            sw, res = fitted[s.name]
            i = res.names.index(s.name)
            why = f"fitted ({sw} sidewall), standard error {res.standard_errors[i]:.3g}"
        elif s.name in src.dimensions:
            why = src.dimensions[s.name][1]
        elif s.name == "R":
            why = (f"inflated free radius R + u_r0 + l_tread = {src.unloaded_radius[0]} m, "
                   f"{src.unloaded_radius[1]} ({src.recommended} sidewall)")
        else:
            why = "paper's set (tsotras2009)"
        lines.append(f"{s.name} = {text}  # {s.unit}, {why}")
    return "\n".join(lines) + "\n"


def main(argv: list[str]) -> int:
    names = argv or list(SOURCES)
    unknown = [n for n in names if n not in SOURCES]
    if unknown:
        print(f"unknown set(s) {unknown}; known: {', '.join(SOURCES)}", file=sys.stderr)
        return 2
    for n in names:
        print(calibrate(n))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
