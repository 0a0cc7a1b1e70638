"""Sweep specifications: a TOML file (or dict) naming a base parameter set, the analysis, fixed values
and the swept dimensions; validated whole before any case runs.

    base = "tsotras2009"          # shipped set name, or a TOML path relative to the spec file
    analysis = "static"           # the only analysis available so far
    [fixed]                       # optional: values every case shares
    n_nodes = 120
    modes = 400.0                 # "complete" or a cut-off in Hz
    increments = 4                # load increments of the frictional path
    [fixed.options]               # optional: static solver options (StaticOptions), e.g. max_iter = 50
    [sweep]                       # dimensions, in the order written
    deflection = [0.01, 0.03]                      # a list (or load = [2000.0, 4000.0] in N: load control)
    P = {start = 2.0e5, stop = 2.4e5, num = 3}     # a range: num values from start to stop (inclusive)
    k_r = {start = 1e5, stop = 1e7, num = 3, log = true}   # ... spaced logarithmically
    sidewall = ["linear", "string"]
    [sweep.lhs]                   # optional: a Latin hypercube, dimension "case"
    samples = 8
    seed = 1
    E = [1.0e8, 2.0e8]            # [low, high] of each sampled quantity

Dimension names: any parameter of the schema (``n_nodes`` in lists only), ``deflection`` (m), ``load``
(N), ``mu``, ``sidewall`` ("linear" | "string"), ``modes`` ("complete" or a cut-off in Hz). Exactly one
of ``deflection`` and ``load`` must be given, in [fixed] or swept: a load case finds its deflection
(``StaticSolver.solve_load``) and records it as ``deflection_m``. Their valid ranges depend on the tyre,
so they are checked per case and an out-of-range case is recorded as rejected.
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import itertools
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Mapping

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10 only
    import tomli as tomllib

from .._version import __version__
from ..errors import ParameterError
from ..parameters import DEFAULT_SET, SCHEMA, available_sets, load_parameters
from ..ring import SIDEWALLS
from ..solvers.options import StaticOptions

ANALYSES = ("static",)
#: analyses named by the issue that do not exist for sweeps yet
PLANNED_ANALYSES = ("transient", "rolling")
#: non-parameter dimensions
CASE_KEYS = ("deflection", "load", "mu", "sidewall", "modes")
#: what [fixed] may hold besides the dimensions
FIXED_ONLY = ("increments", "options")
#: dimensions whose change changes the model structure (built NLPs): they vary slowest in the run order
STRUCTURAL = ("sidewall", "modes", "n_nodes")
TOP_KEYS = ("base", "analysis", "fixed", "sweep", "output")
LHS = "case"
#: default pressure grid: this many points over +-(1.25 x the largest geometric half contact length)
DEFAULT_GRID_POINTS = 201
MAX_CASES = 10_000_000


def _did_you_mean(name: str, valid) -> str:
    close = difflib.get_close_matches(str(name), list(valid), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _number(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(f"{where} must be a finite number, got {value!r}")
    return float(value)


def check_value(name: str, value: Any, where: str) -> Any:
    """One value of dimension/fixed entry ``name``, validated and normalised (or ParameterError)."""
    if name in SCHEMA:
        try:
            return SCHEMA[name].check(value)
        except ParameterError as exc:
            raise ParameterError(f"{where}: {exc}") from None
    if name == "deflection":
        d = _number(f"{where}: deflection", value)
        if d < 0:
            raise ParameterError(f"{where}: deflection = {d:g} m is out of range; valid range is [0, (R - R_w)/2] m")
        return d
    if name == "mu":
        mu = _number(f"{where}: mu", value)
        if mu < 0 or mu > 5:
            raise ParameterError(f"{where}: mu = {mu:g} is out of range; valid range is [0, 5]")
        return mu
    if name == "sidewall":
        if value not in SIDEWALLS:
            raise ParameterError(f"{where}: sidewall = {value!r} is invalid; valid values are "
                                 f"{', '.join(map(repr, SIDEWALLS))}{_did_you_mean(value, SIDEWALLS)}")
        return value
    if name == "modes":
        if value == "complete":
            return value
        if isinstance(value, str) or isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value) or value <= 0:
            raise ParameterError(f"{where}: modes = {value!r} is invalid; valid values are \"complete\" or a "
                                 "cut-off frequency in Hz > 0")
        return float(value)
    if name == "increments":
        if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 1000:
            raise ParameterError(f"{where}: increments = {value!r} is out of range; valid range is integers "
                                 "[1, 1000]")
        return value
    if name == "load":
        F = _number(f"{where}: load", value)
        if F <= 0:
            raise ParameterError(f"{where}: load = {F:g} N is out of range; valid range is F_z > 0 N")
        return F
    valid = [*CASE_KEYS, *SCHEMA]
    raise ParameterError(f"{where}: unknown name {name!r}{_did_you_mean(name, valid)}; valid names "
                         f"are {', '.join(valid)}")


def _range(name: str, table: Mapping[str, Any], where: str) -> list[float]:
    keys = {"start", "stop", "num", "log"}
    extra = sorted(set(table) - keys)
    if extra or not {"start", "stop", "num"} <= set(table):
        raise ParameterError(f"{where}: a range is {{start = A, stop = B, num = N}} (optionally log = true), "
                             f"got keys {sorted(table)}")
    start, stop = _number(f"{where}.start", table["start"]), _number(f"{where}.stop", table["stop"])
    num = table["num"]
    if isinstance(num, bool) or not isinstance(num, int) or num < 1:
        raise ParameterError(f"{where}: num = {num!r} is out of range; valid values are integers >= 1")
    log = table.get("log", False)
    if not isinstance(log, bool):
        raise ParameterError(f"{where}: log = {log!r} is invalid; valid values are true or false")
    import numpy as np

    if log:
        if start <= 0 or stop <= 0:
            raise ParameterError(f"{where}: a log range needs start and stop > 0, got {start:g}, {stop:g}")
        values = np.geomspace(start, stop, num)
    else:
        values = np.linspace(start, stop, num)
    return [float(v) for v in values]


@dataclass(frozen=True)
class Dimension:
    """A swept dimension: ``name`` and its values; for the Latin hypercube ``name == "case"`` and
    ``columns`` maps each sampled quantity to its values per sample."""

    name: str
    values: tuple
    columns: tuple = ()  # ((quantity, (value per sample, ...)), ...) for the "case" dimension

    def __len__(self) -> int:
        return len(self.values)

    def assign(self, i: int) -> dict[str, Any]:
        """The quantities this dimension sets at index ``i``."""
        if self.columns:
            return {q: vals[i] for q, vals in self.columns}
        return {self.name: self.values[i]}


def latin_hypercube(samples: int, n: int, seed: int):
    """``samples`` x ``n`` points in [0, 1): in every column each of the ``samples`` equal strata holds
    exactly one point (McKay's Latin hypercube), reproducible from ``seed``."""
    import numpy as np

    rng = np.random.default_rng(seed)
    u = np.empty((samples, n))
    for j in range(n):
        u[:, j] = (rng.permutation(samples) + rng.random(samples)) / samples
    return u


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: build it with :func:`load_spec`."""

    base: str  # shipped set name or an absolute path
    analysis: str
    fixed: tuple  # ((name, value), ...)
    dims: tuple  # Dimension, ...
    x_grid: tuple  # pressure profile grid (m)
    source: str
    text: str  # the normalised spec as JSON (what resume compares)
    #: a base given as a file: its values, shipped with every case (workers need not see the file)
    base_values: tuple = ()

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(d) for d in self.dims)

    @property
    def n_cases(self) -> int:
        return math.prod(self.shape)

    @property
    def digest(self) -> str:
        return hashlib.sha256((self.text + __version__).encode()).hexdigest()[:16]

    def case(self, index: tuple[int, ...]) -> dict[str, Any]:
        """The plain, picklable description of the case at multi-index ``index``."""
        import numpy as np

        values: dict[str, Any] = dict(self.fixed)
        for dim, i in zip(self.dims, index):
            values.update(dim.assign(i))
        options = values.pop("options", {})
        # mu is a solve input (the parameter set's mu is only its default): not a parameter override, so
        # cases that differ only in mu share one tyre
        overrides = {k: values.pop(k) for k in list(values) if k in SCHEMA and k != "mu"}
        base = self.base
        if self.base_values:  # a file base travels as values over the default set
            base, overrides = DEFAULT_SET, {**dict(self.base_values), **overrides}
        return {"flat": int(np.ravel_multi_index(index, self.shape)) if self.dims else 0,
                "base": base, "analysis": self.analysis, "overrides": overrides,
                "sidewall": values.get("sidewall", "linear"), "modes": values.get("modes", "complete"),
                "deflection": values.get("deflection"), "load": values.get("load"), "mu": values.get("mu"),
                "increments": values.get("increments"), "options": options}

    def run_order(self) -> Iterator[tuple[int, ...]]:
        """Every case multi-index (in the written dimension order), the structural dimensions (sidewall,
        modes, n_nodes) varying slowest: consecutive cases share a built model."""
        order = sorted(range(len(self.dims)), key=lambda k: (self.dims[k].name not in STRUCTURAL, k))
        for combo in itertools.product(*(range(len(self.dims[k])) for k in order)):
            index = [0] * len(self.dims)
            for k, i in zip(order, combo):
                index[k] = i
            yield tuple(index)


def _read(spec: str | Path | Mapping[str, Any]) -> tuple[dict, Path | None, str]:
    if isinstance(spec, Mapping):
        return copy.deepcopy(dict(spec)), None, "<dict>"
    path = Path(spec).expanduser()
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ParameterError(f"cannot read sweep spec {str(path)!r}: {exc.strerror}") from None
    try:
        return tomllib.loads(raw.decode("utf-8")), path.resolve(), str(path)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ParameterError(f"sweep spec {path} is not valid TOML: {exc}") from None


def load_spec(spec: str | Path | Mapping[str, Any] | SweepSpec) -> SweepSpec:
    """Parse and validate a sweep spec (TOML path or dict) completely; raise :class:`ParameterError`
    naming the first bad entry."""
    if isinstance(spec, SweepSpec):
        return spec
    table, path, source = _read(spec)
    for key in table:
        if key not in TOP_KEYS:
            raise ParameterError(f"sweep spec {source}: unknown top-level key {key!r}{_did_you_mean(key, TOP_KEYS)};"
                                 f" valid keys are {', '.join(TOP_KEYS)}")
    base = table.get("base", "tsotras2009")
    if not isinstance(base, str) or not base.strip():
        raise ParameterError(f"sweep spec {source}: base must be a set name or a file path in quotes, got {base!r}")
    if base not in available_sets():
        p = Path(base).expanduser()
        if path is not None and not p.is_absolute():
            p = path.parent / p
        base = str(p.resolve()) if (p.suffix == ".toml" or p.exists()) else base
    params = load_parameters(base)  # names an unknown set or a bad file
    analysis = table.get("analysis", "static")
    if analysis not in ANALYSES:
        later = " is not yet available for sweeps" if analysis in PLANNED_ANALYSES else " is unknown"
        raise ParameterError(f"sweep spec {source}: analysis {analysis!r}{later}; valid analyses are "
                             f"{', '.join(map(repr, ANALYSES))}{_did_you_mean(analysis, ANALYSES)}")

    fixed_table = table.get("fixed", {})
    if not isinstance(fixed_table, dict):
        raise ParameterError(f"sweep spec {source}: [fixed] must be a table")
    fixed: dict[str, Any] = {}
    for name, value in fixed_table.items():
        where = f"sweep spec {source} [fixed]"
        if name == "options":
            if not isinstance(value, dict):
                raise ParameterError(f"{where}: options must be a table of static solver options")
            try:
                StaticOptions.create(**value)
            except ParameterError as exc:
                raise ParameterError(f"{where}.options: {exc}") from None
            except TypeError as exc:
                raise ParameterError(f"{where}.options: {exc}") from None
            fixed[name] = dict(value)
        else:
            fixed[name] = check_value(name, value, where)

    sweep_table = table.get("sweep", {})
    if not isinstance(sweep_table, dict):
        raise ParameterError(f"sweep spec {source}: [sweep] must be a table of dimensions")
    dims: list[Dimension] = []
    for name, given in sweep_table.items():
        where = f"sweep spec {source} [sweep] {name}"
        if name == "lhs":
            continue
        if name in FIXED_ONLY:
            raise ParameterError(f"{where}: {name!r} cannot be swept; give it in [fixed]")
        if name in fixed:
            raise ParameterError(f"{where}: {name!r} is both fixed and swept; give it in one place")
        if name not in SCHEMA and name not in CASE_KEYS:
            check_value(name, 0.0, where)  # raises: unknown name
        if isinstance(given, dict):
            if name in ("sidewall", "modes") or (name in SCHEMA and SCHEMA[name].integer):
                raise ParameterError(f"{where}: give a list of values (a range needs a continuous quantity)")
            values = _range(name, given, where)
        elif isinstance(given, list):
            values = given
        else:
            raise ParameterError(f"{where}: give a list [a, b, ...] or a range {{start, stop, num}}, got {given!r}")
        if not values:
            raise ParameterError(f"{where}: the dimension is empty; give at least one value")
        checked = [check_value(name, v, f"{where}[{i}]") for i, v in enumerate(values)]
        if len(set(map(repr, checked))) != len(checked):
            raise ParameterError(f"{where}: values repeat ({checked}); each coordinate must be unique")
        dims.append(Dimension(name, tuple(checked)))

    if "lhs" in sweep_table:
        dims.append(_lhs(sweep_table["lhs"], fixed, [d.name for d in dims], f"sweep spec {source} [sweep.lhs]"))
    swept = {q for d in dims for q in (dict(d.columns) if d.columns else {d.name: 0})}
    given = [q for q in ("deflection", "load") if q in fixed or q in swept]
    if len(given) != 1:
        what = "both are given" if given else "neither is given"
        raise ParameterError(f"sweep spec {source}: give exactly one of deflection (m) and load (N, load "
                             f"control), in [fixed] or in [sweep]; {what}")

    shape = [len(d) for d in dims]
    n_cases = math.prod(shape)
    if n_cases > MAX_CASES:
        raise ParameterError(f"sweep spec {source}: {n_cases} cases; at most {MAX_CASES} per sweep")
    _check_relations(params, fixed, dims, source)
    grid = _grid(table.get("output", {}), params, fixed, dims, source)
    normal = {"base": base, "analysis": analysis, "fixed": fixed,
              "dims": [{"name": d.name, "values": list(d.values), "columns": {q: list(v) for q, v in d.columns}}
                       for d in dims], "x_m": list(grid)}
    values = tuple(params.to_dict().items()) if base not in available_sets() else ()
    if values:
        normal["base_values"] = dict(values)  # resume compares the file's values too
    return SweepSpec(base, analysis, tuple(sorted(fixed.items(), key=lambda kv: kv[0])), tuple(dims), tuple(grid),
                     source, json.dumps(normal, sort_keys=True), values)


def _lhs(table: Any, fixed: dict, grid_names: list[str], where: str) -> Dimension:
    if not isinstance(table, dict):
        raise ParameterError(f"{where} must be a table: samples = N, seed = S, NAME = [low, high], ...")
    samples, seed = table.get("samples"), table.get("seed", 0)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ParameterError(f"{where}: samples = {samples!r} is out of range; valid values are integers >= 1")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ParameterError(f"{where}: seed = {seed!r} is invalid; valid values are integers >= 0")
    bounds = {k: v for k, v in table.items() if k not in ("samples", "seed")}
    if not bounds:
        raise ParameterError(f"{where}: the hypercube is empty; give at least one NAME = [low, high]")
    names = []
    for name, lohi in bounds.items():
        w = f"{where} {name}"
        if name in ("sidewall", "modes") or name in FIXED_ONLY or (name in SCHEMA and SCHEMA[name].integer):
            raise ParameterError(f"{w}: {name!r} is not continuous; a Latin hypercube samples continuous "
                                 f"quantities (parameters, deflection, mu)")
        if name in fixed or name in grid_names:
            raise ParameterError(f"{w}: {name!r} is already fixed or swept; give it in one place")
        if name not in SCHEMA and name not in CASE_KEYS:
            check_value(name, 0.0, w)
        if not (isinstance(lohi, list) and len(lohi) == 2):
            raise ParameterError(f"{w}: give [low, high], got {lohi!r}")
        lo, hi = (check_value(name, v, w) for v in lohi)
        if not lo < hi:
            raise ParameterError(f"{w}: low = {lo:g} must be below high = {hi:g}")
        names.append((name, lo, hi))
    u = latin_hypercube(samples, len(names), seed)
    columns = tuple((name, tuple(float(lo + (hi - lo) * x) for x in u[:, j])) for j, (name, lo, hi) in enumerate(names))
    for name, vals in columns:
        for i, v in enumerate(vals):
            check_value(name, v, f"{where} {name} sample {i}")
    return Dimension(LHS, tuple(range(samples)), columns)


def _check_relations(params, fixed: dict, dims: list[Dimension], source: str) -> None:
    """Every combination of parameter values must make a valid parameter set (R_w < R, ...)."""
    base = {k: v for k, v in fixed.items() if k in SCHEMA}
    pdims = [d for d in dims if d.columns or d.name in SCHEMA]
    if not pdims and not base:
        return
    sizes = [len(d) for d in pdims]
    if math.prod(sizes) > 100_000:  # too many to check one by one: each is checked when its case runs
        return
    for combo in itertools.product(*(range(n) for n in sizes)):
        over = dict(base)
        for d, i in zip(pdims, combo):
            over.update({k: v for k, v in d.assign(i).items() if k in SCHEMA})
        try:
            params.with_overrides(over)
        except ParameterError as exc:
            raise ParameterError(f"sweep spec {source}: the case {over} is not a valid parameter set: {exc}") from None


def _grid(table: Any, params, fixed: dict, dims: list[Dimension], source: str) -> list[float]:
    import numpy as np

    where = f"sweep spec {source} [output]"
    if not isinstance(table, dict) or set(table) - {"x_m"}:
        raise ParameterError(f"{where}: the only output setting is x_m = {{start, stop, num}} (the pressure grid, m)")
    if "x_m" in table:
        if not isinstance(table["x_m"], dict):
            raise ParameterError(f"{where} x_m: give a range {{start = A, stop = B, num = N}}")
        grid = _range("x_m", table["x_m"], f"{where} x_m")
        if len(grid) < 2 or grid[-1] <= grid[0]:
            raise ParameterError(f"{where} x_m: the grid must rise, with num >= 2")
        return grid
    # default: +-1.25 x the largest geometric half contact length sqrt(2 R d), rounded up to 1 cm
    def largest(q):
        vals = [fixed[q]] if q in fixed else [v for d in dims for v in (dict(d.columns).get(q, ()) if d.columns
                                                                        else (d.values if d.name == q else ()))]
        return max(vals) if vals else None
    R = largest("R") or params.R
    # load control: the deflection is found per case; the grid spans the largest valid deflection
    d = largest("deflection") or (max(0.5 * (R - params.R_w), 0.0) if largest("load") else 0.0)
    half = max(0.01, math.ceil(100 * 1.25 * math.sqrt(2 * R * d)) / 100)
    return [float(x) for x in np.linspace(-half, half, DEFAULT_GRID_POINTS)]
