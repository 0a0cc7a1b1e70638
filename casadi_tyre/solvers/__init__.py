"""Solvers: they take a TyreModel and never write physics of their own."""

from .static import StaticOptions, StaticSolver

__all__ = ["StaticOptions", "StaticSolver"]
