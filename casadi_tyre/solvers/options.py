"""Solver options, validated once, and split into build options (they change the built or compiled
code: a solver is cached by them) and run options (they only change what one run does or reports:
snapshots, progress).

    >>> opts = TransientOptions(method="stepper", snapshots=(0.05,))
    >>> opts.build_key() == TransientOptions(method="stepper").build_key()
    True
    >>> TransientOptions(output_dt=-1)                      # doctest: +IGNORE_EXCEPTION_DETAIL
    Traceback (most recent call last):
    ParameterError: option output_dt = -1 is out of range; valid range is (0, inf)

Dict-valued options (``StaticOptions.ipopt``, ``TransientOptions.extra``) enter the keys frozen (sorted
tuples), so they are hashable.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
from dataclasses import dataclass, field
from typing import Any, Mapping

from ..errors import ParameterError
from ..lru import freeze

METHODS = ("integrator", "stepper", "timestep", "auto")
PLUGINS = ("rosenbrock", "erk", "auto")
STATIC_METHODS = ("ipopt", "newton", "auto")
STEP_CONTROLS = ("fixed", "adaptive")


def _positive(name, value, optional=False):
    if optional and value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) or value <= 0:
        hint = " or None" if optional else ""
        raise ParameterError(f"option {name} = {value!r} is out of range; valid range is (0, inf){hint}")
    return float(value)


def _integer(name, value, low):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < low:
        raise ParameterError(f"option {name} = {value!r} is out of range; valid values are integers >= {low}")
    return int(value)


def _flag(name, value, optional=False):
    if isinstance(value, bool) or (optional and value is None):
        return value
    valid = "True, False or None" if optional else "True or False"
    raise ParameterError(f"option {name} = {value!r} is invalid; valid values are {valid}")


def _choice(name, value, choices):
    if value not in choices:
        close = difflib.get_close_matches(str(value), choices, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ParameterError(f"{name} must be one of {choices}, got {value!r}{hint}")
    return value


def _verbosity(name, value):
    if isinstance(value, bool) or value not in (0, 1, 2):
        raise ParameterError(f"option {name} = {value!r} is invalid; valid values are 0, 1, 2")
    return int(value)


def _mapping(name, value):
    if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
        raise ParameterError(f"option {name} = {value!r} is invalid; valid values are dicts with str keys")
    try:
        hash(freeze(dict(value)))
    except TypeError:
        raise ParameterError(f"option {name} = {value!r} is invalid; its values must be numbers, strings, "
                             "lists or dicts") from None
    return dict(value)


def _times(name, value):
    try:
        times = tuple(float(t) for t in value)
    except (TypeError, ValueError):
        raise ParameterError(f"option {name} = {value!r} is invalid; valid values are sequences of times "
                             "(s) >= 0") from None
    if not all(math.isfinite(t) and t >= 0 for t in times):
        raise ParameterError(f"option {name} = {value!r} is out of range; every time must be in [0, inf) s")
    return times


def _run(default=dataclasses.MISSING, **kw):
    """A run option: it does not change built code, so it is not part of the solver's cache key."""
    return field(default=default, metadata={"run": True}, **kw)


class _Options:
    """Validation and the build/run split shared by the option classes."""

    def __post_init__(self):
        for name, check in self._checks().items():
            object.__setattr__(self, name, check(name, getattr(self, name)))

    def _checks(self) -> dict:  # pragma: no cover - every subclass defines it
        raise NotImplementedError

    @classmethod
    def run_fields(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls) if f.metadata.get("run"))

    @classmethod
    def build_fields(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls) if not f.metadata.get("run"))

    @classmethod
    def create(cls, **options: Any):
        """Options from keyword arguments; an unknown name raises :class:`ParameterError` naming the
        valid ones."""
        names = [f.name for f in dataclasses.fields(cls)]
        for name in options:
            if name not in names:
                close = difflib.get_close_matches(name, names, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise ParameterError(f"unknown {cls.__name__} option {name!r}{hint}; valid options are "
                                     f"{', '.join(names)}")
        return cls(**options)

    def build_key(self) -> tuple:
        """Hashable key of the build options (solvers and compiled code are cached by it)."""
        return tuple((name, freeze(getattr(self, name))) for name in self.build_fields())

    def run_options(self) -> dict[str, Any]:
        return {name: getattr(self, name) for name in self.run_fields()}

    def replace(self, **changes: Any):
        """A validated copy with ``changes``."""
        return dataclasses.replace(self, **changes)


@dataclass
class StaticOptions(_Options):
    """Static solver settings (all of them shape the built NLPs or the solve loop of a solver, so all
    are build options). ``verbose``: 0 silent, 1 progress lines, 2 IPOPT output too. ``tol``,
    ``max_iter`` and ``ipopt`` are IPOPT's; the Newton solver has its own fixed tolerances
    (solvers/newton.py)."""

    #: "newton" (structured semismooth Newton, solvers/newton.py: mu = 0 on a flat road only),
    #: "ipopt" (the NLP), "auto" (Newton where it applies, IPOPT elsewhere and if Newton fails)
    method: str = "auto"
    tol: float = 1e-10
    max_iter: int = 500
    window_margin: float = 1.0  # window half-angle / geometric contact half-angle (+4 nodes)
    friction_tol: float = 1e-10  # |w - mu F_n| relative to the largest contact force
    max_fixed_point: int = 60
    anderson_depth: int = 5
    condense: bool = True  # linear sidewall: condense the ring onto the window (False: keep all modes)
    verbose: int = 0
    ipopt: dict = field(default_factory=dict)  # further IPOPT options (they override the defaults)

    def _checks(self) -> dict:
        return {"method": lambda n, v: _choice(n, v, STATIC_METHODS), "tol": _positive,
                "max_iter": lambda n, v: _integer(n, v, 1),
                "window_margin": _positive, "friction_tol": _positive,
                "max_fixed_point": lambda n, v: _integer(n, v, 1),
                "anderson_depth": lambda n, v: _integer(n, v, 1), "condense": _flag,
                "verbose": _verbosity, "ipopt": _mapping}


@dataclass
class TransientOptions(_Options):
    """Integrator settings; tolerances are rosenbrock's (absolute on states in SI units).

    Run options (not part of the solver's cache key; also accepted by :meth:`TransientSolver.run`):
    ``snapshots`` and ``progress``.
    """

    method: str = "auto"  # "integrator" | "stepper" | "timestep" | "auto" (integrator unless stiff)
    plugin: str = "auto"  # "erk" | "rosenbrock" | "auto" (erk unless the modes are stiff)
    abstol: float = 1e-8
    reltol: float = 1e-6
    output_dt: float = 5e-4  # s between stored outputs
    max_step: float = 5e-4  # s; bounds the step so that no two crossings hide in one step
    max_events: int = 200_000
    window_margin: float = 1.3
    compile: bool = True
    snapshots: tuple = _run(())  # times (s) of stored pressure distributions
    progress: bool | None = _run(None)  # None: as casadi_tyre.progress.reporting says (off by default)
    step: float | None = None  # s: stepper (adaptive: the largest step, default 2e-3; fixed: the step,
    # default 1e-4) and time-stepped reference (default automatic)
    #: stepper: "adaptive" (the default: local error control on the modal and tip states with
    #: step_rtol/step_atol, dyadic step levels, events located on the dense output, dense output at the
    #: output times; solvers/adaptive.py) or "fixed" (step, events bisected).
    #: The other methods do not read step_control, step_rtol, step_atol (a documented no-op).
    step_control: str = "adaptive"
    #: adaptive stepper: relative and absolute (m, m/s: modal states, tips) local error per step. The
    #: defaults: on the standing-tyre benchmark (complete model) more accurate than the fixed 1e-4 s step
    #: in final load, pressure and load history in 0.64x of its steps (docs/BENCHMARKS.md, "Adaptive steps")
    step_rtol: float = 1e-3
    step_atol: float = 1e-6
    extra: dict = field(default_factory=dict)  # further CasADi integrator options

    def _checks(self) -> dict:
        return {"method": lambda n, v: _choice(n, v, METHODS), "plugin": lambda n, v: _choice(n, v, PLUGINS),
                "abstol": _positive, "reltol": _positive, "output_dt": _positive, "max_step": _positive,
                "max_events": lambda n, v: _integer(n, v, 1), "window_margin": _positive, "compile": _flag,
                "snapshots": _times, "progress": lambda n, v: _flag(n, v, optional=True),
                "step": lambda n, v: _positive(n, v, optional=True), "extra": _mapping,
                "step_control": lambda n, v: _choice(n, v, STEP_CONTROLS), "step_rtol": _positive,
                "step_atol": _positive}

    @staticmethod
    def check_run(snapshots=None, progress=None) -> dict[str, Any]:
        """Validated run options (None: not given)."""
        out = {}
        if snapshots is not None:
            out["snapshots"] = _times("snapshots", snapshots)
        if progress is not None:
            out["progress"] = _flag("progress", progress)
        return out
