"""Figs. 9-10: participation factors per (n, group), and normalised, linear sidewall, d = 10-50 mm."""

import numpy as np

from casadi_tyre import Tyre

from _common import DEFLECTIONS, Checks, plt, save, write_csv


def main():
    tyre = Tyre(sidewall="linear")
    check = Checks("Figs. 9-10")
    fig9, (ar, at) = plt.subplots(1, 2, figsize=(10, 4))
    fig10, (br, bt) = plt.subplots(1, 2, figsize=(10, 4))
    rows, breadth = [], []
    inflation = tyre.model.inflated.u_r0
    for d in DEFLECTIONS:
        r = tyre.solve_static(d, mu=1.0)
        part = {(n, g): a for n, g, a in r.participation}
        n_r = np.array(sorted(n for n, g in part if g == "radial"))
        rad = np.array([part[(n, "radial")] for n in n_r])
        n_t = np.array(sorted(n for n, g in part if g == "tangential"))
        # tangential group: the breathing mode's load-induced part (its inflation part is constant)
        tan = np.array([abs(part[(n, "tangential")] - (inflation if n == 0 else 0.0)) for n in n_t])
        label = f"d = {1e3 * d:.0f} mm"
        ar.semilogy(n_r, 1e3 * rad, ".-", ms=3, label=label)
        at.semilogy(n_t, 1e3 * np.maximum(tan, 1e-12), ".-", ms=3, label=label)
        br.plot(n_r, rad / rad.max(), ".-", ms=3, label=label)
        bt.plot(n_t, tan / tan.max(), ".-", ms=3, label=label)
        rows += [(d, n, g, a) for (n, g), a in part.items()]
        check(rad.max() > tan.max(), f"{label}: the radial group dominates ({1e3 * rad.max():.2f} vs "
                                     f"{1e3 * tan.max():.3f} mm)")
        check(rad[n_r == 40][0] < 0.05 * rad.max() and np.mean(rad[20:40]) < np.mean(rad[1:10]),
              f"{label}: radial participation decays with n")
        check(np.argmax(tan) == 0, f"{label}: breathing dominates the tangential group")
        breadth.append(float(np.mean(rad[(n_r >= 10) & (n_r <= 40)] / rad.max())))
    write_csv("fig09-10_participation.csv", ["deflection_m", "n", "group", "amplitude_m"], rows)
    for ax, title in ((ar, "radial group"), (at, "tangential group (breathing: load part)")):
        ax.set(xlabel="harmonic n", ylabel="participation (mm)", title=f"Fig. 9: {title}")
    for ax, title in ((br, "radial group"), (bt, "tangential group")):
        ax.set(xlabel="harmonic n", ylabel="participation / max", title=f"Fig. 10: normalised, {title}")
    save(fig9, "fig09_participation.png")
    save(fig10, "fig10_participation_normalised.png")
    check(breadth[0] > breadth[-1], "lower deflection involves a broader range of modes: mean normalised radial "
                                    "participation over n = 10..40 is " + ", ".join(f"{b:.3f}" for b in breadth))
    return check.report()


if __name__ == "__main__":
    main()
