"""Fig. 16: participation ratios string / linear, both expanded in the modes without radial foundation."""

import numpy as np

from casadi_tyre import ModalBasis, Tyre, load_parameters

from _common import DEFLECTIONS, Checks, plt, save, write_csv


def main():
    string, linear = Tyre(sidewall="string"), Tyre(sidewall="linear")
    basis = ModalBasis(load_parameters(), sidewall="string")  # modes of the ring with k_r = 0
    check = Checks("Fig. 16")
    fig, ax = plt.subplots(figsize=(7, 4))
    rows, low = [], []
    for d in DEFLECTIONS:
        amps = []
        for tyre in (string, linear):
            r = tyre.solve_static(d, mu=0.0)
            eta = basis.project(r.u_r_m - r.inflation.u_r0, r.u_theta_m)
            amps.append({(n, g): a for n, g, a in basis.participation(eta)})
        n = np.arange(1, 41)
        ratio = np.array([amps[0][(k, "radial")] / amps[1][(k, "radial")] for k in n])
        ax.plot(n, ratio, ".-", label=f"d = {1e3 * d:.0f} mm")
        rows += [(d, k, q) for k, q in zip(n, ratio)]
        low.append(float(ratio[0]))
    ax.axhline(1.0, color="0.6", lw=0.8)
    ax.set(xlabel="harmonic n (radial group)", ylabel="participation string / linear",
           title="Fig. 16: participation ratio, both expanded in the k_r = 0 modes")
    save(fig, "fig16_participation_ratio.png")
    write_csv("fig16_participation_ratio.csv", ["deflection_m", "n", "ratio_string_over_linear"], rows)
    check(all(v > 1 for v in low), "the softer string sidewall lets the belt translate more: n = 1 ratio "
                                   + ", ".join(f"{v:.2f}" for v in low))
    check(low[-1] > low[0], "the n = 1 ratio grows with deflection (string softening)")
    return check.report()


if __name__ == "__main__":
    main()
