"""Fig. 12: history of the n = 3 and n = 5 radial participation while the tyre is loaded (transient)."""

import numpy as np

from casadi_tyre import Tyre

from _common import Checks, plt, save, write_csv


def main():
    tyre = Tyre(sidewall="linear")  # complete model: the exponential event stepper
    check = Checks("Fig. 12")
    run = tyre.run_transient(0.03, ramp_time=0.05, hold_time=0.15, mu=1.0, progress=False)
    t = run.t_s
    fig, ax = plt.subplots(figsize=(7, 4))
    rows = [t, run.deflection_m]
    for n in (3, 5):
        p = run.participation(n, "radial")
        ax.plot(1e3 * t, 1e3 * p, label=f"radial n = {n}")
        rows.append(p)
        end = t >= t[-1] - 0.02
        # measured variation over the last 20 ms: 4.8e-5 (n = 3), 1.5e-5 (n = 5) of the settled value
        check(p[t <= 0.005].max() < 0.05 * p[-1] and np.ptp(p[end]) <= 1.5e-4 * p[-1],
              f"n = {n} grows during the 50 ms ramp and settles in the hold (last 20 ms vary "
              f"{np.ptp(p[end]) / p[-1]:.1e})")
    ax2 = ax.twinx()
    ax2.plot(1e3 * t, 1e3 * run.deflection_m, color="0.6", ls="--", label="road deflection")
    ax2.set_ylabel("deflection (mm)")
    ax.set(xlabel="t (ms)", ylabel="participation (mm)",
           title=f"Fig. 12: radial participation during loading, d = 30 mm, mu = 1 ({run.solver.extra['method']})")
    ax.legend(fontsize=8, loc="center right")
    save(fig, "fig12_participation_history.png")
    write_csv("fig12_participation_history.csv", ["t_s", "deflection_m", "radial_n3_m", "radial_n5_m"], zip(*rows))
    check(run.participation(3, "radial")[-1] > run.participation(5, "radial")[-1], "n = 3 participates more than n = 5")
    deviation = abs(run.final.vertical_load_N / tyre.solve_static(0.03, mu=1.0).vertical_load_N - 1)
    check(deviation < 5e-4, f"the settled transient carries the static load (within 0.05 %; measured {deviation:.1e})")
    return check.report()


if __name__ == "__main__":
    main()
