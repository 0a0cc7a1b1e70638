"""Shared helpers of the studies: output folder, CSV writing, checked trends."""

from __future__ import annotations

import csv
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402,F401

OUTPUT = Path(os.environ.get("CASADI_TYRE_STUDIES_OUTPUT", Path(__file__).parent / "output"))
#: the paper's deflections (MODEL.md 8)
DEFLECTIONS = (0.010, 0.020, 0.030, 0.040, 0.050)
#: reduced models of the studies: 130 and 180 Hz are the paper's (Figs. 18-21); 180 Hz keeps the modes of 200 Hz
#: (radial n = 6 is at 200.5 Hz); every cut-off keeps the breathing mode (MODEL.md 2.1)
CUT_OFFS = (100.0, 130.0, 180.0, 400.0, 1000.0, 2000.0)


class Checks:
    """Trends of MODEL.md section 8, each asserted; ``report()`` prints them, failures raise."""

    def __init__(self, name: str):
        self.name, self.items = name, []

    def __call__(self, ok: bool, text: str) -> None:
        self.items.append((bool(ok), text))

    def known_deviation(self, reproduced: bool, text: str, reason: str) -> None:
        """A trend of the paper the model is known not to reproduce (like a strict xfail): reported as
        DEVIATION with the reason; if it is reproduced after all, that is a failure, so that the entry is
        turned back into a check."""
        self.items.append((not reproduced, f"{text} [DEVIATION: {reason}]" if not reproduced
                           else f"{text} is now reproduced: make it a check again"))

    def report(self) -> list[tuple[bool, str]]:
        for ok, text in self.items:
            tag = "DEVIATION" if ok and "[DEVIATION:" in text else ("PASS" if ok else "FAIL")
            print(f"  [{tag}] {self.name}: {text}")
        failed = [t for ok, t in self.items if not ok]
        if failed:
            raise AssertionError(f"{self.name}: trend not reproduced: " + "; ".join(failed))
        return self.items


def write_csv(name: str, header: list[str], rows) -> Path:
    OUTPUT.mkdir(parents=True, exist_ok=True)
    path = OUTPUT / name
    with path.open("w", newline="") as fh:
        out = csv.writer(fh)
        out.writerow(header)
        out.writerows(rows)
    return path


def save(fig, name: str) -> Path:
    """Legend and grid on every axes (twin axes share the first one's grid), then write the PNG."""
    seen = []
    for ax in fig.axes:
        if ax.get_legend() is None and ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
        box = tuple(ax.get_position().bounds)
        if box not in seen:
            ax.grid(alpha=0.3, which="both")
            seen.append(box)
    OUTPUT.mkdir(parents=True, exist_ok=True)
    path = OUTPUT / name
    fig.tight_layout()
    fig.savefig(path, dpi=140)
    plt.close(fig)
    return path


def in_contact(result):
    """(x, vertical, horizontal pressure) of the elements in contact, sorted by x."""
    c = result.contact
    m = c.in_contact
    return c.x_m[m], c.pressure_vertical_Pa[m], c.pressure_horizontal_Pa[m]
