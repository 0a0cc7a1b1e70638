"""Solving sweep cases: what runs on a worker (plain case dicts in, plain arrays out).

Each worker process keeps its own tyres (by parameter set and structure) in :data:`_TYRES`; the static
NLPs are cached by model structure with the parameters as runtime inputs (solvers/static_nlp.py), so a new
parameter value costs a window condensation, not an NLP build.
"""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np

from ..errors import CasadiTyreError, ModelDomainError, ParameterError, SolverError
from ..lru import LRUDict, freeze

#: tyres kept per worker process
TYRE_CACHE_SIZE = 16
_TYRES = LRUDict(TYRE_CACHE_SIZE)

#: scalar outputs: name -> (dtype, fill value of a failed case)
SCALARS = {
    "deflection_m": ("f8", np.nan), "vertical_load_N": ("f8", np.nan), "horizontal_force_N": ("f8", np.nan),
    "contact_length_m": ("f8", np.nan), "peak_pressure_vertical_Pa": ("f8", np.nan),
    "peak_pressure_horizontal_Pa": ("f8", np.nan), "wheel_force_x_N": ("f8", np.nan),
    "wheel_force_y_N": ("f8", np.nan), "u_r0_m": ("f8", np.nan), "elements_in_contact": ("i4", -1),
    "solver_iterations": ("i4", -1), "solver_nlp_solves": ("i4", -1), "solver_increments": ("i4", -1),
    "solver_time_s": ("f8", np.nan), "mu_used": ("f8", np.nan),
}
#: text outputs
TEXTS = ("status", "solver_status", "solver_method", "error")
#: profiles on the x grid
PROFILES = ("pressure_vertical_Pa", "pressure_horizontal_Pa")
#: case status values
SOLVED, REJECTED, FAILED = "solved", "rejected", "failed"


def _tyre(case: dict[str, Any]):
    from ..simulation import Tyre

    key = (case["base"], freeze(case["overrides"]), case["sidewall"], case["modes"])
    return _TYRES.get_or_build(key, lambda: Tyre(case["base"], case["sidewall"], case["modes"],
                                                 overrides=case["overrides"]))


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def profile(x: np.ndarray, values: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """``values`` at the contact points ``x`` (sorted), linearly interpolated onto ``grid``; NaN outside
    [min x, max x] (out of contact)."""
    out = np.full(grid.shape, np.nan)
    if x.size == 0:
        return out
    inside = (grid >= x[0]) & (grid <= x[-1])
    out[inside] = np.interp(grid[inside], x, values)
    return out


def solve_case(case: dict[str, Any], grid: np.ndarray) -> dict[str, Any]:
    """One case as a record: scalars, texts, profiles; a rejected or failed case carries its status and
    message instead of results (never raises for a case's own failure)."""
    rec: dict[str, Any] = {k: fill for k, (_, fill) in SCALARS.items()}
    rec.update({k: "" for k in TEXTS})
    rec.update({k: np.full(grid.shape, np.nan) for k in PROFILES})
    try:
        tyre = _tyre(case)
        solver = tyre.static_solver(**case["options"])
        if case.get("load") is not None:  # load control: the deflection is found
            result = solver.solve_load(case["load"], case["mu"], case["increments"])
        else:
            result = solver.solve(case["deflection"], case["mu"], case["increments"])
    except (ParameterError, ModelDomainError) as exc:
        rec.update(status=REJECTED, solver_status="not run", error=f"{type(exc).__name__}: {_one_line(exc)}")
        return rec
    except SolverError as exc:
        rec.update(status=FAILED, solver_status=exc.status or "failed", error=f"SolverError: {_one_line(exc)}",
                   solver_iterations=exc.iterations)
        return rec
    except (CasadiTyreError, RuntimeError, ArithmeticError, np.linalg.LinAlgError) as exc:
        rec.update(status=FAILED, solver_status="error", error=f"{type(exc).__name__}: {_one_line(exc)}")
        return rec
    s, c = result.solver, result.contact
    m = c.in_contact
    rec.update(
        status=SOLVED, solver_status=s.status, solver_method=(s.method or "ipopt") if s.nlp_solves else "none (no contact)",
        deflection_m=result.deflection_m, vertical_load_N=result.vertical_load_N, horizontal_force_N=result.horizontal_force_N,
        contact_length_m=result.contact_length_m, peak_pressure_vertical_Pa=result.peak_pressure_vertical_Pa,
        peak_pressure_horizontal_Pa=result.peak_pressure_horizontal_Pa,
        wheel_force_x_N=float(result.wheel_force_N[0]), wheel_force_y_N=float(result.wheel_force_N[1]),
        u_r0_m=float(result.inflation.u_r0), elements_in_contact=int(m.sum()), solver_iterations=s.iterations,
        solver_nlp_solves=s.nlp_solves, solver_increments=s.increments, solver_time_s=s.time_s, mu_used=result.mu,
        pressure_vertical_Pa=profile(c.x_m[m], c.pressure_vertical_Pa[m], grid),
        pressure_horizontal_Pa=profile(c.x_m[m], c.pressure_horizontal_Pa[m], grid),
    )
    return rec


def solve_chunk(cases: list[dict[str, Any]], grid: tuple[float, ...]) -> dict[str, Any]:
    """Solve a group of cases (one task); return their records packed as arrays, with the worker's
    compute time and process id."""
    from ..solvers.blas import single_threaded_blas

    start = time.perf_counter()
    g = np.asarray(grid, dtype=float)
    with single_threaded_blas():
        records = [solve_case(case, g) for case in cases]
    packed = pack(records, [c["flat"] for c in cases], len(g))
    packed["compute_s"] = np.array(time.perf_counter() - start)
    packed["pid"] = np.array(os.getpid())
    return packed


def lost_chunk(cases: list[dict[str, Any]], grid: tuple[float, ...], message: str) -> dict[str, Any]:
    """The records of a chunk whose worker process died while solving it (e.g. killed for memory): every
    case failed with ``message``."""
    g = np.asarray(grid, dtype=float)
    rec = {k: fill for k, (_, fill) in SCALARS.items()}
    rec.update(status=FAILED, solver_status="worker died", solver_method="", error=message)
    rec.update({k: np.full(g.shape, np.nan) for k in PROFILES})
    packed = pack([dict(rec) for _ in cases], [c["flat"] for c in cases], len(g))
    packed["compute_s"] = np.array(0.0)
    packed["pid"] = np.array(-1)
    return packed


def pack(records: list[dict[str, Any]], flats: list[int], n_grid: int) -> dict[str, np.ndarray]:
    out = {"flat": np.asarray(flats, dtype=np.int64)}
    for k, (dtype, _) in SCALARS.items():
        out[k] = np.array([r[k] for r in records], dtype=dtype)
    for k in TEXTS:
        out[k] = np.array([r[k] for r in records], dtype=str)
    for k in PROFILES:
        out[k] = np.stack([r[k] for r in records]) if records else np.zeros((0, n_grid))
    return out
