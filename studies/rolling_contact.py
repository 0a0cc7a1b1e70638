"""Rolling: vertical pressure and shear along the contact at K = 0, +-0.05 against the standing tyre (issue 11).

Steady rolling solved directly (docs/MODEL.md 9.4), 1000 Hz model, d = 20 mm, V = 10 m/s, mu = 1; the
standing tyre is the static frictional equilibrium (loaded by indentation) at the same deflection.
Shear is the road's force on the tyre per area, p_x (positive forward).
"""

import numpy as np

from casadi_tyre import Tyre

from _common import Checks, in_contact, plt, save, write_csv

D, SPEED = 0.020, 10.0
SLIPS = (-0.05, 0.0, 0.05)


def main():
    check = Checks("Rolling contact")
    tyre = Tyre(modes=1000.0)
    standing = tyre.solve_static(D)
    xs, pys, pxs = in_contact(standing)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6.5), sharex=True)
    ax1.plot(1e3 * xs, pys / 1e3, "k--", label="standing")
    ax2.plot(1e3 * xs, pxs / 1e3, "k--", label="standing")
    rows = [("standing", x, a, b, "") for x, a, b in zip(xs, pys, pxs)]
    runs = {}
    for k, colour in zip(SLIPS, ("C0", "C2", "C3")):
        r = tyre.run_rolling(D, SPEED, slip=k) if k else tyre.run_rolling(D, SPEED)
        runs[k] = r
        m = r.in_contact
        x, py, px = r.x_m[m], r.pressure_vertical_Pa[m], r.pressure_horizontal_Pa[m]
        label = f"rolling K = {k:+.2f} (F_x = {r.longitudinal_force_N / 1e3:+.2f} kN)"
        ax1.plot(1e3 * x, py / 1e3, color=colour, label=label)
        ax2.plot(1e3 * x, px / 1e3, color=colour, label=label)
        slide = r.state[m] == "slip"
        ax2.plot(1e3 * x[slide], px[slide] / 1e3, ".", color=colour, ms=3)
        rows += [(f"K={k:g}", a, b, c, s) for a, b, c, s in zip(x, py, px, r.state[m])]
    ax1.set(ylabel="vertical pressure (kPa)", title=f"Contact while rolling, d = {1e3 * D:g} mm, V = {SPEED:g} m/s "
            "(front at x > 0)")
    ax2.set(xlabel="x (mm)", ylabel="shear p_x on the tyre (kPa)")
    ax2.text(0.01, 0.03, "dots: sliding", transform=ax2.transAxes, fontsize=7)
    save(fig, "rolling_contact.png")
    write_csv("rolling_contact.csv", ["case", "x_m", "pressure_vertical_Pa", "pressure_horizontal_Pa", "state"], rows)

    free = runs[0.0]
    dev = abs(free.vertical_load_N / standing.vertical_load_N - 1)
    check(dev < 0.01, f"free rolling carries the standing load within 1 % ({100 * dev:.2f} %)")
    shift = np.sum(free.x_m * free.force_y_N) / free.vertical_load_N
    check(shift > 0, f"the pressure centre moves forward while rolling ({1e3 * shift:.2f} mm): rolling resistance")
    for k in (-0.05, 0.05):
        r = runs[k]
        m = r.in_contact
        check(np.sign(r.longitudinal_force_N) == np.sign(k), f"K = {k:+.2f}: F_x = {r.longitudinal_force_N:.0f} N "
              "has the sign of K")
        rear = r.x_m[m] < np.median(r.x_m[m])
        slide = r.state[m] == "slip"
        check(slide[rear].mean() > slide[~rear].mean(), f"K = {k:+.2f}: sliding sits at the rear of the contact "
              f"({slide[rear].mean():.0%} of the rear half, {slide[~rear].mean():.0%} of the front half)")
    return check.report()


if __name__ == "__main__":
    main()
