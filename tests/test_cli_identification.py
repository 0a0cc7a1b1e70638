"""CLI of issue 13: static --sensitivities, fit, import-tir (outputs checked before solving, one-line errors)."""

import json
from pathlib import Path

import numpy as np
import pytest

from casadi_tyre import Tyre, load_parameters
from casadi_tyre.cli import main

DATA = Path(__file__).parent / "data"
SMALL = ["--set", "n_nodes=120"]


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_static_sensitivities_json(capsys):
    code, out, err = run(capsys, "static", "--deflection", "0.02", "--mu", "0", *SMALL, "--json",
                         "--sensitivities", "P,k_r,deflection")
    assert code == 0, err
    data = json.loads(out)
    sens = data["sensitivities"]
    assert set(sens["vertical_load_N"]) == {"P", "k_r", "deflection"}
    assert len(sens["pressure_vertical_Pa"]["P"]) == len(data["contact"]["x_m"])
    assert len(sens["u_r_m"]["k_r"]) == 120 and len(sens["wheel_force_N"]["P"]) == 2
    assert sens["vertical_load_N"]["deflection"] > 0


def test_static_sensitivities_text(capsys):
    code, out, _ = run(capsys, "static", "--deflection", "0.02", "--mu", "0", *SMALL, "--sensitivities", "k_r")
    assert code == 0 and "exact sensitivities" in out and "k_r" in out


@pytest.mark.parametrize("argv, match", [
    (["--mu", "0.5", "--sensitivities", "k_r"], "path"),
    (["--mu", "0", "--sensitivities", "mu"], "'mu' is not defined"),
    (["--mu", "0", "--sensitivities", "k_rr"], "unknown sensitivity parameter 'k_rr'"),
    (["--mu", "0", "--f-cut", "1000", "--sensitivities", "k_r"], "complete model"),
])
def test_static_sensitivities_errors(capsys, argv, match):
    code, _, err = run(capsys, "static", "--deflection", "0.02", *SMALL, *argv)
    assert code == 2 and match in err and len(err.strip().splitlines()) == 1


@pytest.fixture(scope="module")
def csv_file(tmp_path_factory):
    truth = load_parameters().with_overrides(n_nodes=120, k_r=2.2e6)
    tyre = Tyre(truth)
    path = tmp_path_factory.mktemp("fit") / "data.csv"
    rows = ["deflection_m,vertical_load_N,rig"]
    for d in np.linspace(0.005, 0.03, 6):
        rows.append(f"{float(d)!r},{tyre.solve_static(float(d), mu=0.0).vertical_load_N!r},A")
    path.write_text("\n".join(rows) + "\n")
    return path


def test_fit_command(tmp_path, capsys, csv_file):
    out_file, png = tmp_path / "fitted", tmp_path / "fit.png"
    code, out, err = run(capsys, "fit", str(csv_file), *SMALL, "--fit", "k_r", "--out", str(out_file),
                         "--plot", str(png), "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["parameters"]["k_r"]["value"] == pytest.approx(2.2e6, rel=1e-6)
    assert data["notes"] == ["ignored column(s): rig"]
    written = tmp_path / "fitted.toml"
    assert written.exists() and png.stat().st_size > 0
    loaded = load_parameters(written)  # --params accepts it (base = the start, n_nodes override kept)
    assert loaded.k_r == pytest.approx(2.2e6, rel=1e-6) and loaded.n_nodes == 120
    code, out, err = run(capsys, "static", "--params", str(written), "--deflection", "0.01", "--mu", "0", "--json")
    assert code == 0, err


@pytest.mark.parametrize("argv, match", [
    (["--fit", "rho"], "rho cannot be fitted from static data"),
    (["--fit", "nope"], "unknown parameter 'nope'"),
    (["--fit", "k_r", "--out", "/nonexistent/dir/x.toml"], "does not exist"),
])
def test_fit_errors(tmp_path, capsys, csv_file, argv, match):
    args = ["fit", str(csv_file), *SMALL, *argv]
    if "--out" not in argv:
        args += ["--out", str(tmp_path / "o.toml")]
    code, _, err = run(capsys, *args)
    assert code == 2 and match in err and len(err.strip().splitlines()) == 1


def test_fit_bad_csv(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("deflection_m,load\n0.01,100\n")
    code, _, err = run(capsys, "fit", str(bad), "--fit", "k_r", "--out", str(tmp_path / "o.toml"))
    assert code == 2 and "missing column(s) vertical_load_N" in err


def test_import_tir_malformed_fails_before_solving(tmp_path, capsys):
    bad = tmp_path / "bad.tir"
    bad.write_text("[DIMENSION]\nUNLOADED_RADIUS = 0.3\nWIDTH 0.2\n")
    code, _, err = run(capsys, "import-tir", str(bad), "--out", str(tmp_path / "s.toml"))
    assert code == 2 and "line 3" in err
