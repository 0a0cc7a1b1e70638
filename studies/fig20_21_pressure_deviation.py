"""Figs. 20-21: vertical and horizontal pressure deviation from the complete model along the contact, at
the paper's 10 and 50 mm (and 30 mm), linear sidewall, mu = 1, for the paper's 130 and 180 Hz reduced
models (breathing kept) and wider cut-offs."""

import numpy as np

from casadi_tyre import Tyre

from _common import CUT_OFFS, Checks, plt, save, write_csv

DEFLECTIONS = (0.010, 0.030, 0.050)
PLOTTED = (130.0, 180.0, 400.0, 1000.0, 2000.0)  # 100 Hz (a rigid belt) is off every scale: CSV only


def by_node(result):
    c = result.contact
    return {int(k): (x, v, h) for k, x, v, h, on in zip(c.node, c.x_m, c.pressure_vertical_Pa,
                                                         c.pressure_horizontal_Pa, c.in_contact) if on}


def deviation(result, ref):
    """x, vertical and horizontal pressure deviation (of the reference's peaks) on the nodes in contact in
    either solution (a node in contact in one only counts with its whole pressure)."""
    base, cur = by_node(ref), by_node(result)
    nodes = sorted(set(base) | set(cur), key=lambda k: (base.get(k) or cur.get(k))[0])
    zero = (0.0, 0.0, 0.0)
    x = np.array([(base.get(k) or cur.get(k))[0] for k in nodes])
    dv = np.array([cur.get(k, zero)[1] - base.get(k, zero)[1] for k in nodes]) / ref.peak_pressure_vertical_Pa
    dh = np.array([cur.get(k, zero)[2] - base.get(k, zero)[2] for k in nodes]) / ref.peak_pressure_horizontal_Pa
    return x, dv, dh


def main():
    check = Checks("Figs. 20-21")
    fig20, ax20 = plt.subplots(1, len(DEFLECTIONS), figsize=(14, 4))
    fig21, ax21 = plt.subplots(1, len(DEFLECTIONS), figsize=(14, 4))
    rows, summary = [], {}
    tyres = {f: Tyre(sidewall="linear", modes=f) for f in CUT_OFFS}
    complete = Tyre(sidewall="linear")
    for k, d in enumerate(DEFLECTIONS):
        ref = complete.solve_static(d, mu=1.0)
        L = ref.contact_length_m
        for f_cut in CUT_OFFS:
            r = tyres[f_cut].solve_static(d, mu=1.0)
            x, dv, dh = deviation(r, ref)
            if f_cut in PLOTTED:
                ax20[k].plot(1e3 * x, 100 * dv, ".-", ms=3, label=f"f_cut = {f_cut:g} Hz")
                ax21[k].plot(1e3 * x, 100 * dh, ".-", ms=3, label=f"f_cut = {f_cut:g} Hz")
            rows += [(d, f_cut, xi, a, b) for xi, a, b in zip(x, dv, dh)]
            edge = np.abs(x) > 0.25 * L
            summary[d, f_cut] = (r.vertical_load_N / ref.vertical_load_N - 1, np.abs(dv).max(), np.abs(dh).max(),
                                 np.abs(dv[edge]).max() / max(np.abs(dv[~edge]).max(), 1e-300),
                                 np.abs(dh[edge]).max() / max(np.abs(dh[~edge]).max(), 1e-300))
        for ax, name in ((ax20[k], "vertical"), (ax21[k], "horizontal")):
            ax.axhline(0, color="0.6", lw=0.8)
            ax.set(xlabel="X (mm)", ylabel=f"{name} pressure deviation (% of peak)",
                   title=f"Fig. {20 if name == 'vertical' else 21}: {name}, d = {1e3 * d:.0f} mm")
            ax.set_yscale("symlog", linthresh=1.0)
    save(fig20, "fig20_pressure_vertical_deviation.png")
    save(fig21, "fig21_pressure_horizontal_deviation.png")
    write_csv("fig20-21_pressure_deviation.csv", ["deflection_m", "f_cut_hz", "x_m", "vertical_deviation_of_peak",
                                                   "horizontal_deviation_of_peak"], rows)
    print("  d | f_cut | load dev | vertical | horizontal (of peak) | edge/centre vertical, horizontal")
    for (d, f), (ld, pv, ph, ev, eh) in summary.items():
        print(f"  {1e3 * d:3.0f} mm {f:6.0f} Hz: load {100 * ld:+.3f} %, vertical {100 * pv:.2f} %, "
              f"horizontal {100 * ph:.1f} %, edge/centre {ev:.2f}, {eh:.2f}")
    for d in DEFLECTIONS:
        s = [summary[d, f] for f in CUT_OFFS]
        label = f"{1e3 * d:.0f} mm"
        check(all(a[1] > b[1] for a, b in zip(s, s[1:])) and all(a[2] > b[2] for a, b in zip(s, s[1:])),
              f"{label}: the vertical and horizontal pressure deviations shrink as the cut-off grows")
        wide = summary[d, 1000.0]
        check(wide[1] > 3 * abs(wide[0]), f"{label}, 1 kHz: the pressure shape needs a broader modal range than the "
                                          f"load (pressure {100 * wide[1]:.2f} % vs load {100 * abs(wide[0]):.3f} %)")
        edges = [summary[d, f][3] for f in (1000.0, 2000.0)]
        text = (f"{label}: from 1 kHz up the vertical deviation is largest towards the contact edges (|x| > L/4; "
                f"edge/centre ratio {edges[0]:.2f}, {edges[1]:.2f})")
        if d > 0.01:
            check(min(edges) >= 1, text)
        else:  # 19 elements in contact: at 2 kHz the largest deviation sits at the centre (README)
            check.known_deviation(min(edges) >= 1, text, "at 10 mm the 2 kHz model's largest vertical deviation "
                                  "(0.67 % of the peak) is in the central half")
    return check.report()


if __name__ == "__main__":
    main()
