"""Linear against geometrically exact belt kinematics (issue 10, item 1): the docs/MODEL.md section 10 table.

    python studies/kinematics_table.py [n_nodes ...]      # default: the complete 400-node model

Per sidewall and deflection (10/30/50 mm), both kinematics, mu = 1 on the default quasi-static path:
vertical load, contact length, peak vertical pressure, peak |horizontal pressure| and the horizontal
pressure of the outermost contact elements (the contact edge: the mean |p_x| of the first and last
element in contact). Also the frictionless load. Writes ``output/kinematics_table.csv`` and prints a
Markdown table. Not one of the figure studies (``fig*``): it is not run by ``python -m studies``.

    python studies/kinematics_table.py --check            # only the check below (4 frictionless solves, ~1 min)

Check (also run by the full table): the frictionless loads of the linear sidewall at 30 and 50 mm equal the
independent solution of KINEMATICS.md section 4 (its own energy, Newton with an active set, a vertical
Winkler tread), for both kinematics.
"""

from __future__ import annotations

import csv
import sys
import time

import numpy as np

from _common import OUTPUT, Checks
from casadi_tyre import Tyre

DEFLECTIONS = (0.010, 0.030, 0.050)
#: KINEMATICS.md section 4, 400 nodes, frictionless (N): (deflection, kinematics) -> F_z
REFERENCE_LOADS = {(0.030, "linear"): 14_724.0, (0.030, "nonlinear"): 13_287.0,
                   (0.050, "linear"): 29_470.0, (0.050, "nonlinear"): 25_714.0}
COLUMNS = ("sidewall", "n_nodes", "deflection_mm", "kinematics", "load_mu0_N", "load_N", "contact_length_mm",
           "peak_p_y_kPa", "peak_abs_p_x_kPa", "edge_abs_p_x_kPa", "time_s")


def measure(tyre: Tyre, d: float) -> dict:
    start = time.perf_counter()
    r0 = tyre.solve_static(d, mu=0.0)
    r = tyre.solve_static(d, mu=1.0)
    c = r.contact
    on = np.flatnonzero(c.in_contact)
    px = c.pressure_horizontal_Pa
    return {"load_mu0_N": r0.vertical_load_N, "load_N": r.vertical_load_N,
            "contact_length_mm": 1e3 * r.contact_length_m, "peak_p_y_kPa": 1e-3 * r.peak_pressure_vertical_Pa,
            "peak_abs_p_x_kPa": 1e-3 * r.peak_pressure_horizontal_Pa,
            "edge_abs_p_x_kPa": 1e-3 * 0.5 * (abs(px[on[0]]) + abs(px[on[-1]])),
            "time_s": time.perf_counter() - start}


def check_reference(loads: dict) -> list:
    """loads: (deflection, kinematics) -> frictionless F_z of the 400-node linear-sidewall model."""
    check = Checks("kinematics")
    for key, ref in REFERENCE_LOADS.items():
        err = loads[key] / ref - 1
        check(abs(err) < 5e-4,  # measured 0.002-0.013 % (KINEMATICS.md 4: its own 600-node change is 0.021 %)
              f"{key[1]} kinematics, {1e3 * key[0]:.0f} mm: F_z = {loads[key]:.1f} N against KINEMATICS.md 4's "
              f"{ref:.0f} N ({100 * err:+.3f} %)")
    return check.report()


def main_check() -> list:
    loads = {}
    for k in ("linear", "nonlinear"):
        tyre = Tyre(sidewall="linear", kinematics=k)
        for d in (0.030, 0.050):
            loads[d, k] = tyre.solve_static(d, mu=0.0).vertical_load_N
    return check_reference(loads)


def main(nodes=(400,)) -> list[dict]:
    rows = []
    for n in nodes:
        for sidewall in ("linear", "string"):
            tyres = {k: Tyre(sidewall=sidewall, overrides={"n_nodes": n}, kinematics=k)
                     for k in ("linear", "nonlinear")}
            for d in DEFLECTIONS:
                for k, tyre in tyres.items():
                    row = {"sidewall": sidewall, "n_nodes": n, "deflection_mm": 1e3 * d, "kinematics": k,
                           **measure(tyre, d)}
                    rows.append(row)
                    print(", ".join(f"{key}={row[key]:.6g}" if isinstance(row[key], float) else f"{key}={row[key]}"
                                    for key in COLUMNS), flush=True)
    OUTPUT.mkdir(parents=True, exist_ok=True)
    with (OUTPUT / "kinematics_table.csv").open("w", newline="") as fh:
        out = csv.DictWriter(fh, COLUMNS)
        out.writeheader()
        out.writerows(rows)
    print("| sidewall | n | d (mm) | quantity | linear | nonlinear | change |")
    print("|---|---|---|---|---|---|---|")
    for lin, nl in zip(rows[0::2], rows[1::2]):
        for key in COLUMNS[4:-1]:
            a, b = lin[key], nl[key]
            print(f"| {lin['sidewall']} | {lin['n_nodes']} | {lin['deflection_mm']:g} | {key} | {a:.4g} | {b:.4g} | "
                  f"{100 * (b / a - 1):+.1f} % |")
    if 400 in nodes:
        check_reference({(round(r["deflection_mm"] / 1e3, 6), r["kinematics"]): r["load_mu0_N"] for r in rows
                         if r["sidewall"] == "linear" and r["n_nodes"] == 400 and r["deflection_mm"] != 10.0})
    return rows


if __name__ == "__main__":
    if "--check" in sys.argv[1:]:
        main_check()
    else:
        main(tuple(int(a) for a in sys.argv[1:]) or (400,))
