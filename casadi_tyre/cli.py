"""The ``casadi-tyre`` command line: human-readable output by default, ``--json`` for machines."""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import sys
import tempfile
import traceback
import warnings
from pathlib import Path
from typing import Any, Callable, Sequence

from .errors import CasadiTyreError, ParameterError
from .parameters import DEFAULT_SET, RELATIONS, SCHEMA, Parameters, available_sets, load_parameters, parse_assignment
from .model.kinematics import KINEMATICS
from .ring import SIDEWALLS, ModalBasis

PROG = "casadi-tyre"
#: Exit statuses (README): 0 done, 1 internal error (a bug), 2 bad input or solver failure, 130 Ctrl-C.
EXIT_INTERNAL, EXIT_ERROR, EXIT_INTERRUPTED = 1, 2, 130
DEBUG_ENV = "CASADI_TYRE_DEBUG"  # set to 1: print the traceback of every error too


def _common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--params", default=DEFAULT_SET, metavar="NAME|PATH",
                        help=f"parameter set: a shipped name or a TOML file (default {DEFAULT_SET})")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="overrides",
                        help="override one parameter in SI units; repeatable, e.g. --set k_r=1.5e6")
    parser.add_argument("--sidewall", choices=SIDEWALLS, default="linear", help="sidewall model (default linear)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text (no progress)")
    parser.add_argument("--quiet", action="store_true", help="no progress bars on stderr")


def _parameters(args: argparse.Namespace) -> Parameters:
    return load_parameters(args.params, dict(parse_assignment(a) for a in args.overrides))


def _emit(args: argparse.Namespace, data: dict[str, Any], text: str) -> None:
    print(json.dumps(data, indent=2) if args.json else text)


def _progress(args: argparse.Namespace) -> bool:
    return not (args.quiet or args.json)


# --- output files: checked before any solving, written atomically ---------------------------------
#: Options that name an output file: dest -> (option, default suffix, is a plot).
OUTPUTS = {"csv": ("--csv", None, False), "plot": ("--plot", ".png", True),
           "markdown": ("--markdown", None, False), "toml": ("--toml", ".toml", False),
           "out": ("--out", ".toml", False)}


def _plot_formats() -> list[str]:
    from matplotlib.backend_bases import FigureCanvasBase

    return sorted(FigureCanvasBase.get_supported_filetypes())


def _check_output(option: str, text: str, default_suffix: str | None, plot: bool) -> Path:
    """The file an output option will write, or a ParameterError saying why it cannot be written."""
    given = path = Path(text).expanduser()
    if text.strip() and default_suffix and not path.suffix and not path.is_dir():
        path = path.with_name(path.name + default_suffix)
    if not text.strip() or path.is_dir():
        what = "is a directory" if text.strip() else "is empty"
        named = "" if path == given else f" ({path})"
        raise ParameterError(f"{option} {text!r}{named} {what}; give a file name, e.g. {option} out"
                             f"{default_suffix or '.csv'}")
    if plot:
        formats = _plot_formats()
        if path.suffix[1:].lower() not in formats:
            raise ParameterError(f"{option} {text!r}: unknown plot format {path.suffix!r}; "
                                 f"valid suffixes are {', '.join('.' + f for f in formats)}")
    folder = path.parent
    if not folder.is_dir():
        what = "is a file, not a directory" if folder.exists() else "does not exist"
        raise ParameterError(f"{option} {text!r}: the directory {str(folder)!r} {what}")
    try:  # the only test that also holds for root, read-only mounts and immutable directories
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".casadi-tyre-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ParameterError(f"{option} {text!r}: cannot write in the directory {str(folder)!r} "
                             f"({exc.strerror})") from None
    return path


def _check_outputs(args: argparse.Namespace) -> None:
    """Replace every output option's text by the Path it will write; fail before any work."""
    for dest, (option, suffix, plot) in OUTPUTS.items():
        if getattr(args, dest, None) is not None:
            setattr(args, dest, _check_output(option, getattr(args, dest), suffix, plot))


def _write_all(jobs: Sequence[tuple[Path, Callable[[Path], Any]]]) -> None:
    """Run each ``write(temporary path)`` into a temporary file beside its target, then move them all
    into place: an error or Ctrl-C leaves no partial file."""
    temps: list[tuple[Path, Path]] = []
    try:
        for target, write in jobs:
            temp = target.with_name(f".{target.name}.{os.getpid()}.tmp{target.suffix}")
            temps.append((temp, target))
            write(temp)
        for temp, target in temps:
            os.replace(temp, target)
    finally:
        for temp, _ in temps:
            temp.unlink(missing_ok=True)


def cmd_modes(args: argparse.Namespace) -> None:
    params = _parameters(args)
    basis = ModalBasis(params, args.sidewall, _modes(args), not args.no_breathing)
    listed = basis.modes
    if basis.radial_problem:  # listing is fine; solving with this selection is an error
        print(f"casadi-tyre: warning: {basis.radial_problem}", file=sys.stderr)
    rows = [
        {"n": m.n, "name": m.label, "group": m.group, "frequency_hz": m.frequency_hz,
         "damping_ratio": params.beta * m.omega / 2}
        for m in listed
    ]
    lines = [f"Ring modes: parameter set {params.source}, {args.sidewall} sidewall, n = 0..{params.n_max}",
             f"{'n':>4} {'mode':<11} {'frequency (Hz)':>15} {'damping ratio':>14}"]
    lines += [f"{r['n']:>4} {r['name']:<11} {r['frequency_hz']:>15.2f} {r['damping_ratio']:>14.4f}" for r in rows]
    kept = "complete model" if args.f_cut is None else f"f_cut = {args.f_cut:g} Hz"
    lines.append(f"{kept}: keeps {len(listed)} (n, group) modes = {basis.n_modes} basis modes "
                 f"(cos/sin pairs counted twice) of {4 * params.n_max + 2}")
    lines.append("(in (n, group) mode lists: breathing = (0, 'tangential'), extensional = group 'tangential')")
    if args.plot:
        from .plotting import plot_modes

        _write_all([(args.plot, lambda tmp: plot_modes(basis, tmp))])
        lines.append(f"plot written to {args.plot}")
    _emit(args, {"parameters": params.to_dict(), "modes": rows}, "\n".join(lines))


def _modes(args: argparse.Namespace):
    return args.f_cut if args.f_cut is not None else "complete"


def _defaults() -> dict[str, str]:
    """Help texts of the options whose default or range comes from the default parameter set."""
    from .ring import ring_modes

    p = load_parameters(DEFAULT_SET)
    f1 = next(m.frequency_hz for m in ring_modes(p, "linear") if m.key == (1, "radial"))
    lowest = min(m.frequency_hz for m in ring_modes(p, "linear"))
    return {
        "mu": f"Coulomb friction coefficient, valid range [0, 5] (default: the parameter set's mu, "
              f"{p.mu:g} for {DEFAULT_SET})",
        "deflection": f"road deflection in m, from 0 (first touch of the inflated tyre) to half the rim-to-belt gap "
                      f"(R - R_w)/2 = {0.5 * (p.R - p.R_w):.4g} m for {DEFAULT_SET}",
        "f_cut": f"reduced model: keep the ring modes (radial and extensional) at or below HZ; it must keep the "
                 f"radial n = 1 mode to carry a load ({f1:.1f} Hz for {DEFAULT_SET}, linear sidewall; the lowest mode "
                 f"is {lowest:.1f} Hz) (default: the complete model, every mode up to n_max = n_nodes/4)",
    }


def _add_modes(p: argparse.ArgumentParser, helps: dict[str, str]) -> None:
    group = p.add_mutually_exclusive_group()
    group.add_argument("--complete", action="store_true", help="keep every mode up to n_max (default)")
    group.add_argument("--f-cut", type=float, default=None, metavar="HZ", help=helps["f_cut"])
    p.add_argument("--no-breathing", action="store_true",
                   help="strict frequency cut-off: drop the breathing mode (n = 0, 610 Hz for the default set) "
                        "when it lies above --f-cut (default: a cut-off keeps breathing, as the paper's reduced models)")


def _add_correction(p: argparse.ArgumentParser) -> None:
    p.add_argument("--static-correction", action="store_true",
                   help="reduced model (--f-cut) with the quasi-static response of the cut modes (residual "
                        "flexibility on the contact window); statics, and transients with the linear sidewall (stepper); "
                        "an error on the complete model")


def _tyre(args: argparse.Namespace):
    from .simulation import Tyre

    return Tyre(_parameters(args), args.sidewall, _modes(args), keep_breathing=not args.no_breathing,
                static_correction=args.static_correction, kinematics=getattr(args, "kinematics", "linear"))


def _finish(args: argparse.Namespace, result, plot: str, csv_what: str, lines: list[str]) -> None:
    """Write the optional CSV and plot of a result, then print text or JSON."""
    jobs = []
    if args.csv:
        jobs.append((args.csv, result.to_csv))
        lines.append(f"{csv_what} written to {args.csv}")
    if args.plot:
        from . import plotting

        jobs.append((args.plot, lambda tmp: getattr(plotting, plot)(result, tmp)))
        lines.append(f"plot written to {args.plot}")
    _write_all(jobs)
    _emit(args, result.to_dict(), "\n".join(lines))


def cmd_static(args: argparse.Namespace) -> None:
    names = None
    if args.sensitivities is not None:  # checked before any solving
        from .identification.sensitivity import check_model_for_sensitivities, check_parameters

        names = check_parameters(args.sensitivities)
    tyre = _tyre(args)
    if names is not None:
        check_model_for_sensitivities(tyre.model, tyre.params.mu if args.mu is None else args.mu)
    result = tyre.solve_static(args.deflection, mu=args.mu, increments=args.increments, verbose=args.verbose,
                               progress=_progress(args), sensitivities=names, method=args.method, load=args.load)
    s = result.solver
    found = "" if args.load is None else f" (found for F_z = {args.load:g} N in {s.extra['deflection_solves']} solves)"
    lines = [
        f"Static contact: {args.sidewall} sidewall, {result.kinematics} kinematics, "
        f"d = {1e3 * result.deflection_m:.2f} mm{found}, mu = {result.mu:g}, "
        f"modes: {result.modes} ({tyre.model.basis.n_modes} basis modes), parameter set {tyre.params.source}",
        f"  inflation growth u_r0     {1e3 * result.inflation.u_r0:10.4f} mm",
        f"  vertical load F_z         {result.vertical_load_N:10.1f} N",
        f"  horizontal force F_x      {result.horizontal_force_N:10.3g} N",
        f"  contact length            {1e3 * result.contact_length_m:10.2f} mm "
        f"({int(result.contact.in_contact.sum())} elements)",
        f"  peak vertical pressure    {1e-3 * result.peak_pressure_vertical_Pa:10.1f} kPa",
        f"  peak |horizontal| press.  {1e-3 * result.peak_pressure_horizontal_Pa:10.2f} kPa",
        f"  wheel force Y             {result.wheel_force_N[1]:10.1f} N (balance against the contact forces "
        f"{result.force_balance_N[1]:+.3g} N{', static correction' if result.static_correction else ''})",
        f"  solver: {'Newton' if s.method == 'newton' else 'IPOPT'} {s.status}, {s.iterations} iterations in "
        f"{s.nlp_solves} NLP solve(s), {s.increments} increment(s), {s.time_s:.3f} s" if s.nlp_solves else
        f"  solver: exact friction path {s.status}, {s.extra.get('events', 0)} events at "
        f"{s.increments} breakpoint(s), {s.extra.get('steps', 0)} steps, {s.iterations} Newton iterations, "
        f"{s.time_s:.3f} s" if s.method == "newton-path" else
        f"  solver: none needed ({s.status}: no tread tip reaches the road, the inflated state is the "
        f"equilibrium), {s.time_s:.3f} s",
    ]
    if result.sensitivities is not None:
        sens = result.sensitivities
        lines.append("  exact sensitivities (all outputs in --json):")
        lines.append(f"    {'parameter':<10} {'d F_z / d p':>14} {'d peak p_y / d p':>18} {'elasticity of F_z':>18}")
        for n in sens.parameters:
            value = tyre.params[n] if n != "deflection" else result.deflection_m
            dF = sens['vertical_load_N'][n]
            el = value * dF / result.vertical_load_N if result.vertical_load_N else 0.0
            lines.append(f"    {n:<10} {dF:>14.6g} {sens['peak_pressure_vertical_Pa'][n]:>18.6g} {el:>18.4g}")
        lines += [f"  warning: {w}" for w in sens.warnings]
    _finish(args, result, "plot_static", "contact distribution", lines)


def cmd_fit(args: argparse.Namespace) -> None:
    from .identification.fit import check_fit_names, fit, plot_fit, read_data

    data = read_data(args.data)
    names = check_fit_names(args.fit, data, args.sidewall)  # before any solving
    start = _parameters(args)
    result = fit(data, start, names, args.sidewall, max_iter=args.max_iter)
    base = args.params if args.params in available_sets() else str(Path(args.params).expanduser().resolve())
    text = result.to_toml(base, load_parameters(args.params))
    jobs = [(args.out, lambda tmp: tmp.write_text(text, encoding="utf-8"))]
    lines = [result.report(), f"parameter file written to {args.out} (use --params {args.out})"]
    if args.plot:
        jobs.append((args.plot, lambda tmp: plot_fit(result, tmp)))
        lines.append(f"plot written to {args.plot}")
    _write_all(jobs)
    _emit(args, {**result.to_dict(), "out": str(args.out)}, "\n".join(lines))


def cmd_import_tir(args: argparse.Namespace) -> None:
    from .io.tir import import_tir, read_tir

    read_tir(args.tir)  # a malformed file fails before any solving
    names = None
    if args.fit:
        from .identification.fit import check_fit_names

        names = check_fit_names(args.fit, None, args.sidewall)
    overrides = dict(parse_assignment(a) for a in args.overrides)
    base = args.params if args.params in available_sets() else str(Path(args.params).expanduser().resolve())
    params, text, result, mapping = import_tir(args.tir, base, args.sidewall, names, overrides)
    _write_all([(args.out, lambda tmp: tmp.write_text(text, encoding="utf-8"))])
    lines = [f"Imported {args.tir} ({args.sidewall} sidewall):"]
    lines += [f"  {n:<10} = {params[n]:.6g}  ({why})" for n, why in mapping.provenance.items()]
    lines += [f"  note: {n}" for n in mapping.notes]
    if result is not None:
        lines.append(result.report())
    lines.append(f"parameter file written to {args.out} (use --params {args.out})")
    data = {"parameters": params.to_dict(), "provenance": mapping.provenance, "notes": mapping.notes,
            "fit": result.to_dict() if result is not None else None, "out": str(args.out)}
    _emit(args, data, "\n".join(lines))


def cmd_transient(args: argparse.Namespace) -> None:
    tyre = _tyre(args)
    result = tyre.run_transient(args.deflection, args.ramp_time, args.hold_time, mu=args.mu,
                                compile=not args.no_compile, method=args.solver,
                                progress=_progress(args))
    s, f = result.solver, result.final
    ev = result.events
    lines = [
        f"Transient: {args.sidewall} sidewall, d = {1e3 * args.deflection:.2f} mm, ramp {args.ramp_time:g} s, "
        f"hold {args.hold_time:g} s, mu = {result.mu:g}, modes: {f.modes} ({tyre.model.basis.n_modes} basis modes)",
        f"  final vertical load       {f.vertical_load_N:10.1f} N",
        f"  contact length            {1e3 * f.contact_length_m:10.2f} mm ({int(f.contact.in_contact.sum())} elements)",
        f"  peak vertical pressure    {1e-3 * f.peak_pressure_vertical_Pa:10.1f} kPa",
        f"  settled ({result.settling['criterion']}): {result.settling['value']:.2e}"
        f" -> {'yes' if result.settling['settled'] else 'NO'}",
        f"  events: {', '.join(f'{k} {v}' for k, v in ev.items())}",
        f"  integrator: {s.extra['method']} ({s.extra['plugin']}), "
        f"{s.extra['steps'] if s.extra['steps'] is not None else 'n/a (compiled)'} steps, {s.time_s:.2f} s wall, "
        f"compiled {s.extra['compiled']} (compile {s.extra['compile_time_s']:.1f} s"
        f"{', cached' if s.extra.get('compile_cached') else ''})",
    ]
    _finish(args, result, "plot_transient", "history", lines)


def cmd_rolling(args: argparse.Namespace) -> None:
    from .simulation import Tyre

    tyre = Tyre(_parameters(args), args.sidewall, _modes(args))
    extra = {} if args.steady else {"duration": args.duration, "cleat": args.cleat}
    if args.steady and (args.duration is not None or args.cleat is not None):
        raise ParameterError("--duration and --cleat belong to transient rolling; drop --steady")
    r = tyre.run_rolling(args.deflection, args.speed, slip=args.slip, torque=args.torque, mu=args.mu,
                         load=args.load, steady=args.steady, refine=args.refine, **extra)
    s, pw = r.solver, r.power_W
    if not args.steady:
        h = r.history
        lines = [f"Transient rolling: d = {1e3 * r.deflection_m:.2f} mm, V = {r.speed_m_s:g} m/s, slip K = "
                 f"{r.slip_ratio:g}{', cleat %g x %g m' % tuple(args.cleat) if args.cleat else ''}, "
                 f"{h['t_s'][-1]:.4g} s, {s['steps']} steps: {s['status']}",
                 f"  at the end: F_z {r.vertical_load_N:.1f} N, F_x {r.longitudinal_force_N:.2f} N, "
                 f"M {r.wheel_torque_Nm:.2f} N*m",
                 f"  F_z range [{h['vertical_load_N'].min():.1f}, {h['vertical_load_N'].max():.1f}] N, F_x range "
                 f"[{h['longitudinal_force_N'].min():.1f}, {h['longitudinal_force_N'].max():.1f}] N",
                 f"  solver: {s['method']}, {s['iterations']} iterations, {s['time_s']:.2f} s"]
        return _emit(args, r.to_dict(), "\n".join(lines))
    how = f"slip K = {r.slip_ratio:g}" if args.slip is not None else (
        f"torque {args.torque:g} N*m" if args.torque is not None else "free rolling")
    lines = [
        f"Steady rolling: {args.sidewall} sidewall, d = {1e3 * r.deflection_m:.2f} mm, V = {r.speed_m_s:g} m/s, {how}, "
        f"mu = {r.mu:g}, modes: {r.modes} ({tyre.model.basis.n_modes} basis modes)",
        f"  vertical load F_z         {r.vertical_load_N:10.1f} N",
        f"  longitudinal force F_x    {r.longitudinal_force_N:10.2f} N",
        f"  drive torque M            {r.wheel_torque_Nm:10.2f} N*m",
        f"  spin Omega                {r.spin_rad_s:10.4f} rad/s (slip ratio K = {r.slip_ratio:.5g})",
        f"  effective rolling radius  {1e3 * r.effective_rolling_radius_m:10.3f} mm",
        *([f"  rolling resistance F_r    {r.rolling_resistance_N:10.2f} N "
           f"(coefficient {r.rolling_resistance_N / r.vertical_load_N:.4f})"] if r.free_rolling else []),
        f"  contact length            {1e3 * r.contact_length_m:10.2f} mm "
        f"({int(r.in_contact.sum())} window points, {int((r.state == 'slip').sum())} sliding)",
        f"  power in {pw['input']:.1f} W, dissipated {pw['dissipation']:.1f} W (balance {pw['balance_error']:+.2f} W)",
        f"  solver: {s['method']}, {s['status']}, {s['iterations']} iterations, {s['window_points']} window points, "
        f"{s['time_s']:.2f} s",
    ]
    _emit(args, r.to_dict(), "\n".join(lines))


def _set_description(name: str) -> str:
    """The first comment line of a shipped set, without its leading '#'."""
    from importlib import resources

    text = resources.files("casadi_tyre.data").joinpath(f"{name}.toml").read_text(encoding="utf-8")
    first = next((line for line in text.splitlines() if line.startswith("#")), "")
    return first.lstrip("# ").strip()


def cmd_params(args: argparse.Namespace) -> None:
    if args.list:
        sets = [{"name": n, "description": _set_description(n)} for n in available_sets()]
        text = "\n".join(["Shipped parameter sets (use with --params NAME or base = \"NAME\"):"]
                         + [f"  {s['name']:<{max(len(t['name']) for t in sets)}}  {s['description']}" for s in sets])
        _emit(args, {"sets": sets}, text)
        return
    params = _parameters(args)
    rows = params.describe()
    lines = [f"Parameter set {params.source} (SI units)",
             f"{'name':<10} {'value':>12}  {'unit':<8} {'valid range':<16} meaning"]
    lines += [f"{r['name']:<10} {r['value']:>12.6g}  {r['unit']:<8} "
              f"{r['range'].removesuffix(r['unit']).strip():<16} {r['meaning']}" for r in rows]
    lines.append(f"{RELATIONS}.")
    if args.toml:
        _write_all([(args.toml, lambda tmp: tmp.write_text(params.to_toml(), encoding="utf-8"))])
        lines.append(f"parameter file written to {args.toml} (edit it, then use --params {args.toml})")
    schema = {r["name"]: {k: r[k] for k in ("unit", "range", "low", "high", "low_open", "meaning")} for r in rows}
    for name, spec in SCHEMA.items():
        schema[name]["integer"] = spec.integer
    _emit(args, {"source": params.source, "parameters": params.to_dict(), "schema": schema,
                 "relations": RELATIONS}, "\n".join(lines))


def cmd_sweep(args: argparse.Namespace) -> None:
    from .sweeps import check_out, load_spec, sweep

    spec = load_spec(args.spec)  # the whole spec is checked before any case runs
    out = check_out(args.out)
    summary: dict[str, Any] = {}
    try:  # SIGTERM stops like Ctrl-C: the cluster shuts down, finished parts stay
        sweep(spec, out, scheduler=args.scheduler, workers=args.workers, resume=args.resume,
              progress=_progress(args), summary=summary, _signals=(signal.SIGTERM,))
    except KeyboardInterrupt:
        from .sweeps.engine import parts_dir

        print(f"{PROG}: sweep stopped; finished cases are kept in {parts_dir(out)} "
              f"(run again with --resume to continue)", file=sys.stderr)
        raise
    dims = " x ".join(f"{d.name} {len(d)}" for d in spec.dims) or "one case"
    lines = [f"Sweep {spec.source}: {spec.analysis}, {summary['cases']} cases ({dims}), base {spec.base}",
             f"  solved {summary['solved']}, failed or rejected {summary['failed']}"
             + (f", {summary['skipped']} already stored (resumed)" if summary["skipped"] else ""),
             f"  {summary['wall_s']:.2f} s on {summary['engine'] or 'nothing to run'}: "
             f"{summary['cases_per_s']:.2f} cases/s",
             f"  results written to {out}"]
    if summary["statuses"]:
        lines.insert(2, "  statuses: " + ", ".join(f"{k} {v}" for k, v in sorted(summary["statuses"].items())))
    _emit(args, summary, "\n".join(lines))


def cmd_bench(args: argparse.Namespace) -> None:
    from . import bench

    data = bench.load(args.json_file)
    text = bench.report(data)
    lines, jobs = [text], []
    if args.markdown:
        jobs.append((args.markdown, lambda tmp: tmp.write_text(text)))
        lines.append(f"markdown written to {args.markdown}")
    if args.plot:
        jobs.append((args.plot, lambda tmp: bench.plot(data, tmp)))
        lines.append(f"plot written to {args.plot}")
    _write_all(jobs)
    print("\n".join(lines))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="2-D tyre-road contact model (modal ring belt, sidewall, viscoelastic tread, Coulomb friction).",
        epilog="exit status: 0 done, 2 bad input or solver failure, 130 interrupted (Ctrl-C), 1 internal error",
    )
    helps = _defaults()
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    p = sub.add_parser("modes", help="ring mode frequencies and damping", description="List the ring modes.")
    _common(p)
    _add_modes(p, helps)
    p.add_argument("--plot", metavar="FILE", help="draw the first radial modes and breathing "
                   "(format by suffix, default .png)")
    p.set_defaults(func=cmd_modes)

    p = sub.add_parser("static", help="static contact equilibrium (Newton or IPOPT)",
                       description="Solve the static contact equilibrium at a road deflection or a vertical load.")
    _common(p)
    axle = p.add_mutually_exclusive_group(required=True)
    axle.add_argument("--deflection", type=float, metavar="D", help=helps["deflection"])
    axle.add_argument("--load", type=float, metavar="F", help="vertical load in N, > 0 (the deflection is found)")
    p.add_argument("--mu", type=float, default=None, help=helps["mu"])
    _add_modes(p, helps)
    p.add_argument("--increments", type=int, default=None, metavar="K",
                   help="uniform IPOPT load increments of the frictional path, valid range [1, 1000] "
                        "(default: the exact event-driven path where it applies, flat road and linear "
                        "kinematics without the static correction; else one per 2.5 mm, 12 at 30 mm)")
    p.add_argument("--method", choices=("auto", "newton", "ipopt"), default="auto",
                   help="static solver: newton (structured semismooth Newton at mu = 0, the exact friction path "
                        "at mu > 0; flat road only), ipopt (the NLP), auto (default: Newton where it applies, "
                        "IPOPT elsewhere and if Newton fails)")
    p.add_argument("--csv", metavar="FILE", help="write the contact pressure distribution as CSV")
    p.add_argument("--plot", metavar="FILE", help="plot pressures and the deformed belt "
                   "(format by suffix, default .png)")
    p.add_argument("--verbose", type=int, default=0, choices=(0, 1, 2),
                   help="0 silent (default), 1 fixed-point iterations (on stderr), 2 IPOPT's output too (on stdout)")
    p.add_argument("--kinematics", choices=KINEMATICS, default="linear",
                   help="belt kinematics: linear (MODEL.md, default) or nonlinear (geometrically exact strains, "
                        "follower pressure, exact tread normal; docs/MODEL.md section 10)")
    p.add_argument("--sensitivities", metavar="P,k_r,...", default=None,
                   help="exact derivatives of the results (load, pressures, belt, wheel force) with respect to these "
                        "parameters (schema names and 'deflection'; mu = 0 and the complete model only)")
    _add_correction(p)
    p.set_defaults(func=cmd_static)

    p = sub.add_parser("fit", help="fit parameters to static measurements (load vs deflection CSV)",
                       description="Bounded least-squares fit (Levenberg-Marquardt, exact Jacobian) of parameters to "
                                   "a CSV with columns deflection_m, vertical_load_N [, contact_length_m, "
                                   "inflation_pressure_Pa]; writes a parameter file (base = the starting set).")
    _common(p)
    p.add_argument("data", metavar="DATA.csv", help="measurements (header row; SI units)")
    p.add_argument("--fit", required=True, metavar="k_r,E,...", help="parameters to fit (comma-separated)")
    p.add_argument("--out", required=True, metavar="FILE", help="parameter file to write (default suffix .toml)")
    p.add_argument("--plot", metavar="FILE", help="plot data against the fitted model (format by suffix)")
    p.add_argument("--max-iter", type=int, default=50, metavar="N", help="Levenberg-Marquardt iterations (default 50)")
    p.set_defaults(func=cmd_fit)

    p = sub.add_parser("import-tir", help="import a TeimOrbit .tir file (dimensions, vertical stiffness) as a set",
                       description="Read a .tir file, map its dimensions and inflation pressure, fit the structural "
                                   "parameters to its vertical stiffness curve (and PFZ1 pressure effect).")
    _common(p)
    p.add_argument("tir", metavar="FILE.tir", help="TeimOrbit tyre property file")
    p.add_argument("--out", required=True, metavar="FILE", help="parameter file to write (default suffix .toml)")
    p.add_argument("--fit", default=None, metavar="k_r,E,...",
                   help="parameters to fit to the curve (default: k_r,E linear; l_string,E string)")
    p.set_defaults(func=cmd_import_tir)

    p = sub.add_parser("transient", help="transient load case with event-driven contact switching",
                       description="Inflate, ramp the road to the deflection, hold; integrate with contact events.")
    _common(p)
    p.add_argument("--deflection", type=float, required=True, metavar="D", help=helps["deflection"])
    p.add_argument("--ramp-time", type=float, default=0.05, metavar="T",
                   help="ramp duration in s, valid range (0, 100] (default 0.05)")
    p.add_argument("--hold-time", type=float, default=0.15, metavar="T",
                   help="hold duration in s, valid range [0, 100] (default 0.15)")
    p.add_argument("--mu", type=float, default=None, help=helps["mu"])
    _add_modes(p, helps)
    p.add_argument("--solver", choices=("auto", "integrator", "stepper", "timestep"), default="auto",
                   help="CasADi integrator with events, the exponential event stepper (auto: by stiffness), "
                        "or the time-stepped numpy reference (the paper's algorithm) (default auto)")
    p.add_argument("--no-compile", action="store_true", help="run on CasADi's virtual machine (no C compiler)")
    _add_correction(p)
    p.add_argument("--csv", metavar="FILE", help="write the load and participation history as CSV")
    p.add_argument("--plot", metavar="FILE", help="plot load, participation history and final pressures "
                   "(format by suffix, default .png)")
    p.set_defaults(func=cmd_transient)

    p = sub.add_parser("rolling", help="rolling on a flat track: slip, longitudinal force, rolling resistance",
                       description="Roll the tyre at a fixed axle deflection on a road moving at --speed; "
                                   "impose the slip ratio or the drive torque (neither: free rolling).")
    _common(p)
    axle = p.add_mutually_exclusive_group(required=True)
    axle.add_argument("--deflection", type=float, metavar="D", help=helps["deflection"])
    axle.add_argument("--load", type=float, metavar="F", help="vertical load in N (the deflection is found), > 0")
    p.add_argument("--speed", type=float, required=True, metavar="V", help="road speed in m/s, valid range (0, 100]")
    drive = p.add_mutually_exclusive_group()
    drive.add_argument("--slip", type=float, default=None, metavar="K",
                       help="slip ratio K = (Omega R_e - V)/V, valid range (-1, 1]; K > 0 drives")
    drive.add_argument("--torque", type=float, default=None, metavar="M", help="drive torque in N*m (spin direction)")
    p.add_argument("--steady", action="store_true", help="solve the steady state directly (default: march in time)")
    p.add_argument("--duration", type=float, default=None, metavar="T", help="transient: simulated time in s")
    p.add_argument("--cleat", type=float, nargs=2, default=None, metavar=("H", "L"),
                   help="transient: a rounded cleat of height H and length L (m) on the road")
    p.add_argument("--mu", type=float, default=None, help="friction coefficient, valid range (0, 5] (default: the set's)")
    p.add_argument("--refine", type=int, default=4, metavar="N",
                   help="tread points per node spacing, valid range [1, 64] (default 4)")
    _add_modes(p, helps)
    p.set_defaults(func=cmd_rolling)

    p = sub.add_parser("params", help="show a parameter set with units, valid ranges and meaning",
                       description="Print a parameter set as a table (or JSON), or write it as a TOML file to edit.")
    p.add_argument("params", nargs="?", default=DEFAULT_SET, metavar="NAME|PATH",
                   help=f"a shipped set or a TOML file (default {DEFAULT_SET})")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="overrides",
                   help="override one parameter in SI units; repeatable")
    p.add_argument("--toml", metavar="FILE", help="also write the set as a commented TOML file (for --params FILE)")
    p.add_argument("--list", action="store_true", help="list the shipped parameter sets")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.set_defaults(func=cmd_params)

    p = sub.add_parser("sweep", help="parameter sweep on dask.distributed into a netCDF dataset (resumable)",
                       description="Run the cases of a sweep spec (TOML: base set, analysis, [fixed], [sweep] "
                                   "dimensions as lists, {start, stop, num} ranges or a [sweep.lhs] Latin "
                                   "hypercube) and write one xarray dataset as netCDF.")
    p.add_argument("spec", metavar="SPEC.toml", help="the sweep spec (see README, section Sweeps)")
    p.add_argument("--out", required=True, metavar="RESULTS.nc", help="netCDF file to write; finished cases "
                   "stream to RESULTS.nc.parts/ until the end")
    engine = p.add_mutually_exclusive_group()
    engine.add_argument("--scheduler", metavar="ADDRESS", help="a running dask scheduler, tcp://HOST:PORT")
    engine.add_argument("--workers", type=int, default=None, metavar="N",
                        help="workers of the embedded dask LocalCluster, integers >= 1 (default: one per core); "
                             "0 solves in this process without dask")
    p.add_argument("--resume", action="store_true", help="continue a stopped sweep: skip the cases already stored")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object (no progress)")
    p.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("bench", help="report of a benchmark run (markdown table, ratios, scaling plot)",
                       description="Turn the pytest-benchmark JSON of benchmarks/test_suite.py into a report.")
    p.add_argument("json_file", metavar="JSON", help="output of pytest benchmarks/ --benchmark-json=JSON")
    p.add_argument("--markdown", metavar="FILE", help="also write the report to FILE")
    p.add_argument("--plot", metavar="FILE", help="plot cost against n_nodes (format by suffix, default .png)")
    p.set_defaults(func=cmd_bench)
    return parser


def _one_line(text: str) -> str:
    """A message on one line, without CasADi's source locations ("/path/file.cpp:123:")."""
    text = re.sub(r"\S+\.(?:cpp|hpp|cc|hh|c|h|py):\d+:?", "", str(text))
    return " ".join(text.split()) or "(no message)"


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Warnings (no compiler, cache rebuilt, ...) as one line each, like errors."""
    from . import progress

    progress.close_all()
    print(f"{PROG}: warning: {_one_line(message)}", file=sys.stderr)


def _fail(message: str, status: int) -> int:
    from . import progress

    progress.close_all()  # a bar left open by the failure ends its line first
    print(f"{PROG}: {message}", file=sys.stderr)
    return status


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; return the exit status (see :data:`EXIT_ERROR` and friends)."""
    debug = os.environ.get(DEBUG_ENV, "") not in ("", "0")
    interrupted = []

    def on_sigint(signum, frame):  # remember it: CasADi may turn the KeyboardInterrupt into an error
        interrupted.append(True)
        signal.default_int_handler(signum, frame)

    previous = _install_sigint(on_sigint)
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            args = build_parser().parse_args(argv)  # exits with status 2 (0 for --help) by itself
            _check_outputs(args)
            args.func(args)
    except BrokenPipeError:  # output piped into `head` and closed early
        sys.stderr.close()
    except BaseException as exc:  # noqa: BLE001 - the one place that turns every failure into one line
        if isinstance(exc, KeyboardInterrupt) or interrupted:
            return _fail("interrupted", EXIT_INTERRUPTED)
        if isinstance(exc, SystemExit):
            raise
        if debug:
            traceback.print_exc()
        if isinstance(exc, CasadiTyreError):
            return _fail(f"error: {_one_line(exc)}", EXIT_ERROR)
        if isinstance(exc, OSError):
            where = f"{exc.filename}: " if exc.filename else ""
            return _fail(f"error: {where}{exc.strerror or _one_line(exc)}", EXIT_ERROR)
        if isinstance(exc, (RuntimeError, MemoryError)):  # CasADi reports its failures as RuntimeError
            return _fail(f"error: the numerical back end (CasADi) failed: {_one_line(exc)}", EXIT_ERROR)
        return _fail(f"internal error (a bug in casadi_tyre, please report it with the command line): "
                     f"{type(exc).__name__}: {_one_line(exc)}"
                     + ("" if debug else f"; set {DEBUG_ENV}=1 for the traceback"), EXIT_INTERNAL)
    finally:
        _install_sigint(previous)
    return 0


def _install_sigint(handler):
    """Install a SIGINT handler (main thread only); return the previous one."""
    import threading

    if handler is None or threading.current_thread() is not threading.main_thread():
        return None
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:  # started in the background: stay immune
        return None
    return signal.signal(signal.SIGINT, handler)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
