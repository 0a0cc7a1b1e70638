"""Rolling: rolling-resistance coefficient against speed, 1-40 m/s, and where the power goes (issue 11).

Free rolling (zero drive torque), steady state solved directly, 1000 Hz model, d = 20 mm. The power
balance F_r V = D_tread + D_belt + D_slide + D_relax is checked at every speed.
"""

import numpy as np

from casadi_tyre import Tyre

from _common import Checks, plt, save, write_csv

D = 0.020
SPEEDS = np.array([1.0, 2.0, 5.0, 10.0, 15.0, 20.0, 30.0, 40.0])
REFINE = 8  # window points per node spacing: the power balance closes within 0.1-0.9 % at 4, better at 8
KINDS = ("tread_damping", "belt_damping", "sliding", "relaxation_outflow")


def main():
    check = Checks("Rolling resistance")
    tyre = Tyre(modes=1000.0)
    runs = [tyre.run_rolling(D, v, refine=REFINE) for v in SPEEDS]
    coef = np.array([r.rolling_resistance_N / r.vertical_load_N for r in runs])
    power = {k: np.array([r.power_W[k] for r in runs]) for k in KINDS}
    balance = np.array([r.power_W["balance_error"] / r.power_W["input"] for r in runs])
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    ax1.plot(SPEEDS, coef, "o-", label="F_r / F_z (free rolling)")
    ax1.set(xlabel="speed (m/s)", ylabel="rolling-resistance coefficient", title=f"d = {1e3 * D:g} mm")
    total = sum(power.values())
    for k in KINDS:
        ax2.plot(SPEEDS, power[k] / total, "o-", ms=3, label=k.replace("_", " "))
    ax2.set(xlabel="speed (m/s)", ylabel="share of the dissipated power", title="where the power goes")
    save(fig, "rolling_resistance_speed.png")
    write_csv("rolling_resistance_speed.csv",
              ["speed_m_s", "vertical_load_N", "rolling_resistance_N", "coefficient", *[f"{k}_W" for k in KINDS],
               "balance_error_rel"],
              [(v, r.vertical_load_N, r.rolling_resistance_N, c, *[power[k][i] for k in KINDS], balance[i])
               for i, (v, r, c) in enumerate(zip(SPEEDS, runs, coef))])
    check(np.all(np.diff(coef) > 0), f"the coefficient grows with speed ({coef[0]:.4f} at 1 m/s to {coef[-1]:.4f} "
          "at 40 m/s)")
    worst = float(np.max(np.abs(balance)))
    check(worst < 0.01, f"F_r V equals the dissipation within 1 % at every speed (worst {100 * worst:.2f} %)")
    share = power["tread_damping"] / total
    check(np.all(share > 0.5), f"the tread dampers take most of the loss ({share.min():.0%} to {share.max():.0%})")
    return check.report()


if __name__ == "__main__":
    main()
