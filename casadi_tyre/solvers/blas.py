"""Thread count of the OpenBLAS that CasADi bundles (used by MUMPS inside IPOPT and by dense products).

Measured on the 2-core machine this project is benchmarked on: with OpenBLAS's default threading the
complete-model static solve took 100-160 ms and varied by 3x between runs; single-threaded it takes
20-45 ms, steadily. The KKT systems are a few hundred rows, too small to gain from threads. numpy's
own BLAS is not touched. Override with the environment variable CASADI_TYRE_BLAS_THREADS.
"""

from __future__ import annotations

import ctypes
import glob
import os
from functools import lru_cache

import casadi


@lru_cache(maxsize=None)
def limit_casadi_blas_threads(threads: int | None = None) -> int | None:
    """Set CasADi's bundled OpenBLAS to ``threads`` threads (default 1); returns the count or None."""
    threads = int(os.environ.get("CASADI_TYRE_BLAS_THREADS", threads or 1))
    for path in glob.glob(os.path.join(os.path.dirname(casadi.__file__), "libcasadi-tp-openblas.so*")):
        try:
            lib = ctypes.CDLL(path)
            lib.openblas_set_num_threads(ctypes.c_int(threads))
            return int(lib.openblas_get_num_threads())
        except (OSError, AttributeError):
            continue
    return None
