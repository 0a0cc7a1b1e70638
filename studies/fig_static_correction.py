"""Static correction against plain truncation over the cut-off (issue 10, new study (c)).

For each cut-off, the vertical load and the vertical pressure of a reduced model, plain (breathing kept,
as the paper's reduced models) and with the static correction (the cut modes respond quasi-statically,
docs/MODEL.md 2.3), are compared with the complete model at 30 mm (frictionless), for both sidewalls.
With the linear sidewall the correction reproduces the complete model to the solver's tolerance at
every cut-off; with the string sidewall it is exact for the linearised strings and carries their
nonlinear remainder on the window, so a small first-order error remains.
"""

from casadi_tyre import Tyre

from _common import Checks, plt, save, write_csv

CUTS = (100.0, 130.0, 180.0, 200.0, 400.0, 1000.0)
DEFLECTION = 0.03


def errors(result, reference):
    """(relative load error, largest nodewise vertical pressure error / reference peak)."""
    load = result.vertical_load_N / reference.vertical_load_N - 1
    a = dict(zip(result.contact.node.tolist(), result.contact.pressure_vertical_Pa.tolist()))
    b = dict(zip(reference.contact.node.tolist(), reference.contact.pressure_vertical_Pa.tolist()))
    pressure = max(abs(a.get(k, 0.0) - b.get(k, 0.0)) for k in set(a) | set(b)) / reference.peak_pressure_vertical_Pa
    return load, pressure


def main():
    check = Checks("static correction")
    rows, table = [], {}
    for sidewall in ("linear", "string"):
        ref = Tyre(sidewall=sidewall).solve_static(DEFLECTION, mu=0.0)
        for f_cut in CUTS:
            for corrected in (False, True):
                r = Tyre(sidewall=sidewall, modes=f_cut, static_correction=corrected).solve_static(DEFLECTION, mu=0.0)
                load, pressure = errors(r, ref)
                table[sidewall, f_cut, corrected] = (load, pressure, r.force_balance_relative)
                rows.append((sidewall, f_cut, "corrected" if corrected else "plain", load, pressure,
                             r.force_balance_N[1] / r.vertical_load_N, r.solver.time_s))
    write_csv("fig_static_correction.csv", ["sidewall", "f_cut_hz", "model", "load_error", "pressure_error_of_peak",
                                            "force_balance_relative", "solver_time_s"], rows)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, k, name in ((axes[0], 0, "vertical load"), (axes[1], 1, "vertical pressure (of peak)")):
        for sidewall, colour in (("linear", "C0"), ("string", "C1")):
            for corrected, style in ((False, "o--"), (True, "s-")):
                values = [max(abs(table[sidewall, f, corrected][k]), 1e-13) for f in CUTS]
                ax.semilogy(CUTS, values, style, color=colour,
                            label=f"{sidewall}, {'corrected' if corrected else 'plain'}")
        ax.set(xscale="log", xlabel="cut-off (Hz)", ylabel=f"|error| of the {name}",
               title=f"{name}, {1e3 * DEFLECTION:.0f} mm")
    save(fig, "fig_static_correction.png")
    print("  |load error| / |pressure error| (of peak), plain -> corrected:")
    for sidewall in ("linear", "string"):
        for f in CUTS:
            p, c = table[sidewall, f, False], table[sidewall, f, True]
            print(f"    {sidewall:6} {f:6.0f} Hz: {abs(p[0]):.2e} / {p[1]:.2e} -> {abs(c[0]):.2e} / {c[1]:.2e}")
    linear = [table["linear", f, True] for f in CUTS]
    check(all(abs(e[0]) <= 1e-8 and e[1] <= 1e-8 for e in linear),
          "linear sidewall: corrected = complete at every cut-off (load and pressure within 1e-8)")
    check(all(e[2] <= 1e-8 for e in linear), "linear sidewall: the corrected models balance the wheel force")
    check(all(table["linear", f, False][1] > 0.05 for f in CUTS[:4]),
          "plain truncation below 400 Hz misses the pressure by more than 5 % of its peak")
    string = [(table["string", f, False], table["string", f, True]) for f in CUTS]
    check(all(c[1] < 0.1 * p[1] for p, c in string),
          "string sidewall: the correction cuts the pressure error at least tenfold at every cut-off")
    check(all(abs(table["string", f, True][0]) < 5e-3 for f in CUTS if f >= 180),
          "string sidewall: corrected load within 0.5 % from the paper's 180 Hz model up")
    check(all(abs(table["string", f, True][0]) < abs(table["string", f, False][0]) for f in CUTS if f < 180),
          "string sidewall: below 180 Hz the correction reduces the load error (the strings' nonlinearity in "
          "the cut modes outside the window stays: 5 % at 100 Hz)")
    return check.report()


if __name__ == "__main__":
    main()
