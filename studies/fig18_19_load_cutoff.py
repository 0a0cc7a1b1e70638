"""Figs. 18-19: vertical load against deflection for several cut-offs (string sidewall), complete and
complete-linear, and the deviation from the complete model in %."""

import numpy as np

from casadi_tyre import Tyre

from _common import CUT_OFFS, DEFLECTIONS, Checks, plt, save, write_csv


def main():
    check = Checks("Figs. 18-19")
    d = np.array(DEFLECTIONS)
    loads = {}
    for f_cut in (*CUT_OFFS, "complete"):
        tyre = Tyre(sidewall="string", modes=f_cut)
        loads[f_cut] = np.array([tyre.solve_static(v, mu=0.0).vertical_load_N for v in d])
    linear = Tyre(sidewall="linear")
    loads["complete-linear"] = np.array([linear.solve_static(v, mu=0.0).vertical_load_N for v in d])
    fig18, ax18 = plt.subplots(figsize=(6.5, 4))
    fig19, ax19 = plt.subplots(figsize=(6.5, 4))
    rows = []
    for key, F in loads.items():
        label = key if isinstance(key, str) else f"f_cut = {key:g} Hz"
        ax18.plot(1e3 * d, 1e-3 * F, "o-", label=label)
        if key not in ("complete", "complete-linear"):
            ax19.plot(1e3 * d, 100 * (F / loads["complete"] - 1), "o-", label=label)
        rows += [(label, v, f) for v, f in zip(d, F)]
    ax18.set(xlabel="deflection (mm)", ylabel="vertical load (kN)", title="Fig. 18: vertical load, string sidewall")
    ax19.set(xlabel="deflection (mm)", ylabel="deviation from complete (%)", title="Fig. 19: load deviation by cut-off")
    ax19.set_yscale("log")
    for ax in (ax18, ax19):
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3, which="both")
    save(fig18, "fig18_load_cutoff.png")
    save(fig19, "fig19_load_deviation.png")
    write_csv("fig18-19_load_cutoff.csv", ["model", "deflection_m", "vertical_load_N"], rows)
    dev = np.array([loads[f] / loads["complete"] - 1 for f in CUT_OFFS])
    check(np.all(dev > 0), "every reduced model is stiffer than the complete one")
    check(np.all(np.diff(dev, axis=0) < 0), "a narrower cut-off is stiffer at every deflection")
    check(np.all(loads["complete-linear"] > loads["complete"]), "the linear sidewall carries more load than the string")
    print("  load deviation (%) at 10..50 mm:")
    for f, row in zip(CUT_OFFS, dev):
        print(f"    {f:6.0f} Hz: " + ", ".join(f"{100 * v:.3f}" for v in row))
    return check.report()


if __name__ == "__main__":
    main()
