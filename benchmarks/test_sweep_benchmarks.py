"""Sweep engine speed (issue 14): throughput of a 48-case static sweep of the complete model on 2 dask
workers against the same sweep in one process, scheduling overhead per case, client memory.

Run: pytest benchmarks/test_sweep_benchmarks.py --benchmark-json=sweep.json   (about 3 minutes on 2 cores)

The numbers land in each benchmark's extra_info (and are printed); targets in the docstrings.
"""

import json
import os
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from casadi_tyre.sweeps import sweep

ROOT = Path(__file__).resolve().parents[1]
#: 48 cases, complete model (400 nodes, 402 modes), linear sidewall, frictional path in 4 increments
COMPLETE_48 = {"base": "tsotras2009", "analysis": "static",
               "fixed": {"modes": "complete", "sidewall": "linear", "mu": 1.0, "increments": 4},
               "sweep": {"deflection": [0.02, 0.022, 0.024, 0.026, 0.028, 0.03], "P": [2.0e5, 2.2e5, 2.4e5, 2.6e5],
                         "k_r": [1.2e6, 1.5e6]}}


def _env():
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(ROOT), e.get("PYTHONPATH", "")]).strip(os.pathsep)
    return e


def _load() -> str:
    return "load average %.2f %.2f %.2f" % os.getloadavg()


def _serial_in_fresh_process(spec) -> dict:
    """The sweep in one new process (cold caches, like a fresh worker), its summary."""
    code = ("import json, sys; from casadi_tyre.sweeps import sweep; s = {}; "
            "sweep(json.loads(sys.argv[1]), workers=0, summary=s); print(json.dumps(s))")
    run = subprocess.run([sys.executable, "-c", code, json.dumps(spec)], capture_output=True, text=True,
                         env=_env(), timeout=1200, check=True)
    return json.loads(run.stdout.strip().splitlines()[-1])


@pytest.fixture
def cluster():
    distributed = pytest.importorskip("distributed")
    from casadi_tyre.sweeps.engine import _worker_env

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=40, env=_worker_env()) as cl, distributed.Client(cl) as client:
        client.wait_for_workers(2, timeout=60)
        yield client


def test_sweep_throughput_2_workers_vs_serial(benchmark, cluster, tmp_path):
    """Target: 2 workers >= 1.7x the serial throughput (both from cold caches: model and NLP builds
    included; the cluster's start is not, it is paid once per session)."""
    serial = _serial_in_fresh_process(COMPLETE_48)
    load_before = _load()
    summary = {}
    benchmark.pedantic(lambda: sweep(COMPLETE_48, tmp_path / "r.nc", client=cluster, summary=summary),
                       rounds=1, iterations=1)
    ratio = serial["wall_s"] / summary["wall_s"]
    benchmark.extra_info.update(
        kind="sweep", cases=summary["cases"], solved=summary["solved"], serial_wall_s=serial["wall_s"],
        parallel_wall_s=summary["wall_s"], speedup=ratio, serial_cases_per_s=serial["cases_per_s"],
        parallel_cases_per_s=summary["cases_per_s"], cases_per_s_per_core=summary["cases_per_s"] / 2,
        serial_compute_s=serial["compute_s"], parallel_compute_s=summary["compute_s"],
        overhead_per_case_s=summary["overhead_per_case_s"], load_before=load_before, load_after=_load())
    print(json.dumps(benchmark.extra_info, indent=1))
    assert summary["solved"] == 48 and serial["solved"] == 48


def test_sweep_scheduling_overhead_per_case(benchmark, cluster):
    """Target: <= 10 ms per case. 96 trivial cases (d = 0: the inflated state, no NLP) on 2 workers:
    overhead = (wall x workers - time the workers computed) / cases."""
    spec = {"fixed": {"n_nodes": 100, "modes": 600.0, "deflection": 0.0},
            "sweep": {"mu": [float(m) for m in np.linspace(0.0, 1.0, 96)]}}
    sweep(spec, client=cluster)  # the workers build the tyre once; the timed run measures scheduling
    summary = {}
    benchmark.pedantic(lambda: sweep(spec, client=cluster, summary=summary), rounds=1, iterations=1)
    benchmark.extra_info.update(kind="sweep", cases=summary["cases"], wall_s=summary["wall_s"],
                                compute_s=summary["compute_s"], overhead_per_case_s=summary["overhead_per_case_s"],
                                load=_load())
    print(json.dumps(benchmark.extra_info, indent=1))
    assert summary["solved"] == 96


def _peak(spec, out, client) -> dict:
    """Peak traced memory (bytes) of the client process (client and LocalCluster scheduler; the workers are
    other processes) while the cases run, and then while the dataset is assembled and written, with the
    dataset's size."""
    from casadi_tyre.sweeps import engine

    marks = {}
    assemble = engine.assemble

    def measured(*args, **kw):  # the run phase ends where the assembly starts
        marks["run_B"] = tracemalloc.get_traced_memory()[1]
        tracemalloc.reset_peak()
        return assemble(*args, **kw)

    engine.assemble = measured
    tracemalloc.start()
    try:
        ds = sweep(spec, out, client=client)
        marks["assembly_B"] = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
        engine.assemble = assemble
    marks["dataset_B"] = int(ds.nbytes)
    return marks


def test_sweep_client_memory_48_vs_96_cases(benchmark, cluster, tmp_path):
    """Target: the client's peak memory while the cases run does not grow with the number of cases (small
    model, 48 and 96 cases, streamed to the store); the final assembly holds the dataset (reported apart)."""
    def spec(n):
        return {"fixed": {"n_nodes": 100, "modes": 600.0, "mu": 0.0},
                "sweep": {"deflection": [float(d) for d in np.linspace(0.004, 0.03, n)]}}

    _peak(spec(8), tmp_path / "warm.nc", cluster)  # builds the NLPs (cached per process) outside the measurement
    result = {}

    def run():
        result["48"] = _peak(spec(48), tmp_path / "a.nc", cluster)
        result["96"] = _peak(spec(96), tmp_path / "b.nc", cluster)

    benchmark.pedantic(run, rounds=1, iterations=1)
    for n in ("48", "96"):
        benchmark.extra_info.update({f"{k}_{n}": v for k, v in result[n].items()})
    benchmark.extra_info.update(kind="sweep", run_growth_ratio=result["96"]["run_B"] / result["48"]["run_B"])
    print(json.dumps(benchmark.extra_info, indent=1))
