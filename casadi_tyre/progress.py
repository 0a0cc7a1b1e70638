"""Progress bars on stderr (tqdm), off unless asked for.

Solvers call :func:`bar`; whether it shows is decided by the caller of the library, either per call
(``enabled=True``) or for everything inside ``with reporting(True):`` (what ``Tyre.solve_static(...,
progress=True)``, ``Tyre.run_transient(..., progress=True)`` and the command line do). Output goes to
stderr only, also when stderr is not a terminal (then at most one update a second), and only
for jobs that take longer than :data:`DELAY_S`.
"""

from __future__ import annotations

import contextlib
import contextvars
import sys
from typing import TYPE_CHECKING, Iterator

if TYPE_CHECKING:  # pragma: no cover
    from tqdm import tqdm
# tqdm itself is imported on first use (it costs ~75 ms of the package's import, measured)

#: A bar appears only once its job has run this long (s): quick solves print nothing.
DELAY_S = 0.5

_active: contextvars.ContextVar[bool] = contextvars.ContextVar("casadi_tyre_progress", default=False)
#: Set by the command line's SIGINT handler. CasADi turns a KeyboardInterrupt raised inside one of its
#: callbacks (e.g. an IPOPT evaluation) into a warning and goes on; every bar update re-raises it from
#: Python, so a long loop stops at its next step.
_interrupt = {"requested": False}
_bar_class = None


def request_interrupt(on: bool = True) -> None:
    """Ask every running loop to stop at its next progress update (``on=False`` withdraws it)."""
    _interrupt["requested"] = bool(on)


def check_interrupt() -> None:
    """Raise KeyboardInterrupt if an interrupt was requested."""
    if _interrupt["requested"]:
        raise KeyboardInterrupt


@contextlib.contextmanager
def reporting(on: bool | None = True) -> Iterator[None]:
    """Show (True) or hide (False) the progress of every solver called inside the block; None: as outside."""
    token = _active.set(active() if on is None else bool(on))
    try:
        yield
    finally:
        _active.reset(token)


def active() -> bool:
    """True inside ``reporting(True)``."""
    return _active.get()


def bar(total: float, desc: str, unit: str = "", enabled: bool | None = None) -> "tqdm":
    """A progress bar on stderr of ``total`` units (``update(n)`` advances it; use it as a context).

    ``enabled``: True/False force it on/off; None (default) follows :func:`reporting`. A disabled
    bar prints nothing and costs nothing.
    """
    global _bar_class
    if _bar_class is None:
        from tqdm import tqdm

        class _Bar(tqdm):
            def update(self, n=1):
                check_interrupt()
                return super().update(n)

        _bar_class = _Bar
    on = active() if enabled is None else bool(enabled)
    stream = sys.stderr
    tty = bool(getattr(stream, "isatty", lambda: False)())
    fmt = "{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt}" + (f" {unit}" if unit else "") + \
          " [{elapsed}<{remaining}]"
    return _bar_class(total=total, desc=desc, disable=not on, file=stream, bar_format=fmt, leave=True,
                delay=DELAY_S, mininterval=0.1 if tty else 1.0, dynamic_ncols=tty, ncols=None if tty else 80)


def time_bar(end_time_s: float, desc: str, enabled: bool | None = None) -> "tqdm":
    """A bar over simulated time, in ms; advance it with :func:`advance_to`."""
    return bar(int(round(1e3 * end_time_s)), desc, "ms simulated", enabled)


def advance_to(shown: "tqdm", t_s: float) -> None:
    """Move a :func:`time_bar` to simulated time ``t_s`` (s)."""
    step = min(int(round(1e3 * t_s)), shown.total) - shown.n
    if step > 0:
        shown.update(step)


def close_all() -> None:
    """End every open bar (its line stays), e.g. before an error message after an interrupt."""
    module = sys.modules.get("tqdm")
    if module is None:  # no bar was ever made
        return
    for shown in list(getattr(module.tqdm, "_instances", ())):
        shown.close()
