"""Identification: exact static sensitivities and parameter fitting (issue 13)."""

from .sensitivity import DEFLECTION, SENSITIVITY_PARAMETERS, Sensitivities, check_parameters, static_sensitivities

__all__ = ["DEFLECTION", "SENSITIVITY_PARAMETERS", "Sensitivities", "check_parameters", "static_sensitivities"]
