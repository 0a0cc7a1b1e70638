"""Parameter sweeps on dask.distributed into xarray datasets / netCDF, resumable.

    >>> import casadi_tyre
    >>> ds = casadi_tyre.sweep("spec.toml", "results.nc")          # doctest: +SKIP

The spec format is described in :mod:`casadi_tyre.sweeps.spec`; the engine and the store in
:mod:`casadi_tyre.sweeps.engine`; what a worker runs in :mod:`casadi_tyre.sweeps.cases`.
"""

from .engine import SweepSummary, assemble, check_out, sweep
from .spec import SweepSpec, latin_hypercube, load_spec

__all__ = ["SweepSpec", "SweepSummary", "assemble", "check_out", "latin_hypercube", "load_spec", "sweep"]
