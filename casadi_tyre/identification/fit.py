"""Identification of parameters from static measurements (issue 13, item 2).

Data: a CSV with a header row; columns ``deflection_m`` and ``vertical_load_N`` (required),
``contact_length_m`` and ``inflation_pressure_Pa`` (optional; several pressures in one fit); other
columns are ignored with a note. Model: the frictionless static equilibrium (mu = 0, complete model)
at each point; residuals are relative, (model - measured) / measured (a load below 1e-3 of the largest
uses that floor), so a 1 % measurement error weighs the same at every load.

Method: bounded Levenberg-Marquardt in scaled variables x = p / p_start, with the exact Jacobian of
every residual from :func:`~casadi_tyre.identification.sensitivity.static_sensitivities`, bounds from
the schema (and the model's relations: a trial step that leaves them, or the string sidewall's domain,
is rejected like one that raises the cost). Standard errors from the Gauss-Newton covariance
s^2 (J^T J)^-1 with s^2 = RSS / (m - n).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from ..errors import ModelDomainError, ParameterError, SolverError
from ..parameters import SCHEMA, Parameters, load_parameters
from .sensitivity import CONTINUOUS

REQUIRED = ("deflection_m", "vertical_load_N")
OPTIONAL = ("contact_length_m", "inflation_pressure_Pa")
#: parameters without effect on the frictionless static equilibrium (cannot be identified from it)
NO_STATIC_EFFECT = {"rho": "the density", "beta": "the modal damping", "c_tread_r": "a tread damping",
                    "c_tread_t": "a tread damping", "mu": "friction (the fit uses mu = 0)",
                    "alpha": "the centrifugal hoop share (rolling only)"}
#: a parameter is reported as poorly identified when its relative standard error exceeds this or its
#: correlation with another fitted parameter exceeds CORRELATION_LIMIT in magnitude
REL_SE_LIMIT = 0.1
#: largest relative change of a fitted parameter in one Levenberg-Marquardt step
MAX_STEP = 0.5
CORRELATION_LIMIT = 0.99


@dataclass
class FitData:
    deflection_m: np.ndarray
    vertical_load_N: np.ndarray
    contact_length_m: np.ndarray | None = None
    inflation_pressure_Pa: np.ndarray | None = None
    notes: list[str] = field(default_factory=list)
    source: str = "<data>"

    def __post_init__(self):
        self.deflection_m = np.asarray(self.deflection_m, float).ravel()
        self.vertical_load_N = np.asarray(self.vertical_load_N, float).ravel()
        n = self.deflection_m.size
        if n == 0:
            raise ParameterError(f"{self.source}: no data rows")
        for name in ("vertical_load_N", "contact_length_m", "inflation_pressure_Pa"):
            v = getattr(self, name)
            if v is not None:
                v = np.asarray(v, float).ravel()
                setattr(self, name, v)
                if v.size != n:
                    raise ParameterError(f"{self.source}: column {name} has {v.size} values, deflection_m has {n}")
        for name, low, strict in (("deflection_m", 0.0, False), ("vertical_load_N", 0.0, False),
                                  ("contact_length_m", 0.0, False), ("inflation_pressure_Pa", 0.0, True)):
            v = getattr(self, name)
            if v is None:
                continue
            bad = np.flatnonzero(~np.isfinite(v) | ((v <= low) if strict else (v < low)))
            if bad.size:
                i = int(bad[0])
                rng = "> 0" if strict else ">= 0"
                raise ParameterError(f"{self.source}: {name} = {v[i]:g} in data row {i + 1} is out of range; "
                                     f"valid range is {rng}")

    @property
    def size(self) -> int:
        return self.deflection_m.size


def read_data(path: str | Path) -> FitData:
    """Read a measurement CSV (see the module docstring); errors name the file, row and column."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise ParameterError(f"cannot read data file {str(path)!r}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ParameterError(f"data file {str(path)!r} is not UTF-8 text") from None
    rows = [r for r in csv.reader(text.splitlines()) if r and any(c.strip() for c in r)]
    if not rows:
        raise ParameterError(f"data file {path}: empty; it needs a header row with {', '.join(REQUIRED)}")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise ParameterError(f"data file {path}: missing column(s) {', '.join(missing)} in the header "
                             f"{header}; required: {', '.join(REQUIRED)}, optional: {', '.join(OPTIONAL)}")
    ignored = [h for h in header if h not in REQUIRED + OPTIONAL]
    notes = [f"ignored column(s): {', '.join(ignored)}"] if ignored else []
    cols: dict[str, list[float]] = {c: [] for c in REQUIRED + OPTIONAL if c in header}
    for k, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise ParameterError(f"data file {path}, line {k}: {len(row)} fields, the header has {len(header)}")
        for name in cols:
            cell = row[header.index(name)].strip()
            try:
                value = float(cell)
            except ValueError:
                raise ParameterError(f"data file {path}, line {k}, column {name}: {cell!r} is not a number") from None
            cols[name].append(value)
    return FitData(source=str(path), notes=notes, **{k: np.array(v) for k, v in cols.items()})


def check_fit_names(names: Sequence[str] | str, data: FitData | None = None, sidewall: str = "linear") -> list[str]:
    if isinstance(names, str):
        names = names.split(",")
    out = []
    for raw in names:
        name = str(raw).strip()
        if name not in SCHEMA:
            raise ParameterError(f"--fit: unknown parameter {name!r}; fittable parameters are "
                                 f"{', '.join(fittable(sidewall))}")
        if name == "n_nodes":
            raise ParameterError("--fit: n_nodes cannot be fitted (integer, structural)")
        if name in NO_STATIC_EFFECT:
            raise ParameterError(f"--fit: {name} cannot be fitted from static data: {NO_STATIC_EFFECT[name]} has no "
                                 "effect on the static equilibrium")
        if sidewall == "linear" and name in ("l_string", "R_w"):
            raise ParameterError(f"--fit: {name} cannot be fitted with the linear sidewall (it enters only the string "
                                 "sidewall); use --sidewall string")
        if sidewall == "string" and name == "k_r":
            raise ParameterError("--fit: k_r cannot be fitted with the string sidewall (its radial foundation is the "
                                 "string); use --sidewall linear or fit l_string")
        if name == "P" and data is not None and data.inflation_pressure_Pa is not None:
            raise ParameterError("--fit: P cannot be fitted when the data give inflation_pressure_Pa")
        if name not in out:
            out.append(name)
    if not out:
        raise ParameterError("--fit: give at least one parameter name")
    return out


def fittable(sidewall: str = "linear") -> list[str]:
    skip = set(NO_STATIC_EFFECT) | ({"l_string", "R_w"} if sidewall == "linear" else {"k_r"})
    return [n for n in CONTINUOUS if n not in skip]


@dataclass
class FitResult:
    params: Parameters  # fitted set
    start: Parameters
    names: list[str]
    values: np.ndarray
    standard_errors: np.ndarray
    correlation: np.ndarray
    residuals: np.ndarray  # relative, per residual row
    model_load_N: np.ndarray
    model_contact_length_m: np.ndarray | None
    data: FitData
    sidewall: str
    iterations: int
    cost: float
    converged: bool
    message: str
    warnings: list[str] = field(default_factory=list)

    def to_toml(self, base: str, base_params: Parameters | None = None) -> str:
        """Parameter file: ``base =`` the starting set, the start's values that differ from ``base_params``
        (the set ``base`` loads; e.g. --set overrides), then the fitted values with their standard errors."""
        lines = [f"# fitted by casadi-tyre fit to {self.data.source} ({self.data.size} points, {self.sidewall} "
                 f"sidewall, {self.iterations} iterations, rms relative residual {self.rms:.3g})",
                 f"base = {_toml_string(base)}", ""]
        if base_params is not None:
            for name in SCHEMA:
                if name not in self.names and self.start[name] != base_params[name]:
                    v = self.start[name]
                    lines.append(f"{name} = {v if isinstance(v, int) else repr(float(v))}  # starting value (override)")
        for name, v, se in zip(self.names, self.values, self.standard_errors):
            lines.append(f"{name} = {float(v)!r}  # {SCHEMA[name].unit}, standard error {se:.3g}")
        return "\n".join(lines) + "\n"

    @property
    def rms(self) -> float:
        return float(np.sqrt(np.mean(self.residuals**2)))

    def to_dict(self) -> dict:
        return {"parameters": {n: {"value": float(v), "standard_error": float(s), "start": float(self.start[n])}
                               for n, v, s in zip(self.names, self.values, self.standard_errors)},
                "correlation": self.correlation.tolist(), "residuals": self.residuals.tolist(),
                "rms_relative_residual": self.rms, "iterations": self.iterations, "converged": self.converged,
                "message": self.message, "warnings": self.warnings, "notes": self.data.notes,
                "model_vertical_load_N": self.model_load_N.tolist(), "sidewall": self.sidewall}

    def report(self) -> str:
        lines = [f"Fit of {', '.join(self.names)} to {self.data.source}: {self.data.size} points, {self.sidewall} "
                 f"sidewall; {self.message} after {self.iterations} iterations; rms relative residual {self.rms:.3e}",
                 f"{'name':<10} {'start':>12} {'fitted':>14} {'std error':>11} {'rel.':>8}"]
        for n, v, s in zip(self.names, self.values, self.standard_errors):
            lines.append(f"{n:<10} {self.start[n]:>12.6g} {v:>14.8g} {s:>11.3g} {s / abs(v) if v else math.inf:>8.2%}")
        if len(self.names) > 1:
            lines.append("correlations:")
            for i, n in enumerate(self.names):
                lines.append(f"  {n:<10} " + " ".join(f"{c:>7.3f}" for c in self.correlation[i]))
        lines += [f"note: {n}" for n in self.data.notes] + [f"warning: {w}" for w in self.warnings]
        return "\n".join(lines)


def _toml_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _bounds(name: str) -> tuple[float, float]:
    s = SCHEMA[name]
    low = s.low
    if s.low_open:
        low = max(low * (1 + 1e-9), low + 1e-300) if low >= 0 else low
    return low, s.high


class _Problem:
    def __init__(self, data: FitData, start: Parameters, names: list[str], sidewall: str):
        self.data, self.start, self.names, self.sidewall = data, start, names, sidewall
        self.retries = 0
        self.use_length = data.contact_length_m is not None
        self.scale = np.array([start[n] for n in names])
        if np.any(self.scale == 0):
            zero = names[int(np.flatnonzero(self.scale == 0)[0])]
            raise ParameterError(f"--fit: the starting value of {zero} is 0; give a nonzero start (e.g. --set {zero}=...)")
        floor = 1e-3 * float(np.max(data.vertical_load_N))
        self.load_ref = np.maximum(data.vertical_load_N, max(floor, 1e-12))
        if self.use_length:
            self.len_ref = np.maximum(data.contact_length_m, 1e-3 * max(float(np.max(data.contact_length_m)), 1e-6))
        pressures = data.inflation_pressure_Pa
        self.groups = ({None: np.arange(data.size)} if pressures is None else
                       {float(P): np.flatnonzero(pressures == P) for P in np.unique(pressures)})

    def params_at(self, x: np.ndarray) -> Parameters:
        return self.start.with_overrides({n: float(v) for n, v in zip(self.names, x * self.scale)})

    def _solve(self, tyre, d: float, jacobian: bool):
        """One static solve (with its sensitivities). A solve that IPOPT finished only with its
        adaptive barrier (the static solver's fallback, solvers/ipopt_path.py) is counted and reported."""
        result = tyre.solve_static(d, mu=0.0, sensitivities=self.names if jacobian else None)
        self.retries += "adaptive barrier" in result.solver.status
        return result

    def evaluate(self, x: np.ndarray, jacobian: bool = True):
        from ..simulation import Tyre

        params = self.params_at(x)
        m = self.data.size
        load, length = np.zeros(m), np.zeros(m)
        J_load, J_len = np.zeros((m, len(self.names))), np.zeros((m, len(self.names)))
        for P, rows in self.groups.items():
            p = params if P is None else params.with_overrides({"P": P})
            tyre = Tyre(p, sidewall=self.sidewall)
            for i in rows:
                r = self._solve(tyre, float(self.data.deflection_m[i]), jacobian)
                load[i], length[i] = r.vertical_load_N, r.contact_length_m
                if jacobian:
                    J_load[i] = [r.sensitivities["vertical_load_N"][n] for n in self.names]
                    J_len[i] = [r.sensitivities["contact_length_m"][n] for n in self.names]
        res = [(load - self.data.vertical_load_N) / self.load_ref]
        jac = [J_load * self.scale / self.load_ref[:, None]]
        if self.use_length:
            res.append((length - self.data.contact_length_m) / self.len_ref)
            jac.append(J_len * self.scale / self.len_ref[:, None])
        return np.concatenate(res), np.vstack(jac), load, (length if self.use_length else None)


def fit(data: FitData | str | Path, params: Parameters | str | Path = "tsotras2009", names: Sequence[str] | str = (),
        sidewall: str = "linear", max_iter: int = 50, xtol: float = 1e-10, verbose: bool = False) -> FitResult:
    """Bounded least-squares fit of ``names`` to static measurements (module docstring)."""
    from ..ring import check_sidewall

    check_sidewall(sidewall)
    if not isinstance(data, FitData):
        data = read_data(data)
    start = params if isinstance(params, Parameters) else load_parameters(params)
    names = check_fit_names(names, data, sidewall)
    prob = _Problem(data, start, names, sidewall)
    lo = np.array([_bounds(n)[0] for n in names]) / prob.scale
    hi = np.array([_bounds(n)[1] for n in names]) / prob.scale
    x = np.ones(len(names))
    r, J, load, length = prob.evaluate(x)
    cost = 0.5 * float(r @ r)
    lam, it, converged, message = 1e-3, 0, False, "iteration limit reached"
    radius = MAX_STEP
    for it in range(1, max_iter + 1):
        A, g = J.T @ J, J.T @ r
        if np.max(np.abs(g)) <= 1e-14 * max(1.0, cost):
            converged, message = True, "gradient at round-off"
            break
        accepted = False
        for _ in range(30):
            D = np.diag(np.maximum(np.diag(A), 1e-30))
            step = np.linalg.solve(A + lam * D, -g)
            # trust region in the scaled variables: at most `radius` (<= MAX_STEP) relative change per
            # iteration, so a Gauss-Newton step of a strongly nonlinear parameter cannot jump onto a far
            # bound; a rejected trial halves it. (Raising lambda alone left a capped step unchanged: the
            # same trial was rejected again and again while lambda climbed from 1e-12. Measured on a
            # 3-parameter truck fit, issue 13: 30 iterations to rms 34 % before, see docs/IDENTIFICATION.md.)
            longest = float(np.max(np.abs(step) / np.maximum(np.abs(x), 1e-12)))
            if longest > radius:
                step *= radius / longest
            trial = np.clip(x + step, lo, hi)
            actual = trial - x
            predicted = -(g @ actual + 0.5 * actual @ A @ actual)
            if predicted <= 1e-12 * cost:  # the linear model promises nothing measurable: a minimum
                break
            try:
                r_t, J_t, load_t, length_t = prob.evaluate(trial)
            except (ParameterError, ModelDomainError, SolverError) as exc:
                if verbose:
                    import sys

                    print(f"  fit iteration {it}: trial rejected ({exc})", file=sys.stderr)
                lam, radius = lam * 10, max(radius / 2, 1e-6)
                continue
            cost_t = 0.5 * float(r_t @ r_t)
            if verbose:
                import sys

                print(f"  fit iteration {it}: lambda {lam:.1e}, cost {cost:.6e} -> {cost_t:.6e}, x = "
                      f"{np.array2string(trial, precision=6)}", file=sys.stderr)
            if cost_t <= cost:
                accepted = True
                dx = float(np.max(np.abs(trial - x)))
                small = cost - cost_t <= 1e-12 * max(cost, 1e-300) or cost_t <= 1e-30
                x, r, J, load, length, cost = trial, r_t, J_t, load_t, length_t, cost_t
                lam, radius = max(lam / 10, 1e-12), min(2 * radius, MAX_STEP)
                break
            lam, radius = lam * 10, max(radius / 2, 1e-6)
        if not accepted:
            converged, message = True, "converged (no further decrease possible)"
            break
        if dx <= xtol or small:
            converged, message = True, "converged"
            break
    m, n = r.size, len(names)
    warnings = [] if converged else [f"not converged in {max_iter} iterations (the values are the best found; "
                                     "raise --max-iter, or fit fewer or less correlated parameters)"]
    Js = J  # scaled Jacobian (columns per unit relative change)
    dof = max(m - n, 1)
    s2 = 2 * cost / dof
    if m <= n:
        warnings.append(f"{m} residuals for {n} parameters: standard errors are not defined")
    try:
        cov_s = np.linalg.inv(Js.T @ Js) * s2
        se = np.sqrt(np.maximum(np.diag(cov_s), 0.0)) * prob.scale
        d = np.sqrt(np.maximum(np.diag(cov_s), 1e-300))
        corr = cov_s / np.outer(d, d)
    except np.linalg.LinAlgError:
        se, corr = np.full(n, np.inf), np.full((n, n), np.nan)
    sv = np.linalg.svd(Js, compute_uv=False)
    if sv.size and sv[-1] <= 1e-8 * sv[0]:
        warnings.append(f"the data cannot separate the fitted parameters (condition number of the scaled Jacobian "
                        f"{sv[0] / max(sv[-1], 1e-300):.2g}): fit fewer parameters or add data (other pressures, "
                        "contact length)")
    if prob.retries:
        warnings.append(f"{prob.retries} static solve(s) failed with the default IPOPT settings and were solved "
                        "again with the adaptive barrier strategy (the static solver's fallback)")
    values = x * prob.scale
    for i, name in enumerate(names):
        if np.linalg.norm(Js[:, i]) == 0:
            warnings.append(f"{name} has no effect on these data: it cannot be identified from them")
            continue
        if se[i] > REL_SE_LIMIT * abs(values[i]) and s2 > 0:
            rel = f"{se[i] / abs(values[i]):.0%} of the value" if values[i] else "the value is 0"
            warnings.append(f"{name} is poorly identified by these data: standard error {se[i]:.3g} ({rel})")
        partners = [names[j] for j in range(n) if j != i and abs(corr[i, j]) > CORRELATION_LIMIT]
        if partners:
            warnings.append(f"{name} is strongly correlated (|r| > {CORRELATION_LIMIT}) with {', '.join(partners)}: "
                            "the data identify a combination of them, not each")
        if x[i] <= lo[i] * (1 + 1e-9) or x[i] >= hi[i] * (1 - 1e-9):
            warnings.append(f"{name} ended on its schema bound {SCHEMA[name].range_text()}")
    return FitResult(prob.params_at(x), start, names, values, se, corr, r, load, length, data, sidewall, it, cost,
                     converged, message, warnings)


def plot_fit(result: FitResult, path, points: int = 25) -> None:
    """Measured loads (markers) against the fitted model (lines, solved on a fine deflection grid) per
    inflation pressure; contact length in a second panel when the data have it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..simulation import Tyre

    data = result.data
    panels = 2 if data.contact_length_m is not None else 1
    fig, axes = plt.subplots(1, panels, figsize=(6 * panels, 4.5), squeeze=False)
    pressures = [None] if data.inflation_pressure_Pa is None else sorted(set(data.inflation_pressure_Pa.tolist()))
    for k, P in enumerate(pressures):
        rows = np.arange(data.size) if P is None else np.flatnonzero(data.inflation_pressure_Pa == P)
        params = result.params if P is None else result.params.with_overrides(P=P)
        tyre = Tyre(params, sidewall=result.sidewall)
        grid = np.linspace(0.0, float(data.deflection_m[rows].max()) * 1.05, points)
        grid = grid[grid <= tyre.model.max_deflection]
        solved = [tyre.solve_static(float(x), mu=0.0) for x in grid]
        label = "" if P is None else f" {P / 1e5:.3g} bar"
        color = f"C{k}"
        ax = axes[0, 0]
        ax.plot(1e3 * data.deflection_m[rows], 1e-3 * data.vertical_load_N[rows], "o", color=color,
                label="data" + label)
        ax.plot(1e3 * grid, [1e-3 * r.vertical_load_N for r in solved], "-", color=color, label="fitted model" + label)
        if panels == 2:
            ax2 = axes[0, 1]
            ax2.plot(1e3 * data.deflection_m[rows], 1e3 * data.contact_length_m[rows], "o", color=color)
            ax2.plot(1e3 * grid, [1e3 * r.contact_length_m for r in solved], "-", color=color)
            ax2.set(xlabel="deflection (mm)", ylabel="contact length (mm)")
    axes[0, 0].set(xlabel="deflection (mm)", ylabel="vertical load (kN)",
                   title=f"fit of {', '.join(result.names)} ({result.sidewall} sidewall), rms {result.rms:.2%}")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


__all__ = ["plot_fit", "FitData", "FitResult", "fit", "read_data", "fittable", "check_fit_names"]
