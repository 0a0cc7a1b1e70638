"""The user-facing object: one tyre (parameters, sidewall, mode selection, road) and its solvers.

    >>> from casadi_tyre import Tyre
    >>> tyre = Tyre("tsotras2009", sidewall="linear", modes=1000.0)
    >>> result = tyre.solve_static(deflection=0.03, mu=0.0)
    >>> round(result.vertical_load_N)            # doctest: +SKIP
    14727

Solvers and their compiled NLPs are built on first use and kept, so repeated solves are fast.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping

from . import progress as _progress
from .model import Road, TyreModel
from .parameters import DEFAULT_SET, Parameters, load_parameters
from .model.scenario import Scenario
from .results import StaticResult, TransientResult
from .ring import ModeSelection
from .solvers.static import StaticOptions, StaticSolver
from .solvers.transient import TransientOptions, TransientSolver


class Tyre:
    """A tyre model ready to solve: ``Tyre(params, sidewall="linear"|"string", modes=..., road=...)``.

    ``params``: a :class:`Parameters`, a shipped set name or a TOML path; ``overrides`` replace values.
    ``modes``: "complete", a cut-off frequency in Hz, or a list of (n, group) pairs.
    """

    def __init__(self, params: Parameters | str | Path = DEFAULT_SET, sidewall: str = "linear",
                 modes: ModeSelection = "complete", road: Road | None = None,
                 overrides: Mapping[str, Any] | None = None):
        if not isinstance(params, Parameters):
            params = load_parameters(params)
        if overrides:
            params = params.with_overrides(overrides)
        self.model = TyreModel(params, sidewall, modes, road)
        self._static: dict[tuple, StaticSolver] = {}
        self._transient: dict[tuple, TransientSolver] = {}

    @property
    def params(self) -> Parameters:
        return self.model.params

    def static_solver(self, verbose: int = 0, **options: Any) -> StaticSolver:
        key = (verbose, tuple(sorted(options.items())))
        if key not in self._static:
            self._static[key] = StaticSolver(self.model, StaticOptions(verbose=verbose, **options))
        return self._static[key]

    def solve_static(self, deflection: float, mu: float | None = None, increments: int | None = None,
                     verbose: int = 0, progress: bool | None = None) -> StaticResult:
        """Static contact equilibrium at road deflection ``deflection`` (m).

        ``mu``: friction coefficient (default: the parameter set's); 0 solves one frictionless NLP,
        > 0 follows the quasi-static loading path in ``increments`` steps (default: one per 2.5 mm).
        Raises :class:`SolverError` (with status and iterations) if IPOPT does not converge.
        ``progress=True`` shows a progress bar of the load path on stderr.
        """
        with _progress.reporting(progress):
            return self.static_solver(verbose).solve(deflection, mu, increments)

    def transient_solver(self, **options: Any) -> TransientSolver:
        key = tuple(sorted((k, tuple(v) if isinstance(v, list) else v) for k, v in options.items()))
        if key not in self._transient:
            self._transient[key] = TransientSolver(self.model, TransientOptions(**options))
        return self._transient[key]

    def run_transient(self, deflection: float, ramp_time: float = 0.05, hold_time: float = 0.15,
                      mu: float | None = None, inflation: str = "equilibrium", progress: bool | None = None,
                      **options: Any) -> TransientResult:
        """Transient load case: inflate, ramp the road to ``deflection`` (m) in ``ramp_time`` (s), hold.

        ``options`` are :class:`TransientOptions` fields, e.g. ``method="stepper"``, ``compile=False``,
        ``snapshots=(0.05, 0.2)``. Returns histories, pressure snapshots, the final state (in the static
        result's form), the event log and integrator statistics. ``progress=True`` shows a progress bar
        of the simulated time on stderr.
        """
        scenario = Scenario(deflection, ramp_time, hold_time, inflation)
        with _progress.reporting(progress):
            return self.transient_solver(**options).run(scenario, mu)


@lru_cache(maxsize=8)
def _cached_tyre(params: Parameters, sidewall: str, modes, road) -> Tyre:
    return Tyre(params, sidewall, modes, road)


def solve_static(deflection: float, params: Parameters | str | Path = DEFAULT_SET, sidewall: str = "linear",
                 modes: ModeSelection = "complete", mu: float | None = None, increments: int | None = None,
                 road: Road | None = None, verbose: int = 0, progress: bool | None = None) -> StaticResult:
    """One-call static solve; the tyre model (and its NLPs) is cached between calls."""
    if not isinstance(params, Parameters):
        params = load_parameters(params)
    key_modes = tuple(tuple(m) for m in modes) if isinstance(modes, (list, tuple)) else modes
    tyre = _cached_tyre(params, sidewall, key_modes, road)
    return tyre.solve_static(deflection, mu, increments, verbose, progress)
