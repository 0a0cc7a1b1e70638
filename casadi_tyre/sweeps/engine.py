"""Running a sweep: chunks of cases on dask.distributed (or in this process), streamed to a store of
part files, assembled into one xarray Dataset / netCDF file.

The store is ``OUT.parts/`` next to the output: ``spec.json`` (the normalised spec and its digest) and
one ``part-*.npz`` per finished chunk, each written whole (temporary file, then renamed). A killed
sweep loses only the chunks in flight; ``resume=True`` skips every case already in a part. After the
dataset is written the store is removed.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping

import numpy as np

from .._version import __version__
from ..errors import ParameterError
from ..parameters import SCHEMA, load_parameters
from .cases import PROFILES, SCALARS, SOLVED, TEXTS, lost_chunk, solve_chunk
from .spec import LHS, SweepSpec, load_spec

#: chunks in flight per worker (the client holds at most this many pending chunks per worker)
IN_FLIGHT_PER_WORKER = 2
#: cases per chunk at most (a chunk is one task and one part file)
MAX_CHUNK = 8
UNITS = {"deflection": "m", "load": "N", "mu": "1", "sidewall": "", "modes": "Hz or complete"}
INSTALL_HINT = 'pip install "casadi_tyre[sweep]" (from a checkout: pip install ".[sweep]")'


@dataclass
class SweepSummary:
    """What a run did (also in the dataset's attrs)."""

    out: str | None
    cases: int
    solved: int = 0
    failed: int = 0
    skipped: int = 0  # already in the store (resume)
    wall_s: float = 0.0
    compute_s: float = 0.0  # sum of the chunks' compute times on the workers
    workers: int = 0
    engine: str = ""
    statuses: dict = field(default_factory=dict)

    @property
    def run(self) -> int:
        return self.cases - self.skipped

    @property
    def cases_per_s(self) -> float:
        return self.run / self.wall_s if self.wall_s > 0 else 0.0

    @property
    def overhead_per_case_s(self) -> float:
        """Wall time the workers did not spend computing, per case run: (wall x workers - compute) / run."""
        return max(self.wall_s * max(self.workers, 1) - self.compute_s, 0.0) / self.run if self.run else 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"out": self.out, "cases": self.cases, "solved": self.solved, "failed": self.failed,
                "skipped": self.skipped, "wall_s": self.wall_s, "compute_s": self.compute_s,
                "cases_per_s": self.cases_per_s, "overhead_per_case_s": self.overhead_per_case_s,
                "workers": self.workers, "engine": self.engine, "statuses": self.statuses}


# --- the store -----------------------------------------------------------------------------------
def parts_dir(out: Path) -> Path:
    return out.with_name(out.name + ".parts")


def check_out(out: str | Path) -> Path:
    """The netCDF file a sweep writes, or a ParameterError saying why not (before any case runs)."""
    path = Path(out).expanduser()
    if path.suffix.lower() == ".zarr":
        raise ParameterError(f"--out {str(out)!r}: Zarr output is not yet available (the zarr package is not a "
                             "dependency); write netCDF with a .nc file name")
    if path.suffix.lower() != ".nc":
        raise ParameterError(f"--out {str(out)!r}: give a netCDF file name ending in .nc, e.g. results.nc")
    if path.is_dir():
        raise ParameterError(f"--out {str(out)!r} is a directory; give a file name ending in .nc")
    folder = path.parent
    if not folder.is_dir():
        what = "is a file, not a directory" if folder.exists() else "does not exist"
        raise ParameterError(f"--out {str(out)!r}: the directory {str(folder)!r} {what}")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ParameterError(f"--out {str(out)!r}: cannot write in the directory {str(folder)!r}")
    return path


class Store:
    """Part files of one sweep in ``directory`` (see the module docstring)."""

    def __init__(self, directory: Path, spec: SweepSpec, resume: bool):
        self.dir = directory
        self.created = not directory.exists()
        meta = directory / "spec.json"
        if directory.exists() and not resume:
            raise ParameterError(f"{directory} holds an earlier, unfinished run of this output; use --resume "
                                 "(resume=True) to continue it, or delete the directory to start again")
        if directory.exists():
            try:
                old = json.loads(meta.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                raise ParameterError(f"{directory} is not a sweep store (no readable spec.json); delete it "
                                     "to start again") from None
            if old.get("digest") != spec.digest:
                raise ParameterError(f"--resume: {directory} was written for another spec or casadi_tyre version "
                                     f"({old.get('version')}); resume needs the same spec, or delete it to start again")
        else:
            directory.mkdir(parents=True)
            _write_whole(meta, lambda p: p.write_text(json.dumps({"digest": spec.digest, "version": __version__,
                                                                  "spec": json.loads(spec.text)}), encoding="utf-8"))

    def parts(self) -> list[Path]:
        return sorted(self.dir.glob("part-*.npz"))

    def done(self) -> set[int]:
        out: set[int] = set()
        for part in self.parts():
            with np.load(part, allow_pickle=False) as data:
                out.update(int(i) for i in data["flat"])
        return out

    def write(self, packed: Mapping[str, np.ndarray]) -> None:
        target = self.dir / f"part-{uuid.uuid4().hex}.npz"
        _write_whole(target, lambda p: np.savez(p, **packed))


def _write_whole(target: Path, write) -> None:
    temp = target.with_name(f".{target.name}.{os.getpid()}.tmp{target.suffix}")
    try:
        write(temp)
        os.replace(temp, target)
    finally:
        temp.unlink(missing_ok=True)


# --- assembling ------------------------------------------------------------------------------------
def assemble(spec: SweepSpec, parts: Iterator[Mapping[str, np.ndarray]], summary: SweepSummary | None = None):
    """The sweep's xarray Dataset from packed chunks (any order)."""
    import xarray as xr

    shape, n = spec.shape, spec.n_cases
    grid = np.asarray(spec.x_grid)
    flat: dict[str, np.ndarray] = {k: np.full(n, fill, dtype=dtype) for k, (dtype, fill) in SCALARS.items()}
    flat.update({k: np.full(n, "not run", dtype=object) for k in TEXTS})
    flat.update({k: np.full((n, grid.size), np.nan) for k in PROFILES})
    seen = np.zeros(n, bool)
    for packed in parts:
        idx = packed["flat"]
        seen[idx] = True
        for k in [*SCALARS, *TEXTS, *PROFILES]:
            flat[k][idx] = packed[k]
    dims = tuple(d.name for d in spec.dims)
    data = {}
    for k in SCALARS:
        data[k] = (dims, flat[k].reshape(shape))
    for k in TEXTS:
        data[k] = (dims, flat[k].astype(str).reshape(shape))
    for k in PROFILES:
        data[k] = ((*dims, "x_m"), flat[k].reshape((*shape, grid.size)))
    coords: dict[str, Any] = {"x_m": grid}
    for d in spec.dims:
        if d.columns:
            coords[LHS] = np.arange(len(d))
            for q, vals in d.columns:
                coords[q] = (LHS, np.asarray(vals, dtype=float))
        elif d.name == "modes":
            coords["modes"] = np.array([v if v == "complete" else f"{v:g}" for v in d.values], dtype=str)
        elif d.name == "sidewall":
            coords["sidewall"] = np.array(d.values, dtype=str)
        else:
            coords[d.name] = np.asarray(d.values)
    ds = xr.Dataset(data, coords)
    _label(ds, spec)
    base = load_parameters(spec.base)
    ds.attrs.update({
        "title": "casadi_tyre parameter sweep", "casadi_tyre_version": __version__, "analysis": spec.analysis,
        "base": str(spec.base), "base_source": str(base.source), "spec": spec.text, "spec_digest": spec.digest,
        "sweep_dimensions": json.dumps(list(dims)), "cases": int(n), "cases_stored": int(seen.sum()),
        "cases_solved": int((flat["status"] == SOLVED).sum()),
        "fixed": json.dumps(dict(spec.fixed), sort_keys=True),
    })
    ds.attrs.update({f"param_{k}": v for k, v in base.to_dict().items()})
    return ds


LONG = {
    "deflection_m": "road deflection of the case (found by load control where the load is given)",
    "vertical_load_N": "vertical load (sum of the vertical contact forces)",
    "horizontal_force_N": "horizontal force (sum of the horizontal contact forces)",
    "contact_length_m": "contact length (extent of the elements in contact)",
    "peak_pressure_vertical_Pa": "peak vertical contact pressure",
    "peak_pressure_horizontal_Pa": "peak absolute horizontal contact pressure",
    "wheel_force_x_N": "force the belt passes to the wheel, x", "wheel_force_y_N": "force the belt passes to the wheel, y",
    "u_r0_m": "radial growth of the belt by inflation", "elements_in_contact": "tread elements in contact (-1: not solved)",
    "solver_iterations": "IPOPT iterations, summed over the NLP solves (-1: not solved)",
    "solver_nlp_solves": "NLP solves", "solver_increments": "load increments of the frictional path",
    "solver_time_s": "solver wall time of the case", "mu_used": "friction coefficient of the case",
    "status": "case status: solved, rejected (input out of the tyre's range) or failed (solver)",
    "solver_status": "IPOPT return status (or 'no contact', 'not run')", "solver_method": "how the case was solved",
    "error": "error message of a rejected or failed case ('' if solved)",
    "pressure_vertical_Pa": "vertical contact pressure on the x grid (NaN outside the contact)",
    "pressure_horizontal_Pa": "horizontal contact pressure on the x grid (NaN outside the contact)",
    "x_m": "position along the road (fixed grid of the pressure profiles)",
}
UNIT_OF = {"N": "N", "m": "m", "Pa": "Pa", "s": "s"}


def _label(ds, spec: SweepSpec) -> None:
    for name in ds.variables:
        var = ds[name]
        suffix = name.rsplit("_", 1)[-1]
        if name in SCHEMA:
            var.attrs["units"] = SCHEMA[name].unit if SCHEMA[name].unit != "-" else "1"
            var.attrs["long_name"] = SCHEMA[name].meaning
        elif name in UNITS:
            if UNITS[name]:
                var.attrs["units"] = UNITS[name]
        elif name in TEXTS:
            pass  # text: no unit (netCDF 3 cannot store an empty attribute)
        elif name == LHS:
            var.attrs["units"] = "1"
        else:
            var.attrs["units"] = UNIT_OF.get(suffix, "1")
        if name in LONG:
            var.attrs["long_name"] = LONG[name]
    if LHS in ds.coords:
        ds[LHS].attrs["long_name"] = "Latin hypercube sample"


def write_netcdf(ds, out: Path) -> None:
    """Write ``ds`` whole to ``out`` (netCDF 3, scipy backend)."""
    _write_whole(out, lambda p: ds.to_netcdf(p, engine="scipy", format="NETCDF3_64BIT"))


# --- running -----------------------------------------------------------------------------------------
def chunks(spec: SweepSpec, skip: set[int], size: int) -> Iterator[list[dict[str, Any]]]:
    """Consecutive cases of the run order (structure varying slowest), ``size`` at a time; a chunk never
    spans two model structures."""
    chunk: list[dict[str, Any]] = []
    key = None
    for index in spec.run_order():
        case = spec.case(index)
        if case["flat"] in skip:
            continue
        k = (case["sidewall"], case["modes"], case["overrides"].get("n_nodes"))
        if chunk and (len(chunk) >= size or k != key):
            yield chunk
            chunk = []
        key = k
        chunk.append(case)
    if chunk:
        yield chunk


def chunk_size(cases: int, workers: int) -> int:
    """About four chunks per worker, 1..MAX_CHUNK cases each (balance against per-task overhead)."""
    return max(1, min(MAX_CHUNK, math.ceil(cases / (4 * max(workers, 1)))))


class _Interrupts:
    """While a sweep runs: SIGINT (and the CLI's SIGTERM) set a flag, then raise KeyboardInterrupt as
    usual. CasADi turns a KeyboardInterrupt inside IPOPT into a failed solve; the flag tells the sweep
    that such a chunk was interrupted, so it is dropped (not stored as failed) and the sweep stops."""

    def __init__(self, signals):
        self.signals, self.previous, self.hit = tuple(signals), {}, False

    def __enter__(self):
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():
            for sig in self.signals:
                if signal.getsignal(sig) is not signal.SIG_IGN:
                    self.previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, frame):
        self.hit = True
        raise KeyboardInterrupt

    def check(self) -> None:
        if self.hit:
            raise KeyboardInterrupt

    def __exit__(self, *exc):
        import signal

        for sig, handler in self.previous.items():
            signal.signal(sig, handler)
        return False


def sweep(spec, out: str | Path | None = None, *, scheduler: str | None = None, workers: int | None = None,
          resume: bool = False, progress: bool = False, client=None, summary: dict | None = None,
          _signals: tuple = ()):
    """Run a parameter sweep and return its :class:`xarray.Dataset` (see casadi_tyre/sweeps/spec.py).

    ``spec``: a TOML path, a dict of the same form or a :class:`SweepSpec`. ``out``: a ``.nc`` file to
    write (its store ``OUT.parts/`` makes the run resumable with ``resume=True``); None: results stay in
    memory. Engine: ``client`` (a ``distributed.Client``), else ``scheduler`` (address of a running dask
    scheduler, ``tcp://HOST:PORT``), else an embedded LocalCluster of ``workers`` processes (default:
    one per core, one thread each); ``workers=0`` solves in this process without dask. ``progress``:
    bar on stderr. ``summary``: a dict to receive :meth:`SweepSummary.to_dict`.
    """
    spec = load_spec(spec)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 0):
        raise ParameterError(f"workers = {workers!r} is out of range; valid values are integers >= 0 (0: in this "
                             "process, without dask)")
    if scheduler is not None and workers is not None:
        raise ParameterError("give either a scheduler address or a number of workers, not both")
    if scheduler is not None and (not isinstance(scheduler, str) or "://" not in scheduler):
        raise ParameterError(f"scheduler = {scheduler!r} is invalid; give an address like tcp://HOST:PORT")
    if resume and out is None:
        raise ParameterError("resume=True needs out (the .nc file whose stored cases to continue)")
    out_path = check_out(out) if out is not None else None
    store = Store(parts_dir(out_path), spec, resume) if out_path is not None else None
    done = store.done() if store is not None else set()
    info = SweepSummary(str(out_path) if out_path else None, spec.n_cases, skipped=len(done))
    memory: list[Mapping[str, np.ndarray]] = []

    def record(packed: Mapping[str, np.ndarray]) -> None:
        info.compute_s += float(packed["compute_s"])
        status = packed["status"]
        info.solved += int((status == SOLVED).sum())
        info.failed += int((status != SOLVED).sum())
        for s in status:
            info.statuses[str(s)] = info.statuses.get(str(s), 0) + 1
        if store is not None:
            store.write(packed)
        else:
            memory.append(dict(packed))

    import signal

    start = time.perf_counter()
    todo = spec.n_cases - len(done)
    with _Interrupts((signal.SIGINT, *_signals)) as interrupts, _bar(todo, progress) as shown:
        def recorded(packed):
            interrupts.check()  # a chunk solved while interrupted may hold cases IPOPT stopped: drop it
            record(packed)
            shown.update(len(packed["flat"]))
            failed = info.failed
            shown.set_postfix_str(f"{failed} failed", refresh=False)

        try:
            if todo and workers == 0:
                info.engine, info.workers = "in process", 1
                for chunk in chunks(spec, done, MAX_CHUNK):
                    recorded(solve_chunk(chunk, spec.x_grid))
            elif todo:
                _run_dask(spec, done, todo, recorded, info, scheduler, workers, client)
        except BaseException as exc:
            if store is not None and store.created and not store.parts():  # nothing stored: leave nothing
                shutil.rmtree(store.dir, ignore_errors=True)
            if interrupts.hit and not isinstance(exc, KeyboardInterrupt):
                raise KeyboardInterrupt from exc  # CasADi may turn the interrupt into another error
            raise
    info.wall_s = time.perf_counter() - start
    if store is not None:
        ds = assemble(spec, _load_parts(store), info)
        write_netcdf(ds, out_path)
        shutil.rmtree(store.dir, ignore_errors=True)
    else:
        ds = assemble(spec, iter(memory), info)
    if summary is not None:
        summary.update(info.to_dict())
    return ds


def _load_parts(store: Store) -> Iterator[dict[str, np.ndarray]]:
    for part in store.parts():
        with np.load(part, allow_pickle=False) as data:
            yield {k: data[k] for k in data.files}


def _bar(total: int, on: bool):
    import sys

    from tqdm import tqdm

    from ..progress import DELAY_S

    tty = bool(getattr(sys.stderr, "isatty", lambda: False)())
    fmt = "{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} cases{postfix} [{elapsed}<{remaining}, {rate_fmt}]"
    return tqdm(total=total, desc="sweep", disable=not on, file=sys.stderr, bar_format=fmt, leave=True,
                delay=DELAY_S, mininterval=0.1 if tty else 1.0, dynamic_ncols=tty, ncols=None if tty else 100,
                unit="case", postfix="0 failed")


def _dask():
    try:
        import distributed
    except ImportError:
        raise ParameterError(f"sweeps on dask need the optional dependencies: {INSTALL_HINT}; or run in this "
                             "process with workers=0 (--workers 0)") from None
    return distributed


def _run_dask(spec, done, todo, recorded, info, scheduler, workers, client) -> None:
    distributed = _dask()
    import contextlib

    with contextlib.ExitStack() as stack:
        if client is None:
            if scheduler is not None:
                try:
                    client = stack.enter_context(distributed.Client(scheduler, timeout=30))
                except (OSError, TimeoutError, ValueError) as exc:
                    raise ParameterError(f"cannot connect to the dask scheduler {scheduler}: "
                                         f"{' '.join(str(exc).split())}") from None
                info.engine = f"dask scheduler {scheduler}"
            else:
                n = workers or os.cpu_count() or 1
                cluster = stack.enter_context(distributed.LocalCluster(
                    n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                    silence_logs=40, env=_worker_env()))
                client = stack.enter_context(distributed.Client(cluster))
                info.engine = f"dask LocalCluster ({n} workers)"
        else:
            info.engine = "dask client"
        n_workers = _wait_workers(client)
        info.workers = n_workers
        size = chunk_size(todo, n_workers)
        pending = chunks(spec, done, size)
        limit = IN_FLIGHT_PER_WORKER * n_workers
        flying = distributed.as_completed()
        given: dict = {}  # future key -> its chunk (to record it if its worker dies)

        def submit(chunk):
            future = client.submit(solve_chunk, chunk, spec.x_grid, pure=False)
            given[future.key] = chunk
            flying.add(future)

        for chunk in _take(pending, limit):
            submit(chunk)
        for future in flying:
            chunk = given.pop(future.key)
            try:
                packed = future.result()
            except distributed.KilledWorker as exc:  # the chunk killed its workers (crash, memory): record it
                packed = lost_chunk(chunk, spec.x_grid, f"KilledWorker: {' '.join(str(exc).split())}")
            future.release()
            recorded(packed)
            for chunk in _take(pending, 1):
                submit(chunk)


def _take(iterator, n):
    for _ in range(n):
        try:
            yield next(iterator)
        except StopIteration:
            return


def _wait_workers(client, timeout_s: float = 60.0) -> int:
    deadline = time.monotonic() + timeout_s
    while True:
        n = len(client.scheduler_info(n_workers=-1).get("workers", {})) if _takes_n_workers(client) \
            else len(client.scheduler_info().get("workers", {}))
        if n:
            return n
        if time.monotonic() > deadline:
            raise ParameterError(f"the dask cluster has no workers after {timeout_s:g} s; start some "
                                 "(dask worker ADDRESS) or use --workers N")
        time.sleep(0.2)


def _takes_n_workers(client) -> bool:
    import inspect

    return "n_workers" in inspect.signature(client.scheduler_info).parameters


def _worker_env() -> dict[str, str]:
    """Environment of LocalCluster workers: single-threaded BLAS, and this process's import path and
    compile cache."""
    env = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    here = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join([here, os.environ.get("PYTHONPATH", "")]).strip(os.pathsep)
    if os.environ.get("CASADI_TYRE_CACHE"):
        env["CASADI_TYRE_CACHE"] = os.environ["CASADI_TYRE_CACHE"]
    return env
