"""The ``casadi-tyre`` command line: human-readable output by default, ``--json`` for machines.

Each room of the library has its commands in a module of its own (``solve``, ``data``, ``runs``);
this module builds the parser from them and turns every failure into one line and an exit status."""

from __future__ import annotations

import argparse
import os
import re
import signal
import sys
import traceback
import warnings
from typing import Sequence

from .. import progress
from ..errors import CasadiTyreError
from . import data, runs, solve
from .common import PROG, check_outputs, option_helps

#: Exit statuses (README): 0 done, 1 internal error (a bug), 2 bad input or solver failure, 130 Ctrl-C.
EXIT_INTERNAL, EXIT_ERROR, EXIT_INTERRUPTED = 1, 2, 130
DEBUG_ENV = "CASADI_TYRE_DEBUG"  # set to 1: print the traceback of every error too


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="2-D tyre-road contact model (modal ring belt, sidewall, viscoelastic tread, Coulomb friction).",
        epilog="exit status: 0 done, 2 bad input or solver failure, 130 interrupted (Ctrl-C), 1 internal error",
    )
    helps = option_helps()
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for room in (solve, data, runs):
        room.register(sub, helps)
    return parser


def _one_line(text: str) -> str:
    """A message on one line, without CasADi's source locations ("/path/file.cpp:123:")."""
    text = re.sub(r"\S+\.(?:cpp|hpp|cc|hh|c|h|py):\d+:?", "", str(text))
    return " ".join(text.split()) or "(no message)"


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Warnings (no compiler, cache rebuilt, ...) as one line each, like errors."""
    progress.close_all()
    print(f"{PROG}: warning: {_one_line(message)}", file=sys.stderr)


def _fail(message: str, status: int) -> int:
    progress.close_all()  # a bar left open by the failure ends its line first
    print(f"{PROG}: {message}", file=sys.stderr)
    return status


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; return the exit status (see :data:`EXIT_ERROR` and friends)."""
    debug = os.environ.get(DEBUG_ENV, "") not in ("", "0")
    interrupted = []

    def on_sigint(signum, frame):  # remember it: CasADi may turn the KeyboardInterrupt into an error or
        interrupted.append(True)  # a warning inside IPOPT; the progress module raises it again
        progress.request_interrupt()
        signal.default_int_handler(signum, frame)

    previous = _install_sigint(on_sigint)
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            args = build_parser().parse_args(argv)  # exits with status 2 (0 for --help) by itself
            check_outputs(args)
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
        progress.request_interrupt(False)
    return 0


def _install_sigint(handler):
    """Install a SIGINT handler (main thread only); return the previous one."""
    import threading

    if handler is None or threading.current_thread() is not threading.main_thread():
        return None
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:  # started in the background: stay immune
        return None
    return signal.signal(signal.SIGINT, handler)


__all__ = ["EXIT_ERROR", "EXIT_INTERNAL", "EXIT_INTERRUPTED", "build_parser", "main"]
