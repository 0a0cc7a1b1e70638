"""Rolling: longitudinal force against slip ratio at two loads, with the brush model overlaid (issue 11).

Steady rolling solved directly (docs/MODEL.md 9.4), 1000 Hz model, V = 10 m/s. The brush model
(Pacejka 3.2, ROLLING.md 4) takes the model's own vertical load and contact length at free rolling and
the same tread stiffness and damping: C_Fk = c_px L^2 / 2 + c_tread_t b V L, theta = C_Fk / (3 mu F_z),
F_x = mu F_z sgn(s) [1 - (1 - theta |s|)^3] up to full sliding, s = K / (1 + K).
"""

import numpy as np

from casadi_tyre import Tyre

from _common import Checks, plt, save, write_csv

SPEED = 10.0
DEFLECTIONS = (0.015, 0.030)
SLIPS = np.array([-0.9, -0.6, -0.4, -0.3, -0.2, -0.15, -0.1, -0.07, -0.05, -0.035, -0.02, -0.01, -0.005, 0.0,
                  0.005, 0.01, 0.02, 0.035, 0.05, 0.07, 0.1, 0.15, 0.2, 0.3, 0.4, 0.6, 1.0])


def brush(slip, F_z, L, params):
    """Brush-model F_x (N) at slip ratios ``slip`` for load F_z and contact length L (independent formula)."""
    C = params.k_tread_t * params.b * L**2 / 2 + params.c_tread_t * params.b * SPEED * L
    mu = params.mu
    theta = C / (3 * mu * F_z)
    s = slip / (1 + slip)
    inner = np.clip(1 - theta * np.abs(s), 0.0, None)
    return mu * F_z * np.sign(s) * (1 - inner**3), C


def main():
    check = Checks("Rolling F_x(K)")
    tyre = Tyre(modes=1000.0)
    p = tyre.params
    fig, ax = plt.subplots(figsize=(7, 4.5))
    rows = []
    for d, colour in zip(DEFLECTIONS, ("C0", "C3")):
        free = tyre.run_rolling(d, SPEED)
        x = np.sort(free.x_m[free.in_contact])
        F_z, L = free.vertical_load_N, x[-1] - x[0] + np.median(np.diff(x))  # spread + one spacing
        results = [tyre.run_rolling(d, SPEED, slip=k) if k != 0 else free for k in SLIPS]
        fx = np.array([r.longitudinal_force_N for r in results])
        fz = np.array([r.vertical_load_N for r in results])
        ref, C = brush(SLIPS, F_z, L, p)
        ax.plot(SLIPS, fx / 1e3, "o-", color=colour, ms=3, label=f"ring model, d = {1e3 * d:.0f} mm (F_z = {F_z / 1e3:.2f} kN)")
        ax.plot(SLIPS, ref / 1e3, "--", color=colour, label=f"brush, same tread and L_c = {1e3 * L:.0f} mm")
        rows += [(d, k, a, z, b_) for k, a, z, b_ in zip(SLIPS, fx, fz, ref)]
        i = np.flatnonzero(SLIPS == 0)[0]
        slope = (fx[i + 1] - fx[i - 1]) / (SLIPS[i + 1] - SLIPS[i - 1])
        near = np.abs(SLIPS) <= 0.1  # beyond, every element slides and F_x = mu F_z follows the load's small changes
        check(np.all(np.diff(fx[near]) > 0), f"d = {1e3 * d:.0f} mm: F_x rises monotonically with K for |K| <= 0.1")
        check(fx[SLIPS == 0.01][0] > 0 > fx[SLIPS == -0.01][0], f"d = {1e3 * d:.0f} mm: K > 0 drives (F_x > 0)")
        big = np.abs(SLIPS) >= 0.4
        err = np.max(np.abs(np.abs(fx[big]) / (p.mu * fz[big]) - 1))
        check(err < 0.02, f"d = {1e3 * d:.0f} mm: |F_x| -> mu F_z at |K| >= 0.4 (largest deviation {err:.1e})")
        check(0.8 < slope / C < 1.1, f"d = {1e3 * d:.0f} mm: slip stiffness {slope:.4g} N vs brush {C:.4g} N "
              f"(ratio {slope / C:.3f}, secant over K = +-0.005)")
        # most of the difference is the element density: the tread stiffness is per unit belt-centreline length,
        # the stuck tips lie R_e / R further apart on the road (docs/MODEL.md 9.4)
        density = p.R / free.effective_rolling_radius_m
        check(abs(slope / C / density - 1) < 0.03, f"d = {1e3 * d:.0f} mm: ratio / (R / R_e = {density:.4f}) = "
              f"{slope / C / density:.4f} (the rest: carcass in series, rear-edge sliding)")
    ax.axhline(0, color="0.6", lw=0.8)
    ax.set(xlabel="slip ratio K = (Omega R_e - V) / V", ylabel="F_x (kN)",
           title=f"Longitudinal force, steady rolling at V = {SPEED:g} m/s (mu = {p.mu:g})")
    save(fig, "rolling_fx_slip.png")
    write_csv("rolling_fx_slip.csv", ["deflection_m", "slip_ratio", "longitudinal_force_N", "vertical_load_N",
                                      "brush_longitudinal_force_N"], rows)
    return check.report()


if __name__ == "__main__":
    main()
