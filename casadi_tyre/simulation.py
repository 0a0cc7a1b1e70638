"""The user-facing object: one tyre (parameters, sidewall, mode selection, road) and its solvers.

    >>> from casadi_tyre import Tyre
    >>> tyre = Tyre("tsotras2009", sidewall="linear", modes=1000.0)
    >>> result = tyre.solve_static(deflection=0.03, mu=0.0)
    >>> round(result.vertical_load_N)            # doctest: +SKIP
    14727

Solvers and their compiled NLPs are built on first use and kept (bounded caches, keyed by the build
options), so repeated solves are fast.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Mapping, Sequence

from . import progress as _progress
from .errors import ParameterError
from .lru import LRUDict, freeze
from .model import Road, TyreModel
from .parameters import DEFAULT_SET, Parameters, load_parameters
from .model.scenario import Scenario
from .results import RollingResult, StaticResult, TransientResult
from .ring import ModeSelection
from .solvers.options import StaticOptions, TransientOptions
from .solvers.static import StaticSolver
from .solvers.transient import TransientSolver

#: solvers kept per Tyre (each holds its own built NLPs or hybrid models), and tyres kept by solve_static
SOLVER_CACHE_SIZE = 8
TYRE_CACHE_SIZE = 8


class Tyre:
    """A tyre model ready to solve: ``Tyre(params, sidewall="linear"|"string", modes=..., road=...)``.

    ``params``: a :class:`Parameters`, a shipped set name or a TOML path; ``overrides`` replace values.
    ``modes``: "complete", a cut-off frequency in Hz, or a list of (n, group) pairs; a cut-off keeps the
    breathing mode unless ``keep_breathing=False`` (the strict frequency cut-off).
    ``static_correction=True``: the modes a reduced model cuts respond quasi-statically (residual
    flexibility on the contact window, docs/MODEL.md 2.3): static solves, and transients with the
    linear sidewall (the stepper); an error on the
    complete model (nothing is cut).
    ``kinematics``: "linear" (MODEL.md, the default) or "nonlinear" (geometrically exact belt strains,
    follower pressure and tread normal; docs/MODEL.md section 10): complete model; static solves and
    transients on the CasADi integrator (``method='integrator'`` or ``'auto'``); not rolling.
    """

    def __init__(self, params: Parameters | str | Path = DEFAULT_SET, sidewall: str = "linear",
                 modes: ModeSelection = "complete", road: Road | None = None,
                 overrides: Mapping[str, Any] | None = None, keep_breathing: bool = True,
                 static_correction: bool = False, kinematics: str = "linear"):
        if not isinstance(params, Parameters):
            params = load_parameters(params)
        if overrides:
            params = params.with_overrides(overrides)
        self.model = TyreModel(params, sidewall, modes, road, keep_breathing, static_correction, kinematics)
        self._static: LRUDict = LRUDict(SOLVER_CACHE_SIZE)
        self._transient: LRUDict = LRUDict(SOLVER_CACHE_SIZE)
        self._rolling: LRUDict = LRUDict(SOLVER_CACHE_SIZE)

    @property
    def params(self) -> Parameters:
        return self.model.params

    def static_solver(self, verbose: int = 0, **options: Any) -> StaticSolver:
        """The (cached) static solver for :class:`StaticOptions` ``options``; unknown or invalid options
        raise :class:`ParameterError`."""
        opts = StaticOptions.create(verbose=verbose, **options)
        return self._static.get_or_build(opts.build_key(), lambda: StaticSolver(self.model, opts))

    def solve_static(self, deflection: float | None = None, mu: float | None = None, increments: int | None = None,
                     verbose: int = 0, progress: bool | None = None,
                     sensitivities: Sequence[str] | str | None = None, method: str = "auto",
                     load: float | None = None) -> StaticResult:
        """Static contact equilibrium at road deflection ``deflection`` (m), or at the vertical load
        ``load`` (N; the deflection is found to 1e-8 of the load, ``result.deflection_m``).

        ``mu``: friction coefficient (default: the parameter set's); 0 solves one frictionless problem,
        > 0 follows the quasi-static loading path: by default the exact event-driven path (breakpoints at
        every touch-down, stick/slip change and lift-off; solvers/friction_path.py) where it applies (flat
        road, linear kinematics, no static correction), else, or with ``increments=k``, k uniform IPOPT
        increments (default one per 2.5 mm).
        Raises :class:`SolverError` (with status and iterations) if IPOPT does not converge.
        ``progress=True`` shows a progress bar of the load path on stderr.
        ``method``: "auto" (default: the structured Newton solver where it applies, a flat road: mu = 0
        "newton", mu > 0 the exact path "newton-path"; else or if it fails IPOPT), "newton" or "ipopt";
        ``result.solver.method`` says which ran.
        ``sensitivities``: parameter names (schema names and ``"deflection"``) for exact derivatives of
        the result by the implicit function theorem (mu = 0, complete model): ``result.sensitivities``
        (:class:`casadi_tyre.identification.Sensitivities`), in JSON as ``sensitivities``.
        """
        if (deflection is None) == (load is None):
            raise ParameterError("give the deflection (m) or the vertical load (N), exactly one of them")
        names = None
        if sensitivities is not None and self.model.exact:
            raise ParameterError("sensitivities are available with kinematics='linear' only; "
                                 "valid kinematics for sensitivities: ('linear',)")
        if sensitivities is not None:
            if load is not None:
                raise ParameterError("sensitivities are derivatives at a fixed deflection: solve at the deflection "
                                     "that carries the load (result.deflection_m of a load-controlled solve)")
            from .identification.sensitivity import check_model_for_sensitivities, check_parameters

            names = check_parameters(sensitivities)
            check_model_for_sensitivities(self.model, self.params.mu if mu is None else float(mu))
        with _progress.reporting(progress):
            solver = self.static_solver(verbose, method=method)
            result = (solver.solve(deflection, mu, increments) if load is None
                      else solver.solve_load(load, mu, increments))
        if names is not None:
            from .identification.sensitivity import static_sensitivities

            result.sensitivities = static_sensitivities(self.model, result, names)
        return result

    def transient_solver(self, **options: Any) -> TransientSolver:
        """The transient solver for :class:`TransientOptions` ``options``, cached by the build options:
        other run options (snapshots, progress) reuse the built hybrid models and compiled code."""
        opts = TransientOptions.create(**options)
        solver = self._transient.get_or_build(opts.build_key(), lambda: TransientSolver(self.model, opts))
        return solver if solver.options == opts else solver.with_options(opts)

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

    def rolling_solver(self, **options: Any):
        """The (cached) steady rolling solver for :class:`~casadi_tyre.solvers.rolling.RollingOptions`
        ``options`` (refine, window_margin, tol, max_iter, verbose, scheme, edge, stick_slip, lift_off, drum_radius)."""
        from .solvers.rolling import RollingOptions, SteadyRollingSolver

        try:
            opts = RollingOptions(**options)
        except TypeError as exc:
            raise ParameterError(f"unknown rolling option: {exc}; valid options are {_fields(RollingOptions)}") from None
        return self._rolling.get_or_build(opts, lambda: SteadyRollingSolver(self.model, opts))

    def transient_rolling_solver(self, **options: Any):
        """The (cached) transient rolling solver for
        :class:`~casadi_tyre.solvers.rolling_transient.TransientRollingOptions` ``options``."""
        from .solvers.rolling_transient import TransientRollingOptions, TransientRollingSolver

        try:
            opts = TransientRollingOptions(**options)
        except TypeError as exc:
            raise ParameterError(f"unknown transient rolling option: {exc}; valid options are "
                                 f"{_fields(TransientRollingOptions)}") from None
        steady = self.rolling_solver(refine=opts.refine, window_margin=opts.window_margin, scheme=opts.scheme, edge=opts.edge,
                                     stick_slip=opts.stick_slip, lift_off=opts.lift_off,
                                     drum_radius=opts.drum_radius)
        return self._rolling.get_or_build(("transient", opts),
                                          lambda: TransientRollingSolver(self.model, opts, steady=steady))

    def run_rolling(self, deflection: float | None = None, speed: float | None = None, slip: float | None = None,
                    torque: float | None = None, steady: bool = True, mu: float | None = None,
                    load: float | None = None, duration: float | None = None,
                    cleat: tuple[float, float] | None = None, cleat_at: float | None = None,
                    snapshot_times: Sequence[float] = (), start: str | None = None, record_modal: bool = False,
                    **options: Any) -> RollingResult:
        """Rolling on a flat track (or a drum: ``drum_radius``) at axle deflection ``deflection`` (m), or at the vertical load ``load`` (N,
        the deflection found by root finding), and road speed ``speed`` (m/s, > 0).

        Give the slip ratio ``slip`` K = (Omega R_e - V)/V in (-1, 1] (K > 0 driving), or the drive torque
        ``torque`` (N*m, positive in the spin direction); neither gives free rolling (zero torque), whose
        spin defines R_e = V / Omega. ``steady=True`` solves the periodic steady state directly (docs/MODEL.md
        9.4); ``options``: RollingOptions (e.g. ``refine=8``, or ``drum_radius=0.854`` to roll on the outside of
        a drum of that radius in m instead of the flat track, docs/MODEL.md 9.6).

        ``steady=False`` marches in time (docs/MODEL.md 9.5) for ``duration`` s at the imposed spin
        Omega = V (1 + K) / R_e (K = 0 without ``slip``), or, with ``torque``, under the drive torque M applied
        as a step at t = 0 with the spin a state (wheel inertia ``I_wheel``; ``slip`` is then the initial slip),
        at a deflection (not a load), on the flat road (or a drum, ``drum_radius``; the cleat then on the drum
        surface) or over a rounded ``cleat`` = (height, length) (m)
        that reaches the contact centre after ``cleat_at`` m of road travel, from the static solution with a
        speed ramp (``start="static"``, flat-road default) or the steady state (``start="steady"``, cleat
        default); ``options``:
        TransientRollingOptions. The result has ``history`` (t_s, vertical_load_N, longitudinal_force_N,
        wheel_torque_Nm, axle forces, ...; with ``record_modal`` also eta and eta') and ``solver["status"]`` "settled" / "not settled" (flat road; a
        NotSettledWarning is issued for the latter).
        Raises :class:`ParameterError` for bad input and :class:`SolverError` if Newton does not converge.
        """
        if speed is None:
            raise ParameterError("speed (m/s) is required; valid range is (0, 100] m/s")
        if (deflection is None) == (load is None):
            raise ParameterError("give the deflection (m) or the vertical load (N), exactly one of them")
        if not steady:
            if load is not None:
                raise ParameterError("transient rolling runs at a deflection; give deflection (m), not load")
            return self.transient_rolling_solver(**options).run(deflection, speed, slip=slip, duration=duration,
                                                                mu=mu, cleat=cleat, cleat_at=cleat_at,
                                                                snapshot_times=snapshot_times, start=start,
                                                                torque=torque, record_modal=record_modal)
        if duration is not None or cleat is not None:
            raise ParameterError("duration and cleat belong to transient rolling; use steady=False")
        solver = self.rolling_solver(**options)
        if load is not None:
            return solver.solve_load(load, speed, slip=slip, torque=torque, mu=mu)
        return solver.solve(deflection, speed, slip=slip, torque=torque, mu=mu)


_TYRES = LRUDict(TYRE_CACHE_SIZE)


def _cached_tyre(params: Parameters, sidewall: str, modes, road, keep_breathing: bool = True,
                 static_correction: bool = False, kinematics: str = "linear") -> Tyre:
    key = (params, sidewall, freeze(modes), road, bool(keep_breathing), bool(static_correction), kinematics)
    return _TYRES.get_or_build(key, lambda: Tyre(params, sidewall, modes, road, keep_breathing=keep_breathing,
                                                 static_correction=static_correction, kinematics=kinematics))


def solve_static(deflection: float | None = None, params: Parameters | str | Path = DEFAULT_SET, sidewall: str = "linear",
                 modes: ModeSelection = "complete", mu: float | None = None, increments: int | None = None,
                 road: Road | None = None, verbose: int = 0, progress: bool | None = None,
                 sensitivities: Sequence[str] | str | None = None, method: str = "auto", keep_breathing: bool = True,
                 static_correction: bool = False, load: float | None = None, kinematics: str = "linear") -> StaticResult:
    """One-call static solve at ``deflection`` (m) or ``load`` (N); the tyre model (and its NLPs) is cached
    between calls."""
    if not isinstance(params, Parameters):
        params = load_parameters(params)
    key_modes = tuple(tuple(m) for m in modes) if isinstance(modes, (list, tuple)) else modes
    tyre = _cached_tyre(params, sidewall, key_modes, road, keep_breathing, static_correction, kinematics)
    return tyre.solve_static(deflection, mu, increments, verbose, progress, sensitivities, method, load)


def _fields(options_class) -> str:
    """The option names of an options dataclass, for error messages."""
    return ", ".join(f.name for f in dataclasses.fields(options_class))
