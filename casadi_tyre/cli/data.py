"""Commands on parameter data: ``params`` (show, write), ``fit`` (to measurements), ``import-tir``."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..parameters import DEFAULT_SET, RELATIONS, SCHEMA, available_sets, load_parameters, parse_assignment
from .common import add_common, emit, parameters_from, write_all


def cmd_fit(args: argparse.Namespace) -> None:
    from ..identification.fit import check_fit_names, fit, plot_fit, read_data

    data = read_data(args.data)
    names = check_fit_names(args.fit, data, args.sidewall)  # before any solving
    start = parameters_from(args)
    result = fit(data, start, names, args.sidewall, max_iter=args.max_iter)
    base = args.params if args.params in available_sets() else str(Path(args.params).expanduser().resolve())
    text = result.to_toml(base, load_parameters(args.params))
    jobs = [(args.out, lambda tmp: tmp.write_text(text, encoding="utf-8"))]
    lines = [result.report(), f"parameter file written to {args.out} (use --params {args.out})"]
    if args.plot:
        jobs.append((args.plot, lambda tmp: plot_fit(result, tmp)))
        lines.append(f"plot written to {args.plot}")
    write_all(jobs)
    emit(args, {**result.to_dict(), "out": str(args.out)}, "\n".join(lines))


def cmd_import_tir(args: argparse.Namespace) -> None:
    from ..io.tir import import_tir, read_tir

    read_tir(args.tir)  # a malformed file fails before any solving
    names = None
    if args.fit:
        from ..identification.fit import check_fit_names

        names = check_fit_names(args.fit, None, args.sidewall)
    overrides = dict(parse_assignment(a) for a in args.overrides)
    base = args.params if args.params in available_sets() else str(Path(args.params).expanduser().resolve())
    params, text, result, mapping = import_tir(args.tir, base, args.sidewall, names, overrides)
    write_all([(args.out, lambda tmp: tmp.write_text(text, encoding="utf-8"))])
    lines = [f"Imported {args.tir} ({args.sidewall} sidewall):"]
    lines += [f"  {n:<10} = {params[n]:.6g}  ({why})" for n, why in mapping.provenance.items()]
    lines += [f"  note: {n}" for n in mapping.notes]
    if result is not None:
        lines.append(result.report())
    lines.append(f"parameter file written to {args.out} (use --params {args.out})")
    data = {"parameters": params.to_dict(), "provenance": mapping.provenance, "notes": mapping.notes,
            "fit": result.to_dict() if result is not None else None, "out": str(args.out)}
    emit(args, data, "\n".join(lines))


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
        emit(args, {"sets": sets}, text)
        return
    params = parameters_from(args)
    rows = params.describe()
    lines = [f"Parameter set {params.source} (SI units)",
             f"{'name':<10} {'value':>12}  {'unit':<8} {'valid range':<16} meaning"]
    lines += [f"{r['name']:<10} {r['value']:>12.6g}  {r['unit']:<8} "
              f"{r['range'].removesuffix(r['unit']).strip():<16} {r['meaning']}" for r in rows]
    lines.append(f"{RELATIONS}.")
    if args.toml:
        write_all([(args.toml, lambda tmp: tmp.write_text(params.to_toml(), encoding="utf-8"))])
        lines.append(f"parameter file written to {args.toml} (edit it, then use --params {args.toml})")
    schema = {r["name"]: {k: r[k] for k in ("unit", "range", "low", "high", "low_open", "meaning")} for r in rows}
    for name, spec in SCHEMA.items():
        schema[name]["integer"] = spec.integer
    emit(args, {"source": params.source, "parameters": params.to_dict(), "schema": schema,
                 "relations": RELATIONS}, "\n".join(lines))


def register(sub, helps: dict[str, str]) -> None:
    """Add this module's commands to the subparsers ``sub``."""
    p = sub.add_parser("fit", help="fit parameters to static measurements (load vs deflection CSV)",
                       description="Bounded least-squares fit (Levenberg-Marquardt, exact Jacobian) of parameters to "
                                   "a CSV with columns deflection_m, vertical_load_N [, contact_length_m, "
                                   "inflation_pressure_Pa]; writes a parameter file (base = the starting set).")
    add_common(p)
    p.add_argument("data", metavar="DATA.csv", help="measurements (header row; SI units)")
    p.add_argument("--fit", required=True, metavar="k_r,E,...", help="parameters to fit (comma-separated)")
    p.add_argument("--out", required=True, metavar="FILE", help="parameter file to write (default suffix .toml)")
    p.add_argument("--plot", metavar="FILE", help="plot data against the fitted model (format by suffix)")
    p.add_argument("--max-iter", type=int, default=50, metavar="N", help="Levenberg-Marquardt iterations (default 50)")
    p.set_defaults(func=cmd_fit)

    p = sub.add_parser("import-tir", help="import a TeimOrbit .tir file (dimensions, vertical stiffness) as a set",
                       description="Read a .tir file, map its dimensions and inflation pressure, fit the structural "
                                   "parameters to its vertical stiffness curve (and PFZ1 pressure effect).")
    add_common(p)
    p.add_argument("tir", metavar="FILE.tir", help="TeimOrbit tyre property file")
    p.add_argument("--out", required=True, metavar="FILE", help="parameter file to write (default suffix .toml)")
    p.add_argument("--fit", default=None, metavar="k_r,E,...",
                   help="parameters to fit to the curve (default: k_r,E linear; l_string,E string)")
    p.set_defaults(func=cmd_import_tir)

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
