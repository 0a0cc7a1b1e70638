"""Figs. 9-10: participation factors per (n, group), and normalised, linear sidewall, d = 10-50 mm.

Where the radial maximum lies depends on how a mode is normalised. The library's modes have unit norm
(A^2 + B^2 = 1, MODEL.md 2.2), so a participation is the amplitude of the displacement vector; the n = 1
radial mode (the belt's translation, mixed by k_r != k_theta) has only |A| = 0.70 of it radially, against
0.89 for n = 2. Normalised to a unit *radial* amplitude (A = 1, i.e. participation = |A| eta, the mode's
u_r amplitude) the maximum moves. The independent reference for that normalisation is the Fourier
amplitude of the belt's radial deformation itself, sqrt(a_n^2 + b_n^2) with a_n = (2/N) sum (u_r - u_r0)
cos(n theta) over the nodes (no basis used), which adds both branches of each n.

Why the maximum sits at n = 1-2 (closed form, no basis): statically each harmonic n of the linear ring
answers the harmonics of the contact loads through MODEL.md 2.1's 2 x 2 K_n,
[a_n, b_n] = K_n^-1 [Q_A, Q_B] / (pi R), with Q_A = sum_i (F_r cos n theta_i + M_i n sin n theta_i / R) and
Q_B = sum_i (F_theta sin n theta_i + M_i sin n theta_i / R) (node forces along e_r, e_theta and the tread
moment M_i = (c_i - r_i) x F_i acting through beta). The radial compliance [K_n^-1]_00 peaks at n = 2 (the
n = 1 deformation is a translation that k_theta resists as well); the load spectrum Q_A,n falls with n
the faster the longer the contact, so n = 2 leads for short contacts and n = 1 for long ones.
"""

import numpy as np

from casadi_tyre import Tyre, load_parameters, ring_modes

from _common import DEFLECTIONS, Checks, plt, save, write_csv


def ring_matrix(p, n: int) -> np.ndarray:
    """MODEL.md 2.1's K_n (N/m^2) for u_r = A cos n theta, u_theta = B sin n theta."""
    D, K, N = p.E * p.b * p.d ** 3 / 12, p.E * p.b * p.d, p.P * p.b * p.R
    R = p.R
    off = D * n ** 3 / R ** 4 + K * n / R ** 2 + N * n / R ** 2
    return np.array([[D * n ** 4 / R ** 4 + K / R ** 2 + N * n ** 2 / R ** 2 + p.k_r, off],
                     [off, D * n ** 2 / R ** 4 + K * n ** 2 / R ** 2 + N * n ** 2 / R ** 2 + p.k_theta]])


def harmonic_balance(p, r, k):
    """Closed-form cos-harmonics of u_r and sin-harmonics of u_theta (n in k) from the contact forces of r,
    and the radial load harmonics Q_A."""
    c = r.contact
    m = c.in_contact
    t = r.theta_rad[c.node[m]]
    er, et = np.stack([np.sin(t), -np.cos(t)]), np.stack([np.cos(t), np.sin(t)])
    F = np.stack([c.force_x_N[m], c.force_y_N[m]])
    node = (p.R + r.u_r_m[c.node[m]]) * er + r.u_theta_m[c.node[m]] * et
    M = (c.x_m[m] - node[0]) * F[1] - (c.y_m[m] - node[1]) * F[0]
    Fr, Ft = (F * er).sum(0), (F * et).sum(0)
    out, QA = [], []
    for n in k:
        q = np.array([np.sum(Fr * np.cos(n * t) + M * n * np.sin(n * t) / p.R),
                      np.sum(Ft * np.sin(n * t) + M * np.sin(n * t) / p.R)])
        out.append(np.linalg.solve(ring_matrix(p, n), q) / (np.pi * p.R))
        QA.append(q[0])
    return np.array(out), np.array(QA)


def main():
    tyre = Tyre(sidewall="linear")
    check = Checks("Figs. 9-10")
    fig9, (ar, at, aa) = plt.subplots(1, 3, figsize=(15, 4))
    A = {m.n: abs(m.A) for m in ring_modes(load_parameters()) if m.group == "radial"}
    radial_rows, radial_max, fourier_max, fourier_gap, balance_gap, load_ratio = [], [], [], [], [], []
    fig10, (br, bt) = plt.subplots(1, 2, figsize=(10, 4))
    rows, breadth = [], []
    inflation = tyre.model.inflated.u_r0
    for d in DEFLECTIONS:
        r = tyre.solve_static(d, mu=1.0)
        part = {(n, g): a for n, g, a in r.participation}
        n_r = np.array(sorted(n for n, g in part if g == "radial"))
        rad = np.array([part[(n, "radial")] for n in n_r])
        n_t = np.array(sorted(n for n, g in part if g == "tangential"))
        # tangential group: the breathing mode's load-induced part (its inflation part is constant)
        tan = np.array([abs(part[(n, "tangential")] - (inflation if n == 0 else 0.0)) for n in n_t])
        label = f"d = {1e3 * d:.0f} mm"
        ar.semilogy(n_r, 1e3 * rad, ".-", ms=3, label=label)
        at.semilogy(n_t, 1e3 * np.maximum(tan, 1e-12), ".-", ms=3, label=label)
        br.plot(n_r, rad / rad.max(), ".-", ms=3, label=label)
        bt.plot(n_t, tan / tan.max(), ".-", ms=3, label=label)
        rows += [(d, n, g, a) for (n, g), a in part.items()]
        # the radial amplitude of each radial mode, and the Fourier amplitude of u_r (both branches, no basis)
        u = r.u_r_m - r.inflation.u_r0
        k = np.arange(1, 11)
        fourier = np.hypot(*(2 / u.size * np.array([np.cos(np.outer(k, r.theta_rad)) @ u,
                                                   np.sin(np.outer(k, r.theta_rad)) @ u])))
        amp = np.array([A[n] * part[(n, "radial")] for n in k])
        aa.plot(k, amp / amp[0], "o-", ms=4, label=f"|A| eta, {label}")
        aa.plot(k, fourier / fourier[0], "k+", ms=7)
        radial_max.append(int(k[np.argmax(amp)]))
        fourier_max.append(int(k[np.argmax(fourier)]))
        fourier_gap.append(float(np.abs(amp - fourier).max() / fourier.max()))
        radial_rows += [(d, n, part[(n, "radial")], A[n], a, f) for n, a, f in zip(k, amp, fourier)]
        closed, QA = harmonic_balance(tyre.params, r, k)
        field = 2 / u.size * np.array([np.cos(np.outer(k, r.theta_rad)) @ u,
                                       np.sin(np.outer(k, r.theta_rad)) @ r.u_theta_m]).T
        balance_gap.append(float(np.abs(closed - field).max() / np.abs(field).max()))
        load_ratio.append(float(QA[1] / QA[0]))
        check(np.argmax(rad) == 0, f"{label}: unit-norm modes: the radial maximum is at n = 1 "
                                   f"({1e3 * rad[0]:.2f} mm, n = 2: {1e3 * rad[1]:.2f} mm)")
        check(rad.max() > tan.max(), f"{label}: the radial group dominates ({1e3 * rad.max():.2f} vs "
                                     f"{1e3 * tan.max():.3f} mm)")
        check(rad[n_r == 40][0] < 0.05 * rad.max() and np.mean(rad[20:40]) < np.mean(rad[1:10]),
              f"{label}: radial participation decays with n")
        check(np.argmax(tan) == 0, f"{label}: breathing dominates the tangential group")
        breadth.append(float(np.mean(rad[(n_r >= 10) & (n_r <= 40)] / rad.max())))
    write_csv("fig09-10_participation.csv", ["deflection_m", "n", "group", "amplitude_m"], rows)
    for ax, title in ((ar, "radial group"), (at, "tangential group (breathing: load part)")):
        ax.set(xlabel="harmonic n", ylabel="participation (mm)", title=f"Fig. 9: {title}")
    write_csv("fig09_radial_amplitude.csv", ["deflection_m", "n", "eta_unit_norm_m", "abs_A", "radial_amplitude_m",
                                              "fourier_u_r_m"], radial_rows)
    aa.axhline(1.0, color="0.6", lw=0.8)
    aa.set(xlabel="harmonic n", ylabel="radial amplitude / its n = 1 value",
           title="Fig. 9: unit radial amplitude (+: Fourier of u_r)")
    for ax, title in ((br, "radial group"), (bt, "tangential group")):
        ax.set(xlabel="harmonic n", ylabel="participation / max", title=f"Fig. 10: normalised, {title}")
    save(fig9, "fig09_participation.png")
    save(fig10, "fig10_participation_normalised.png")
    check(max(fourier_gap) < 0.02,  # measured 0.94-1.00 %: the extensional branch of each n, which the Fourier amplitude adds
          "the radial amplitudes |A| eta of the radial modes equal the Fourier amplitudes of u_r (n = 1..10) to "
          + ", ".join(f"{100 * g:.2f} %" for g in fourier_gap) + " of the largest")
    # 40 mm sits within 0.13 % (Fourier) / 0.98 % (|A| eta) of the switch: only the ends and one switch are checked
    check(radial_max[0] == fourier_max[0] == 2 and radial_max[-1] == fourier_max[-1] == 1
          and all(a >= b for a, b in zip(radial_max, radial_max[1:])) and all(a >= b for a, b in zip(fourier_max, fourier_max[1:])),
          "unit radial amplitude: the radial maximum switches with deflection, n = " + ", ".join(map(str, radial_max))
          + " at 10-50 mm (the Fourier amplitude of u_r: n = " + ", ".join(map(str, fourier_max)) + ")")
    # measured 3e-14 to 1.3e-13 on the exact friction path (3e-15 to 1e-14 on IPOPT's); both stop their
    # stationarity at 1e-11 of the force scale
    check(max(balance_gap) < 1e-12,
          "the field's harmonics n = 1..10 equal the closed-form harmonic balance K_n^-1 Q_n / (pi R) of MODEL.md 2.1 "
          "to " + ", ".join(f"{g:.0e}" for g in balance_gap) + " of the largest")
    comp = [np.linalg.inv(ring_matrix(tyre.params, n))[0, 0] for n in (1, 2, 3)]
    check(comp[1] > comp[0] > comp[2], "the ring's static radial compliance [K_n^-1]_00 peaks at n = 2: "
          + ", ".join(f"{1e7 * c:.3f}e-7" for c in comp) + " m^2/N at n = 1, 2, 3")
    print("  radial load spectrum Q_A,2 / Q_A,1 at 10-50 mm: " + ", ".join(f"{q:.4f}" for q in load_ratio)
          + f" (compliance ratio c_1 / c_2 = {comp[0] / comp[1]:.4f})")
    check(load_ratio[0] > comp[0] / comp[1] > load_ratio[-1] and all(a > b for a, b in zip(load_ratio, load_ratio[1:])),
          "the switch follows from the two: the load spectrum ratio Q_A,2 / Q_A,1 falls with deflection through "
          "the compliance ratio c_1 / c_2")
    check(breadth[0] > breadth[-1], "lower deflection involves a broader range of modes: mean normalised radial "
                                    "participation over n = 10..40 is " + ", ".join(f"{b:.3f}" for b in breadth))
    return check.report()


if __name__ == "__main__":
    main()
