"""What every command of the command line shares: common options, parameters, output files, text or JSON."""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Callable, Sequence

from ..errors import ParameterError
from ..parameters import DEFAULT_SET, Parameters, load_parameters, parse_assignment
from ..ring import SIDEWALLS

PROG = "casadi-tyre"


def add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--params", default=DEFAULT_SET, metavar="NAME|PATH",
                        help=f"parameter set: a shipped name or a TOML file (default {DEFAULT_SET})")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="overrides",
                        help="override one parameter in SI units; repeatable, e.g. --set k_r=1.5e6")
    parser.add_argument("--sidewall", choices=SIDEWALLS, default="linear", help="sidewall model (default linear)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text (no progress)")
    parser.add_argument("--quiet", action="store_true", help="no progress bars on stderr")


def parameters_from(args: argparse.Namespace) -> Parameters:
    return load_parameters(args.params, dict(parse_assignment(a) for a in args.overrides))


def emit(args: argparse.Namespace, data: dict[str, Any], text: str) -> None:
    print(json.dumps(data, indent=2) if args.json else text)


def show_progress(args: argparse.Namespace) -> bool:
    return not (args.quiet or args.json)


# --- output files: checked before any solving, written atomically ---------------------------------
#: Options that name an output file: dest -> (option, default suffix, is a plot).
OUTPUTS = {"csv": ("--csv", None, False), "plot": ("--plot", ".png", True),
           "markdown": ("--markdown", None, False), "toml": ("--toml", ".toml", False),
           "out": ("--out", ".toml", False)}


def plot_formats() -> list[str]:
    from matplotlib.backend_bases import FigureCanvasBase

    return sorted(FigureCanvasBase.get_supported_filetypes())


def check_output(option: str, text: str, default_suffix: str | None, plot: bool) -> Path:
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
        formats = plot_formats()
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


def check_outputs(args: argparse.Namespace) -> None:
    """Replace every output option's text by the Path it will write; fail before any work."""
    for dest, (option, suffix, plot) in OUTPUTS.items():
        if getattr(args, dest, None) is not None:
            setattr(args, dest, check_output(option, getattr(args, dest), suffix, plot))


def write_all(jobs: Sequence[tuple[Path, Callable[[Path], Any]]]) -> None:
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


def modes_of(args: argparse.Namespace):
    return args.f_cut if args.f_cut is not None else "complete"


def option_helps() -> dict[str, str]:
    """Help texts of the options whose default or range comes from the default parameter set."""
    from ..ring import ring_modes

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


def add_modes(p: argparse.ArgumentParser, helps: dict[str, str]) -> None:
    group = p.add_mutually_exclusive_group()
    group.add_argument("--complete", action="store_true", help="keep every mode up to n_max (default)")
    group.add_argument("--f-cut", type=float, default=None, metavar="HZ", help=helps["f_cut"])
    p.add_argument("--no-breathing", action="store_true",
                   help="strict frequency cut-off: drop the breathing mode (n = 0, 610 Hz for the default set) "
                        "when it lies above --f-cut (default: a cut-off keeps breathing, as the paper's reduced models)")


def add_correction(p: argparse.ArgumentParser) -> None:
    p.add_argument("--static-correction", action="store_true",
                   help="reduced model (--f-cut) with the quasi-static response of the cut modes (residual "
                        "flexibility on the contact window); statics, and transients with the linear sidewall (stepper); "
                        "an error on the complete model")


def tyre_from(args: argparse.Namespace):
    from ..simulation import Tyre

    return Tyre(parameters_from(args), args.sidewall, modes_of(args), keep_breathing=not args.no_breathing,
                static_correction=args.static_correction, kinematics=getattr(args, "kinematics", "linear"))


def finish(args: argparse.Namespace, result, plot: str, csv_what: str, lines: list[str]) -> None:
    """Write the optional CSV and plot of a result, then print text or JSON."""
    jobs = []
    if args.csv:
        jobs.append((args.csv, result.to_csv))
        lines.append(f"{csv_what} written to {args.csv}")
    if args.plot:
        from .. import plotting

        jobs.append((args.plot, lambda tmp: getattr(plotting, plot)(result, tmp)))
        lines.append(f"plot written to {args.plot}")
    write_all(jobs)
    emit(args, result.to_dict(), "\n".join(lines))
