"""Turn a pytest-benchmark JSON of ``benchmarks/test_suite.py`` into a markdown report and a plot."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .errors import ParameterError

METHODS = ("static", "event_compiled", "event_vm", "timestep")
LABEL = {"static": "static NLP", "event_compiled": "event-driven (compiled)", "event_vm": "event-driven (VM)",
         "timestep": "time-stepped"}


def load(path: str | Path) -> dict:
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ParameterError(f"cannot read benchmark JSON {path}: {exc}") from None
    if "benchmarks" not in data:
        raise ParameterError(f"{path} is not a pytest-benchmark JSON (no 'benchmarks')")
    return data


def _rows(data, kind):
    return [dict(b["extra_info"], time_s=b["stats"]["median"]) for b in data["benchmarks"]
            if b.get("extra_info", {}).get("kind") == kind]


def _fmt(x, digits=3):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return f"{x:.{digits}g}"


def exponent(n, t) -> float:
    """Slope of log(time) against log(n) (least squares)."""
    return float(np.polyfit(np.log(n), np.log(t), 1)[0])


def equal_accuracy_ratio(row) -> tuple[float, float]:
    """(time-stepped cost at the event-driven error, ratio to the event-driven time); log-log interpolation
    of the time-stepped series, extrapolated with its own slope beyond the finest step."""
    series = sorted(row["timestep"], key=lambda s: s["error"])
    err = np.array([s["error"] for s in series])
    cost = np.array([s["time_s"] for s in series])
    target = row["event_error"]
    slope = np.polyfit(np.log(err), np.log(cost), 1)[0] if len(err) > 1 else 0.0
    if target <= err[0]:
        t = cost[0] * (target / err[0]) ** slope
    elif target >= err[-1]:
        t = cost[-1] * (target / err[-1]) ** slope
    else:
        t = float(np.exp(np.interp(np.log(target), np.log(err), np.log(cost))))
    return float(t), float(t / row["time_s"])


def report(data: dict) -> str:
    machine = data.get("machine_info", {})
    cpu = machine.get("cpu", {})
    lines = ["## Benchmarks", "",
             f"Measured {data.get('datetime', '')[:19]} on {cpu.get('brand_raw', machine.get('processor', '?'))}, "
             f"{cpu.get('count', '?')} cores, Python {machine.get('python_version', '?')}; one run, same machine.",
             "30 mm load case (ramp 0.05 s, hold 0.15 s). Errors are against the complete-model static solution: "
             "vertical load, and the largest vertical / horizontal pressure difference relative to its peak.", ""]
    rows = _rows(data, "compare")
    cases = sorted({(r["sidewall"], r["mu"], r["modes"]) for r in rows},
                   key=lambda c: (c[0], c[1], ["200Hz", "1kHz", "complete"].index(c[2])))
    lines += ["| sidewall | mu | modes | " + " | ".join(f"{LABEL[m]} (s)" for m in METHODS)
              + " | static load err | static p err | event load err | event p err | time-stepped load err |",
              "|---" * (3 + len(METHODS) + 5) + "|"]
    index = {(r["sidewall"], r["mu"], r["modes"], r["method"]): r for r in rows}
    for c in cases:
        get = lambda m: index.get((*c, m), {})  # noqa: E731
        lines.append(f"| {c[0]} | {c[1]:g} | {c[2]} | " + " | ".join(_fmt(get(m).get("time_s")) for m in METHODS)
                     + f" | {_fmt(get('static').get('load_error'), 2)} | {_fmt(get('static').get('pressure_error'), 2)}"
                     + f" | {_fmt(get('event_compiled').get('load_error'), 2)}"
                     + f" | {_fmt(get('event_compiled').get('pressure_error'), 2)}"
                     + f" | {_fmt(get('timestep').get('load_error'), 2)} |")
    lines += ["", "**Ratios** (same run):", ""]
    for c in cases:
        get = lambda m: index.get((*c, m), {}).get("time_s")  # noqa: E731
        s, ts, ec, ev = get("static"), get("timestep"), get("event_compiled"), get("event_vm")
        if s and ts and ec and ev:
            lines.append(f"- {c[0]}, mu = {c[1]:g}, {c[2]}: time-stepped settling / static NLP = {ts / s:.0f}x; "
                         f"time-stepped / event-driven = {ts / ec:.2f}x; VM / compiled = {ev / ec:.2f}x")
    acc = _rows(data, "accuracy")
    if acc:
        lines += ["", "**Equal load accuracy** (load error against a fine event-driven run, relative to the peak "
                  "load; RMS over the history unless another measure is named):", ""]
        for r in acc:
            t_eq, ratio = equal_accuracy_ratio(r)
            series = ", ".join(f"h = {s['step_s']:.2e} s: {s['error']:.1e} in {s['time_s']:.1f} s" for s in r["timestep"])
            measure = f" [{r['error_measure']}]" if r.get("error_measure") else ""
            lines.append(f"- {r['modes']}{measure}: event-driven ({r['event_method']}) error {r['event_error']:.1e} in "
                         f"{r['time_s']:.2f} s; time-stepped {series}; at equal error the time-stepped run "
                         f"needs ~{t_eq:.1f} s = **{ratio:.1f}x** the event-driven time")
    scale = _rows(data, "scaling")
    if scale:
        lines += ["", "**Scaling with n_nodes** (complete model, linear sidewall):", "",
                  "| n_nodes | modes | static (s) | transient (s) |", "|---|---|---|---|"]
        by = {}
        for r in scale:
            by.setdefault(r["n_nodes"], {})[r["what"]] = r
        for n in sorted(by):
            lines.append(f"| {n} | {next(iter(by[n].values()))['n_modes']} | "
                         f"{_fmt(by[n].get('static', {}).get('time_s'))} | {_fmt(by[n].get('transient', {}).get('time_s'))} |")
        for what in ("static", "transient"):
            pts = sorted((r["n_nodes"], r["time_s"]) for r in scale if r["what"] == what)
            if len(pts) > 1:
                lines.append(f"\n{what}: cost ~ n_nodes^{exponent(*zip(*pts)):.2f} (least-squares slope)")
    return "\n".join(lines) + "\n"


def plot(data: dict, path: str | Path) -> Path:
    from .plotting import plt, save_figure

    scale = _rows(data, "scaling")
    fig, ax = plt.subplots(figsize=(5.5, 4.0))
    for what, marker in (("static", "o"), ("transient", "s")):
        pts = sorted((r["n_nodes"], r["time_s"]) for r in scale if r["what"] == what)
        if pts:
            n, t = zip(*pts)
            ax.loglog(n, t, marker + "-", label=f"{what} (slope {exponent(n, t):.2f})" if len(n) > 1 else what)
    ax.set_xlabel("n_nodes (complete model: n_nodes + 2 modes)")
    ax.set_ylabel("wall time (s)")
    ax.set_title("Cost against model size, 30 mm load case", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return save_figure(fig, path)
