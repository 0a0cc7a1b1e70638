"""Fig. 11: the belt shape along the contact against single radial mode shapes, d = 10-50 mm (linear sidewall,
mu = 1): which mode shape matches the deformed belt best, and how that changes with deflection.

Fit: over the contact (|theta| <= theta_c, theta_c from the contact length), the radial deformation
u_r - u_r0 against one radial mode shape a cos(n theta) (the symmetric orientation of the pair), a by least
squares; the match is the relative rms residual. Independent reference: the same fit to the flat line
r(theta) = h / cos(theta) a belt pressed flat onto the road follows (h = R + u_r0 - w_0, w_0 the model's centre
deflection of the belt); expanding both about theta = 0 gives n ~ sqrt((R + u_r0) / w_0).
"""

import numpy as np

from casadi_tyre import Tyre

from _common import DEFLECTIONS, Checks, plt, save, write_csv

N_MAX = 40


def fit(theta, u):
    """Relative rms residual and amplitude of the best a cos(n theta) per n = 1..N_MAX."""
    res, amp = [], []
    for n in range(1, N_MAX + 1):
        s = np.cos(n * theta)
        a = s @ u / (s @ s)
        res.append(np.linalg.norm(u - a * s) / np.linalg.norm(u))
        amp.append(a)
    return np.array(res), np.array(amp)


def main():
    tyre = Tyre(sidewall="linear")
    check = Checks("Fig. 11")
    th = np.angle(np.exp(1j * tyre.model.basis.theta))
    order = np.argsort(th)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    rows, best, flat_best, rule, match = [], {}, {}, {}, {}
    for d in DEFLECTIONS:
        r = tyre.solve_static(d, mu=1.0)
        u = r.u_r_m - r.inflation.u_r0
        tc = np.arcsin(r.contact_length_m / 2 / tyre.params.R)
        w = np.abs(th) <= tc
        res, amp = fit(th[w], u[w])
        R0 = tyre.params.R + r.inflation.u_r0
        w0 = -u[np.argmin(np.abs(th))]
        res_flat, _ = fit(th[w], (R0 - w0) / np.cos(th[w]) - R0)
        n = int(np.argmin(res)) + 1
        best[d], flat_best[d], rule[d], match[d] = n, int(np.argmin(res_flat)) + 1, np.sqrt(R0 / w0), res[n - 1]
        rows += [(d, k + 1, res[k], amp[k], res_flat[k]) for k in range(N_MAX)]
        label = f"d = {1e3 * d:.0f} mm"
        axes[2].semilogy(np.arange(1, N_MAX + 1), res, ".-", ms=3, label=f"{label}: best n = {n}")
        if d in (0.01, 0.05):
            ax = axes[0 if d == 0.01 else 1]
            near = np.abs(th) < min(3 * tc, 1.2)
            t = th[order][near[order]]
            ax.plot(t, 1e3 * u[order][near[order]], "k-", lw=2.2, label="belt u_r - u_r0 (complete)")
            for k, style in ((n - 1, ":"), (n, "-"), (n + 1, "--")):
                ax.plot(t, 1e3 * amp[k - 1] * np.cos(k * t), style, lw=1.2,
                        label=f"{amp[k - 1] * 1e3:.1f} mm x cos({k} theta): rms {100 * res[k - 1]:.1f} %")
            ax.axvspan(-tc, tc, color="C3", alpha=0.08, label="contact (fit range)")
            ax.set(xlabel="theta (rad, 0 = contact centre)", ylabel="radial displacement (mm)",
                   title=f"Fig. 11: best single mode shape, {label}: n = {n}")
    axes[2].set(xlabel="radial harmonic n", ylabel="rms residual / rms u_r over the contact",
                title="match of a cos(n theta) along the contact")
    save(fig, "fig11_belt_shape.png")
    write_csv("fig11_belt_shape.csv", ["deflection_m", "n", "relative_rms_residual", "amplitude_m",
                                       "flat_line_relative_rms_residual"], rows)
    print("  best n (model / flat line / sqrt rule):",
          ", ".join(f"{1e3 * d:.0f} mm: {best[d]} / {flat_best[d]} / {rule[d]:.2f}" for d in DEFLECTIONS))
    check(best[0.01] > best[0.05], f"the best-matching mode shape switches with deflection: n = {best[0.01]} at "
                                   f"10 mm, n = {best[0.05]} at 50 mm")
    check(all(a >= b for a, b in zip([best[d] for d in DEFLECTIONS], [best[d] for d in DEFLECTIONS[1:]])),
          "the best n never rises with deflection: " + ", ".join(str(best[d]) for d in DEFLECTIONS))
    check(all(abs(best[d] - flat_best[d]) <= 1 for d in DEFLECTIONS),  # measured: equal at 20-40 mm, 1 apart at 10, 50 mm
          "the model's best n is within 1 of the flat belt's (h / cos theta) at every deflection: "
          + ", ".join(f"{best[d]} vs {flat_best[d]}" for d in DEFLECTIONS))
    check(all(abs(best[d] - rule[d]) < 1 for d in DEFLECTIONS),  # measured |difference| 0.00-0.77
          "and within 1 of n = sqrt((R + u_r0) / w_0): " + ", ".join(f"{rule[d]:.2f}" for d in DEFLECTIONS))
    check(max(match.values()) < 0.1,  # measured 0.26-4.7 %
          "one mode shape matches the belt along the contact to " + ", ".join(f"{100 * match[d]:.1f} %" for d in DEFLECTIONS)
          + " rms")
    return check.report()


if __name__ == "__main__":
    main()
