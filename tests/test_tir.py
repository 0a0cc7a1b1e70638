"""TeimOrbit (.tir) reader and mapping (issue 13, item 3): own sample files, missing keys, malformed files."""

from pathlib import Path

import numpy as np
import pytest

from casadi_tyre import ParameterError, Tyre, load_parameters
from casadi_tyre.io.tir import import_tir, map_tir, read_tir

DATA = Path(__file__).parent / "data"
COMPLETE = DATA / "sample_205_60R15.tir"
MINIMAL = DATA / "sample_mm_kpa_minimal.tir"


def test_complete_sample():
    tir = read_tir(COMPLETE)
    assert tir.get("MDI_HEADER", "FILE_TYPE") == "tir"  # quoted string
    assert tir.get("MODEL", "TYRESIDE") == "LEFT"
    assert tir.get("VERTICAL", "Q_FZ2") == 10.0  # trailing ! comment
    assert tir.lines[("DIMENSION", "WIDTH")] == 22
    assert tir.tables["SHAPE"].shape == (3, 2)
    m = map_tir(tir)
    assert m.values["b"] == 0.205 and m.values["R_w"] == 0.1905 and m.values["P"] == 220000.0
    c = m.curve
    # MF 6.1: Q_FZ1 = sqrt((C_z R0 / F_z0)^2 - 4 Q_FZ2); tangent stiffness at rho = 0 is Q_FZ1 F_z0 / R0
    assert c.q1 == pytest.approx(np.sqrt((210000 * 0.3135 / 4000) ** 2 - 40), rel=1e-14)
    assert c.load(c.deflection(4000.0)) == pytest.approx(4000.0, rel=1e-12)
    assert c.load(0.01, 1.1 * 220000) == pytest.approx(c.load(0.01) * 1.07, rel=1e-12)  # PFZ1 = 0.7
    assert any("BOTTOM_STIFF" in n for n in m.notes)


def test_units_and_missing_optional_keys():
    m = map_tir(read_tir(MINIMAL))
    assert m.values["b"] == pytest.approx(0.205, rel=1e-14)  # mm -> m
    assert m.values["P"] == pytest.approx(220000.0, rel=1e-14)  # kPa -> Pa (NOMPRES only)
    assert m.curve.q2 == 0 and m.curve.pfz1 == 0
    assert m.curve.q1 * m.curve.F0 / m.curve.R0 == pytest.approx(210000.0, rel=1e-12)  # 210 N/mm -> N/m
    assert "R_w" not in m.values and any("RIM_RADIUS" in n for n in m.notes)


@pytest.mark.parametrize("text, match", [
    ("[DIMENSION]\nUNLOADED_RADIUS = 0.3\nWIDTH 0.2\n", "line 3: cannot read 'WIDTH 0.2'"),
    ("UNLOADED_RADIUS = 0.3\n", "line 1: .* before the first \\[SECTION\\]"),
    ("[DIMENSION\nUNLOADED_RADIUS = 0.3\n", "line 1: malformed section header"),
    ("[MDI_HEADER]\nFILE_TYPE = 'tir\n", "line 2: unterminated string"),
    ("[DIMENSION]\nUNLOADED_RADIUS = abc\n", "line 2: UNLOADED_RADIUS = 'abc' is neither"),
    ("[DIMENSION]\nUNLOADED_RADIUS =\n", "line 2: UNLOADED_RADIUS has no value"),
    ("[UNITS]\nLENGTH = 'furlong'\n[DIMENSION]\nUNLOADED_RADIUS = 0.3\n", "line 2: unknown LENGTH unit 'furlong'"),
    ("[DIMENSION]\nWIDTH = 0.2\n", "UNLOADED_RADIUS missing"),
    ("[SHAPE]\n{radial width}\n1.0 0.0\n1.0 x\n", "line 4: table row"),
    ("$ only a comment\n", "no \\[SECTION\\]"),
])
def test_malformed(tmp_path, text, match):
    path = tmp_path / "bad.tir"
    path.write_text(text)
    with pytest.raises(ParameterError, match=match):
        map_tir(read_tir(path))


def test_import_minimal_fits_the_stiffness(tmp_path):
    """No PFZ1: one pressure. Fitting k_r alone (linear sidewall) matches the load at the file's FNOMIN
    deflection to 1.5 % (measured); the rms over the curve is 5 % because the file's curve is linear
    (Q_FZ2 = 0) and the model's is progressive — reported, not hidden."""
    params, text, result, mapping = import_tir(MINIMAL, fit_names=["k_r"], overrides={"n_nodes": 120})
    out = tmp_path / "set.toml"
    out.write_text(text)
    loaded = load_parameters(out)
    assert loaded == params
    c = mapping.curve
    load = Tyre(loaded).solve_static(float(c.deflection(4000.0)), mu=0.0).vertical_load_N
    assert result.converged and result.rms < 0.1
    assert load == pytest.approx(4000.0, rel=0.03)
    assert "UNLOADED_RADIUS" in text and "fitted to the file's vertical curve" in text
    assert params.R + Tyre(params).model.inflated.u_r0 + params.l_tread == pytest.approx(0.3135, rel=1e-9)


TABLE = DATA / "sample_deflection_table.tir"


def test_deflection_load_table_is_the_data():
    """A [DEFLECTION_LOAD_CURVE] table (mm) is read in SI; points above FZMAX are dropped except the
    first one at or above it (so the range is covered), the zero point is dropped."""
    m = map_tir(read_tir(TABLE))
    rho, load = m.table
    np.testing.assert_array_equal(rho, np.array([10.0, 20.0, 30.0, 40.0, 50.0]) * 1e-3)
    np.testing.assert_array_equal(load, [7000.0, 15500.0, 25000.0, 35500.0, 47000.0])
    assert any("5 of 7 points used" in n and "FZMAX = 45000 N" in n for n in m.notes)


@pytest.mark.parametrize("rows, match", [
    ("0 0\n10 500\n5 900\n", "increasing deflections"),
    ("0 0\n10 -5\n", "loads >= 0"),
])
def test_deflection_load_table_malformed(tmp_path, rows, match):
    path = tmp_path / "bad.tir"
    path.write_text("[DIMENSION]\nUNLOADED_RADIUS = 0.5\n[DEFLECTION_LOAD_CURVE]\n{pen fz}\n" + rows)
    with pytest.raises(ParameterError, match=match):
        map_tir(read_tir(path))


def test_curve_without_pressure_keys_has_no_pressure_effect(tmp_path):
    """No NOMPRES/INFLPRES and no PFZ1 (e.g. a PAC2002 file with the pressure only in a comment): the
    curve is F = C_z rho at any pressure (it used to divide by a zero NOMPRES)."""
    path = tmp_path / "nopress.tir"
    path.write_text("[DIMENSION]\nUNLOADED_RADIUS = 0.376\n[VERTICAL]\nFNOMIN = 3800\nVERTICAL_STIFFNESS = 175000\n")
    c = map_tir(read_tir(path)).curve
    assert c.load(0.02, 1.9e5) == pytest.approx(175000 * 0.02, rel=1e-13)
    assert c.deflection(3800.0, 2.5e5) == pytest.approx(3800 / 175000, rel=1e-13)
