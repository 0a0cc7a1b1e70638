"""The ``casadi-tyre`` command line: human-readable output by default, ``--json`` for machines."""

from __future__ import annotations

import argparse
import json
import sys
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
    basis = ModalBasis(params, args.sidewall, "complete" if args.f_cut is None else args.f_cut)
    listed = basis.modes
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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="casadi-tyre",
        description="2-D tyre-road contact model (modal ring belt, sidewall, viscoelastic tread, Coulomb friction).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    p = sub.add_parser("modes", help="ring mode frequencies and damping", description="List the ring modes.")
    _common(p)
    p.add_argument("--f-cut", type=float, default=None, metavar="HZ", help="keep modes at or below this frequency")
    p.add_argument("--plot", metavar="FILE", help="draw the first radial modes and breathing (PNG)")
    p.set_defaults(func=cmd_modes)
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
