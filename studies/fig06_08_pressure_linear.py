"""Figs. 6-8: linear sidewall, d = 10-50 mm (mu = 1): vertical, horizontal and normalised pressure."""

import numpy as np

from casadi_tyre import Tyre

from _common import DEFLECTIONS, Checks, in_contact, plt, save, write_csv


def main():
    tyre = Tyre(sidewall="linear")
    check = Checks("Figs. 6-8")
    fig6, ax6 = plt.subplots(figsize=(6.5, 4))
    fig7, ax7 = plt.subplots(figsize=(6.5, 4))
    fig8, ax8 = plt.subplots(figsize=(6.5, 4))
    rows, quarter, peaks_at, centre_shear, end_shear = [], [], [], [], []
    for d in DEFLECTIONS:
        r = tyre.solve_static(d, mu=1.0)
        x, pv, ph = in_contact(r)
        shear = -ph  # the tread's shear on the road (p_x of MODEL.md 4 is the road's force on the tyre)
        L = x.max() - x.min()
        label = f"d = {1e3 * d:.0f} mm"
        ax6.plot(1e3 * x, 1e-3 * pv, ".-", label=label)
        ax7.plot(1e3 * x, 1e-3 * shear, ".-", label=label)
        ax8.plot(x / (L / 2), pv / pv.max(), ".-", label=label)
        rows += [(d, xi, a, b) for xi, a, b in zip(x, pv, ph)]
        quarter.append(float(np.interp(L / 4, x, pv) / pv.max()))
        peaks_at.append(float(abs(x[np.argmax(shear)])))
        # over the central quarter, not at x = 0 where the odd p_x vanishes by symmetry
        centre_shear.append(np.abs(shear[np.abs(x) <= L / 8]).max() / np.abs(shear).max())
        end_shear.append(max(abs(shear[0]), abs(shear[-1])) / np.abs(shear).max())
        inner = (np.abs(x) > 0.1 * x.max()) & (np.arange(len(x)) > 0) & (np.arange(len(x)) < len(x) - 1)
        check(np.all(np.sign(shear[inner]) == -np.sign(x[inner])),
              f"{label}: the tread's horizontal pressure on the road points to the contact centre "
              f"(outermost elements: {1e-3 * shear[0]:+.1f} / {1e-3 * shear[-1]:+.1f} kPa)")
    write_csv("fig06-08_pressure_linear.csv", ["deflection_m", "x_m", "pressure_vertical_Pa",
                                                "pressure_horizontal_Pa_road_on_tyre"], rows)
    ax6.set(xlabel="X (mm)", ylabel="vertical pressure (kPa)", title="Fig. 6: vertical pressure, linear sidewall, mu = 1")
    ax7.set(xlabel="X (mm)", ylabel="horizontal pressure on the road (kPa)",
            title="Fig. 7: horizontal pressure (tread on road), linear sidewall")
    ax7.axhline(0, color="0.6", lw=0.8)
    ax8.set(xlabel="x / (L/2)", ylabel="p / p_max", title="Fig. 8: normalised vertical pressure, linear sidewall")
    save(fig6, "fig06_pressure_vertical_linear.png")
    save(fig7, "fig07_pressure_horizontal_linear.png")
    save(fig8, "fig08_pressure_normalised_linear.png")
    check(quarter[0] < 0.90, f"10 mm parabolic: p(L/4) = {quarter[0]:.3f} p_max < 0.90")
    check(quarter[-1] >= 0.95, f"50 mm trapezoidal (flat top): p(L/4) = {quarter[-1]:.3f} p_max")
    check(quarter[0] < quarter[1] < quarter[2], "the top flattens as the deflection grows (10 -> 30 mm)")
    check.known_deviation(
        max(centre_shear) <= 0.1,
        "horizontal pressure negligible over the central quarter |x| <= L/8 (<= 0.1 of its peak)",
        "measured " + ", ".join(f"{v:.2f}" for v in centre_shear) + " of the peak at 10-50 mm: the shear rises "
        "linearly from the centre: the tread rotation l_tread * theta, which with l_tread = 10 mm points the shear "
        "on the tyre outwards over the whole front (fig_px_tread_depth.py)")
    check(max(end_shear) <= 0.25 and max(end_shear[2:]) <= 0.05,
          "horizontal pressure falls towards zero at the contact ends: outermost element / peak = "
          + ", ".join(f"{v:.3f}" for v in end_shear))
    check(all(a < b for a, b in zip(peaks_at, peaks_at[1:])),
          "the maximum of the horizontal pressure moves outwards with d: |x_max| = "
          + ", ".join(f"{1e3 * v:.0f}" for v in peaks_at) + " mm")
    return check.report()


if __name__ == "__main__":
    main()
