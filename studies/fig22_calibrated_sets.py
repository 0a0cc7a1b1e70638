"""Calibrated sets (issue 13, item 5): vertical stiffness and contact length against load and inflation
pressure for the shipped real-tyre sets, with the source data overlaid, both sidewall models.

The sets were fitted at the nominal pressure only (studies/calibrate_sets.py). The truck tyre's source
gives the stiffness at three more pressures: the model's prediction there is the check of the pressure
effect (the string's tension grows with P; the linear k_r does not, only the belt's own tension P b R).
Stiffness at a pressure: the secant F_z / rho at the source's nominal point rho = FNOMIN / C_z.
"""

import sys
from pathlib import Path

import numpy as np

from casadi_tyre import Tyre

from _common import Checks, plt, save, write_csv

sys.path.insert(0, str(Path(__file__).resolve().parent))
from calibrate_sets import SOURCES, fit_data, read_calibration  # noqa: E402

SIDEWALLS = ("string", "linear")
#: deflections of the contact-length curves, in units of the source's nominal deflection FNOMIN / C_z
DEFLECTION_FACTORS = (0.25, 0.5, 0.75, 1.0, 1.25)
#: pressures of those curves, in units of the set's nominal pressure
PRESSURE_FACTORS = (0.75, 1.0, 1.25)


def main():
    check = Checks("Fig. 22 (calibrated sets)")
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.5))
    rows, pressure_error = [], {}
    for (name, src), (ax_curve, ax_k, ax_len) in zip(SOURCES.items(), axes):
        data = read_calibration(src.csv)
        nominal = data["kind"] == "nominal"
        P_src, k_src, F_src = (data[k][nominal] for k in ("inflation_pressure_Pa", "vertical_stiffness_N_per_m",
                                                          "vertical_load_N"))
        P0 = src.dimensions["P"][0]
        j0 = int(np.flatnonzero(P_src == P0)[0])
        rho_nom = F_src[j0] / k_src[j0]
        points = fit_data(src, P0)
        ax_curve.plot(1e3 * points.deflection_m, 1e-3 * points.vertical_load_N, "ks", ms=4, label="source (fit data)")
        ax_k.plot(1e-5 * P_src, 1e-3 * k_src, "ks", label="source C_z")
        for sidewall in SIDEWALLS:
            tyre = Tyre(name, sidewall=sidewall)
            F = np.array([tyre.solve_static(d, mu=0.0).vertical_load_N for d in points.deflection_m])
            rms = float(np.sqrt(np.mean((F / points.vertical_load_N - 1) ** 2)))
            ax_curve.plot(1e3 * points.deflection_m, 1e-3 * F, "-", label=f"{sidewall}, rms {rms:.1%}")
            rows += [(name, sidewall, "curve", P0, d, f, g) for d, f, g in zip(points.deflection_m, F, points.vertical_load_N)]
            tol = 0.025 if points.deflection_m.size > 8 else 0.06  # measured: truck 1.6 %, 1.5 %; passenger 4.9 %, 5.2 %
            check(rms < tol, f"{name}, {sidewall}: rms load residual on the fit data {rms:.2%} < {tol:.1%}")
            # stiffness at the source's pressures: secant at the source's nominal point
            k_model = np.array([Tyre(name, sidewall=sidewall, overrides={"P": float(P)})
                                .solve_static(float(f / k), mu=0.0).vertical_load_N / (f / k)
                                for P, k, f in zip(P_src, k_src, F_src)])
            ax_k.plot(1e-5 * P_src, 1e-3 * k_model, "o-", label=f"{sidewall} (secant at FNOMIN/C_z)")
            rows += [(name, sidewall, "stiffness", P, f / k, km * f / k, f)
                     for P, k, f, km in zip(P_src, k_src, F_src, k_model)]
            if P_src.size > 1:
                err = (k_model / k_model[j0]) / (k_src / k_src[j0]) - 1
                pressure_error[(name, sidewall)] = err
                print(f"  {name}, {sidewall}: stiffness ratio to the fit pressure, model/source - 1: "
                      + ", ".join(f"{1e-5 * P:.2f} bar {100 * e:+.1f} %" for P, e in zip(P_src, err)))
            # contact length against load at three pressures (the sources give no contact length)
            for pf in PRESSURE_FACTORS:
                t = Tyre(name, sidewall=sidewall, overrides={"P": pf * P0})
                res = [t.solve_static(f * rho_nom, mu=0.0) for f in DEFLECTION_FACTORS]
                F = np.array([r.vertical_load_N for r in res])
                L = np.array([r.contact_length_m for r in res])
                rows += [(name, sidewall, "contact", pf * P0, r.deflection_m, f, length) for r, f, length in zip(res, F, L)]
                ax_len.plot(1e-3 * F, 1e3 * L, "-" if sidewall == "string" else "--",
                            label=f"{sidewall}, {1e-5 * pf * P0:.2f} bar")
                check(np.all(np.diff(L) >= 0) and np.all(np.diff(F) > 0),
                      f"{name}, {sidewall}, {1e-5 * pf * P0:.2f} bar: load and contact length grow with the deflection")
        ax_curve.set(xlabel="deflection (mm)", ylabel="vertical load (kN)", title=f"{src.title}: fit pressure")
        ax_k.set(xlabel="inflation pressure (bar)", ylabel="vertical stiffness (kN/m)", title="stiffness against pressure",
                 ylim=(0, 1.15e-3 * max(k_src.max(), ax_k.get_ylim()[1] * 1e3)))
        ax_len.set(xlabel="vertical load (kN)", ylabel="contact length (mm)", title="contact length (no source data)")
    save(fig, "fig22_calibrated_sets.png")
    write_csv("fig22_calibrated_sets.csv", ["set", "sidewall", "kind", "inflation_pressure_Pa", "deflection_m",
                                            "vertical_load_N", "source_load_N_or_contact_length_m"], rows)
    truck = "truck_335_65r22_5"
    worst = {sw: float(np.max(np.abs(pressure_error[(truck, sw)]))) for sw in SIDEWALLS}
    check(worst["string"] < worst["linear"], f"truck: the string sidewall predicts the pressure effect better than "
                                             f"the linear one (worst {worst['string']:.1%} vs {worst['linear']:.1%})")
    # measured: string worst -11.4 % (6.5 bar), linear worst -22.9 % (6.5 bar)
    check(worst["string"] < 0.12, f"truck: string sidewall within 12 % of the source's stiffness ratios at 2.7-6.5 bar "
                                  f"(worst {worst['string']:.1%})")
    return check.report()


if __name__ == "__main__":
    main()
