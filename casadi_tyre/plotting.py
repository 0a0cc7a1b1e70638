"""Matplotlib figures of modes and results (files only, no screen needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .ring import ModalBasis, Mode  # noqa: E402


def save_figure(fig, path: str | Path) -> Path:
    """Lay out, write (PNG at 130 dpi) and close a figure."""
    path = Path(path)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def _ring_xy(theta: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cartesian points of a ring with the MODEL.md convention: theta from the downward vertical."""
    return radius * np.sin(theta), -radius * np.cos(theta)


def plot_modes(basis: ModalBasis, path: str | Path, n_radial: int = 5, scale: float = 0.25) -> Path:
    """Draw the first ``n_radial`` radial modes and the breathing mode on the ring (paper Fig. 1)."""
    radial = [m for m in basis.all_modes if m.group == "radial"][:n_radial]
    breathing = next(m for m in basis.all_modes if m.label == "breathing")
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
        name = mode.label if n == 0 else f"{mode.label} n = {n}"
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
    return save_figure(fig, path)


def _no_contact_note(ax, text: str = "no contact: no tread element touches the road") -> None:
    """Say so in a pressure panel that has nothing to show."""
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", fontsize=11, color="C3",
            bbox={"boxstyle": "round", "facecolor": "white", "edgecolor": "C3"})


def plot_static(result, path: str | Path) -> Path:
    """Vertical and horizontal pressure along the contact and the deformed belt near it
    (with a "no contact" note when no element touches the road)."""
    c = result.contact
    m = c.in_contact
    x_mm = 1e3 * c.x_m[m]
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 8.0), gridspec_kw={"height_ratios": [1, 1, 1.2]})
    label = (f"{result.sidewall} sidewall, d = {1e3 * result.deflection_m:.1f} mm, mu = {result.mu:g}, "
             f"{result.modes}")
    axes[0].plot(x_mm, 1e-3 * c.pressure_vertical_Pa[m], "o-", ms=3, color="C0")
    axes[0].set_ylabel("vertical pressure (kPa)")
    axes[0].set_title(f"{label}\nF_z = {result.vertical_load_N:.0f} N, contact length "
                      f"{1e3 * result.contact_length_m:.1f} mm", fontsize=10)
    axes[1].plot(x_mm, 1e-3 * c.pressure_horizontal_Pa[m], "o-", ms=3, color="C1")
    axes[1].axhline(0, color="0.6", lw=0.8)
    axes[1].set_ylabel("horizontal pressure (kPa)\n(road on tyre, +X forward)")
    for ax in axes[:2]:
        ax.set_xlabel("X (mm)")
        ax.grid(alpha=0.3)
        if not m.any():
            _no_contact_note(ax, f"no contact at d = {1e3 * result.deflection_m:.2f} mm: "
                                 "no tread element touches the road")
    # belt near the contact
    th, R = result.theta_rad, result.params.R
    near = np.abs(np.angle(np.exp(1j * th))) < 2.5 * max(result.contact_length_m, 0.02) / R
    order = np.argsort(np.angle(np.exp(1j * th[near])))
    thn = th[near][order]
    ur, ut = result.u_r_m[near][order], result.u_theta_m[near][order]
    x0, y0 = R * np.sin(thn), -R * np.cos(thn)
    x = (R + ur) * np.sin(thn) + ut * np.cos(thn)
    y = -(R + ur) * np.cos(thn) + ut * np.sin(thn)
    ax = axes[2]
    ax.plot(1e3 * x0, 1e3 * y0, "--", color="0.6", lw=1, label="undeformed belt")
    ax.plot(1e3 * x, 1e3 * y, "-", color="C0", lw=1.6, label="deformed belt (centre line)")
    road = -(R + result.inflation.u_r0 + result.params.l_tread) + result.deflection_m
    ax.axhline(1e3 * road, color="k", lw=1.2, label="road")
    ax.plot(1e3 * c.x_m[m], 1e3 * c.y_m[m], ".", color="C3", ms=4, label="tread contact points")
    ax.set_xlabel("X (mm)")
    ax.set_ylabel("Y (mm)")
    ax.legend(fontsize=7, loc="upper center", ncol=2)
    ax.grid(alpha=0.3)
    return save_figure(fig, path)


def plot_transient(result, path: str | Path) -> Path:
    """Vertical load and road deflection history, n = 3 and 5 radial participation, final pressures."""
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 8.5))
    t_ms = 1e3 * result.t_s
    ax = axes[0]
    ax.plot(t_ms, 1e-3 * result.vertical_load_N, color="C0", label="vertical load")
    ax.set_ylabel("F_z (kN)")
    ax2 = ax.twinx()
    ax2.plot(t_ms, 1e3 * result.deflection_m, color="0.5", ls="--", label="road deflection")
    ax2.set_ylabel("deflection (mm)")
    lines = ax.get_lines() + ax2.get_lines()
    ax.legend(lines, [line.get_label() for line in lines], fontsize=8, loc="lower right")
    ax.set_title(f"transient: d = {1e3 * result.scenario.deflection:.0f} mm, ramp {1e3 * result.scenario.ramp_time:.0f} ms, "
                 f"mu = {result.mu:g}, {result.final.sidewall} sidewall, {result.final.modes}", fontsize=10)
    ax = axes[1]
    for n in (1, 3, 5):
        if (n, "radial") in result.participation_labels:
            ax.plot(t_ms, 1e3 * result.participation(n, "radial"), label=f"radial n = {n}")
    ax.set_ylabel("participation (mm)")
    ax.legend(fontsize=8)
    for a in axes[:2]:
        a.set_xlabel("t (ms)")
        a.grid(alpha=0.3)
    c = result.final.contact
    m = c.in_contact
    ax = axes[2]
    ax.plot(1e3 * c.x_m[m], 1e-3 * c.pressure_vertical_Pa[m], "o-", ms=3, label="vertical")
    ax.plot(1e3 * c.x_m[m], 1e-3 * c.pressure_horizontal_Pa[m], "o-", ms=3, label="horizontal (road on tyre)")
    ax.set_xlabel("X (mm)")
    ax.set_ylabel("pressure at the end (kPa)")
    if m.any():
        ax.legend(fontsize=8)
    else:
        _no_contact_note(ax, "no contact at the end: no tread element touches the road")
    ax.grid(alpha=0.3)
    return save_figure(fig, path)
