"""casadi_tyre: 2-D transient tyre-road contact on CasADi (MODEL.md)."""

from ._version import __version__
from .errors import CasadiTyreError, ModelDomainError, ParameterError, SolverError
from .parameters import SCHEMA, Parameters, available_sets, load_parameters
from .model import Road, TyreModel
from .model.scenario import Scenario
from .results import StaticResult, TransientResult
from .ring import ModalBasis, Mode, ring_modes, select_modes
from .simulation import Tyre, solve_static

#: public names of the rooms that a single solve does not need, imported on first use (PEP 562)
_LAZY = {"fit": "identification.fit", "sweep": "sweeps", "load_spec": "sweeps"}


def __getattr__(name: str):
    if name in _LAZY:
        from importlib import import_module

        value = getattr(import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = [
    "__version__",
    "CasadiTyreError", "ModelDomainError", "ParameterError", "SolverError",
    "SCHEMA", "Parameters", "available_sets", "load_parameters",
    "ModalBasis", "Mode", "ring_modes", "select_modes",
    "Road", "TyreModel", "Tyre", "solve_static", "StaticResult", "Scenario", "TransientResult",
    "fit", "sweep", "load_spec",
]


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})
