"""Figs. 18-19: vertical load against deflection for several cut-offs (string sidewall), complete and
complete-linear, and the deviation from the complete model in %."""

import numpy as np

from casadi_tyre import SolverError, Tyre

from _common import CUT_OFFS, DEFLECTIONS, Checks, plt, save, write_csv


def load(tyre, d):
    """Vertical load, or NaN where the reduced model cannot reach the deflection (reported)."""
    try:
        return tyre.solve_static(d, mu=0.0).vertical_load_N
    except SolverError as exc:
        print(f"  {tyre.model.basis.n_modes} basis modes cannot reach d = {1e3 * d:.0f} mm: {exc}")
        return np.nan


def main():
    check = Checks("Figs. 18-19")
    d = np.array(DEFLECTIONS)
    loads = {}
    for f_cut in (*CUT_OFFS, "complete"):
        tyre = Tyre(sidewall="string", modes=f_cut)
        loads[f_cut] = np.array([load(tyre, v) for v in d])
    linear = Tyre(sidewall="linear")
    loads["complete-linear"] = np.array([linear.solve_static(v, mu=0.0).vertical_load_N for v in d])
    fig18, ax18 = plt.subplots(figsize=(6.5, 4))
    fig19, ax19 = plt.subplots(figsize=(6.5, 4))
    rows = []
    for key, F in loads.items():
        label = key if isinstance(key, str) else f"f_cut = {key:g} Hz"
        ax18.plot(1e3 * d, 1e-3 * F, "o-", label=label)  # NaN: deflection out of reach
        if key not in ("complete", "complete-linear"):
            ax19.plot(1e3 * d, 100 * (F / loads["complete"] - 1), "o-", label=label)
        rows += [(label, v, f) for v, f in zip(d, F)]
    ax18.set(xlabel="deflection (mm)", ylabel="vertical load (kN)", title="Fig. 18: vertical load, string sidewall")
    ax19.set(xlabel="deflection (mm)", ylabel="deviation from complete (%)", title="Fig. 19: load deviation by cut-off")
    ax19.set_yscale("symlog", linthresh=1e-2)
    save(fig18, "fig18_load_cutoff.png")
    save(fig19, "fig19_load_deviation.png")
    write_csv("fig18-19_load_cutoff.csv", ["model", "deflection_m", "vertical_load_N"], rows)
    dev = np.array([loads[f] / loads["complete"] - 1 for f in CUT_OFFS])
    mean_abs = np.array([np.nanmean(np.abs(row)) for row in dev])
    check(np.nanmin(dev[0]) > 0.5, f"the narrowest cut-off ({CUT_OFFS[0]:g} Hz: n <= 1) is far stiffer "
                                   f"(+{100 * np.nanmin(dev[0]):.0f} % or more)")
    check(np.all(np.diff(mean_abs) < 0), "the load deviation shrinks as the cut-off grows (mean |dev| "
                                         + ", ".join(f"{100 * v:.3g} %" for v in mean_abs) + ")")
    coarse = [k for k, f in enumerate(CUT_OFFS) if f < 1000]
    check(all(np.nanmean(dev[k]) > 0 for k in coarse), "cut-offs below 1 kHz are stiffer on average")
    fine = [k for k, f in enumerate(CUT_OFFS) if f >= 1000]
    check(all(np.nanmax(np.abs(dev[k])) < 1e-3 for k in fine),
          "from 1 kHz up the load is within 0.1 % (its sign then changes with d: see README)")
    check(np.all(loads["complete-linear"] > loads["complete"]), "the linear sidewall carries more load than the string")
    # Rayleigh-Ritz: the frictionless equilibrium minimises the potential energy; a reduced basis minimises it
    # over a subspace (the same inflated state: breathing is kept), so its energy at every deflection,
    # E(d) = integral of the load over d, is at least that of a larger basis. Trapezoid rule from d = 0;
    # checked for the nested paper models, whose margins (1.6-15 % of the energy) are far above the rule's error.
    dd = np.concatenate([[0.0], d])

    def energy(F):
        F = np.concatenate([[0.0], F])
        return np.cumsum(np.concatenate([[0.0], 0.5 * (F[1:] + F[:-1]) * np.diff(dd)]))[1:]

    chain = (100.0, 130.0, 180.0, "complete")
    E = {k: energy(loads[k]) for k in chain}
    check(all(np.all(E[a] > E[b]) for a, b in zip(chain, chain[1:])),
          "Rayleigh-Ritz: the energy integral of the load is ordered 100 > 130 > 180 Hz > complete at every "
          "deflection (180 Hz over complete: " + ", ".join(f"{100 * (a / b - 1):+.2f} %" for a, b in
                                                          zip(E[180.0], E["complete"])) + ")")
    print("  load deviation (%) at 10..50 mm:")
    for f, row in zip(CUT_OFFS, dev):
        print(f"    {f:6.0f} Hz: " + ", ".join("  -  " if np.isnan(v) else f"{100 * v:.4f}" for v in row))
    return check.report()


if __name__ == "__main__":
    main()
