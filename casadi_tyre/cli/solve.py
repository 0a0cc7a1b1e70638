"""Commands that solve the model: ``modes``, ``static``, ``transient``, ``rolling``."""

from __future__ import annotations

import argparse
import sys

from ..errors import ParameterError
from ..model.kinematics import KINEMATICS
from ..ring import ModalBasis
from .common import (add_common, add_correction, add_modes, emit, finish, modes_of, parameters_from, show_progress,
                     tyre_from, write_all)


def cmd_modes(args: argparse.Namespace) -> None:
    params = parameters_from(args)
    basis = ModalBasis(params, args.sidewall, modes_of(args), not args.no_breathing)
    listed = basis.modes
    if basis.radial_problem:  # listing is fine; solving with this selection is an error
        print(f"casadi-tyre: warning: {basis.radial_problem}", file=sys.stderr)
    rows = [
        {"n": m.n, "name": m.label, "group": m.group, "frequency_hz": m.frequency_hz,
         "damping_ratio": params.beta * m.omega / 2}
        for m in listed
    ]
    lines = [f"Ring modes: parameter set {params.source}, {args.sidewall} sidewall, n = 0..{params.n_max}",
             f"{'n':>4} {'mode':<11} {'frequency (Hz)':>15} {'damping ratio':>14}"]
    lines += [f"{r['n']:>4} {r['name']:<11} {r['frequency_hz']:>15.2f} {r['damping_ratio']:>14.4f}" for r in rows]
    kept = "complete model" if args.f_cut is None else f"f_cut = {args.f_cut:g} Hz"
    lines.append(f"{kept}: keeps {len(listed)} (n, group) modes = {basis.n_modes} basis modes "
                 f"(cos/sin pairs counted twice) of {4 * params.n_max + 2}")
    lines.append("(in (n, group) mode lists: breathing = (0, 'tangential'), extensional = group 'tangential')")
    if args.plot:
        from ..plotting import plot_modes

        write_all([(args.plot, lambda tmp: plot_modes(basis, tmp))])
        lines.append(f"plot written to {args.plot}")
    emit(args, {"parameters": params.to_dict(), "modes": rows}, "\n".join(lines))


def cmd_static(args: argparse.Namespace) -> None:
    names = None
    if args.sensitivities is not None:  # checked before any solving
        from ..identification.sensitivity import check_model_for_sensitivities, check_parameters

        names = check_parameters(args.sensitivities)
    tyre = tyre_from(args)
    if names is not None:
        check_model_for_sensitivities(tyre.model, tyre.params.mu if args.mu is None else args.mu)
    result = tyre.solve_static(args.deflection, mu=args.mu, increments=args.increments, verbose=args.verbose,
                               progress=show_progress(args), sensitivities=names, method=args.method, load=args.load)
    s = result.solver
    found = "" if args.load is None else f" (found for F_z = {args.load:g} N in {s.extra['deflection_solves']} solves)"
    lines = [
        f"Static contact: {args.sidewall} sidewall, {result.kinematics} kinematics, "
        f"d = {1e3 * result.deflection_m:.2f} mm{found}, mu = {result.mu:g}, "
        f"modes: {result.modes} ({tyre.model.basis.n_modes} basis modes), parameter set {tyre.params.source}",
        f"  inflation growth u_r0     {1e3 * result.inflation.u_r0:10.4f} mm",
        f"  vertical load F_z         {result.vertical_load_N:10.1f} N",
        f"  horizontal force F_x      {result.horizontal_force_N:10.3g} N",
        f"  contact length            {1e3 * result.contact_length_m:10.2f} mm "
        f"({int(result.contact.in_contact.sum())} elements)",
        f"  peak vertical pressure    {1e-3 * result.peak_pressure_vertical_Pa:10.1f} kPa",
        f"  peak |horizontal| press.  {1e-3 * result.peak_pressure_horizontal_Pa:10.2f} kPa",
        f"  wheel force Y             {result.wheel_force_N[1]:10.1f} N (balance against the contact forces "
        f"{result.force_balance_N[1]:+.3g} N{', static correction' if result.static_correction else ''})",
        f"  solver: {'Newton' if s.method == 'newton' else 'IPOPT'} {s.status}, {s.iterations} iterations in "
        f"{s.nlp_solves} NLP solve(s), {s.increments} increment(s), {s.time_s:.3f} s" if s.nlp_solves else
        f"  solver: exact friction path {s.status}, {s.extra.get('events', 0)} events at "
        f"{s.increments} breakpoint(s), {s.extra.get('steps', 0)} steps, {s.iterations} Newton iterations, "
        f"{s.time_s:.3f} s" if s.method == "newton-path" else
        f"  solver: none needed ({s.status}: no tread tip reaches the road, the inflated state is the "
        f"equilibrium), {s.time_s:.3f} s",
    ]
    if result.sensitivities is not None:
        sens = result.sensitivities
        lines.append("  exact sensitivities (all outputs in --json):")
        lines.append(f"    {'parameter':<10} {'d F_z / d p':>14} {'d peak p_y / d p':>18} {'elasticity of F_z':>18}")
        for n in sens.parameters:
            value = tyre.params[n] if n != "deflection" else result.deflection_m
            dF = sens['vertical_load_N'][n]
            el = value * dF / result.vertical_load_N if result.vertical_load_N else 0.0
            lines.append(f"    {n:<10} {dF:>14.6g} {sens['peak_pressure_vertical_Pa'][n]:>18.6g} {el:>18.4g}")
        lines += [f"  warning: {w}" for w in sens.warnings]
    finish(args, result, "plot_static", "contact distribution", lines)


def cmd_transient(args: argparse.Namespace) -> None:
    tyre = tyre_from(args)
    result = tyre.run_transient(args.deflection, args.ramp_time, args.hold_time, mu=args.mu,
                                compile=not args.no_compile, method=args.solver,
                                progress=show_progress(args))
    s, f = result.solver, result.final
    ev = result.events
    lines = [
        f"Transient: {args.sidewall} sidewall, {f.kinematics} kinematics, d = {1e3 * args.deflection:.2f} mm, "
        f"ramp {args.ramp_time:g} s, "
        f"hold {args.hold_time:g} s, mu = {result.mu:g}, modes: {f.modes} ({tyre.model.basis.n_modes} basis modes)",
        f"  final vertical load       {f.vertical_load_N:10.1f} N",
        f"  contact length            {1e3 * f.contact_length_m:10.2f} mm ({int(f.contact.in_contact.sum())} elements)",
        f"  peak vertical pressure    {1e-3 * f.peak_pressure_vertical_Pa:10.1f} kPa",
        f"  settled ({result.settling['criterion']}): {result.settling['value']:.2e}"
        f" -> {'yes' if result.settling['settled'] else 'NO'}",
        f"  events: {', '.join(f'{k} {v}' for k, v in ev.items())}",
        f"  integrator: {s.extra['method']} ({s.extra['plugin']}), "
        f"{s.extra['steps'] if s.extra['steps'] is not None else 'n/a (compiled)'} steps, {s.time_s:.2f} s wall, "
        f"compiled {s.extra['compiled']} (compile {s.extra['compile_time_s']:.1f} s"
        f"{', cached' if s.extra.get('compile_cached') else ''})",
    ]
    finish(args, result, "plot_transient", "history", lines)


def cmd_rolling(args: argparse.Namespace) -> None:
    from ..simulation import Tyre

    tyre = Tyre(parameters_from(args), args.sidewall, modes_of(args))
    extra = {} if args.steady else {"duration": args.duration, "cleat": args.cleat}
    if args.steady and (args.duration is not None or args.cleat is not None):
        raise ParameterError("--duration and --cleat belong to transient rolling; drop --steady")
    if args.drum_radius is not None:  # steady or transient (a cleat then sits on the drum)
        extra["drum_radius"] = args.drum_radius
    r = tyre.run_rolling(args.deflection, args.speed, slip=args.slip, torque=args.torque, mu=args.mu,
                         load=args.load, steady=args.steady, refine=args.refine, **extra)
    s, pw = r.solver, r.power_W
    if not args.steady:
        h = r.history
        lines = [f"Transient rolling: d = {1e3 * r.deflection_m:.2f} mm, V = {r.speed_m_s:g} m/s, slip K = "
                 f"{r.slip_ratio:g}{', cleat %g x %g m' % tuple(args.cleat) if args.cleat else ''}"
                 f"{', on a drum, R_d = %g m' % r.drum_radius_m if r.rig == 'drum' else ''}, "
                 f"{h['t_s'][-1]:.4g} s, {s['steps']} steps: {s['status']}",
                 f"  at the end: F_z {r.vertical_load_N:.1f} N, F_x {r.longitudinal_force_N:.2f} N, "
                 f"M {r.wheel_torque_Nm:.2f} N*m",
                 f"  F_z range [{h['vertical_load_N'].min():.1f}, {h['vertical_load_N'].max():.1f}] N, F_x range "
                 f"[{h['longitudinal_force_N'].min():.1f}, {h['longitudinal_force_N'].max():.1f}] N",
                 f"  solver: {s['method']}, {s['iterations']} iterations, {s['time_s']:.2f} s"]
        return emit(args, r.to_dict(), "\n".join(lines))
    how = f"slip K = {r.slip_ratio:g}" if args.slip is not None else (
        f"torque {args.torque:g} N*m" if args.torque is not None else "free rolling")
    lines = [
        f"Steady rolling on {'a drum, R_d = %g m' % r.drum_radius_m if r.rig == 'drum' else 'the flat track'}: "
        f"{args.sidewall} sidewall, d = {1e3 * r.deflection_m:.2f} mm, V = {r.speed_m_s:g} m/s, {how}, "
        f"mu = {r.mu:g}, modes: {r.modes} ({tyre.model.basis.n_modes} basis modes)",
        f"  vertical load F_z         {r.vertical_load_N:10.1f} N",
        f"  longitudinal force F_x    {r.longitudinal_force_N:10.2f} N",
        f"  drive torque M            {r.wheel_torque_Nm:10.2f} N*m",
        f"  spin Omega                {r.spin_rad_s:10.4f} rad/s (slip ratio K = {r.slip_ratio:.5g})",
        f"  effective rolling radius  {1e3 * r.effective_rolling_radius_m:10.3f} mm",
        *([f"  rolling resistance F_r    {r.rolling_resistance_N:10.2f} N "
           f"(coefficient {r.rolling_resistance_N / r.vertical_load_N:.4f}"
           f"{', at the drum surface' if r.rig == 'drum' else ''})"] if r.free_rolling else []),
        f"  contact length            {1e3 * r.contact_length_m:10.2f} mm "
        f"({int(r.in_contact.sum())} window points, {int((r.state == 'slip').sum())} sliding)",
        f"  power in {pw['input']:.1f} W, dissipated {pw['dissipation']:.1f} W (balance {pw['balance_error']:+.2f} W)",
        f"  solver: {s['method']}, {s['status']}, {s['iterations']} iterations, {s['window_points']} window points, "
        f"{s['time_s']:.2f} s",
    ]
    emit(args, r.to_dict(), "\n".join(lines))


def register(sub, helps: dict[str, str]) -> None:
    """Add this module's commands to the subparsers ``sub``."""
    p = sub.add_parser("modes", help="ring mode frequencies and damping", description="List the ring modes.")
    add_common(p)
    add_modes(p, helps)
    p.add_argument("--plot", metavar="FILE", help="draw the first radial modes and breathing "
                   "(format by suffix, default .png)")
    p.set_defaults(func=cmd_modes)

    p = sub.add_parser("static", help="static contact equilibrium (Newton or IPOPT)",
                       description="Solve the static contact equilibrium at a road deflection or a vertical load.")
    add_common(p)
    axle = p.add_mutually_exclusive_group(required=True)
    axle.add_argument("--deflection", type=float, metavar="D", help=helps["deflection"])
    axle.add_argument("--load", type=float, metavar="F", help="vertical load in N, > 0 (the deflection is found)")
    p.add_argument("--mu", type=float, default=None, help=helps["mu"])
    add_modes(p, helps)
    p.add_argument("--increments", type=int, default=None, metavar="K",
                   help="uniform IPOPT load increments of the frictional path, valid range [1, 1000] "
                        "(default: the exact event-driven path where it applies, flat road and linear "
                        "kinematics without the static correction; else one per 2.5 mm, 12 at 30 mm)")
    p.add_argument("--method", choices=("auto", "newton", "ipopt"), default="auto",
                   help="static solver: newton (structured semismooth Newton at mu = 0, the exact friction path "
                        "at mu > 0; flat road only), ipopt (the NLP), auto (default: Newton where it applies, "
                        "IPOPT elsewhere and if Newton fails)")
    p.add_argument("--csv", metavar="FILE", help="write the contact pressure distribution as CSV")
    p.add_argument("--plot", metavar="FILE", help="plot pressures and the deformed belt "
                   "(format by suffix, default .png)")
    p.add_argument("--verbose", type=int, default=0, choices=(0, 1, 2),
                   help="0 silent (default), 1 fixed-point iterations (on stderr), 2 IPOPT's output too (on stdout)")
    p.add_argument("--kinematics", choices=KINEMATICS, default="linear",
                   help="belt kinematics: linear (MODEL.md, default) or nonlinear (geometrically exact strains, "
                        "follower pressure, exact tread normal; docs/MODEL.md section 10)")
    p.add_argument("--sensitivities", metavar="P,k_r,...", default=None,
                   help="exact derivatives of the results (load, pressures, belt, wheel force) with respect to these "
                        "parameters (schema names and 'deflection'; mu = 0 and the complete model only)")
    add_correction(p)
    p.set_defaults(func=cmd_static)

    p = sub.add_parser("transient", help="transient load case with event-driven contact switching",
                       description="Inflate, ramp the road to the deflection, hold; integrate with contact events.")
    add_common(p)
    p.add_argument("--deflection", type=float, required=True, metavar="D", help=helps["deflection"])
    p.add_argument("--ramp-time", type=float, default=0.05, metavar="T",
                   help="ramp duration in s, valid range (0, 100] (default 0.05)")
    p.add_argument("--hold-time", type=float, default=0.15, metavar="T",
                   help="hold duration in s, valid range [0, 100] (default 0.15)")
    p.add_argument("--mu", type=float, default=None, help=helps["mu"])
    add_modes(p, helps)
    p.add_argument("--solver", choices=("auto", "integrator", "stepper", "timestep"), default="auto",
                   help="CasADi integrator with events, the exponential event stepper (auto: by stiffness), "
                        "or the time-stepped numpy reference (the paper's algorithm) (default auto)")
    p.add_argument("--no-compile", action="store_true", help="run on CasADi's virtual machine (no C compiler)")
    p.add_argument("--kinematics", choices=KINEMATICS, default="linear",
                   help="belt kinematics: linear (default) or nonlinear (geometrically exact; complete model, "
                        "--solver integrator or auto; docs/MODEL.md section 10)")
    add_correction(p)
    p.add_argument("--csv", metavar="FILE", help="write the load and participation history as CSV")
    p.add_argument("--plot", metavar="FILE", help="plot load, participation history and final pressures "
                   "(format by suffix, default .png)")
    p.set_defaults(func=cmd_transient)

    p = sub.add_parser("rolling", help="rolling on a flat track: slip, longitudinal force, rolling resistance",
                       description="Roll the tyre at a fixed axle deflection on a road moving at --speed; "
                                   "impose the slip ratio or the drive torque (neither: free rolling).")
    add_common(p)
    axle = p.add_mutually_exclusive_group(required=True)
    axle.add_argument("--deflection", type=float, metavar="D", help=helps["deflection"])
    axle.add_argument("--load", type=float, metavar="F", help="vertical load in N (the deflection is found), > 0")
    p.add_argument("--speed", type=float, required=True, metavar="V", help="road speed in m/s, valid range (0, 100]")
    drive = p.add_mutually_exclusive_group()
    drive.add_argument("--slip", type=float, default=None, metavar="K",
                       help="slip ratio K = (Omega R_e - V)/V, valid range (-1, 1]; K > 0 drives")
    drive.add_argument("--torque", type=float, default=None, metavar="M", help="drive torque in N*m (spin direction)")
    p.add_argument("--steady", action="store_true", help="solve the steady state directly (default: march in time)")
    p.add_argument("--duration", type=float, default=None, metavar="T", help="transient: simulated time in s")
    p.add_argument("--cleat", type=float, nargs=2, default=None, metavar=("H", "L"),
                   help="transient: a rounded cleat of height H and length L (m) on the road")
    p.add_argument("--mu", type=float, default=None, help="friction coefficient, valid range (0, 5] (default: the set's)")
    p.add_argument("--refine", type=int, default=4, metavar="N",
                   help="tread points per node spacing, valid range [1, 64] (default 4)")
    p.add_argument("--drum-radius", type=float, default=None, metavar="R",
                   help="roll on the outside of a drum of radius R in m (>= 2 x the tyre radius; test drums "
                        "0.854, 1.707) instead of the flat track (transient: --cleat sits on the drum)")
    add_modes(p, helps)
    p.set_defaults(func=cmd_rolling)
