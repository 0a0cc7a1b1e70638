"""Shipped calibrated sets (issue 13, item 4): provenance, dimensions and free radius from their sources,
and the fitted stiffness against the source data (casadi_tyre/data/calibration, values copied from the
public files named there)."""

import csv
from importlib import resources

import numpy as np
import pytest

from casadi_tyre import Tyre, available_sets, load_parameters

SETS = {  # name: (unloaded radius, width, rim radius, pressure) of the source, data file
    "truck_335_65r22_5": ((0.4987, 0.335, 0.2858, 4.14e5), "truck_335_65R22_5.csv"),
    "passenger_185_80r14": ((0.376, 0.185, 0.1778, 1.9e5), "passenger_185_80R14.csv"),
}


def calibration(name):
    text = resources.files("casadi_tyre.data").joinpath("calibration").joinpath(name).read_text()
    rows = list(csv.DictReader(line for line in text.splitlines() if not line.startswith("#")))
    return rows, text


@pytest.mark.parametrize("name", SETS)
def test_set_is_shipped_with_its_provenance(name):
    assert name in available_sets()
    header = resources.files("casadi_tyre.data").joinpath(f"{name}.toml").read_text()
    assert "projectchrono/chrono" in header and "Recommended sidewall: string" in header
    rows, text = calibration(SETS[name][1])
    assert "BSD-3-Clause" in text and rows
    (r0, b, r_w, P), _ = SETS[name]
    p = load_parameters(name)
    assert (p.b, p.R_w, p.P) == (b, r_w, P)
    # R is solved so that the inflated free radius is the source's unloaded radius (string sidewall)
    assert p.R + Tyre(p, sidewall="string").model.inflated.u_r0 + p.l_tread == pytest.approx(r0, rel=1e-9)
    assert load_parameters("tsotras2009").R == 0.30  # the default set is untouched


def test_truck_curve_at_its_nominal_load():
    """The truck set against its source's deflection-load table at 40 mm (near FNOMIN = 21.7 kN), both
    sidewalls: string (fitted l_string, k_tread_r) and linear (k_r fitted with the string's tread)."""
    rows, _ = calibration(SETS["truck_335_65r22_5"][1])
    point = next(r for r in rows if r["kind"] == "curve" and float(r["deflection_m"]) == 0.040)
    target = float(point["vertical_load_N"])
    # measured: string -0.7 %, linear -0.2 % (the fits' rms residuals are 1.6 % and 1.5 %)
    for sidewall, tol in (("string", 0.015), ("linear", 0.005)):
        load = Tyre("truck_335_65r22_5", sidewall=sidewall).solve_static(0.040, mu=0.0).vertical_load_N
        assert load == pytest.approx(target, rel=tol), sidewall


def test_passenger_secant_stiffness():
    """The passenger set at its source's nominal point (FNOMIN / C_z): the source's characteristic is
    linear, the model's progressive, so the nominal point is matched only to the fit's rms."""
    rows, _ = calibration(SETS["passenger_185_80r14"][1])
    F0, kz = float(rows[0]["vertical_load_N"]), float(rows[0]["vertical_stiffness_N_per_m"])
    loads = [Tyre("passenger_185_80r14", sidewall=sw).solve_static(F0 / kz, mu=0.0).vertical_load_N
             for sw in ("string", "linear")]
    # measured: string +1.3 %, linear +1.2 % (rms over the sampled line: 4.9 %, 5.2 %)
    np.testing.assert_allclose(loads, F0, rtol=0.02)
