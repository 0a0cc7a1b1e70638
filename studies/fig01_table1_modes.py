"""Fig. 1 and Table 1: ring mode shapes and frequencies; which modes fall below each cut-off."""

from casadi_tyre import ModalBasis, load_parameters, ring_modes, select_modes
from casadi_tyre.plotting import plot_modes

from _common import CUT_OFFS, OUTPUT, Checks, write_csv

PAPER_FIG1 = {1: 88.0, 2: 108.0, 3: 127.0, 4: 149.0, 5: 173.0}


def main():
    params = load_parameters()
    check = Checks("Fig. 1 / Table 1")
    modes = ring_modes(params)
    write_csv("fig01_modes.csv", ["n", "group", "frequency_hz"], [(m.n, m.group, m.frequency_hz) for m in modes])
    OUTPUT.mkdir(parents=True, exist_ok=True)
    plot_modes(ModalBasis(params), OUTPUT / "fig01_modes.png")
    radial = {m.n: m.frequency_hz for m in modes if m.group == "radial"}
    worst = max(abs(radial[n] / f - 1) for n, f in PAPER_FIG1.items())
    check(worst <= 0.01, f"radial n = 1..5 within 1 % of the paper's 88-173 Hz (worst {100 * worst:.2f} %)")
    check(all(radial[n + 1] > radial[n] for n in range(1, 100)), "radial frequency rises with n")
    rows = []
    for f_cut in (*CUT_OFFS, None):
        kept = select_modes(modes, "complete" if f_cut is None else f_cut)
        rad = [m.n for m in kept if m.group == "radial"]
        tan = [m.n for m in kept if m.group == "tangential"]
        rows.append(("complete" if f_cut is None else f"{f_cut:g}", len(kept), len(rad), max(rad, default=0),
                     len(tan), "yes" if 0 in tan else "no", sum(2 if m.n else 1 for m in kept)))
    write_csv("table1_cutoffs.csv", ["f_cut_hz", "modes_n_group", "radial", "highest_radial_n", "tangential",
                                     "breathing_kept", "basis_columns"], rows)
    print("  Table 1: f_cut | (n, group) modes | radial (highest n) | tangential | breathing | basis columns")
    for r in rows:
        print(f"  {r[0]:>8} | {r[1]:4d} | {r[2]:3d} (n <= {r[3]:3d}) | {r[4]:3d} | {r[5]:>3} | {r[6]}")
    check(all(a[1] < b[1] for a, b in zip(rows, rows[1:])), "a higher cut-off keeps more modes")
    check(rows[-1][6] == 4 * params.n_max + 2, f"the complete model has 4 n_max + 2 = {4 * params.n_max + 2} columns")
    return check.report()


if __name__ == "__main__":
    main()
