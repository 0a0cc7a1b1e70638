"""`casadi-tyre static`: human summary, JSON schema, CSV, plot and clear errors (exit status 2)."""

import csv
import json

import pytest

from casadi_tyre.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_static_summary(capsys):
    code, out, err = run(capsys, "static", "--deflection", "0.02", "--f-cut", "1000", "--mu", "0")
    assert code == 0 and err == ""
    for text in ("vertical load F_z", "contact length", "peak vertical pressure", "Newton Newton_Converged"):
        assert text in out
    code, out, err = run(capsys, "static", "--deflection", "0.02", "--f-cut", "1000", "--mu", "0", "--method", "ipopt")
    assert code == 0 and err == "" and "IPOPT Solve_Succeeded" in out


def test_static_json_csv_plot(tmp_path, capsys):
    csv_path, png = tmp_path / "p.csv", tmp_path / "p.png"
    code, out, _ = run(capsys, "static", "--deflection", "0.03", "--f-cut", "1000", "--sidewall", "string",
                       "--json", "--csv", str(csv_path), "--plot", str(png))
    assert code == 0
    data = json.loads(out)
    for key in ("vertical_load_N", "contact_length_m", "contact", "belt", "participation", "solver"):
        assert key in data
    contact = data["contact"]
    assert set(contact) >= {"x_m", "pressure_vertical_Pa", "pressure_horizontal_Pa"}
    assert contact["x_m"] == sorted(contact["x_m"]) and min(contact["pressure_vertical_Pa"]) >= 0
    assert len(data["belt"]["theta_rad"]) == len(data["belt"]["u_r_m"]) == 400
    assert {"n", "group", "amplitude_m"} == set(data["participation"][0])
    # mu = 1 from the parameter set: the exact friction path, its breakpoints at the events
    assert data["solver"]["status"] == "Path_Converged" and data["solver"]["method"] == "newton-path"
    assert data["solver"]["events"] >= data["solver"]["increments"] > 1 and data["solver"]["iterations"] > 0
    assert sum(contact["pressure_vertical_Pa"]) * 0.152 * 2 * 3.141592653589793 * 0.3 / 400 == pytest.approx(
        data["vertical_load_N"], rel=1e-6)
    rows = list(csv.DictReader(csv_path.open()))
    assert len(rows) == len(contact["x_m"]) and float(rows[0]["x_m"]) == pytest.approx(contact["x_m"][0])
    assert png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("argv, fragment", [
    (["--deflection", "-0.01"], "deflection = -0.01 m is out of range; valid range is [0, 0.055] m"),
    (["--deflection", "0.02", "--mu", "-2"], "mu = -2.0 is out of range"),
    (["--deflection", "0.02", "--f-cut", "10"], "f_cut = 10 Hz keeps no mode"),
    (["--deflection", "0.02", "--set", "k_r=-5"], "'k_r' = -5 is out of range"),
    (["--deflection", "0.02", "--increments", "0"], "increments = 0 is out of range"),
])
def test_static_errors(capsys, argv, fragment):
    code, out, err = run(capsys, "static", *argv)
    assert code == 2 and out == "" and fragment in err and "Traceback" not in err


def test_transient_json(capsys):
    code, out, err = run(capsys, "transient", "--deflection", "0.02", "--f-cut", "200", "--json")
    assert code == 0
    data = json.loads(out)
    for key in ("vertical_load_N", "contact_length_m", "contact", "belt", "participation", "solver"):
        assert key in data  # the static command's fields for the final state
    assert len(data["history"]["t_s"]) == len(data["history"]["vertical_load_N"]) > 100
    assert data["events"]["touch_down"] > 0 and data["events"]["total"] >= data["events"]["touch_down"]
    assert set(data["integrator"]) >= {"plugin", "steps", "time_s", "compiled", "compile_time_s"}


def test_transient_summary_and_errors(capsys, tmp_path):
    code, out, _ = run(capsys, "transient", "--deflection", "0.01", "--f-cut", "200", "--hold-time", "0.05",
                       "--plot", str(tmp_path / "t.png"), "--csv", str(tmp_path / "t.csv"))
    assert code == 0 and "final vertical load" in out and "events: touch_down" in out
    assert (tmp_path / "t.png").stat().st_size > 10_000 and (tmp_path / "t.csv").exists()
    code, out, err = run(capsys, "transient", "--deflection", "0.01", "--ramp-time", "-1")
    assert code == 2 and "ramp_time = -1.0 s is out of range" in err
