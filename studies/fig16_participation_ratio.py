"""Fig. 16: participation ratios string / linear, both expanded in the modes without radial foundation,
for the default (k_r-matched) l_string and the softer l_string = 0.14 m of Fig. 14."""

import numpy as np

from casadi_tyre import ModalBasis, Tyre, load_parameters

from _common import DEFLECTIONS, Checks, plt, save, write_csv


def main():
    string, linear = Tyre(sidewall="string"), Tyre(sidewall="linear")
    soft = Tyre(sidewall="string", overrides={"l_string": 0.14})
    basis = ModalBasis(load_parameters(), sidewall="string")  # modes of the ring with k_r = 0
    check = Checks("Fig. 16")
    fig, ax = plt.subplots(figsize=(7, 4))
    rows, low, low_soft = [], [], []
    for d in DEFLECTIONS:
        amps = []
        for tyre in (string, linear, soft):
            r = tyre.solve_static(d, mu=0.0)
            eta = basis.project(r.u_r_m - r.inflation.u_r0, r.u_theta_m)
            amps.append({(n, g): a for n, g, a in basis.participation(eta)})
        n = np.arange(1, 41)
        ratio = np.array([amps[0][(k, "radial")] / amps[1][(k, "radial")] for k in n])
        ratio_soft = np.array([amps[2][(k, "radial")] / amps[1][(k, "radial")] for k in n])
        line, = ax.plot(n, ratio, ".-", label=f"d = {1e3 * d:.0f} mm")
        ax.plot(n, ratio_soft, "x--", ms=4, color=line.get_color(), label=f"d = {1e3 * d:.0f} mm, l_string = 0.14 m")
        rows += [(d, 0.123, k, q) for k, q in zip(n, ratio)] + [(d, 0.14, k, q) for k, q in zip(n, ratio_soft)]
        low.append(float(ratio[0]))
        low_soft.append(float(ratio_soft[0]))
    ax.axhline(1.0, color="0.6", lw=0.8)
    ax.set_yscale("log")  # the spikes sit where a harmonic's participation changes sign between the two
    ax.set(xlabel="harmonic n (radial group)", ylabel="participation string / linear",
           title="Fig. 16: participation ratio, both expanded in the k_r = 0 modes")
    save(fig, "fig16_participation_ratio.png")
    write_csv("fig16_participation_ratio.csv", ["deflection_m", "l_string_m", "n", "ratio_string_over_linear"], rows)
    check(all(v > 1 for v in low), "the softer string sidewall lets the belt translate more: n = 1 ratio "
                                   + ", ".join(f"{v:.2f}" for v in low))
    check(low[-1] > low[0], "the n = 1 ratio grows with deflection (string softening)")
    check(all(b > a for a, b in zip(low, low_soft)),
          "the softer string (l_string = 0.14 m, k_s = 0.41 k_r, Fig. 14) translates the belt more: n = 1 ratio "
          + ", ".join(f"{v:.2f}" for v in low_soft))
    return check.report()


if __name__ == "__main__":
    main()
