"""Fig. 11: the belt along the contact (30 mm, linear sidewall) against its mode-shape content."""

import numpy as np

from casadi_tyre import Tyre

from _common import Checks, plt, save, write_csv


def main():
    tyre = Tyre(sidewall="linear")
    check = Checks("Fig. 11")
    r = tyre.solve_static(0.03, mu=1.0)
    b = tyre.model.basis
    th = np.angle(np.exp(1j * b.theta))
    near = np.abs(th) < 0.8
    order = np.argsort(th[near])
    u = r.u_r_m - r.inflation.u_r0
    fig, ax = plt.subplots(figsize=(7, 4.2))
    ax.plot(th[near][order], 1e3 * u[near][order], "k-", lw=2.2, label="belt u_r (complete)")
    n_of = np.array([m.n for m, _ in b.columns])
    radial = np.array([m.group == "radial" for m, _ in b.columns])
    rows, errors = [], []
    for n_max in (2, 5, 10, 20, 40):
        keep = (radial & (n_of <= n_max)) | (n_of == 0)
        eta = np.where(keep, r.eta, 0.0)
        eta[b.breathing_column] -= r.inflation.u_r0
        approx = b.phi_r @ eta
        err = float(np.abs(approx - u)[near].max() / np.abs(u).max())
        errors.append(err)
        ax.plot(th[near][order], 1e3 * approx[near][order], "--", lw=1, label=f"radial modes n <= {n_max}")
        rows += [(n_max, t_, a) for t_, a in zip(th[near][order], approx[near][order])]
    half = np.arcsin(r.contact_length_m / 2 / tyre.params.R)
    ax.axvspan(-half, half, color="C3", alpha=0.08, label="contact")
    ax.set(xlabel="theta (rad, 0 = contact centre)", ylabel="radial displacement u_r - u_r0 (mm)",
           title="Fig. 11: belt shape along the contact and its radial-mode content, d = 30 mm")
    save(fig, "fig11_belt_shape.png")
    write_csv("fig11_belt_shape.csv", ["highest_radial_n", "theta_rad", "u_r_m"], rows)
    check(all(a > b for a, b in zip(errors, errors[1:])),
          "the flattened belt needs more and more radial modes: max error " + ", ".join(f"{e:.3f}" for e in errors))
    flat = np.abs(th) < 0.5 * half
    y = -(tyre.params.R + r.u_r_m) * np.cos(b.theta) + r.u_theta_m * np.sin(b.theta)
    check(np.ptp(y[flat]) < 0.1 * np.abs(u).max(),
          f"the belt is flat along the central half of the contact (height varies {1e3 * np.ptp(y[flat]):.2f} mm)")
    return check.report()


if __name__ == "__main__":
    main()
