"""Horizontal pressure against tread depth (issue 10, new study (a)): sign and size of p_x for l_tread from
0.5 to 20 mm at 30 mm deflection, mu = 1, linear sidewall, complete model (linear kinematics).

Two effects compete at a tread element stuck where it touched down (docs/MODEL.md 4, studies/README.md):
- the **tread rotation**: the belt normal at angle theta turns vertical as the belt flattens, so the tip,
  l_tread below the belt, moves towards the contact centre by about l_tread * theta;
- the **inextensible flattening**: a belt point at arc length R theta from the centre lands at x = R theta
  on the flat road instead of R sin(theta), i.e. it moves outwards by about R theta^3 / 6.

Closed-form picture (independent of the solver; it only takes the nodes in contact from the result): an
element touches down at its free-tip position on the undeformed circle, (R + l) sin(theta), and ends on
the flattened, inextensible belt at R theta with a vertical normal, so its shear on the tyre is
proportional to (R + l) sin(theta) - R theta (positive: outwards on the front half). Then

- the shear changes sign along the contact at theta_0 with sin(theta_0)/theta_0 = R / (R + l)
  (theta_0 ~ sqrt(6 l / R)): outwards on the tyre inside, inwards beyond;
- the front half's resultant sum_i [(R + l) sin(theta_i) - R theta_i] (equal tangential stiffness per
  element) vanishes at l* = R (sum theta_i / sum sin(theta_i) - 1) ~ R theta_c^2 / 12.

The study measures the model's resultant, its zero crossing in l_tread, and the position of the sign
change along the contact, and checks them against this picture. Exact kinematics (kinematics =
"nonlinear", 64 s per frictional solve) are run only with ``--exact`` (numbers in studies/README.md).
"""

from __future__ import annotations

import sys

import numpy as np

from casadi_tyre import Tyre

from _common import Checks, in_contact, plt, save, write_csv

L_TREAD = (0.0005, 0.001, 0.0015, 0.002, 0.0025, 0.003, 0.004, 0.005, 0.0075, 0.010, 0.015, 0.020)
DEFLECTION = 0.03
EXACT_L_TREAD = (0.0005, 0.001, 0.002, 0.003)  # with --exact: about 1-2.5 min per frictional solve


def measure(tyre: Tyre, l_tread: float) -> dict:
    r = tyre.solve_static(DEFLECTION, mu=1.0)
    p = tyre.params
    x, pv, ph = in_contact(r)
    area = p.b * 2 * np.pi * p.R / p.n_nodes
    front = x > 0.25 * p.R * 2 * np.pi / p.n_nodes  # the front half, without the centre element (p_x = 0 there)
    outward = ph * np.sign(x)  # road on tyre, positive = away from the contact centre
    c = r.contact
    nodes = c.node[c.in_contact]  # in the order of x, as in_contact's arrays
    theta = np.abs(np.angle(np.exp(1j * r.theta_rad[nodes])))
    # the model's sign change along the front half: first element (from the centre) whose shear points inwards
    xf, of = x[front], outward[front]
    inward = np.flatnonzero(of < -1e-6 * np.abs(of).max())
    if inward.size == 0:
        x_change = np.nan  # outwards over the whole front
    elif inward[0] == 0:
        x_change = 0.0
    else:
        k = inward[0]  # linear interpolation of the zero between elements k - 1 and k
        x_change = xf[k - 1] + (xf[k] - xf[k - 1]) * of[k - 1] / (of[k - 1] - of[k])
    th = theta[front]
    theta_0 = _theta_zero(p.R, l_tread)
    return {"l_tread_m": l_tread, "load_N": r.vertical_load_N, "half_length_m": 0.5 * r.contact_length_m,
            "front_resultant_N": float(ph[front].sum() * area),
            "peak_outward_Pa": float(outward.max()), "peak_inward_Pa": float(-outward.min()),
            "edge_outward_Pa": float(0.5 * (outward[0] + outward[-1])),
            "x_change_m": x_change, "x_change_predicted_m": p.R * theta_0,
            "l_star_predicted_m": float(p.R * (th.sum() / np.sin(th).sum() - 1)),
            "slope_rigid_N_per_m": float(p.k_tread_t * area * np.sin(th).sum()), "x": x, "outward": outward}


def _theta_zero(R: float, l: float) -> float:
    """theta_0 > 0 with (R + l) sin(theta_0) = R theta_0 (Newton from sqrt(6 l / R))."""
    t = np.sqrt(6 * l / R)
    for _ in range(30):
        f = (R + l) * np.sin(t) - R * t
        t -= f / ((R + l) * np.cos(t) - R)
    return float(t)


def zero_crossing(ls, values) -> float:
    """l where the sampled curve changes sign (linear interpolation; exactly one change is checked)."""
    k = np.flatnonzero(np.diff(np.sign(values)) != 0)[0]
    return float(ls[k] - values[k] * (ls[k + 1] - ls[k]) / (values[k + 1] - values[k]))


def main(exact: bool = False):
    check = Checks("p_x against l_tread")
    results = {"linear": [measure(Tyre(sidewall="linear", overrides={"l_tread": lt}), lt) for lt in L_TREAD]}
    if exact:
        results["nonlinear"] = [measure(Tyre(sidewall="linear", overrides={"l_tread": lt}, kinematics="nonlinear"), lt)
                                for lt in EXACT_L_TREAD]
    keys = ("l_tread_m", "load_N", "half_length_m", "front_resultant_N", "peak_outward_Pa", "peak_inward_Pa",
            "edge_outward_Pa", "x_change_m", "x_change_predicted_m", "l_star_predicted_m")
    write_csv("fig_px_tread_depth.csv", ["kinematics", *keys],
              [(k, *(row[c] for c in keys)) for k, rows in results.items() for row in rows])
    lin = results["linear"]
    ls = np.array([row["l_tread_m"] for row in lin])
    front = np.array([row["front_resultant_N"] for row in lin])

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    for row in lin:
        if row["l_tread_m"] in (0.0005, 0.001, 0.002, 0.003, 0.005, 0.010, 0.020):
            a.plot(1e3 * row["x"], 1e-3 * row["outward"], ".-", ms=3, label=f"l_tread = {1e3 * row['l_tread_m']:g} mm")
    a.axhline(0, color="0.6", lw=0.8)
    a.set(xlabel="X (mm)", ylabel="p_x on the tyre, outwards positive (kPa)",
          title=f"p_x along the contact, d = {1e3 * DEFLECTION:.0f} mm, mu = 1")
    b.plot(1e3 * ls, front, "o-", label="model: front-half resultant (linear kinematics)")
    for k, rows in results.items():
        if k != "linear":
            b.plot([1e3 * r["l_tread_m"] for r in rows], [r["front_resultant_N"] for r in rows], "s--",
                   label="model, exact kinematics")
    l_star = zero_crossing(ls, front)
    l_pred = float(np.mean([row["l_star_predicted_m"] for row in lin]))
    b.axvline(1e3 * l_pred, color="C3", ls=":", label=f"closed form l* = R(sum theta / sum sin theta - 1) = {1e3 * l_pred:.2f} mm")
    b.axhline(0, color="0.6", lw=0.8)
    b.set(xlabel="l_tread (mm)", ylabel="sum of F_x over the front half (N, + outwards)",
          title="sign and size of the shear on the tyre")
    save(fig, "fig_px_tread_depth.png")

    print("  front resultant (N) at l_tread (mm) " + ", ".join(f"{1e3 * l:g}: {f:.1f}" for l, f in zip(ls, front)))
    print(f"  zero crossing l* = {1e3 * l_star:.3f} mm (model), {1e3 * l_pred:.3f} mm (closed form)")
    for row in lin:
        print(f"    l = {1e3 * row['l_tread_m']:5.1f} mm: sign change at x = {1e3 * row['x_change_m']:6.1f} mm "
              f"(closed form {1e3 * row['x_change_predicted_m']:6.1f} mm, half length {1e3 * row['half_length_m']:.1f} mm), "
              f"peak out/in {1e-3 * row['peak_outward_Pa']:.1f} / {1e-3 * row['peak_inward_Pa']:.1f} kPa, "
              f"edge {1e-3 * row['edge_outward_Pa']:+.1f} kPa")
    for k, rows in results.items():
        if k != "linear":
            print(f"  {k}: " + ", ".join(f"l = {1e3 * r['l_tread_m']:g} mm: {r['front_resultant_N']:.1f} N, change at "
                                        f"{1e3 * r['x_change_m']:.1f} mm" for r in rows))
    check(np.count_nonzero(np.diff(np.sign(front))) == 1 and front[0] < 0 < front[-1],
          "the front-half shear on the tyre changes sign once: inwards for thin treads, outwards for thick ones")
    # two effects: the rotation term grows like l_tread, the flattening term does not depend on it, so the
    # resultant is affine in l_tread while the contact hardly changes (0.5-5 mm: half length 90.7-91.1 mm)
    thin = ls <= 0.005
    slope, offset = np.polyfit(ls[thin], front[thin], 1)
    residual = np.abs(np.polyval([slope, offset], ls[thin]) - front[thin]).max()
    check(residual < 0.01 * np.abs(front[thin]).max(),  # measured 0.31 % of the largest |resultant|
          f"two effects, one growing with l_tread: the resultant is affine in l_tread (0.5-5 mm) to "
          f"{100 * residual / np.abs(front[thin]).max():.2f} % (slope {1e-3 * slope:.1f} N/mm, offset {offset:.1f} N)")
    rigid = np.mean([row["slope_rigid_N_per_m"] for row in lin if row["l_tread_m"] <= 0.005])
    check(slope < rigid, f"the tread-rotation slope {1e-3 * slope:.1f} N/mm is below the rigid-carcass value "
                         f"k_t b ds sum sin(theta) = {1e-3 * rigid:.1f} N/mm (the belt yields to the tread's own shear)")
    check(abs(l_star / l_pred - 1) < 0.2,  # measured 13 %
          f"the crossing l* = {1e3 * l_star:.2f} mm is within 20 % of the closed form {1e3 * l_pred:.2f} mm")
    xs = [(row["x_change_m"], row["x_change_predicted_m"], row["half_length_m"]) for row in lin]
    inside = [(m, q) for m, q, a in xs if q < 0.7 * a]
    check(len(inside) >= 4 and all(0.8 < m / q <= 1.0 for m, q in inside),  # measured 0.877-0.957
          "where the closed-form sign change lies in the inner 70 % of the contact, the model's is at "
          + ", ".join(f"{m / q:.3f}" for m, q in inside) + " of sqrt-rule position R theta_0")
    moving = [m for m, _, _ in xs if not np.isnan(m)]
    check(all(a < b for a, b in zip(moving, moving[1:])) and np.isnan(xs[L_TREAD.index(0.010)][0]),
          "the sign change moves outwards with l_tread and leaves the contact by l_tread = 10 mm "
          "(the default: outwards over the whole front, the paper's 'inwards' on the road)")
    if exact:
        ex = results["nonlinear"]
        le = np.array([r["l_tread_m"] for r in ex])
        fe = np.array([r["front_resultant_N"] for r in ex])
        slope_e, offset_e = np.polyfit(le, fe, 1)
        print(f"  exact kinematics: slope {1e-3 * slope_e:.1f} N/mm, offset {offset_e:.1f} N, "
              f"l* = {-1e3 * offset_e / slope_e:.3f} mm")
        check(abs(slope_e / slope - 1) < 0.05,  # measured 1.3 %
              f"exact kinematics keep the tread-rotation slope ({1e-3 * slope_e:.1f} against {1e-3 * slope:.1f} N/mm): "
              "the normal's rotation is the same to O(beta^3)")
        check(-offset_e < 0.5 * -offset,
              f"and carry a much smaller flattening term ({offset_e:.1f} against {offset:.1f} N): most of the linear "
              "model's inward shear is the spurious (1/2) beta^2 stretch of its belt; the crossing moves from "
              f"{1e3 * l_star:.2f} to {-1e3 * offset_e / slope_e:.2f} mm")
    return check.report()


if __name__ == "__main__":
    main(exact="--exact" in sys.argv[1:])
