"""Parameter sweeps (casadi_tyre.sweeps, `casadi-tyre sweep`): spec validation, results equal to one-by-one
solves, dask LocalCluster and an external scheduler with workers, failures recorded, kill and resume."""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import casadi_tyre
from casadi_tyre import ParameterError, Tyre
from casadi_tyre.sweeps import latin_hypercube, load_spec, sweep

ROOT = Path(__file__).resolve().parents[1]
SMALL = {"n_nodes": 100, "modes": 600.0}
#: the issue's grid on a small model
GRID = {"base": "tsotras2009", "analysis": "static", "fixed": dict(SMALL),
        "sweep": {"deflection": [0.01, 0.03], "mu": [0.0, 1.0], "sidewall": ["linear", "string"],
                  "P": [2.0e5, 2.4e5]}}
#: variables that differ between runs by nature (wall times)
TIMING = ("solver_time_s",)


def env():
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(ROOT), e.get("PYTHONPATH", "")]).strip(os.pathsep)
    return e


def cli(*args, timeout=300, **kw):
    return subprocess.run([sys.executable, "-m", "casadi_tyre", *args], capture_output=True, text=True,
                          timeout=timeout, env=env(), **kw)


def same(a: xr.Dataset, b: xr.Dataset):
    """Bit-for-bit equal data, coordinates and attributes, except the wall times."""
    assert set(a.data_vars) == set(b.data_vars)
    for name in a.variables:
        if name in TIMING:
            continue
        x, y = np.asarray(a[name].values), np.asarray(b[name].values)
        if x.dtype.kind in "fc":
            np.testing.assert_array_equal(x, y, err_msg=name)  # NaN == NaN, else exact
        else:
            assert x.astype(str).tolist() == y.astype(str).tolist(), name
        assert a[name].dims == b[name].dims, name
    assert a.attrs == b.attrs


def small_grid():
    return json.loads(json.dumps(GRID))


# --- the spec ----------------------------------------------------------------------------------
@pytest.mark.parametrize("change, words", [
    (lambda s: s["sweep"].update(k_rr=[1e6]), ["unknown name 'k_rr'", "did you mean 'k_r'"]),
    (lambda s: s["sweep"].update(P=[2e5, -1.0]), ["'P'", "out of range", "[0, 1e+07] Pa", "P[1]"]),
    (lambda s: s["sweep"].update(mu=[]), ["mu", "empty"]),
    (lambda s: s.update(analysis="statik"), ["'statik'", "unknown", "'static'"]),
    (lambda s: s.update(analysis="transient"), ["'transient'", "not yet available", "'static'"]),
    (lambda s: s["sweep"].update(load=[1000.0]), ["exactly one of deflection", "load", "both are given"]),
    (lambda s: (s["sweep"].pop("deflection"), s["sweep"].update(load=[1000.0, -5.0])), ["load[1]", "-5", "F_z > 0"]),
    (lambda s: s["sweep"].update(sidewall=["linear", "strings"]), ["'strings'", "did you mean 'string'"]),
    (lambda s: (s["fixed"].pop("modes"), s["sweep"].update(modes=["complete", -5.0])), ["modes", "-5.0", "cut-off"]),
    (lambda s: s["fixed"].update(P=2e5), ["'P'", "both fixed and swept"]),
    (lambda s: s["fixed"].update(options={"max_itr": 5}), ["max_itr", "did you mean 'max_iter'"]),
    (lambda s: s["sweep"].update(R_w=[0.5]), ["R_w", "smaller than the belt radius"]),
    (lambda s: s["sweep"].pop("deflection"), ["exactly one of deflection", "neither is given"]),
    (lambda s: s["sweep"].update(P={"start": 1.0, "stop": 2.0}), ["range", "num"]),
    (lambda s: s.update(base="tsotras2008"), ["unknown parameter set", "did you mean 'tsotras2009'"]),
    (lambda s: s["sweep"].update(lhs={"samples": 4, "E": [2e8, 1e8]}), ["lhs", "E", "below"]),
    (lambda s: s["sweep"].update(lhs={"samples": 4, "c_tread_r": [1.0, 2.0], "modes": [80, 120]}), ["modes", "not continuous"]),
    (lambda s: s.update(sweeep={}), ["sweeep", "did you mean 'sweep'"]),
])
def test_bad_spec_fails_before_any_case(tmp_path, change, words):
    spec = small_grid()
    change(spec)
    with pytest.raises(ParameterError) as err:
        sweep(spec, tmp_path / "r.nc", workers=0)
    for w in words:
        assert w in str(err.value)
    assert list(tmp_path.iterdir()) == []  # nothing ran, nothing written


def test_spec_file_ranges_and_base_relative_to_spec(tmp_path):
    (tmp_path / "sets").mkdir()
    (tmp_path / "sets" / "soft.toml").write_text('base = "tsotras2009"\n[sidewall]\nk_r = 1.2e6\n')
    (tmp_path / "spec.toml").write_text(
        'base = "sets/soft.toml"\n[fixed]\ndeflection = 0.02\n[sweep]\n'
        'P = {start = 2.0e5, stop = 2.4e5, num = 3}\nk_theta = {start = 1e5, stop = 1e7, num = 3, log = true}\n')
    spec = load_spec(tmp_path / "spec.toml")
    assert spec.base == str((tmp_path / "sets" / "soft.toml").resolve())
    assert [d.name for d in spec.dims] == ["P", "k_theta"]
    np.testing.assert_allclose(spec.dims[0].values, [2.0e5, 2.2e5, 2.4e5], rtol=1e-15)
    np.testing.assert_allclose(spec.dims[1].values, [1e5, 1e6, 1e7], rtol=1e-14)
    case = spec.case((1, 2))  # a file base travels as its values: workers need not read the file
    soft = casadi_tyre.load_parameters(tmp_path / "sets" / "soft.toml")
    assert case["base"] == "tsotras2009"
    assert case["overrides"] == {**soft.to_dict(), "P": spec.dims[0].values[1], "k_theta": spec.dims[1].values[2]}
    assert case["overrides"]["k_r"] == 1.2e6


def test_load_controlled_sweep_hits_its_loads_and_round_trips(tmp_path):
    """Load control: each case's vertical load is the requested one (the search stops within rtol 1e-8;
    measured 2e-13 .. 1.3e-12 on these cases, asserted to 1e-11), and a deflection-controlled solve at the
    recorded deflection_m gives that load back (the record's deflection is the one solved; the search itself
    is tested in test_load_control.py); deflection_m grows with the load."""
    spec = {"base": "tsotras2009", "analysis": "static", "fixed": {**SMALL, "mu": 0.0},
            "sweep": {"load": [1500.0, 3000.0], "sidewall": ["linear", "string"]}}
    ds = sweep(spec, tmp_path / "r.nc", workers=0)
    assert ds.vertical_load_N.dims == ("load", "sidewall") and ds["load"].attrs["units"] == "N"
    assert (ds.status.values == "solved").all()
    np.testing.assert_allclose(ds.vertical_load_N.values, ds["load"].values[:, None] * np.ones((1, 2)), rtol=1e-11)
    assert (np.diff(ds.deflection_m.values, axis=0) > 0).all()
    for side in ("linear", "string"):
        tyre = Tyre("tsotras2009", side, 600.0, overrides={"n_nodes": 100})
        for F in (1500.0, 3000.0):
            d = float(ds.deflection_m.sel(load=F, sidewall=side))
            assert tyre.solve_static(d, mu=0.0).vertical_load_N == pytest.approx(F, rel=1e-11)


def test_latin_hypercube_has_one_sample_per_stratum():
    u = latin_hypercube(7, 3, seed=5)
    for j in range(3):
        assert sorted(np.floor(u[:, j] * 7).astype(int)) == list(range(7))
    np.testing.assert_array_equal(u, latin_hypercube(7, 3, seed=5))
    assert not np.array_equal(u, latin_hypercube(7, 3, seed=6))


# --- results ---------------------------------------------------------------------------------------
def test_grid_equals_cases_solved_one_by_one(tmp_path):
    """The issue's 2 x 2 x 2 x 2 grid: dimensions in written order; every value equal, bit for bit, to
    Tyre.solve_static of the same case in this process; profiles = np.interp of the contact points."""
    ds = sweep(small_grid(), tmp_path / "r.nc", workers=0)
    assert ds.vertical_load_N.dims == ("deflection", "mu", "sidewall", "P")
    assert ds.pressure_vertical_Pa.dims == ("deflection", "mu", "sidewall", "P", "x_m")
    assert ds.vertical_load_N.attrs["units"] == "N" and ds.P.attrs["units"] == "Pa"
    assert ds.attrs["casadi_tyre_version"] == casadi_tyre.__version__
    assert ds.attrs["param_P"] == casadi_tyre.load_parameters("tsotras2009").P
    assert json.loads(ds.attrs["spec"])["base"] == "tsotras2009"
    grid = ds.x_m.values
    for d in (0.01, 0.03):
        for mu in (0.0, 1.0):
            for side in ("linear", "string"):
                for P in (2.0e5, 2.4e5):
                    r = Tyre("tsotras2009", side, 600.0, overrides={"n_nodes": 100, "P": P}).solve_static(d, mu=mu)
                    case = ds.sel(deflection=d, mu=mu, sidewall=side, P=P)
                    assert str(case.status.values) == "solved"
                    assert float(case.vertical_load_N) == r.vertical_load_N
                    assert float(case.contact_length_m) == r.contact_length_m
                    assert float(case.peak_pressure_vertical_Pa) == r.peak_pressure_vertical_Pa
                    assert float(case.wheel_force_y_N) == float(r.wheel_force_N[1])
                    assert int(case.solver_iterations) == r.solver.iterations
                    assert str(case.solver_status.values) == r.solver.status
                    c = r.contact
                    m = c.in_contact
                    x, p = c.x_m[m], c.pressure_vertical_Pa[m]
                    inside = (grid >= x.min()) & (grid <= x.max())
                    expect = np.where(inside, np.interp(grid, x, p), np.nan)
                    np.testing.assert_array_equal(case.pressure_vertical_Pa.values, expect)
    on_disk = xr.open_dataset(tmp_path / "r.nc", engine="scipy").load()
    same(ds, on_disk)
    assert not (tmp_path / "r.nc.parts").exists()


def test_failures_are_recorded_and_the_sweep_completes(tmp_path):
    """max_iter = 9: 0.5 mm converges (6 iterations), 30 mm does not (12 needed); 80 mm is beyond this
    tyre's deflection range (0.055 m) and is rejected at solve time."""
    spec = {"fixed": {**SMALL, "mu": 0.0, "options": {"max_iter": 9, "method": "ipopt"}},
            "sweep": {"deflection": [0.0005, 0.03, 0.08]}}
    summary = {}
    ds = sweep(spec, tmp_path / "r.nc", workers=0, summary=summary)
    assert ds.status.values.tolist() == ["solved", "failed", "rejected"]
    assert ds.solver_status.values.tolist()[1:] == ["Maximum_Iterations_Exceeded", "not run"]
    assert "did not converge" in str(ds.error.values[1]) and "0.055" in str(ds.error.values[2])
    assert str(ds.error.values[0]) == ""
    assert np.isnan(ds.vertical_load_N.values[1:]).all() and ds.vertical_load_N.values[0] > 0
    assert np.isnan(ds.pressure_vertical_Pa.values[1:]).all()
    assert summary["solved"] == 1 and summary["failed"] == 2


def test_latin_hypercube_dataset(tmp_path):
    spec = {"fixed": {**SMALL, "mu": 0.0}, "sweep": {"sidewall": ["linear"],
                                                     "lhs": {"samples": 3, "seed": 2, "deflection": [0.01, 0.03],
                                                             "k_r": [1e6, 2e6]}}}
    ds = sweep(spec, workers=0)
    assert ds.vertical_load_N.dims == ("sidewall", "case")
    assert ds.deflection.dims == ("case",) and ds.k_r.dims == ("case",)
    u = latin_hypercube(3, 2, 2)
    np.testing.assert_allclose(ds.deflection.values, 0.01 + 0.02 * u[:, 0], rtol=1e-15)
    for i in range(3):
        r = Tyre(overrides={"n_nodes": 100, "k_r": float(ds.k_r[i])}, modes=600.0).solve_static(
            float(ds.deflection[i]), mu=0.0)
        assert float(ds.vertical_load_N[0, i]) == r.vertical_load_N


def test_resume_refuses_another_spec_and_a_stale_store(tmp_path):
    out = tmp_path / "r.nc"
    (tmp_path / "r.nc.parts").mkdir()
    with pytest.raises(ParameterError, match="--resume"):
        sweep(small_grid(), out, workers=0)
    (tmp_path / "r.nc.parts" / "spec.json").write_text(json.dumps({"digest": "0" * 16, "version": "0"}))
    with pytest.raises(ParameterError, match="another spec"):
        sweep(small_grid(), out, workers=0, resume=True)
    with pytest.raises(ParameterError, match="resume=True needs out"):
        sweep(small_grid(), workers=0, resume=True)
    with pytest.raises(ParameterError, match="workers = -1"):
        sweep(small_grid(), workers=-1)


# --- engines -----------------------------------------------------------------------------------
def test_local_cluster_two_workers_equals_in_process(tmp_path):
    spec = small_grid()
    spec["sweep"]["mu"] = [0.0]
    serial = sweep(spec, workers=0)
    summary = {}
    ds = sweep(spec, tmp_path / "r.nc", workers=2, summary=summary)
    assert summary["workers"] == 2 and summary["engine"].startswith("dask LocalCluster")
    same(serial, ds)
    same(serial, xr.open_dataset(tmp_path / "r.nc", engine="scipy").load())


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(proc):
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


def test_existing_cluster_via_scheduler_address(tmp_path):
    """`dask scheduler` and two `dask worker` processes on 127.0.0.1; the CLI sweeps through --scheduler;
    everything shuts down (bounded waits, killed in finally)."""
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = []
    logs = [open(tmp_path / f"log{i}.txt", "w") for i in range(3)]
    try:
        procs.append(subprocess.Popen([*dask, "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                                      env=env(), stdout=logs[0], stderr=subprocess.STDOUT))
        for i in (1, 2):
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1", "--nworkers", "1",
                 "--no-dashboard", "--host", "127.0.0.1", "--death-timeout", "60"],
                env=env(), stdout=logs[i], stderr=subprocess.STDOUT, cwd=tmp_path))
        spec = small_grid()
        spec["sweep"] = {"deflection": [0.01, 0.03], "P": [2.0e5, 2.4e5]}
        (tmp_path / "spec.toml").write_text(_toml(spec))
        from distributed import Client

        with Client(address, timeout=60) as client:  # both workers up before the sweep starts
            client.wait_for_workers(2, timeout=90)
        run = cli("sweep", str(tmp_path / "spec.toml"), "--out", str(tmp_path / "r.nc"), "--scheduler", address,
                  "--json", timeout=240)
        assert run.returncode == 0, run.stderr
        summary = json.loads(run.stdout)
        assert summary["workers"] == 2 and summary["solved"] == 4 and summary["engine"] == f"dask scheduler {address}"
        same(sweep(spec, workers=0), xr.open_dataset(tmp_path / "r.nc", engine="scipy").load())
    finally:
        for proc in reversed(procs):
            _stop(proc)
        for log in logs:
            log.close()
    assert all(p.returncode is not None for p in procs)


def _toml(spec) -> str:
    def value(v):
        return json.dumps(v)

    lines = [f"{k} = {value(v)}" for k, v in spec.items() if not isinstance(v, dict)]
    for table in ("fixed", "sweep"):
        if table in spec:
            lines.append(f"[{table}]")
            lines += [f"{k} = {value(v)}" for k, v in spec[table].items() if not isinstance(v, dict)]
            for k, v in spec[table].items():
                if isinstance(v, dict):
                    lines.append(f"[{table}.{k}]")
                    lines += [f"{kk} = {value(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


# --- the command line ----------------------------------------------------------------------------
def test_cli_kill_and_resume_equals_uninterrupted(tmp_path):
    """SIGTERM to the CLI half way: exit 130 with a hint, finished parts kept; --resume runs only the rest
    and the final file equals an uninterrupted run."""
    spec = {"fixed": {**SMALL, "mu": 0.0}, "sweep": {"deflection": [0.005, 0.01, 0.015, 0.02, 0.025, 0.03],
                                                     "sidewall": ["linear", "string"], "P": [2.0e5, 2.4e5]}}
    path = tmp_path / "spec.toml"
    path.write_text(_toml(spec))
    out = tmp_path / "r.nc"
    parts = tmp_path / "r.nc.parts"
    proc = subprocess.Popen([sys.executable, "-m", "casadi_tyre", "sweep", str(path), "--out", str(out),
                             "--workers", "0", "--quiet"], env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(list(parts.glob("part-*.npz"))) < 1:
            time.sleep(0.05)
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    assert proc.returncode == 130, stderr
    assert "--resume" in stderr and "interrupted" in stderr
    assert not out.exists()
    with np.load(sorted(parts.glob("part-*.npz"))[0]) as first:
        stored = len(first["flat"])
    assert 0 < stored < 24
    run = cli("sweep", str(path), "--out", str(out), "--workers", "0", "--resume", "--json")
    assert run.returncode == 0, run.stderr
    summary = json.loads(run.stdout)
    assert summary["skipped"] >= stored and summary["skipped"] + summary["solved"] == 24
    assert not parts.exists()
    same(sweep(spec, workers=0), xr.open_dataset(out, engine="scipy").load())


def test_cli_errors_are_one_line(tmp_path):
    path = tmp_path / "spec.toml"
    path.write_text('base = "tsotras2009"\n[sweep]\ndeflection = [0.01]\nk_rr = [1e6]\n')
    run = cli("sweep", str(path), "--out", str(tmp_path / "r.nc"), "--workers", "0")
    assert run.returncode == 2
    assert run.stderr.strip().splitlines() == [run.stderr.strip()]
    assert "unknown name 'k_rr'" in run.stderr and "did you mean 'k_r'" in run.stderr
    for out, words in ((tmp_path / "r.zarr", "Zarr output is not yet available"),
                       (tmp_path / "r.csv", "ending in .nc"), (tmp_path / "no" / "r.nc", "does not exist")):
        path.write_text('[fixed]\ndeflection = 0.01\n')
        run = cli("sweep", str(path), "--out", str(out), "--workers", "0")
        assert run.returncode == 2 and words in run.stderr, run.stderr
    run = cli("sweep", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "r.nc"))
    assert run.returncode == 2 and "cannot read sweep spec" in run.stderr
    assert list(tmp_path.glob("*.parts")) == []


def test_cli_summary_text(tmp_path):
    path = tmp_path / "spec.toml"
    path.write_text('[fixed]\nn_nodes = 100\nmodes = 600.0\nmu = 0.0\n[sweep]\ndeflection = [0.01, 0.02]\n')
    run = cli("sweep", str(path), "--out", str(tmp_path / "r.nc"), "--workers", "0")
    assert run.returncode == 0, run.stderr
    assert "2 cases (deflection 2)" in run.stdout and "solved 2" in run.stdout and "results written to" in run.stdout
    ds = xr.open_dataset(tmp_path / "r.nc", engine="scipy")
    assert ds.vertical_load_N.dims == ("deflection",)


def test_cli_sigterm_shuts_down_its_local_cluster(tmp_path):
    """SIGTERM to a CLI running an embedded LocalCluster: exit 130 and no worker process left behind."""
    import psutil

    spec = {"fixed": {**SMALL, "mu": 0.0}, "sweep": {"deflection": [0.005, 0.01, 0.015, 0.02, 0.025, 0.03],
                                                     "sidewall": ["linear", "string"], "P": [2.0e5, 2.4e5]}}
    path = tmp_path / "spec.toml"
    path.write_text(_toml(spec))
    parts = tmp_path / "r.nc.parts"
    proc = subprocess.Popen([sys.executable, "-m", "casadi_tyre", "sweep", str(path), "--out", str(tmp_path / "r.nc"),
                             "--workers", "2", "--quiet"], env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    children = []
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(list(parts.glob("part-*.npz"))) < 1:
            time.sleep(0.05)
        children = psutil.Process(proc.pid).children(recursive=True)
        assert children, "the LocalCluster runs worker processes"
        proc.send_signal(signal.SIGTERM)
        _, stderr = proc.communicate(timeout=60)
        assert proc.returncode == 130, stderr
        gone, alive = psutil.wait_procs(children, timeout=30)
        assert not alive
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
        for child in children:
            if child.is_running():
                child.kill()
    assert len(list(parts.glob("part-*.npz"))) >= 1


def test_readme_example_spec_is_the_issue_grid():
    """The spec in README's Sweeps section parses to the issue's dimensions (the README's command runs it
    on the complete model; measured in the report, too slow for the default tests)."""
    import re

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    toml = re.search(r"cat > grid.toml <<'TOML'\n(.*?)TOML\n", text, re.S).group(1)
    from casadi_tyre.sweeps.spec import tomllib  # tomli on Python 3.10

    spec = load_spec(tomllib.loads(toml))
    assert [(d.name, len(d)) for d in spec.dims] == [("deflection", 2), ("mu", 2), ("sidewall", 2), ("P", 2)]
    assert spec.n_cases == 16 and spec.base == "tsotras2009"


def test_a_chunk_whose_worker_died_is_recorded_as_failed():
    from casadi_tyre.sweeps import assemble
    from casadi_tyre.sweeps.cases import lost_chunk

    spec = load_spec({"fixed": SMALL, "sweep": {"deflection": [0.01, 0.02]}})
    cases = [spec.case((i,)) for i in range(2)]
    ds = assemble(spec, iter([lost_chunk(cases, spec.x_grid, "KilledWorker: boom")]))
    assert ds.status.values.tolist() == ["failed", "failed"]
    assert ds.solver_status.values.tolist() == ["worker died"] * 2 and "boom" in str(ds.error.values[0])
    assert np.isnan(ds.vertical_load_N.values).all()


def test_unreachable_scheduler_is_a_clear_error_and_leaves_nothing(tmp_path, monkeypatch):
    import distributed

    def refuse(address, timeout=None, **kw):
        raise OSError(f"Timed out trying to connect to {address} after {timeout} s")

    monkeypatch.setattr(distributed, "Client", refuse)
    with pytest.raises(ParameterError, match="cannot connect to the dask scheduler tcp://127.0.0.1:9"):
        sweep(small_grid(), tmp_path / "r.nc", scheduler="tcp://127.0.0.1:9")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ParameterError, match="tcp://HOST:PORT"):
        sweep(small_grid(), tmp_path / "r.nc", scheduler="127.0.0.1:9")
