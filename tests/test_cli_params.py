"""`casadi-tyre params`: a set as a table, JSON or a TOML file to edit; `--params` files with `base =`."""

import json

import pytest

from casadi_tyre import SCHEMA, load_parameters
from casadi_tyre.cli import main


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_params_table(capsys, params):
    code, out, err = run(capsys, "params")
    assert code == 0 and err == ""
    lines = out.splitlines()
    assert lines[0] == "Parameter set tsotras2009 (SI units)"
    rows = {line.split()[0]: line for line in lines[2:-1]}
    assert list(rows) == list(SCHEMA)
    for name, spec in SCHEMA.items():
        fields = rows[name].split()
        assert float(fields[1]) == pytest.approx(params[name], rel=1e-5)
        assert fields[2] == spec.unit and spec.meaning in rows[name]
    assert "[0, 1e+11]" in rows["k_r"] and "(0, 100000]" in rows["rho"] and "[8, 4096]" in rows["n_nodes"]
    assert "R_w < R" in lines[-1]


def test_params_json_and_overrides(capsys, params):
    code, out, _ = run(capsys, "params", "--json", "--set", "k_r=1.5e6")
    assert code == 0
    data = json.loads(out)
    assert data["parameters"] == params.with_overrides(k_r=1.5e6).to_dict()
    assert data["source"] == "tsotras2009 + k_r"
    assert data["schema"]["rho"] == {"unit": "kg/m^3", "range": "(0, 100000] kg/m^3", "low": 0.0, "high": 1e5,
                                     "low_open": True, "meaning": "density of the belt", "integer": False}
    assert data["schema"]["n_nodes"]["integer"] is True


def test_params_toml_round_trip(capsys, tmp_path, params):
    target = tmp_path / "mytyre"  # .toml appended
    code, out, _ = run(capsys, "params", "--set", "mu=0.7", "--set", "n_nodes=200", "--toml", target)
    written = tmp_path / "mytyre.toml"
    assert code == 0 and f"parameter file written to {written}" in out
    assert load_parameters(written) == params.with_overrides(mu=0.7, n_nodes=200)
    text = written.read_text()
    assert text.count("# ") >= len(SCHEMA) and "mu = 0.7" in text
    # and loads back through the CLI: the same set printed from the file
    code, out2, _ = run(capsys, "params", written, "--json")
    assert json.loads(out2)["parameters"] == params.with_overrides(mu=0.7, n_nodes=200).to_dict()
    code, out3, _ = run(capsys, "modes", "--params", written, "--json")
    assert code == 0 and json.loads(out3)["parameters"]["n_nodes"] == 200


def test_params_list(capsys):
    code, out, _ = run(capsys, "params", "--list")
    assert code == 0 and "tsotras2009" in out and "Tsotras & Mavros (2009)" in out
    code, out, _ = run(capsys, "params", "--list", "--json")
    sets = json.loads(out)["sets"]
    assert {s["name"] for s in sets} == {"tsotras2009", "truck_335_65r22_5", "passenger_185_80r14"}
    assert any("335/65R22.5" in s.get("description", "") for s in sets), sets


def test_params_errors(capsys, tmp_path):
    code, out, err = run(capsys, "params", "tsotras2090")
    assert code == 2 and out == "" and "did you mean 'tsotras2009'" in err and err.count("\n") == 1
    code, out, err = run(capsys, "params", "--toml", tmp_path / "nodir" / "x.toml")
    assert code == 2 and "--toml" in err and "does not exist" in err


def test_base_file_through_the_cli(capsys, tmp_path):
    mine = tmp_path / "mytyre.toml"
    mine.write_text('base = "tsotras2009"\n\n[sidewall]\nk_r = 1.0e6\n')
    code, out, _ = run(capsys, "modes", "--params", mine, "--json")
    assert code == 0 and json.loads(out)["parameters"]["k_r"] == 1.0e6
    code, out, _ = run(capsys, "modes", "--params", mine)
    assert f"parameter set {mine} (base tsotras2009)" in out
    # a softer foundation lowers the radial n = 1 frequency (sqrt(k/m) dominated): an independent check
    n1 = next(m for m in json.loads(run(capsys, "modes", "--params", mine, "--json")[1])["modes"]
              if (m["n"], m["name"]) == (1, "radial"))
    assert n1["frequency_hz"] < 88.0
