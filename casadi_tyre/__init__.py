"""casadi_tyre: 2-D transient tyre-road contact on CasADi (MODEL.md)."""

from .errors import CasadiTyreError, ModelDomainError, ParameterError, SolverError
from .parameters import SCHEMA, Parameters, available_sets, load_parameters
from .ring import ModalBasis, Mode, ring_modes, select_modes

__all__ = [
    "CasadiTyreError", "ModelDomainError", "ParameterError", "SolverError",
    "SCHEMA", "Parameters", "available_sets", "load_parameters",
    "ModalBasis", "Mode", "ring_modes", "select_modes",
]
__version__ = "0.1.0"
