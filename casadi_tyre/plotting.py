"""Matplotlib figures of modes and results (files only, no screen needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .ring import ModalBasis, Mode  # noqa: E402


def _ring_xy(theta: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cartesian points of a ring with the MODEL.md convention: theta from the downward vertical."""
    return radius * np.sin(theta), -radius * np.cos(theta)


def plot_modes(basis: ModalBasis, path: str | Path, n_radial: int = 5, scale: float = 0.25) -> Path:
    """Draw the first ``n_radial`` radial modes and the breathing mode on the ring (paper Fig. 1)."""
    radial = [m for m in basis.all_modes if m.group == "radial"][:n_radial]
    breathing = next(m for m in basis.all_modes if m.key == (0, "tangential"))
    shown: list[Mode] = [breathing, *radial]
    R = basis.params.R
    theta = np.linspace(0.0, 2.0 * np.pi, 721)
    ncol = 3
    nrow = int(np.ceil(len(shown) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.2 * ncol, 3.2 * nrow))
    for ax, mode in zip(np.ravel(axes), shown):
        n = mode.n
        u_r = mode.A * np.cos(n * theta)
        u_t = mode.B * (np.sin(n * theta) if n else np.ones_like(theta))
        amp = scale * R
        x0, y0 = _ring_xy(theta, np.full_like(theta, R))
        # deformed centre line: (R + u_r) e_r + u_t e_theta
        x = (R + amp * u_r) * np.sin(theta) + amp * u_t * np.cos(theta)
        y = -(R + amp * u_r) * np.cos(theta) + amp * u_t * np.sin(theta)
        ax.plot(x0, y0, color="0.6", lw=0.8, ls="--", label="undeformed")
        ax.plot(x, y, color="C0", lw=1.6, label="mode shape")
        name = "breathing" if n == 0 else f"radial n = {n}"
        ax.set_title(f"{name}: {mode.frequency_hz:.1f} Hz", fontsize=10)
        ax.set_aspect("equal")
        ax.set_xlabel("X (m)")
        ax.set_ylabel("Y (m)")
        lim = 1.35 * R
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.tick_params(labelsize=8)
    for ax in np.ravel(axes)[len(shown):]:
        ax.set_visible(False)
    np.ravel(axes)[0].legend(fontsize=7, loc="upper right")
    fig.suptitle(f"Ring modes ({basis.sidewall} sidewall), amplitude exaggerated", fontsize=11)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
