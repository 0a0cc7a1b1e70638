"""Single-threaded BLAS while casadi_tyre solves (CasADi's bundled OpenBLAS and numpy's).

Measured on the 2-core machine this project is benchmarked on: with OpenBLAS's default threading the
complete-model static solve took 100-160 ms and varied 3x between runs, single-threaded 20-45 ms;
the transient stepper's 100x100 Newton solves took 13 ms each instead of 0.2 ms when the other core
was busy. The matrices here are a few hundred rows: threads only cost. The previous thread counts are
restored on exit, so the caller's own numpy/CasADi work keeps its settings. The environment
variable CASADI_TYRE_BLAS_THREADS sets another count.
"""

from __future__ import annotations

import contextlib
import ctypes
import glob
import os
from functools import lru_cache

import casadi
import numpy


@lru_cache(maxsize=None)
def _openblas_libraries() -> tuple:
    """(set, get) ctypes functions of every OpenBLAS that CasADi and numpy bundle."""
    found = []
    candidates = glob.glob(os.path.join(os.path.dirname(casadi.__file__), "libcasadi-tp-openblas.so*"))
    libs_dir = os.path.join(os.path.dirname(os.path.dirname(numpy.__file__)), "numpy.libs")
    candidates += glob.glob(os.path.join(libs_dir, "*openblas*.so*"))
    # scipy's own OpenBLAS (scipy.linalg's LU in the static Newton solver)
    candidates += glob.glob(os.path.join(os.path.dirname(libs_dir), "scipy.libs", "*openblas*.so*"))
    for path in sorted({os.path.realpath(c) for c in candidates}):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for set_name, get_name in (("openblas_set_num_threads", "openblas_get_num_threads"),
                                   ("scipy_openblas_set_num_threads64_", "scipy_openblas_get_num_threads64_"),
                                   ("scipy_openblas_set_num_threads", "scipy_openblas_get_num_threads"),
                                   ("openblas_set_num_threads64_", "openblas_get_num_threads64_")):
            if hasattr(lib, set_name) and hasattr(lib, get_name):
                found.append((getattr(lib, set_name), getattr(lib, get_name)))
                break
    return tuple(found)


@contextlib.contextmanager
def single_threaded_blas():
    """Run the block with BLAS limited to CASADI_TYRE_BLAS_THREADS (default 1) threads."""
    threads = int(os.environ.get("CASADI_TYRE_BLAS_THREADS", "1"))
    libs = _openblas_libraries()
    before = [int(get()) for _, get in libs]
    for set_, _ in libs:
        set_(ctypes.c_int(threads))
    try:
        yield
    finally:
        for (set_, _), n in zip(libs, before):
            set_(ctypes.c_int(n))
