"""Reader of TeimOrbit tyre property files (.tir, e.g. Magic Formula 5.2/6.1/6.2) and the mapping of
their dimensions and vertical characteristic onto this model's parameters (issue 13, item 3).

Format: ``[SECTION]`` headers; ``KEY = value`` lines (numbers or quoted strings, ``'...'`` or
``"..."``), trailing ``$`` or ``!`` comments; whole-line comments start with ``$``, ``!`` or ``#``;
tables (``{a b c}`` header, then rows of numbers) are kept as arrays. The ``[UNITS]`` section gives
LENGTH, FORCE, PRESSURE, ANGLE, MASS, TIME; values of the mapped keys are converted to SI. A malformed
line raises :class:`ParameterError` naming the file and the line number.

Mapped (section: key -> parameter):
- DIMENSION: UNLOADED_RADIUS -> R (the free outer radius is R + u_r0 + l_tread, solved for R),
  WIDTH -> b [decision: the belt width is taken as the section width], RIM_RADIUS -> R_w;
- OPERATING_CONDITIONS: INFLPRES (else NOMPRES) -> P;
- VERTICAL: FNOMIN, VERTICAL_STIFFNESS, Q_FZ1/Q_FZ2, PFZ1: the Magic Formula 6.1 vertical
  characteristic F_z = (Q_FZ1 rho/R0 + Q_FZ2 (rho/R0)^2)(1 + PFZ1 dp) FNOMIN, dp = (P - NOMPRES)/NOMPRES,
  Q_FZ1 = sqrt((VERTICAL_STIFFNESS R0 / FNOMIN)^2 - 4 Q_FZ2) when not given (speed, camber and
  force-coupling terms are zero for a standing tyre and dropped), sampled up to 1.5 FNOMIN and fitted;
- DEFLECTION_LOAD_CURVE (a ``{pen fz}`` table, PAC2002/MF-Tyre 5 files): when present, its points are
  the data of the fit instead of the MF formula, restricted to the file's VERTICAL_FORCE_RANGE (FZMAX)
  when it gives one;
- BOTTOM_OFFST / BOTTOM_STIFF (rim bottoming) are reported: the model has no rim contact.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ParameterError

#: unit names of the [UNITS] section -> factor to SI
UNIT_FACTORS = {
    "LENGTH": {"meter": 1.0, "metre": 1.0, "m": 1.0, "mm": 1e-3, "millimeter": 1e-3, "millimetre": 1e-3,
               "cm": 1e-2, "centimeter": 1e-2, "inch": 0.0254, "in": 0.0254, "foot": 0.3048, "ft": 0.3048},
    "FORCE": {"newton": 1.0, "n": 1.0, "kn": 1e3, "kilonewton": 1e3, "pound_force": 4.4482216152605,
              "lbf": 4.4482216152605, "kgf": 9.80665, "kilogram_force": 9.80665},
    "PRESSURE": {"pascal": 1.0, "pa": 1.0, "kpa": 1e3, "kilopascal": 1e3, "bar": 1e5, "mpa": 1e6, "psi": 6894.757293168},
    "ANGLE": {"radian": 1.0, "radians": 1.0, "rad": 1.0, "degree": math.pi / 180, "degrees": math.pi / 180,
              "deg": math.pi / 180},
    "MASS": {"kg": 1.0, "kilogram": 1.0, "gram": 1e-3, "g": 1e-3, "pound_mass": 0.45359237, "lbm": 0.45359237,
             "tonne": 1e3},
    "TIME": {"second": 1.0, "sec": 1.0, "s": 1.0, "millisecond": 1e-3, "ms": 1e-3, "minute": 60.0, "hour": 3600.0},
}
_SECTION = re.compile(r"^\[\s*([A-Za-z0-9_]+)\s*\]$")
_ASSIGN = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\s*=\s*(.*)$")
_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eEdD][+-]?\d+)?$")


@dataclass
class TirFile:
    path: str
    sections: dict[str, dict[str, float | str]] = field(default_factory=dict)
    lines: dict[tuple[str, str], int] = field(default_factory=dict)  # (section, key) -> line number
    tables: dict[str, np.ndarray] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def get(self, section: str, key: str, default=None):
        return self.sections.get(section, {}).get(key, default)

    def unit(self, kind: str) -> float:
        """SI factor of the [UNITS] entry ``kind`` (default SI)."""
        name = self.get("UNITS", kind)
        if name is None:
            return 1.0
        factor = UNIT_FACTORS[kind].get(str(name).strip().lower())
        if factor is None:
            line = self.lines.get(("UNITS", kind), 0)
            raise ParameterError(f"{self.path}, line {line}: unknown {kind} unit {name!r}; known: "
                                 f"{', '.join(sorted(UNIT_FACTORS[kind]))}")
        return factor

    def number(self, section: str, key: str, kind: str | None = None, required: bool = False) -> float | None:
        """Value of ``key`` in SI (``kind``: LENGTH, FORCE, PRESSURE or a compound 'FORCE/LENGTH')."""
        value = self.get(section, key)
        if value is None:
            if required:
                raise ParameterError(f"{self.path}: required key {key} missing in section [{section}]")
            return None
        if isinstance(value, str):
            raise ParameterError(f"{self.path}, line {self.lines[(section, key)]}: {key} must be a number, "
                                 f"got the string {value!r}")
        factor = 1.0
        if kind:
            num, _, den = kind.partition("/")
            factor = self.unit(num) / (self.unit(den) if den else 1.0)
        return float(value) * factor


def _strip_comment(text: str) -> str:
    """The line without a trailing $ or ! comment (outside quotes)."""
    quote = None
    for i, ch in enumerate(text):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
        elif ch in "$!":
            return text[:i]
    return text


def read_tir(path: str | Path) -> TirFile:
    """Parse a TeimOrbit file; errors name the file and the line number."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ParameterError(f"cannot read .tir file {str(path)!r}: {exc.strerror}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    tir = TirFile(str(path))
    section = None
    table: list[list[float]] | None = None
    for k, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped[0] in "$!#":
            continue
        body = _strip_comment(stripped).strip()
        if not body:
            continue
        m = _SECTION.match(body)
        if m:
            section = m.group(1).upper()
            if section in tir.sections:
                tir.notes.append(f"section [{section}] repeated at line {k}; its keys are merged")
            tir.sections.setdefault(section, {})
            table = None
            continue
        if body.startswith("["):
            raise ParameterError(f"{path}, line {k}: malformed section header {body!r} (expected [NAME])")
        if section is None:
            raise ParameterError(f"{path}, line {k}: {body!r} before the first [SECTION] header")
        if body.startswith("{"):
            if not body.endswith("}"):
                raise ParameterError(f"{path}, line {k}: unterminated table header {body!r}")
            table = []
            tir.tables[section] = np.zeros((0, len(body[1:-1].split())))
            continue
        m = _ASSIGN.match(body)
        if m:
            key, value = m.group(1).upper(), m.group(2).strip()
            tir.sections[section][key] = _value(value, path, k, key)
            tir.lines[(section, key)] = k
            table = None
            continue
        if table is not None:
            fields = body.replace(",", " ").split()
            if not all(_NUMBER.match(f) for f in fields):
                raise ParameterError(f"{path}, line {k}: table row in [{section}] has a non-number: {body!r}")
            row = [float(f.replace("d", "e").replace("D", "e")) for f in fields]
            prev = tir.tables[section]
            if prev.shape[1] and len(row) != prev.shape[1]:
                raise ParameterError(f"{path}, line {k}: table row in [{section}] has {len(row)} values, "
                                     f"the table has {prev.shape[1]} columns")
            tir.tables[section] = np.vstack([prev.reshape(-1, len(row)), row])
            continue
        raise ParameterError(f"{path}, line {k}: cannot read {body!r}: expected KEY = value, [SECTION], "
                             "a comment ($ or !) or a table row")
    if not tir.sections:
        raise ParameterError(f"{path}: no [SECTION] found; not a TeimOrbit (.tir) file")
    return tir


def _value(text: str, path: Path, line: int, key: str) -> float | str:
    if not text:
        raise ParameterError(f"{path}, line {line}: {key} has no value")
    if text[0] in "'\"":
        if len(text) < 2 or text[-1] != text[0]:
            raise ParameterError(f"{path}, line {line}: unterminated string in {key} = {text}")
        return text[1:-1]
    if _NUMBER.match(text):
        return float(text.replace("d", "e").replace("D", "e"))
    raise ParameterError(f"{path}, line {line}: {key} = {text!r} is neither a number nor a quoted string")


@dataclass
class VerticalCurve:
    """The file's vertical characteristic: F_z(rho, P) of a standing tyre (MF 6.1 form)."""

    R0: float
    F0: float
    q1: float
    q2: float
    pfz1: float
    p_nom: float

    def pressure_factor(self, pressure=None):
        """1 + PFZ1 dp, dp = (P - NOMPRES) / NOMPRES (1 without PFZ1 or a pressure: no pressure effect)."""
        if pressure is None or not self.pfz1:
            return 1.0
        return 1 + self.pfz1 * (np.asarray(pressure, float) - self.p_nom) / self.p_nom

    def load(self, rho, pressure=None):
        x = np.asarray(rho, float) / self.R0
        return (self.q1 * x + self.q2 * x * x) * self.pressure_factor(pressure) * self.F0

    def deflection(self, load, pressure=None):
        """rho for a load (inverse of :meth:`load`, the positive root)."""
        f = np.asarray(load, float) / (self.F0 * self.pressure_factor(pressure))
        if self.q2 == 0:
            return f / self.q1 * self.R0
        return (-self.q1 + np.sqrt(self.q1**2 + 4 * self.q2 * f)) / (2 * self.q2) * self.R0


@dataclass
class TirMapping:
    values: dict[str, float]
    provenance: dict[str, str]
    curve: VerticalCurve | None
    notes: list[str]
    #: the file's [DEFLECTION_LOAD_CURVE] points (deflection m, load N) within its load range, if any
    table: tuple[np.ndarray, np.ndarray] | None = None


def map_tir(tir: TirFile) -> TirMapping:
    """The parameters this model takes directly from the file, and its vertical curve (if any)."""
    values, prov, notes = {}, {}, list(tir.notes)
    r0 = tir.number("DIMENSION", "UNLOADED_RADIUS", "LENGTH")
    if r0 is None:
        raise ParameterError(f"{tir.path}: required key UNLOADED_RADIUS missing in section [DIMENSION]")
    for key, name in (("WIDTH", "b"), ("RIM_RADIUS", "R_w")):
        v = tir.number("DIMENSION", key, "LENGTH")
        if v is not None:
            values[name] = v
            prov[name] = f"[DIMENSION] {key} (line {tir.lines[('DIMENSION', key)]})"
        else:
            notes.append(f"{key} not in the file: {name} keeps the base set's value")
    p_nom = tir.number("OPERATING_CONDITIONS", "NOMPRES", "PRESSURE")
    p_infl = tir.number("OPERATING_CONDITIONS", "INFLPRES", "PRESSURE")
    pressure = p_infl if p_infl is not None else p_nom
    if pressure is not None:
        values["P"] = pressure
        key = "INFLPRES" if p_infl is not None else "NOMPRES"
        prov["P"] = f"[OPERATING_CONDITIONS] {key} (line {tir.lines[('OPERATING_CONDITIONS', key)]})"
    else:
        notes.append("neither INFLPRES nor NOMPRES in the file: P keeps the base set's value")
    curve = None
    f0 = tir.number("VERTICAL", "FNOMIN", "FORCE")
    cz = tir.number("VERTICAL", "VERTICAL_STIFFNESS", "FORCE/LENGTH")
    if f0 is not None and cz is not None:
        if f0 <= 0 or cz <= 0:
            raise ParameterError(f"{tir.path}: FNOMIN and VERTICAL_STIFFNESS must be > 0 (got {f0:g} N, {cz:g} N/m)")
        q2 = tir.number("VERTICAL", "Q_FZ2") or 0.0
        q1 = tir.number("VERTICAL", "Q_FZ1")
        if q1 is None or q1 == 0:
            arg = (cz * r0 / f0) ** 2 - 4 * q2
            if arg <= 0:
                raise ParameterError(f"{tir.path}: Q_FZ2 = {q2:g} is inconsistent with VERTICAL_STIFFNESS "
                                     "(Q_FZ1 = sqrt((C_z R0/F_z0)^2 - 4 Q_FZ2) has no real value)")
            q1 = math.sqrt(arg)
        pfz1 = tir.number("VERTICAL", "PFZ1") or 0.0
        curve = VerticalCurve(r0, f0, q1, q2, pfz1, p_nom if p_nom else (pressure or 0.0))
        if pfz1 and not curve.p_nom:
            notes.append("PFZ1 given but no NOMPRES: pressure dependence not used")
            curve.pfz1 = 0.0
    else:
        notes.append("FNOMIN or VERTICAL_STIFFNESS missing: no vertical curve to fit")
    table = _deflection_load_table(tir, notes)
    for key in ("BOTTOM_OFFST", "BOTTOM_STIFF"):
        if tir.get("VERTICAL", key) is not None:
            notes.append(f"{key} (rim bottoming) read but not used: the model has no rim contact")
    values["_R0"] = r0
    return TirMapping(values, prov, curve, notes, table)


def _deflection_load_table(tir: TirFile, notes: list[str]) -> tuple[np.ndarray, np.ndarray] | None:
    """Points (rho > 0) of [DEFLECTION_LOAD_CURVE] in SI, up to [VERTICAL_FORCE_RANGE] FZMAX if given."""
    table = tir.tables.get("DEFLECTION_LOAD_CURVE")
    if table is None:
        return None
    if table.ndim != 2 or table.shape[1] != 2 or table.shape[0] == 0:
        raise ParameterError(f"{tir.path}: [DEFLECTION_LOAD_CURVE] must be a table of two columns (pen fz), "
                             f"got shape {table.shape}")
    rho, load = table[:, 0] * tir.unit("LENGTH"), table[:, 1] * tir.unit("FORCE")
    if np.any(np.diff(rho) <= 0) or np.any(rho < 0) or np.any(load < 0):
        raise ParameterError(f"{tir.path}: [DEFLECTION_LOAD_CURVE] needs increasing deflections >= 0 and "
                             "loads >= 0")
    keep = rho > 0
    fz_max = tir.number("VERTICAL_FORCE_RANGE", "FZMAX", "FORCE")
    if fz_max is not None:
        # the first point at or above FZMAX is kept so that the range is covered
        above = np.flatnonzero(load >= fz_max)
        if above.size:
            keep &= np.arange(len(rho)) <= above[0]
    notes.append(f"[DEFLECTION_LOAD_CURVE]: {int(keep.sum())} of {len(rho)} points used"
                 + (f" (loads up to FZMAX = {fz_max:g} N)" if fz_max is not None else ""))
    return rho[keep], load[keep]


def curve_data(curve: VerticalCurve, pressures: list[float], points: int = 8, max_load: float = 1.5):
    """Synthetic 'measurements' from the file's curve: ``points`` loads up to ``max_load`` FNOMIN per
    pressure (deflections from the curve's inverse)."""
    from ..identification.fit import FitData

    d, F, P = [], [], []
    for p in pressures:
        loads = np.linspace(max_load / points, max_load, points) * curve.F0
        d += list(curve.deflection(loads, p))
        F += list(loads)
        P += [p] * points
    return FitData(np.array(d), np.array(F), inflation_pressure_Pa=np.array(P), source="vertical curve of the .tir")


def with_free_radius(params, r0: float, sidewall: str):
    """``params`` with R such that the inflated free radius R + u_r0 + l_tread is r0 (fixed point: u_r0
    depends weakly on R), and l_string at least 1.15 (R - R_w) when the base's is too short for the gap."""
    from ..model.tyre import TyreModel

    R = r0 - params.l_tread
    for _ in range(50):
        # l_string must exceed the rim-to-belt gap whatever the sidewall (the schema checks it)
        change = {"R": R}
        if params.l_string <= 1.001 * (R - params.R_w):
            change["l_string"] = 1.15 * (R - params.R_w)
        params = params.with_overrides(change)
        new = r0 - params.l_tread - TyreModel(params, sidewall).inflated.u_r0
        if abs(new - R) <= 1e-13 * r0:
            break
        R = new
    return params.with_overrides(R=new)


def import_tir(path: str | Path, base="tsotras2009", sidewall: str = "linear", fit_names=None, overrides=None,
               pressures: tuple[float, ...] = (0.8, 1.0, 1.2), max_iter: int = 30):
    """Read ``path``, map its dimensions, then fit ``fit_names`` (default: linear k_r, E; string l_string, E:
    the foundation and the belt's bending, which set the stiffness and its curvature) to its vertical curve at ``pressures`` times NOMPRES (only the nominal one
    without PFZ1). Returns (Parameters, TOML text, FitResult or None, TirMapping)."""
    from ..identification.fit import fit
    from ..parameters import Parameters, load_parameters

    tir = read_tir(path)
    mapping = map_tir(tir)
    start = base if isinstance(base, Parameters) else load_parameters(base)
    values = {k: v for k, v in mapping.values.items() if not k.startswith("_")}
    r0 = mapping.values["_R0"]
    # R from the free radius: R + u_r0(R) + l_tread = R0 (fixed point; u_r0 is a small correction)
    params = with_free_radius(start.with_overrides({**values, **(overrides or {})}), r0, sidewall)
    mapping.provenance["R"] = "[DIMENSION] UNLOADED_RADIUS minus l_tread and the inflated growth u_r0"
    result = None
    if mapping.curve is not None or mapping.table is not None:
        from ..identification.fit import FitData

        names = fit_names or (["k_r", "E"] if sidewall == "linear" else ["l_string", "E"])
        if mapping.table is not None:
            rho, load = mapping.table
            data = FitData(rho, load, source="[DEFLECTION_LOAD_CURVE] of the .tir")
        else:
            curve = mapping.curve
            factors = pressures if curve.pfz1 else (1.0,)
            p_nom = curve.p_nom or params.P
            data = curve_data(curve, [f * p_nom for f in factors])
        result = fit(data, params, names, sidewall, max_iter=max_iter)
        # the fitted values change the inflated growth u_r0: R is solved again so that the free radius
        # stays the file's (a shift of |dR| ~ |d u_r0|, reported in the notes)
        fitted = with_free_radius(result.params.with_overrides(P=values.get("P", params.P)), r0, sidewall)
        mapping.notes.append(f"R re-solved after the fit for the fitted set's inflated growth: changed by "
                             f"{fitted.R - result.params.R:+.3g} m")
        params = fitted
    lines = [f"# imported by casadi-tyre import-tir from {Path(path).name} ({sidewall} sidewall)",
             "# provenance of each value is in its comment; values not listed are the base set's"]
    lines += [f"# note: {n}" for n in mapping.notes]
    base_name = base if isinstance(base, str) else start.source
    lines += [f'base = "{base_name}"', ""]
    fitted = set(result.names) if result else set()
    for name in params:
        if name in values or name == "R" or name in fitted or (overrides and name in overrides) or \
                (name == "l_string" and params.l_string != start.l_string):
            why = mapping.provenance.get(name, "")
            if name in fitted:
                i = result.names.index(name)
                what = ("the file's [DEFLECTION_LOAD_CURVE] points" if mapping.table is not None
                        else "the file's vertical curve (MF 6.1 form from its [VERTICAL] keys)")
                why = f"fitted to {what}, standard error {result.standard_errors[i]:.3g}"
            elif overrides and name in overrides:
                why = "given with --set"
            value = params[name]
            text = str(value) if isinstance(value, int) else repr(float(value))
            lines.append(f"{name} = {text}  # {why}".rstrip(" #"))
    return params, "\n".join(lines) + "\n", result, mapping


__all__ = ["TirFile", "read_tir", "map_tir", "import_tir", "VerticalCurve", "curve_data", "with_free_radius"]
