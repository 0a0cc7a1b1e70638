"""Static correction against plain truncation over the cut-off (issue 10, new study (c)).

For each cut-off, the vertical load and the vertical pressure of a reduced model, plain (breathing kept,
as the paper's reduced models) and with the static correction (the cut modes respond quasi-statically,
docs/MODEL.md 2.3), are compared with the complete model at 10, 30 and 50 mm (frictionless), for both sidewalls.
With the linear sidewall the correction reproduces the complete model to the solver's tolerance at
every cut-off; with the string sidewall it is exact for the linearised strings and carries their
nonlinear remainder on the window, so a small first-order error remains.
"""

from casadi_tyre import Tyre

from _common import Checks, plt, save, write_csv

CUTS = (100.0, 130.0, 180.0, 200.0, 400.0, 1000.0)
DEFLECTIONS = (0.01, 0.03, 0.05)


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
        tyres = {(f, c): Tyre(sidewall=sidewall, modes=f, static_correction=c) for f in CUTS for c in (False, True)}
        complete = Tyre(sidewall=sidewall)
        for d in DEFLECTIONS:
            ref = complete.solve_static(d, mu=0.0)
            for (f_cut, corrected), tyre in tyres.items():
                r = tyre.solve_static(d, mu=0.0)
                load, pressure = errors(r, ref)
                table[sidewall, d, f_cut, corrected] = (load, pressure, r.force_balance_relative)
                rows.append((sidewall, d, f_cut, "corrected" if corrected else "plain", load, pressure,
                             r.force_balance_N[1] / r.vertical_load_N, r.solver.time_s))
    write_csv("fig_static_correction.csv", ["sidewall", "deflection_m", "f_cut_hz", "model", "load_error",
                                            "pressure_error_of_peak", "force_balance_relative", "solver_time_s"], rows)
    fig, axes = plt.subplots(2, len(DEFLECTIONS), figsize=(14, 7.5))
    for j, d in enumerate(DEFLECTIONS):
        for i, (k, name) in enumerate(((0, "vertical load"), (1, "vertical pressure (of peak)"))):
            ax = axes[i, j]
            for sidewall, colour in (("linear", "C0"), ("string", "C1")):
                for corrected, style in ((False, "o--"), (True, "s-")):
                    values = [max(abs(table[sidewall, d, f, corrected][k]), 1e-13) for f in CUTS]
                    ax.semilogy(CUTS, values, style, color=colour,
                                label=f"{sidewall}, {'corrected' if corrected else 'plain'}")
            ax.set(xscale="log", xlabel="cut-off (Hz)", ylabel=f"|error| of the {name}",
                   title=f"{name}, {1e3 * d:.0f} mm")
    save(fig, "fig_static_correction.png")
    print("  |load error| / |pressure error| (of peak), plain -> corrected:")
    for sidewall in ("linear", "string"):
        for d in DEFLECTIONS:
            for f in CUTS:
                p, c = table[sidewall, d, f, False], table[sidewall, d, f, True]
                print(f"    {sidewall:6} {1e3 * d:3.0f} mm {f:6.0f} Hz: {abs(p[0]):.2e} / {p[1]:.2e} -> "
                      f"{abs(c[0]):.2e} / {c[1]:.2e}")
    linear = [table["linear", d, f, True] for d in DEFLECTIONS for f in CUTS]
    check(all(abs(e[0]) <= 1e-8 and e[1] <= 1e-8 for e in linear),
          "linear sidewall: corrected = complete at every cut-off and deflection (load and pressure within 1e-8)")
    check(all(e[2] <= 1e-8 for e in linear), "linear sidewall: the corrected models balance the wheel force")
    check(all(table["linear", d, f, False][1] > 0.05 for d in DEFLECTIONS for f in CUTS[:4]),
          "plain truncation below 400 Hz misses the pressure by more than 5 % of its peak at every deflection")
    string = [(table["string", d, f, False], table["string", d, f, True]) for d in DEFLECTIONS for f in CUTS]
    gain = min(p[1] / c[1] for p, c in string)
    check(gain > 8,  # measured: 9.9 at 50 mm / 130 Hz, 10.2 at 50 mm / 180 Hz, >= 35 elsewhere
          f"string sidewall: the correction cuts the pressure error at every cut-off and deflection, at least "
          f"{gain:.1f}-fold")
    for d in DEFLECTIONS:
        worst = max(abs(table["string", d, f, True][0]) for f in CUTS if f >= 180)
        check(worst < 5e-3, f"string sidewall, {1e3 * d:.0f} mm: corrected load within 0.5 % from the paper's 180 Hz "
                            f"model up (worst {100 * worst:.2f} %)")
    check(all(abs(table["string", d, f, True][0]) < abs(table["string", d, f, False][0])
              for d in DEFLECTIONS for f in CUTS if f < 180),
          "string sidewall: below 180 Hz the correction reduces the load error (the strings' nonlinearity in "
          "the cut modes outside the window stays)")
    return check.report()


if __name__ == "__main__":
    main()
