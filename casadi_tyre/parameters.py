"""Model parameters: the one place that names, documents and validates them.

Every parameter of MODEL.md section 7 is declared in :data:`SCHEMA` with its unit, meaning and
valid range. Parameter sets are TOML files; the shipped ones live in ``casadi_tyre/data``.
A set may be flat (names at the top level) or grouped into tables; names are the MODEL.md names.
A file may start from another set with a top-level ``base = "tsotras2009"`` (a shipped name, or a
path relative to the file) and then give only the values that change.
"""

from __future__ import annotations

import difflib
import math
import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Iterator, Mapping

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

from .errors import ParameterError

#: Number of sidewalls pulling on each belt node in the string model (MODEL.md section 3).
N_SIDEWALLS = 2

DEFAULT_SET = "tsotras2009"


@dataclass(frozen=True)
class Spec:
    """Declaration of one parameter: unit, meaning and valid range ``[low, high]``."""

    name: str
    unit: str
    meaning: str
    low: float
    high: float
    low_open: bool = False  # True: the range excludes ``low``
    integer: bool = False

    def range_text(self) -> str:
        left = "(" if self.low_open else "["
        return f"{left}{self.low:g}, {self.high:g}] {self.unit}".rstrip()

    def check(self, value: Any) -> float | int:
        """Return ``value`` converted to float/int, or raise :class:`ParameterError`."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(
                f"parameter {self.name!r} must be a number, got {value!r} "
                f"(valid range {self.range_text()})"
            )
        if self.integer:
            if not (math.isfinite(value) and float(value).is_integer()):
                raise ParameterError(
                    f"parameter {self.name!r} must be an integer, got {value!r} "
                    f"(valid range {self.range_text()})"
                )
            value = int(value)
        else:
            value = float(value)
        below = value <= self.low if self.low_open else value < self.low
        if not math.isfinite(value) or below or value > self.high:
            raise ParameterError(
                f"parameter {self.name!r} = {value:g} is out of range; "
                f"valid range is {self.range_text()} ({self.meaning})"
            )
        return value


_INF = math.inf

#: Every model parameter (MODEL.md section 7), in the order of the default file.
SCHEMA: dict[str, Spec] = {
    s.name: s
    for s in [
        Spec("R", "m", "belt centre-line radius", 0.0, 5.0, low_open=True),
        Spec("b", "m", "belt width", 0.0, 2.0, low_open=True),
        Spec("d", "m", "belt thickness (ring height)", 0.0, 0.1, low_open=True),
        Spec("E", "Pa", "Young's modulus of the belt", 0.0, 1e13, low_open=True),
        Spec("rho", "kg/m^3", "density of the belt", 0.0, 1e5, low_open=True),
        Spec("P", "Pa", "inflation pressure", 0.0, 1e7),
        Spec("k_r", "N/m^2", "radial sidewall foundation stiffness per unit length", 0.0, 1e11),
        Spec("k_theta", "N/m^2", "tangential sidewall foundation stiffness per unit length", 0.0, 1e11),
        Spec("beta", "s", "stiffness-proportional modal damping coefficient", 0.0, 1.0),
        Spec("R_w", "m", "rim radius (string sidewall anchor)", 0.0, 5.0, low_open=True),
        Spec("l_string", "m", "arc length of the sidewall string", 0.0, 5.0, low_open=True),
        Spec("l_tread", "m", "free length of a tread element", 0.0, 0.1, low_open=True),
        Spec("k_tread_r", "N/m^3", "radial tread stiffness per unit contact area", 0.0, 1e13, low_open=True),
        Spec("c_tread_r", "N*s/m^3", "radial tread damping per unit contact area", 0.0, 1e11),
        Spec("k_tread_t", "N/m^3", "tangential tread stiffness per unit contact area", 0.0, 1e13, low_open=True),
        Spec("c_tread_t", "N*s/m^3", "tangential tread damping per unit contact area", 0.0, 1e11),
        Spec("mu", "-", "Coulomb friction coefficient tread/road", 0.0, 5.0),
        Spec("alpha", "-", "share of the centrifugal load of a spinning belt carried by hoop tension", 0.0, 1.0),
        Spec("I_wheel", "kg*m^2", "rotational inertia of the rim, hub and all that spins rigidly with the rim "
             "(not the belt, whose inertia is in the ring model; transient rolling under a drive torque)", 0.0, 1e4,
             low_open=True),
        Spec("n_nodes", "-", "number of belt nodes (= tread elements)", 8, 4096, integer=True),
    ]
}


def _unknown(name: str) -> ParameterError:
    close = difflib.get_close_matches(name, SCHEMA, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return ParameterError(
        f"unknown parameter {name!r}{hint}; valid names are: {', '.join(SCHEMA)}"
    )


class Parameters(Mapping[str, float]):
    """A complete, validated, immutable parameter set (SI units).

    Access values as ``p["k_r"]`` or ``p.k_r``; derived ring quantities are properties
    (:attr:`D`, :attr:`K`, :attr:`N`, :attr:`m`, :attr:`ds`).
    """

    def __init__(self, values: Mapping[str, Any], source: str = "<dict>"):
        missing = [n for n in SCHEMA if n not in values]
        for name in values:
            if name not in SCHEMA:
                raise _unknown(name)
        if missing:
            raise ParameterError(f"parameter set {source} lacks: {', '.join(missing)} "
                                 f"(give every parameter, or start from a set with base = \"{DEFAULT_SET}\")")
        checked = {name: SCHEMA[name].check(values[name]) for name in SCHEMA}
        _check_relations(checked)
        self._values = checked
        self.source = source

    # Mapping interface
    def __getitem__(self, name: str) -> float:
        try:
            return self._values[name]
        except KeyError:
            raise _unknown(name) from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __getattr__(self, name: str) -> float:
        if name.startswith("_"):
            raise AttributeError(name)
        values = self.__dict__.get("_values", {})
        if name in values:
            return values[name]
        raise AttributeError(name)

    def __repr__(self) -> str:
        return f"Parameters({self.source})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Parameters) and self._values == other._values

    def __hash__(self) -> int:
        return hash(tuple(self._values.items()))

    def with_overrides(self, overrides: Mapping[str, Any] | None = None, **kw: Any) -> "Parameters":
        """A new set with some values replaced (validated like a file)."""
        new = dict(self._values)
        for name, value in {**(overrides or {}), **kw}.items():
            if name not in SCHEMA:
                raise _unknown(name)
            new[name] = value
        changed = sorted(k for k in new if new[k] != self._values[k])
        source = self.source + (f" + {', '.join(changed)}" if changed else "")
        return Parameters(new, source)

    def to_dict(self) -> dict[str, float]:
        return dict(self._values)

    def describe(self) -> list[dict[str, Any]]:
        """One row per parameter: name, value, unit, valid range (text and bounds) and meaning."""
        return [{"name": s.name, "value": self._values[s.name], "unit": s.unit, "range": s.range_text(),
                 "low": s.low, "high": s.high, "low_open": s.low_open, "meaning": s.meaning}
                for s in SCHEMA.values()]

    def to_toml(self) -> str:
        """The set as a commented TOML file (one line per parameter) that :func:`load_parameters`
        reads back to an equal set."""
        lines = [f"# casadi_tyre parameter set, from {self.source}. SI units.",
                 "# Edit the values; each comment gives the unit, the valid range and the meaning.",
                 f"# {RELATIONS}.",
                 f"# To list only what changes, delete the other lines and add: base = \"{DEFAULT_SET}\"", ""]
        width = max(len(f"{n} = {_number_text(v)}") for n, v in self._values.items())
        for s in SCHEMA.values():
            assignment = f"{s.name} = {_number_text(self._values[s.name])}"
            lines.append(f"{assignment:<{width}}  # {s.unit}, valid {s.range_text().removesuffix(s.unit).strip()}: "
                         f"{s.meaning}")
        return "\n".join(lines) + "\n"

    # Derived ring quantities (MODEL.md section 2)
    @property
    def D(self) -> float:
        """Bending stiffness E b d^3 / 12, N*m^2."""
        return self.E * self.b * self.d**3 / 12.0

    @property
    def K(self) -> float:
        """Membrane stiffness E b d, N."""
        return self.E * self.b * self.d

    @property
    def N(self) -> float:
        """Inflation tension P b R, N."""
        return self.P * self.b * self.R

    @property
    def m(self) -> float:
        """Belt mass per unit length rho b d, kg/m."""
        return self.rho * self.b * self.d

    @property
    def ds(self) -> float:
        """Arc length per node 2 pi R / n_nodes, m."""
        return 2.0 * math.pi * self.R / self.n_nodes

    @property
    def n_max(self) -> int:
        """Highest harmonic the node grid resolves (four node spacings per wavelength)."""
        return self.n_nodes // 4


def _number_text(value: float | int) -> str:
    """The shorter of the plain and the exponent form of a number that reads back exactly (TOML too)."""
    if isinstance(value, int):
        return str(value)
    plain = repr(value)
    exponent = next(t for t in (f"{value:.{k}e}" for k in range(17)) if float(t) == value)
    mantissa, power = exponent.split("e")
    exponent = f"{mantissa}e{int(power)}" if "." in mantissa else f"{mantissa}.0e{int(power)}"
    return exponent if len(exponent) < len(plain) else plain


#: The constraints between parameters that :func:`_check_relations` enforces, for the user.
RELATIONS = "Also R_w < R and l_string > R - R_w (the string is longer than the rim-to-belt gap)"


def _check_relations(v: Mapping[str, float]) -> None:
    if v["R_w"] >= v["R"]:
        raise ParameterError(
            f"parameter 'R_w' = {v['R_w']:g} m must be smaller than the belt radius R = {v['R']:g} m "
            f"(valid range (0, {v['R']:g}) m)"
        )
    gap = v["R"] - v["R_w"]
    if v["l_string"] <= gap:
        raise ParameterError(
            f"parameter 'l_string' = {v['l_string']:g} m is not longer than the rim-to-belt gap "
            f"R - R_w = {gap:g} m; valid range is ({gap:g}, 5] m"
        )


def _flatten(table: Mapping[str, Any], source: str) -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in table.items():
        items = _flatten(value, source).items() if isinstance(value, dict) else [(key, value)]
        for name, val in items:
            if name in flat:
                raise ParameterError(f"parameter {name!r} is given twice in {source}")
            flat[name] = val
    return flat


def available_sets() -> list[str]:
    """Names of the parameter sets shipped with the package."""
    return sorted(p.name[:-5] for p in resources.files("casadi_tyre.data").iterdir() if p.name.endswith(".toml"))


def load_parameters(
    name_or_path: str | Path = DEFAULT_SET, overrides: Mapping[str, Any] | None = None
) -> Parameters:
    """Load a parameter set by shipped name (e.g. ``"tsotras2009"``) or from a TOML file path.

    A file may name a ``base`` set (shipped name or path, relative to the file) and give only the
    values that change; bases may have bases. ``overrides`` replace values after loading; everything
    is validated.
    """
    values, source = _read_set(str(name_or_path), None, ())
    params = Parameters(values, source)
    return params.with_overrides(overrides) if overrides else params


def _read_set(ref: str, parent: Path | None, chain: tuple[str, ...]) -> tuple[dict[str, Any], str]:
    """Values and source description of the set ``ref``, named by the file ``parent`` (None: by the
    caller); ``chain`` holds the files already being read, to find a cycle."""
    shipped = available_sets()
    path = Path(ref).expanduser()
    if parent is not None and not path.is_absolute():
        path = parent.parent / path
    if ref in shipped:
        raw = resources.files("casadi_tyre.data").joinpath(f"{ref}.toml").read_bytes()
        key = f"<shipped {ref}>"
    elif path.suffix == ".toml" or path.exists():
        key = str(path.resolve())
        try:
            raw = path.read_bytes()
        except OSError as exc:
            named = f" (base of {parent})" if parent is not None else ""
            raise ParameterError(f"cannot read parameter file {str(path)!r}{named}: {exc.strerror}") from None
    else:
        close = difflib.get_close_matches(ref, shipped, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        named = f", named as base in {parent}" if parent is not None else ""
        raise ParameterError(f"unknown parameter set {ref!r}{named}: not a shipped set ({', '.join(shipped)})"
                             f"{hint} and not a file")
    if key in chain:
        raise ParameterError(f"parameter files inherit in a cycle: {' -> '.join([*chain, key])}; "
                             "remove one of the base = lines")
    source = ref if ref in shipped else str(path if parent is not None else ref)
    try:
        table = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ParameterError(f"parameter file {source} is not valid TOML: {exc}") from None
    base = table.pop("base", None)
    values = _flatten(table, source)
    if base is None:
        return values, source
    if not isinstance(base, str) or not base.strip():
        raise ParameterError(f"base in {source} must be a set name or a file path in quotes, got {base!r} "
                             f"(e.g. base = \"{DEFAULT_SET}\")")
    inherited, base_source = _read_set(base.strip(), None if ref in shipped else path, (*chain, key))
    return {**inherited, **values}, f"{source} (base {base_source})"


def parse_assignment(text: str) -> tuple[str, float]:
    """Parse a command-line override ``NAME=VALUE`` (value in SI units)."""
    name, sep, value = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise ParameterError(f"--set expects NAME=VALUE, got {text!r}")
    if name not in SCHEMA:
        raise _unknown(name)
    try:
        number = float(value)
    except ValueError:
        raise ParameterError(
            f"--set {name}: {value.strip()!r} is not a number (valid range {SCHEMA[name].range_text()})"
        ) from None
    return name, number
