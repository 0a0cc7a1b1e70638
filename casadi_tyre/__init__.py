"""casadi_tyre: 2-D transient tyre-road contact on CasADi (MODEL.md)."""

from ._version import __version__
from .errors import CasadiTyreError, ModelDomainError, ParameterError, SolverError
from .parameters import SCHEMA, Parameters, available_sets, load_parameters
from .model import Road, TyreModel
from .model.scenario import Scenario
from .results import StaticResult, TransientResult
from .ring import ModalBasis, Mode, ring_modes, select_modes
from .simulation import Tyre, solve_static
from .identification.fit import fit
from .sweeps import load_spec, sweep

__all__ = [
    "CasadiTyreError", "ModelDomainError", "ParameterError", "SolverError",
    "SCHEMA", "Parameters", "available_sets", "load_parameters",
    "ModalBasis", "Mode", "ring_modes", "select_modes",
    "Road", "TyreModel", "Tyre", "solve_static", "StaticResult", "Scenario", "TransientResult",
    "fit", "sweep", "load_spec",
]
