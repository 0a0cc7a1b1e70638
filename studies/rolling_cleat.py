"""Rolling over a cleat: F_z(t), F_x(t) at 5, 10 and 20 m/s (issue 11, ROLLING.md 6).

Transient rolling (docs/MODEL.md 9.5): 1000 Hz model, refine 2, d = 20 mm, free-rolling spin (K = 0 from
the steady R_e), started from the steady flat-road state; a rounded cleat 10 mm high and 20 mm long. The
time axis is the cleat centre's position behind the contact centre, s = V t - X_0 (m), so the three speeds
share it (from 0.25 m ahead to 0.5 m behind, to show the decaying oscillations). Forces are the road's on the tyre (contact sums) and at the axle (the sidewall's, rim side).
"""

import numpy as np

from casadi_tyre import Tyre

from _common import Checks, plt, save, write_csv

D, CLEAT = 0.020, (0.010, 0.020)
SPEEDS = (5.0, 10.0, 20.0)
AHEAD, BEHIND = 0.25, 0.5  # m of road before the cleat centre reaches the contact centre, and after


def main():
    check = Checks("Rolling over a cleat")
    tyre = Tyre(modes=1000.0)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6.5), sharex=True)
    rows = []
    for V, colour in zip(SPEEDS, ("C0", "C2", "C3")):
        r = tyre.run_rolling(D, V, steady=False, cleat=CLEAT, cleat_at=AHEAD, duration=(AHEAD + BEHIND) / V, refine=2)
        h = r.history
        s = h["road_travel_m"] - r.solver["cleat_at_m"]
        base = s < -0.2
        Fz0, Fx0 = h["vertical_load_N"][base][-1], h["longitudinal_force_N"][base][-1]
        ax1.plot(s * 1e3, h["vertical_load_N"] / 1e3, color=colour, label=f"V = {V:g} m/s")
        ax1.plot(s * 1e3, h["axle_vertical_N"] / 1e3, ":", color=colour, lw=0.8)
        ax2.plot(s * 1e3, h["longitudinal_force_N"] / 1e3, color=colour, label=f"V = {V:g} m/s")
        ax2.plot(s * 1e3, h["axle_longitudinal_N"] / 1e3, ":", color=colour, lw=0.8)
        rows += [(V, a, b, c, d, e, f) for a, b, c, d, e, f in zip(h["t_s"], s, h["vertical_load_N"],
                                                                   h["longitudinal_force_N"], h["axle_vertical_N"],
                                                                   h["axle_longitudinal_N"])]
        dFz = h["vertical_load_N"] - Fz0
        first = s[np.argmax(dFz > 0.01 * Fz0)]
        check(first < 0, f"V = {V:g} m/s: F_z is 1 % up while the cleat is {-1e3 * first:.0f} mm ahead of the "
              f"contact centre (peak {dFz.max() / Fz0:+.1%} of {Fz0 / 1e3:.2f} kN, {r.solver['time_s']:.1f} s, "
              f"{r.solver['steps']} steps)")
        w = (s > -0.2) & (s < 0.3)
        dFx = h["longitudinal_force_N"] - Fx0
        k_min, k_max = np.argmin(np.where(w, dFx, np.inf)), np.argmax(np.where(w, dFx, -np.inf))
        check(s[k_min] < s[k_max], f"V = {V:g} m/s: F_x swings backward first ({dFx[k_min]:+.0f} N at "
              f"s = {1e3 * s[k_min]:.0f} mm), then forward ({dFx[k_max]:+.0f} N at s = {1e3 * s[k_max]:.0f} mm)")
    ax1.set(ylabel="F_z (kN)", title=f"Cleat {1e3 * CLEAT[0]:g} x {1e3 * CLEAT[1]:g} mm, d = {1e3 * D:g} mm, "
            "free-rolling spin (solid: contact, dotted: axle)")
    ax2.set(xlabel="cleat centre behind the contact centre (mm)", ylabel="F_x (kN)")
    ax1.legend(fontsize=8)
    save(fig, "rolling_cleat.png")
    write_csv("rolling_cleat.csv", ["speed_m_s", "t_s", "cleat_behind_centre_m", "vertical_load_N",
                                    "longitudinal_force_N", "axle_vertical_N", "axle_longitudinal_N"], rows)
    return check.report()


if __name__ == "__main__":
    main()
