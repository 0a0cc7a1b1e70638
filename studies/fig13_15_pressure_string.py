"""Figs. 13-15: string sidewall: vertical pressure, belt deformation (against linear), normalised pressure."""

import numpy as np

from casadi_tyre import Tyre

from _common import DEFLECTIONS, Checks, in_contact, plt, save, write_csv


def main():
    string, linear = Tyre(sidewall="string"), Tyre(sidewall="linear")
    check = Checks("Figs. 13-15")
    fig13, ax13 = plt.subplots(figsize=(6.5, 4))
    fig14, ax14 = plt.subplots(figsize=(6.5, 4))
    fig15, ax15 = plt.subplots(figsize=(6.5, 4))
    rows, dips = [], []
    for d in DEFLECTIONS:
        rs, rl = string.solve_static(d, mu=1.0), linear.solve_static(d, mu=1.0)
        x, pv, _ = in_contact(rs)
        L = x.max() - x.min()
        label = f"d = {1e3 * d:.0f} mm"
        ax13.plot(1e3 * x, 1e-3 * pv, ".-", label=label)
        ax15.plot(x / (L / 2), pv / pv.max(), ".-", label=label)
        dips.append(float(np.interp(0.0, x, pv) / pv.max()))
        rows += [(d, xi, p) for xi, p in zip(x, pv)]
        us, ul = rs.u_r_m - rs.inflation.u_r0, rl.u_r_m - rl.inflation.u_r0
        th = np.angle(np.exp(1j * rs.theta_rad))
        order = np.argsort(th)
        if d in (0.02, 0.05):
            ax14.plot(th[order], 1e3 * us[order], label=f"string, {label}")
            ax14.plot(th[order], 1e3 * ul[order], "--", label=f"linear, {label}")
        check(np.abs(us).max() > np.abs(ul).max() or d < 0.02,
              f"{label}: the string belt deforms more than the linear one ({1e3 * np.abs(us).max():.1f} vs "
              f"{1e3 * np.abs(ul).max():.1f} mm)")
    write_csv("fig13-15_pressure_string.csv", ["deflection_m", "x_m", "pressure_vertical_Pa"], rows)
    ax13.set(xlabel="X (mm)", ylabel="vertical pressure (kPa)", title="Fig. 13: vertical pressure, string sidewall, mu = 1")
    ax14.set(xlabel="theta (rad)", ylabel="u_r - u_r0 (mm)", title="Fig. 14: belt radial deformation, string vs linear")
    ax15.set(xlabel="x / (L/2)", ylabel="p / p_max", title="Fig. 15: normalised vertical pressure, string sidewall")
    save(fig13, "fig13_pressure_string.png")
    save(fig14, "fig14_belt_deformation_string.png")
    save(fig15, "fig15_pressure_normalised_string.png")
    check(dips[-1] <= 0.95, f"50 mm: concave dip at the centre, p(0) = {dips[-1]:.3f} p_max")
    check(all(a >= b for a, b in zip(dips[2:], dips[3:])) and dips[2] > dips[-1],
          "the dip deepens with deflection from 30 mm: p(0)/p_max = " + ", ".join(f"{v:.3f}" for v in dips))
    return check.report()


if __name__ == "__main__":
    main()
