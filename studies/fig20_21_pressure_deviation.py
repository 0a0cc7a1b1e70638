"""Figs. 20-21: vertical and horizontal pressure deviation from the complete model along the contact."""

import numpy as np

from casadi_tyre import Tyre

from _common import CUT_OFFS, Checks, plt, save, write_csv


def by_node(result):
    c = result.contact
    return {int(k): (x, v, h) for k, x, v, h, on in zip(c.node, c.x_m, c.pressure_vertical_Pa,
                                                         c.pressure_horizontal_Pa, c.in_contact) if on}


def main():
    check = Checks("Figs. 20-21")
    d = 0.03
    ref = Tyre(sidewall="linear").solve_static(d, mu=1.0)
    base = by_node(ref)
    pv_max, ph_max = ref.peak_pressure_vertical_Pa, ref.peak_pressure_horizontal_Pa
    fig20, ax20 = plt.subplots(figsize=(6.5, 4))
    fig21, ax21 = plt.subplots(figsize=(6.5, 4))
    rows, summary = [], []
    L = ref.contact_length_m
    for f_cut in CUT_OFFS:
        r = Tyre(sidewall="linear", modes=f_cut).solve_static(d, mu=1.0)
        cur = by_node(r)
        nodes = sorted(set(base) & set(cur), key=lambda k: base[k][0])
        x = np.array([base[k][0] for k in nodes])
        dv = np.array([cur[k][1] - base[k][1] for k in nodes]) / pv_max
        dh = np.array([cur[k][2] - base[k][2] for k in nodes]) / ph_max
        if f_cut >= 400:  # 100 and 200 Hz miss the shape altogether (off the scale; see the CSV)
            ax20.plot(1e3 * x, 100 * dv, ".-", label=f"f_cut = {f_cut:g} Hz")
            ax21.plot(1e3 * x, 100 * dh, ".-", label=f"f_cut = {f_cut:g} Hz")
        rows += [(f_cut, xi, a, b) for xi, a, b in zip(x, dv, dh)]
        edge = np.abs(x) > 0.25 * L
        load_dev = abs(r.vertical_load_N / ref.vertical_load_N - 1)
        summary.append((f_cut, load_dev, np.abs(dv).max(), np.abs(dh).max()))
        if f_cut >= 1000:  # below, the whole shape deviates (centre-dominated; see README)
            check(np.abs(dv[edge]).max() >= np.abs(dv[~edge]).max(),
                  f"{f_cut:g} Hz: the vertical deviation is largest towards the contact edges")
    for ax, name in ((ax20, "vertical"), (ax21, "horizontal")):
        ax.axhline(0, color="0.6", lw=0.8)
        ax.set(xlabel="X (mm)", ylabel=f"{name} pressure deviation (% of peak)",
               title=f"Fig. {20 if name == 'vertical' else 21}: {name} pressure deviation from complete, 30 mm")
    save(fig20, "fig20_pressure_vertical_deviation.png")
    save(fig21, "fig21_pressure_horizontal_deviation.png")
    write_csv("fig20-21_pressure_deviation.csv", ["f_cut_hz", "x_m", "vertical_deviation_of_peak",
                                                   "horizontal_deviation_of_peak"], rows)
    for f, ld, pv, ph in summary:
        print(f"  {f:6.0f} Hz: load {100 * ld:.3f} %, vertical pressure {100 * pv:.2f} %, horizontal {100 * ph:.1f} % of peak")
    one_k = summary[CUT_OFFS.index(1000.0)]
    check(one_k[2] > 3 * one_k[1], f"1 kHz: the pressure shape needs a broader modal range than the load "
                                   f"(pressure {100 * one_k[2]:.2f} % vs load {100 * one_k[1]:.2f} %)")
    check(all(a[2] > b[2] for a, b in zip(summary, summary[1:])), "pressure deviation shrinks as the cut-off grows")
    return check.report()


if __name__ == "__main__":
    main()
