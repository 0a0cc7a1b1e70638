"""The ``casadi-tyre`` command line: human-readable output by default, ``--json`` for machines."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Sequence

from .errors import CasadiTyreError
from .parameters import DEFAULT_SET, Parameters, load_parameters, parse_assignment
from .ring import SIDEWALLS, ModalBasis


def _common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--params", default=DEFAULT_SET, metavar="NAME|PATH",
                        help=f"parameter set: a shipped name or a TOML file (default {DEFAULT_SET})")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="overrides",
                        help="override one parameter in SI units; repeatable, e.g. --set k_r=1.5e6")
    parser.add_argument("--sidewall", choices=SIDEWALLS, default="linear", help="sidewall model (default linear)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text")


def _parameters(args: argparse.Namespace) -> Parameters:
    return load_parameters(args.params, dict(parse_assignment(a) for a in args.overrides))


def _emit(args: argparse.Namespace, data: dict[str, Any], text: str) -> None:
    print(json.dumps(data, indent=2) if args.json else text)


def cmd_modes(args: argparse.Namespace) -> None:
    params = _parameters(args)
    basis = ModalBasis(params, args.sidewall, _modes(args))
    listed = basis.modes
    if basis.radial_problem:  # listing is fine; solving with this selection is an error
        print(f"casadi-tyre: warning: {basis.radial_problem}", file=sys.stderr)
    rows = [
        {"n": m.n, "group": m.group, "frequency_hz": m.frequency_hz, "damping_ratio": params.beta * m.omega / 2}
        for m in listed
    ]
    lines = [f"Ring modes: parameter set {params.source}, {args.sidewall} sidewall, n = 0..{params.n_max}",
             f"{'n':>4} {'group':<11} {'frequency (Hz)':>15} {'damping ratio':>14}"]
    lines += [f"{r['n']:>4} {r['group']:<11} {r['frequency_hz']:>15.2f} {r['damping_ratio']:>14.4f}" for r in rows]
    kept = "complete model" if args.f_cut is None else f"f_cut = {args.f_cut:g} Hz"
    lines.append(f"{kept}: keeps {len(listed)} (n, group) modes = {basis.n_modes} basis modes "
                 f"(cos/sin pairs counted twice) of {4 * params.n_max + 2}")
    if args.plot:
        from .plotting import plot_modes

        lines.append(f"plot written to {plot_modes(basis, args.plot)}")
    _emit(args, {"parameters": params.to_dict(), "modes": rows}, "\n".join(lines))


def _modes(args: argparse.Namespace):
    return args.f_cut if args.f_cut is not None else "complete"


def _add_modes(p: argparse.ArgumentParser) -> None:
    group = p.add_mutually_exclusive_group()
    group.add_argument("--complete", action="store_true", help="keep every mode up to n_max (default)")
    group.add_argument("--f-cut", type=float, default=None, metavar="HZ",
                       help="reduced model: keep modes at or below this frequency (both groups)")


def _finish(args: argparse.Namespace, result, plot: str, csv_what: str, lines: list[str]) -> None:
    """Write the optional CSV and plot of a result, then print text or JSON."""
    if args.csv:
        lines.append(f"{csv_what} written to {result.to_csv(args.csv)}")
    if args.plot:
        from . import plotting

        lines.append(f"plot written to {getattr(plotting, plot)(result, args.plot)}")
    _emit(args, result.to_dict(), "\n".join(lines))


def cmd_static(args: argparse.Namespace) -> None:
    from .simulation import Tyre

    tyre = Tyre(_parameters(args), args.sidewall, _modes(args))
    result = tyre.solve_static(args.deflection, mu=args.mu, increments=args.increments, verbose=args.verbose)
    s = result.solver
    lines = [
        f"Static contact: {args.sidewall} sidewall, d = {1e3 * result.deflection_m:.2f} mm, mu = {result.mu:g}, "
        f"modes: {result.modes} ({tyre.model.basis.n_modes} basis modes), parameter set {tyre.params.source}",
        f"  inflation growth u_r0     {1e3 * result.inflation.u_r0:10.4f} mm",
        f"  vertical load F_z         {result.vertical_load_N:10.1f} N",
        f"  horizontal force F_x      {result.horizontal_force_N:10.3g} N",
        f"  contact length            {1e3 * result.contact_length_m:10.2f} mm "
        f"({int(result.contact.in_contact.sum())} elements)",
        f"  peak vertical pressure    {1e-3 * result.peak_pressure_vertical_Pa:10.1f} kPa",
        f"  peak |horizontal| press.  {1e-3 * result.peak_pressure_horizontal_Pa:10.2f} kPa",
        f"  solver: IPOPT {s.status}, {s.iterations} iterations in {s.nlp_solves} NLP solve(s), "
        f"{s.increments} increment(s), {s.time_s:.3f} s",
    ]
    _finish(args, result, "plot_static", "contact distribution", lines)


def cmd_transient(args: argparse.Namespace) -> None:
    from .simulation import Tyre

    tyre = Tyre(_parameters(args), args.sidewall, _modes(args))
    result = tyre.run_transient(args.deflection, args.ramp_time, args.hold_time, mu=args.mu,
                                compile=not args.no_compile, method=args.solver,
                                progress=None if not args.json else False)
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


def cmd_bench(args: argparse.Namespace) -> None:
    from . import bench

    data = bench.load(args.json_file)
    text = bench.report(data)
    lines = [text]
    if args.markdown:
        Path(args.markdown).write_text(text)
        lines.append(f"markdown written to {args.markdown}")
    if args.plot:
        lines.append(f"plot written to {bench.plot(data, args.plot)}")
    print("\n".join(lines))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="casadi-tyre",
        description="2-D tyre-road contact model (modal ring belt, sidewall, viscoelastic tread, Coulomb friction).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    p = sub.add_parser("modes", help="ring mode frequencies and damping", description="List the ring modes.")
    _common(p)
    _add_modes(p)
    p.add_argument("--plot", metavar="FILE", help="draw the first radial modes and breathing (PNG)")
    p.set_defaults(func=cmd_modes)

    p = sub.add_parser("static", help="static contact equilibrium (IPOPT NLP)",
                       description="Solve the static contact equilibrium at a road deflection.")
    _common(p)
    p.add_argument("--deflection", type=float, required=True, metavar="D", help="road deflection in m (e.g. 0.03)")
    p.add_argument("--mu", type=float, default=None, help="friction coefficient (default: parameter set's mu)")
    _add_modes(p)
    p.add_argument("--increments", type=int, default=None, metavar="K",
                   help="load increments of the frictional path (default: one per 2.5 mm)")
    p.add_argument("--csv", metavar="FILE", help="write the contact pressure distribution as CSV")
    p.add_argument("--plot", metavar="FILE", help="plot pressures and the deformed belt (PNG)")
    p.add_argument("--verbose", type=int, default=0, choices=(0, 1, 2), help="0 silent, 1 progress, 2 IPOPT output")
    p.set_defaults(func=cmd_static)

    p = sub.add_parser("transient", help="transient load case with event-driven contact switching",
                       description="Inflate, ramp the road to the deflection, hold; integrate with contact events.")
    _common(p)
    p.add_argument("--deflection", type=float, required=True, metavar="D", help="target road deflection in m")
    p.add_argument("--ramp-time", type=float, default=0.05, metavar="T", help="ramp duration in s (default 0.05)")
    p.add_argument("--hold-time", type=float, default=0.15, metavar="T", help="hold duration in s (default 0.15)")
    p.add_argument("--mu", type=float, default=None, help="friction coefficient (default: parameter set's mu)")
    _add_modes(p)
    p.add_argument("--solver", choices=("auto", "integrator", "stepper", "timestep"), default="auto",
                   help="CasADi integrator with events, the exponential event stepper (auto: by stiffness), "
                        "or the time-stepped numpy reference (the paper's algorithm)")
    p.add_argument("--no-compile", action="store_true", help="run on CasADi's virtual machine (no C compiler)")
    p.add_argument("--csv", metavar="FILE", help="write the load and participation history as CSV")
    p.add_argument("--plot", metavar="FILE", help="plot load, participation history and final pressures (PNG)")
    p.set_defaults(func=cmd_transient)

    p = sub.add_parser("bench", help="report of a benchmark run (markdown table, ratios, scaling plot)",
                       description="Turn the pytest-benchmark JSON of benchmarks/test_suite.py into a report.")
    p.add_argument("json_file", metavar="JSON", help="output of pytest benchmarks/ --benchmark-json=JSON")
    p.add_argument("--markdown", metavar="FILE", help="also write the report to FILE")
    p.add_argument("--plot", metavar="FILE", help="plot cost against n_nodes (PNG)")
    p.set_defaults(func=cmd_bench)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        args.func(args)
    except CasadiTyreError as exc:
        print(f"casadi-tyre: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` and closed early
        sys.stderr.close()
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
