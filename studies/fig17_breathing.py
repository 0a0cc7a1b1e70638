"""Fig. 17: breathing participation against deflection, linear and string sidewall."""

import numpy as np

from casadi_tyre import Tyre

from _common import Checks, plt, save, write_csv


def main():
    check = Checks("Fig. 17")
    d = np.linspace(0.0, 0.05, 11)
    fig, ax = plt.subplots(figsize=(6.5, 4))
    rows, curves = [], {}
    for sidewall in ("linear", "string"):
        tyre = Tyre(sidewall=sidewall)
        b = np.array([tyre.solve_static(v, mu=0.0).breathing_participation_m for v in d])
        curves[sidewall] = b
        ax.plot(1e3 * d, 1e3 * b, "o-", label=f"{sidewall} sidewall")
        rows += [(sidewall, v, a) for v, a in zip(d, b)]
    ax.axhline(0, color="0.6", lw=0.8)
    ax.set(xlabel="deflection (mm)", ylabel="breathing participation (mm)",
           title="Fig. 17: breathing mode participation (inflation included)")
    save(fig, "fig17_breathing.png")
    write_csv("fig17_breathing.csv", ["sidewall", "deflection_m", "breathing_m"], rows)
    for sidewall, b in curves.items():
        check(np.all(np.diff(b) < 0), f"{sidewall}: breathing falls with deflection ({1e3 * b[0]:.3f} -> {1e3 * b[-1]:.3f} mm)")
    s = curves["string"]
    crossing = np.interp(0.0, -s, d)
    check(s[0] > 0 > s[-1], f"string: the belt radius decreases below the unloaded one beyond d ~ {1e3 * crossing:.0f} mm")
    check(curves["linear"][-1] > 0, "linear: the breathing participation stays positive up to 50 mm (k_r holds the radius)")
    return check.report()


if __name__ == "__main__":
    main()
