"""`casadi-tyre modes`: human table, JSON schema, plot, and clear errors with exit status 2."""

import json
import shutil
import subprocess
import sys

import pytest

from casadi_tyre.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_modes_table(capsys):
    code, out, err = run(capsys, "modes")
    assert code == 0 and err == ""
    assert "frequency (Hz)" in out and "damping ratio" in out
    assert "keeps 202 (n, group) modes = 402 basis modes" in out
    row = next(line for line in out.splitlines() if line.split()[:2] == ["1", "radial"])
    assert float(row.split()[2]) == pytest.approx(88.0, rel=0.01)
    row = next(line for line in out.splitlines() if line.split()[:2] == ["0", "breathing"])
    assert float(row.split()[2]) == pytest.approx(610.5, abs=0.1)
    assert "tangential" not in "\n".join(out.splitlines()[:-1])  # only the note on mode lists names the key


def test_modes_json_schema(capsys):
    code, out, _ = run(capsys, "modes", "--json")
    assert code == 0
    data = json.loads(out)
    assert set(data) == {"parameters", "modes"}
    assert data["parameters"]["k_r"] == 1.712e6
    assert len(data["modes"]) == 202  # one per (n, group)
    assert {tuple(sorted(m)) for m in data["modes"]} == {("damping_ratio", "frequency_hz", "group", "n", "name")}
    assert {m["group"] for m in data["modes"]} == {"radial", "tangential", "rotation"}
    # the user-facing name: n = 0 tangential is the breathing mode (uniform u_r, 610.5 Hz)
    names = {(m["n"], m["group"]): m["name"] for m in data["modes"]}
    assert names[(0, "tangential")] == "breathing" and names[(0, "rotation")] == "rotation"
    assert {names[(n, "radial")] for n in range(1, 101)} == {"radial"}
    assert {names[(n, "tangential")] for n in range(1, 101)} == {"extensional"}
    breathing = next(m for m in data["modes"] if m["name"] == "breathing")
    assert breathing["frequency_hz"] == pytest.approx(610.5, abs=0.1)
    code, out, _ = run(capsys, "modes", "--json", "--f-cut", "200", "--sidewall", "string", "--set", "k_r=1e6")
    assert code == 0
    modes = json.loads(out)["modes"]
    # a cut-off keeps breathing (n = 0 tangential, above 200 Hz) and otherwise the modes at or below it
    assert all(m["frequency_hz"] <= 200 for m in modes if m["name"] != "breathing") and len(modes) > 3
    assert [m["frequency_hz"] > 200 for m in modes].count(True) == 1 and "breathing" in {m["name"] for m in modes}


def test_modes_plot(tmp_path, capsys):
    target = tmp_path / "modes.png"
    code, out, _ = run(capsys, "modes", "--plot", str(target))
    assert code == 0 and target.stat().st_size > 10_000
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["modes", "--set", "k_r=-1"], "'k_r' = -1 is out of range"),
        (["modes", "--set", "kr=1"], "unknown parameter 'kr'"),
        (["modes", "--set", "n_nodes=4"], "'n_nodes' = 4 is out of range; valid range is [8, 4096]"),
        (["modes", "--params", "missing_set"], "unknown parameter set 'missing_set'"),
        (["modes", "--f-cut", "5"], "f_cut = 5 Hz keeps no mode"),
    ],
)
def test_modes_errors(capsys, argv, fragment):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert err.startswith("casadi-tyre: error:") and fragment in err and "Traceback" not in err


def test_console_script_help():
    exe = shutil.which("casadi-tyre") or pytest.skip("console script not on PATH")
    done = subprocess.run([exe, "--help"], capture_output=True, text=True, check=True)
    assert "modes" in done.stdout
    done = subprocess.run([exe, "modes", "--set", "rho=0"], capture_output=True, text=True)
    assert done.returncode == 2 and "'rho' = 0 is out of range" in done.stderr and "Traceback" not in done.stderr


def test_module_entry_point():
    done = subprocess.run([sys.executable, "-m", "casadi_tyre", "modes", "--json"], capture_output=True, text=True)
    assert done.returncode == 0 and json.loads(done.stdout)["modes"][0]["n"] == 0
