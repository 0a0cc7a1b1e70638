"""Solvers: they take a TyreModel and never write physics of their own."""

from .static import StaticOptions, StaticSolver


def clear_caches() -> None:
    """Drop the built functions shared by every tyre of a structure (static NLPs, Gram structures,
    transient hybrid models, integrators, stepper and Newton kernels) from this process; the compiled
    code on disk stays. They rebuild on next use."""
    from . import newton, static_nlp, stepper, transient

    for cache in (static_nlp._NLPS, static_nlp._GRAMS, transient._FUNCTIONS, transient._INTEGRATORS, transient._FREE_TIPS,
                  stepper._KERNELS, newton._KERNELS):
        cache.clear()


__all__ = ["StaticOptions", "StaticSolver", "clear_caches"]
