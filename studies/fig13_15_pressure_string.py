"""Figs. 13-15: string sidewall: vertical pressure, belt deformation (against linear), normalised pressure.

Fig. 14 compares the belt deformation of the string and linear sidewalls for several string lengths: the
default l_string = 0.123 m was chosen so that the string's radial stiffness at inflation equals k_r
(MODEL.md 7), which leaves the two belts within about 1 %; longer strings are softer and show the paper's
effect. The string's radial stiffness per unit length at inflation, k_s = dF_s/dL / ds, is computed here
in closed form from MODEL.md 3 (its own bisection for the string angle, not the library's kernel), at the
model's inflated string length L_0 = R + u_r0 - R_w.
"""

import numpy as np

from casadi_tyre import Tyre

from _common import DEFLECTIONS, Checks, in_contact, plt, save, write_csv

#: string lengths of Fig. 14: the k_r-matched default, and two softer sidewalls
L_STRINGS = (0.123, 0.14, 0.17)


def string_stiffness(params, l_string: float, L0: float) -> float:
    """Radial stiffness per unit length of both strings at chord L0 (N/m^2), from MODEL.md 3:
    L (pi - 2w) = 2 l cos w, F_s / ds = n P l sin w / (pi - 2w); dF/dL = (dF/dw) / (dL/dw)."""
    chord = lambda w: 2 * l_string * np.cos(w) / (np.pi - 2 * w)  # noqa: E731 (rises from 0 to l_string)
    lo, hi = -np.pi / 2 + 1e-12, np.pi / 2 - 1e-12  # chord(lo) = 0 < L0 < l_string = chord(hi)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if chord(mid) < L0 else (lo, mid)
    w = 0.5 * (lo + hi)
    force = lambda w: 2 * params.P * l_string * np.sin(w) / (np.pi - 2 * w)  # noqa: E731
    h = 1e-6
    return (force(w + h) - force(w - h)) / (chord(w + h) - chord(w - h))


def rms_deformation(result) -> float:
    """rms over the circumference of the belt's load-induced radial deformation u_r - u_r0."""
    return float(np.sqrt(np.mean((result.u_r_m - result.inflation.u_r0) ** 2)))


def main():
    string, linear = Tyre(sidewall="string"), Tyre(sidewall="linear")
    check = Checks("Figs. 13-15")
    softer = {ls: Tyre(sidewall="string", overrides={"l_string": ls}) for ls in L_STRINGS}
    fig13, ax13 = plt.subplots(figsize=(6.5, 4))
    fig14, (ax14, ax14b) = plt.subplots(1, 2, figsize=(12, 4.2))
    fig15, ax15 = plt.subplots(figsize=(6.5, 4))
    rows, dips = [], []
    k_r = string.params.k_r
    k_s = {ls: string_stiffness(string.params, ls, string.params.R + t.model.inflated.u_r0 - string.params.R_w)
           for ls, t in softer.items()}
    ratios, loads = {ls: [] for ls in L_STRINGS}, {ls: [] for ls in L_STRINGS}
    for d in DEFLECTIONS:
        rs = string.solve_static(d, mu=1.0)
        x, pv, _ = in_contact(rs)
        L = x.max() - x.min()
        label = f"d = {1e3 * d:.0f} mm"
        ax13.plot(1e3 * x, 1e-3 * pv, ".-", label=label)
        ax15.plot(x / (L / 2), pv / pv.max(), ".-", label=label)
        dips.append(float(np.interp(0.0, x, pv) / pv.max()))
        rows += [(d, xi, p) for xi, p in zip(x, pv)]
        # Fig. 14 (frictionless: the belt shape, not the shear, is compared): string lengths against linear
        ref = linear.solve_static(d, mu=0.0)
        for ls, tyre in softer.items():
            rr = tyre.solve_static(d, mu=0.0)
            ratios[ls].append(rms_deformation(rr) / rms_deformation(ref))
            loads[ls].append(rr.vertical_load_N / ref.vertical_load_N)
            if d == 0.05:
                th = np.angle(np.exp(1j * rr.theta_rad))
                order = np.argsort(th)
                ax14.plot(th[order], 1e3 * (rr.u_r_m - rr.inflation.u_r0)[order],
                          label=f"string, l_string = {1e3 * ls:.0f} mm (k_s = {k_s[ls] / k_r:.2f} k_r)")
        if d == 0.05:
            ax14.plot(th[order], 1e3 * (ref.u_r_m - ref.inflation.u_r0)[order], "k--", label="linear (k_r)")
    write_csv("fig13-15_pressure_string.csv", ["deflection_m", "x_m", "pressure_vertical_Pa"], rows)
    write_csv("fig14_belt_deformation_string.csv", ["l_string_m", "k_s_over_k_r", "deflection_m",
                                                    "rms_deformation_string_over_linear", "load_string_over_linear"],
              [(ls, k_s[ls] / k_r, d, q, f) for ls in L_STRINGS for d, q, f in zip(DEFLECTIONS, ratios[ls], loads[ls])])
    for ls in L_STRINGS:
        ax14b.plot(1e3 * np.array(DEFLECTIONS), ratios[ls], "o-",
                   label=f"l_string = {1e3 * ls:.0f} mm, k_s = {k_s[ls] / k_r:.2f} k_r")
    ax14b.axhline(1.0, color="0.6", lw=0.8)
    ax14b.set(xlabel="deflection (mm)", ylabel="rms belt deformation, string / linear",
              title="Fig. 14: string against linear sidewall, mu = 0")
    print("  Fig. 14, rms belt deformation string / linear (load string / linear) at 10..50 mm:")
    for ls in L_STRINGS:
        print(f"    l_string = {1e3 * ls:.0f} mm, k_s = {k_s[ls] / k_r:.3f} k_r: "
              + ", ".join(f"{q:.4f} ({f:.3f})" for q, f in zip(ratios[ls], loads[ls])))
    check(abs(k_s[0.123] / k_r - 1) < 0.02,  # measured 0.93 %
          f"the default l_string = 0.123 m matches k_r at inflation: k_s = {k_s[0.123] / k_r:.4f} k_r (closed form)")
    check(max(abs(q - 1) for q in ratios[0.123]) < 0.03,  # measured 1.2 % at most
          "with the matched string the belts differ little: rms deformation string / linear = "
          + ", ".join(f"{q:.3f}" for q in ratios[0.123]))
    stiff = [k_s[ls] for ls in L_STRINGS]
    check(all(a > b for a, b in zip(stiff, stiff[1:]))
          and all(all(a < b for a, b in zip(ratios[x], ratios[y])) for x, y in zip(L_STRINGS, L_STRINGS[1:])),
          "a longer string is softer (closed form k_s / k_r = " + ", ".join(f"{v / k_r:.2f}" for v in stiff)
          + ") and its belt deforms more at every deflection")
    check(min(ratios[0.14]) > 1.03,  # measured 4.0-11.2 %
          "the paper's effect: with l_string = 0.14 m (k_s = 0.41 k_r) the string belt deforms more than the linear "
          "one at every deflection, by " + ", ".join(f"{100 * (q - 1):.1f} %" for q in ratios[0.14]))
    ax13.set(xlabel="X (mm)", ylabel="vertical pressure (kPa)", title="Fig. 13: vertical pressure, string sidewall, mu = 1")
    ax14.set(xlabel="theta (rad)", ylabel="u_r - u_r0 (mm)", title="Fig. 14: belt radial deformation at 50 mm, mu = 0")
    ax15.set(xlabel="x / (L/2)", ylabel="p / p_max", title="Fig. 15: normalised vertical pressure, string sidewall")
    save(fig13, "fig13_pressure_string.png")
    save(fig14, "fig14_belt_deformation_string.png")
    save(fig15, "fig15_pressure_normalised_string.png")
    check(dips[-1] <= 0.95, f"50 mm: concave dip at the centre, p(0) = {dips[-1]:.3f} p_max")
    check(all(a >= b for a, b in zip(dips[2:], dips[3:])) and dips[2] > dips[-1],
          "the dip deepens with deflection from 30 mm: p(0)/p_max = " + ", ".join(f"{v:.3f}" for v in dips))
    return check.report()


if __name__ == "__main__":
    main()
