"""Command line: ``vbi-cosim`` (same as ``python -m vbi_cosim``).

Bad input ends with exit code 2 and one line naming the field and the value.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import sys

import numpy as np

from master.coupling import ACCELERATIONS, DEFAULT_ACCELERATION
from master.fmu_system import SCHEMES, VEHICLE_FMUS
from master.scenario import PRESETS, RECONTACT, preset, steps_for_macro_step
from master.solver import SOLVERS, SolverError
from master.sanity import scenario_warnings
from master.ssp import MAX_TYRE_STEP, paper_ssp_scenario, start_time, tyre_step, write_ssp
from vbi_kernels.bridge.beam import Beam, natural_frequencies
from vbi_kernels.common.errors import ParameterError

from .args import Parser, UsageError, number, positive_int
from .figures import draw_all, draw_axle_forces, read_results
from . import reproduce as reproduction
from .scenario_file import SOLVER_DEFAULTS, load_scenario, solve_scenario
from .provenance import provenance, solver_settings
from .report import REPORT_NAME, write_report
from .sweep import add_sweep_parser, cmd_sweep, print_warnings

__all__ = ["main", "entry", "build_parser", "check_reproduction_flags", "UsageError", "positive_int",
           "REPRODUCTION_OUT"]

#: The reproduction's default output folder per solver: a monolithic run does not overwrite
#: the co-simulation's figures.
REPRODUCTION_OUT = {"cosim": "results", "monolithic": "results-monolithic"}
#: The reproduction's own options (dest: flag); with a command they are refused, not ignored.
REPRODUCTION_FLAGS = {"out": "--out", "workers": "--workers", "repro_solver": "--solver", "quick": "--quick"}


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="vbi-cosim", description="Vehicle-bridge interaction with separation and impact "
                     "(Cheng, Au, Cheung & Zheng 1999).  Without a COMMAND: the paper's numerical example "
                     "(Figs. 5-16) into results/, or results-monolithic/ with --solver monolithic; the options "
                     "below are its own (a COMMAND's options go after it).")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="output folder of the reproduction (default results/ with --solver cosim, "
                        "results-monolithic/ with --solver monolithic); its files are replaced")
    parser.add_argument("--workers", type=positive_int, default=None, metavar="N",
                        help="worker processes of the reproduction (default 2)")
    parser.add_argument("--solver", dest="repro_solver", choices=SOLVERS, default=None,
                        help="the reproduction's solver: cosim (through the FMUs, default) or monolithic")
    parser.add_argument("--quick", action="store_true", default=None,
                        help="reproduction on a coarse alpha grid (a smoke test, not the paper's figures)")
    sub = parser.add_subparsers(dest="command", parser_class=Parser, metavar="COMMAND",
                                help="modes, run, ssp, plot, report or sweep (none: the reproduction, options above)")

    modes = sub.add_parser("modes", help="natural frequencies of a continuous beam (dynamic stiffness method)")
    modes.add_argument("--spans", type=number, nargs="+", required=True, metavar="L", help="span lengths (m)")
    modes.add_argument("--ends", choices=("pinned", "clamped", "free"), nargs="+", default=["pinned"],
                       help="outer end condition, one for both ends or left and right (default pinned)")
    modes.add_argument("--EI", type=number, nargs="+", default=[1.0], help="flexural rigidity (N m^2), one or per span")
    modes.add_argument("--rhoA", type=number, nargs="+", default=[1.0], help="mass per length (kg/m), one or per span")
    modes.add_argument("-n", type=positive_int, default=6, help="number of frequencies (default 6)")
    modes.add_argument("--json", action="store_true", help="print JSON")

    run = sub.add_parser("run", help="simulate one crossing: a preset or a scenario file")
    run.add_argument("scenario", nargs="?", default=None, metavar="SCENARIO.toml",
                     help="scenario file (see examples/ and the schema in vbi_cosim/scenario_file.py); flags given here "
                     "override its [solver] settings")
    run.add_argument("--preset", choices=PRESETS, default=None, help="a preset (default paper-rough)")
    run.add_argument("--alpha", type=number, default=None, help="speed ratio v pi/(omega_1 l) (default 0.5)")
    run.add_argument("--recontact", choices=RECONTACT, default=None, help="re-contact treatment (default impact)")
    run.add_argument("--modes", type=positive_int, default=None, help="bridge modes (default 8)")
    run.add_argument("--steps", type=positive_int, default=None, help="time steps over the crossing (default 200)")
    run.add_argument("--integrator", choices=("wilson", "newmark"), default=None,
                     help="time integration: wilson (Wilson-theta, theta from --theta, default) or newmark "
                     "(average acceleration)")
    run.add_argument("--theta", type=number, default=None, help="Wilson's theta (default 1.4)")
    run.add_argument("--kappa", type=number, default=None, help="vehicle/bridge mass ratio (default 0.5)")
    run.add_argument("--free-time", type=number, default=None, help="free vibration after the exit (s)")
    run.add_argument("--solver", choices=SOLVERS, default=None,
                     help="cosim (the FMUs through the master, default) or monolithic (the direct solver)")
    run.add_argument("--macro-step", type=number, default=None, metavar="S",
                     help="macro (time) step in seconds, instead of --steps (rounded down to fit the crossing)")
    run.add_argument("--scheme", choices=SCHEMES, default=None,
                     help="co-simulation coupling (default implicit; explicit ones need compliant contact)")
    run.add_argument("--acceleration", choices=tuple(ACCELERATIONS), default=None,
                     help=f"how the implicit coupling solves each step's interface (default {DEFAULT_ACCELERATION}: "
                          "Newton on the FMUs' interface matrices; iqn-ils, aitken: fixed-point acceleration)")
    run.add_argument("--vehicle-fmus", choices=VEHICLE_FMUS, default=None,
                     help="co-simulation: fleet (default: one vehicle FMU for the vehicles with equal matrices, "
                          "a convoy's) or each (one FMU per vehicle); the numbers are the same")
    run.add_argument("--coupling-tol", type=number, default=None, metavar="TOL",
                     help="implicit coupling tolerance on the contact forces, relative to the axle load "
                     "(default 1e-10)")
    run.add_argument("--csv", default=None, metavar="PATH", help="write the histories as CSV")
    run.add_argument("--figure", default=None, metavar="PNG",
                     help="draw the contact force on each axle along the bridge, separations shaded")
    run.add_argument("--json", action="store_true", help="print the result summary as JSON")

    ssp = sub.add_parser("ssp", help="write a scenario (compliant contact) as an SSP for other FMI masters")
    ssp.add_argument("scenario", nargs="?", default=None, metavar="SCENARIO.toml",
                     help="scenario file with contact = compliant and a [tyre] (default: --preset)")
    ssp.add_argument("--preset", choices=PRESETS, default=None,
                     help="a preset on the 0.5 mm linear tyre (default paper-smooth)")
    ssp.add_argument("--alpha", type=number, default=None, help="the preset's speed ratio (default 0.5)")
    ssp.add_argument("--steps", type=positive_int, default=None,
                     help="time steps over the crossing the package suggests (default the scenario's)")
    ssp.add_argument("--out", dest="ssp_out", required=True, metavar="FILE.ssp", help="the SSP file to write")

    plot = sub.add_parser("plot", help="redraw the figures from the files a reproduction wrote")
    plot.add_argument("result_dir", metavar="RESULT_DIR", help="folder with summary.json and the fig*.csv files")
    plot.add_argument("--dest", default=None, metavar="DIR", help="write the figures here (default RESULT_DIR)")
    report = sub.add_parser("report", help="one self-contained HTML file of a reproduction's folder (figures, "
                                           "numbers, warnings, provenance, the readings of the paper)")
    report.add_argument("result_dir", metavar="RESULT_DIR", help="folder with summary.json (a reproduction's)")
    report.add_argument("--html", default=None, metavar="FILE", help=f"write it here (default RESULT_DIR/{REPORT_NAME})")

    add_sweep_parser(sub)
    return parser


def cmd_modes(args):
    n_s = len(args.spans)
    if len(args.ends) > 2:
        raise UsageError(f"--ends takes one or two values, got {len(args.ends)}")
    left, right = (args.ends * 2)[:2]
    per_span = {}
    for name in ("EI", "rhoA"):
        values = getattr(args, name)
        if len(values) not in (1, n_s):
            raise UsageError(f"--{name} takes one value or one per span ({n_s}), got {len(values)}")
        per_span[name] = values * n_s if len(values) == 1 else values
    beam = Beam(tuple(args.spans), tuple(per_span["EI"]), tuple(per_span["rhoA"]), left, right)
    omega = natural_frequencies(beam, args.n)
    lam = beam.spans[0] * (omega**2 * beam.rhoA[0] / beam.EI[0]) ** 0.25
    if args.json:
        print(json.dumps({"omega": omega.tolist(), "lambda": lam.tolist(),
                          "provenance": provenance({"name": "dynamic stiffness method (Wittrick-Williams)"},
                                                   beam=dict(spans=beam.spans, EI=beam.EI, rhoA=beam.rhoA,
                                                             ends=[beam.left, beam.right]), n_modes=args.n)}))
    else:
        print(f"{'i':>3} {'omega (rad/s)':>16} {'f (Hz)':>12} {'lambda':>10}")
        for i, (w, l) in enumerate(zip(omega, lam), 1):
            print(f"{i:>3} {w:16.8g} {w / (2 * np.pi):12.6g} {l:10.6f}")
    return 0


def cmd_run(args):
    kw = {k: v for k, v in dict(alpha=args.alpha, kappa=args.kappa).items() if v is not None}
    solver_kw = {k: v for k, v in dict(recontact=args.recontact, n_modes=args.modes, steps=args.steps,
                                       integrator=args.integrator, theta=args.theta,
                                       free_time=args.free_time).items() if v is not None}
    if args.scenario is not None:
        if args.preset is not None:
            raise UsageError("give a SCENARIO.toml or --preset, not both")
        if kw:
            raise UsageError(f"--{next(iter(kw))} applies to --preset only; set it in the scenario file")
        scenario, options = load_scenario(args.scenario)
        scenario = scenario.with_(**solver_kw)
    else:
        scenario, options = preset(args.preset or "paper-rough", **kw, **solver_kw), dict(SOLVER_DEFAULTS)
    flags = dict(solver=args.solver, scheme=args.scheme, acceleration=args.acceleration,
                 coupling_tol=args.coupling_tol, vehicle_fmus=args.vehicle_fmus)
    options.update({k: v for k, v in flags.items() if v is not None})
    if args.macro_step is not None:
        if args.steps is not None:
            raise UsageError("give --steps or --macro-step, not both")
        if args.macro_step <= 0:
            raise UsageError(f"argument --macro-step: must be > 0, got {args.macro_step}")
        scenario = scenario.with_(steps=steps_for_macro_step(scenario.crossing_time, args.macro_step, "--macro-step"))
    for flag, path in (("--csv", args.csv), ("--figure", args.figure)):
        check_output(flag, path)
    # said before the run (a long one would otherwise keep them until it ends); the result's
    # JSON carries them too
    for warning in scenario_warnings(scenario, scheme=options["scheme"] if options["solver"] == "cosim" else "implicit"):
        print(f"vbi-cosim: warning: {warning}", file=sys.stderr)
    try:
        result = solve_scenario(scenario, options)
    except SolverError as exc:
        if args.csv and exc.partial is not None:
            exc.partial.write_csv(args.csv)
        print(f"vbi-cosim: the solver stopped {exc}" + (f"; results so far in {args.csv}" if args.csv else ""),
              file=sys.stderr)
        return 1
    if args.csv:
        result.write_csv(args.csv)
    if args.figure:
        draw_axle_forces(result, args.figure)
    for warning in result.extra.get("fmu_warnings", ()):    # the FMUs' own, about accepted steps
        print(f"vbi-cosim: warning from FMU {warning}", file=sys.stderr)
    summary = result.summary()
    summary["solver"] = options["solver"]
    summary["provenance"] = provenance(solver_settings(options), scenario)
    if args.json:
        print(json.dumps(summary))
    else:
        alpha = f"alpha = {scenario.meta['alpha']:g}, " if "alpha" in scenario.meta else ""
        print(f"{scenario.name}: {alpha}{len(scenario.vehicles)} vehicle(s), recontact = {scenario.recontact}, "
              f"{scenario.n_modes} modes, {scenario.steps} steps ({scenario.integrator}, {options['solver']})")
        print(f"  D_d = {result.Dd:.4f}   D_m = {result.Dm:.4f}   min p_c/W = {result.min_contact_force_ratio:.4f}")
        several = len(result.axles) > 1

        def whose(rec):     # which axle, where there is more than one
            return f" (vehicle {rec['vehicle']}, axle {rec['axle']})" if several else ""

        for sep in result.separations:
            print(f"  separation x/l = {sep['xi_start']:.4f} .. {sep['xi_end']:.4f}{whose(sep)}")
        for imp in result.impacts:
            print(f"  re-contact at x/l = {imp['xi']:.4f}: impulse {imp.get('impulse', 0):.4g} N s{whose(imp)}")
        print(f"  {result.n_steps} steps in {result.wall_s:.3f} s")
    return 0


def check_output(flag, path):
    """A file the command will write: its folder must exist (checked before the run, so no
    computed result is lost to a mistyped path).  UsageError naming the flag otherwise."""
    if path is None:
        return
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise UsageError(f"argument {flag}: cannot write {path!r}: no folder {folder!r}")
    if os.path.isdir(path):
        raise UsageError(f"argument {flag}: {path!r} is a folder, not a file name")


def cmd_reproduce(args):
    solver = args.repro_solver or "cosim"
    out = args.out or REPRODUCTION_OUT[solver]
    print(f"Reproducing Cheng et al. (1999), section 3, with the {solver} solver, into {os.path.join(out, '')} ...",
          file=sys.stderr)
    summary = reproduction.reproduce(out, workers=args.workers or 2, quick=bool(args.quick), solver=solver)
    reproduction.print_table(summary)
    print_warnings([row for rows in summary["sweeps"].values() for row in rows]
                   + [dict(alpha=h["alpha"], recontact=t, warnings=h.get("warnings", []))
                      for t, h in summary.get("histories", {}).items()])
    print(f"\nwrote {len(summary['files'])} files into {os.path.join(out, '')}")
    return 0


#: What to use instead of a reproduction option given before a command.
_COMMAND_FLAGS = {
    ("run", "--out"): "'run' writes the histories with --csv PATH",
    ("run", "--solver"): "give it after the command: vbi-cosim run ... --solver NAME",
    ("sweep", "--out"): "give it after the command: vbi-cosim sweep ... --out DIR",
    ("sweep", "--workers"): "give it after the command: vbi-cosim sweep ... --workers N",
    ("sweep", "--solver"): "give it after the command: vbi-cosim sweep ... --solver NAME",
    ("plot", "--out"): "'plot' writes into RESULT_DIR or --dest DIR",
    ("report", "--out"): "'report' writes RESULT_DIR/report.html or --html FILE",
}


def check_reproduction_flags(args):
    """The reproduction's options given before a command would be ignored: refuse them, in
    one line naming the flag and what to use instead."""
    for dest, flag in REPRODUCTION_FLAGS.items():
        value = getattr(args, dest)
        if value is None:
            continue
        given = flag if value is True else f"{flag} {value}"
        hint = _COMMAND_FLAGS.get((args.command, flag), f"'{args.command}' has no {flag}")
        raise UsageError(f"argument {given}: an option of the reproduction (vbi-cosim without a command), "
                         f"not of '{args.command}'; {hint}")


def cmd_ssp(args):
    if args.scenario is not None:
        if args.preset is not None or args.alpha is not None:
            raise UsageError("give a SCENARIO.toml or --preset (--alpha), not both")
        scenario = load_scenario(args.scenario)[0]
        scenario = scenario.with_(steps=args.steps) if args.steps else scenario
    else:
        scenario = paper_ssp_scenario(args.preset or "paper-smooth", 0.5 if args.alpha is None else args.alpha,
                                      args.steps or 200)
    path = write_ssp(args.ssp_out, scenario)
    h = scenario.crossing_time / scenario.steps
    print(f"{path}: {scenario.name}, {len(scenario.vehicles)} vehicle(s); run it from t = {start_time(scenario):g} s "
          f"for {scenario.crossing_time:.6g} s with steps of {h:.6g} s (parameter set initialValues)")
    if tyre_step(scenario) > MAX_TYRE_STEP:
        print(f"vbi-cosim: warning: omega_t h = {tyre_step(scenario):.3g} > {MAX_TYRE_STEP}: a master that "
              f"exchanges once a step does not resolve the wheel on its tyre; take more steps (--steps)",
              file=sys.stderr)
    return 0


def cmd_report(args):
    if args.html is not None:
        check_output("--html", args.html)
    print(write_report(args.result_dir, args.html))
    return 0


def cmd_plot(args):
    files = draw_all(args.dest or args.result_dir, read_results(args.result_dir))
    for path in files:
        print(path)
    return 0


def entry():
    """The console script: ``main``, then an exit that does not run the interpreter's
    finalisers (pythonfmu's and OpenBLAS's exit handlers have aborted finished processes
    here); everything is written and flushed first, so the exit code is main's."""
    try:
        code = main()
        sys.stdout.flush()
    except BrokenPipeError:     # the reader went away (vbi-cosim ... | head): no traceback
        code = 128 + signal.SIGPIPE
    try:
        sys.stderr.flush()
    except BrokenPipeError:
        pass
    os._exit(code)


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(sys.argv[1:] if argv is None else argv)
        if args.command is None:
            return cmd_reproduce(args)
        check_reproduction_flags(args)
        return {"modes": cmd_modes, "run": cmd_run, "ssp": cmd_ssp, "plot": cmd_plot, "report": cmd_report,
                "sweep": cmd_sweep}[args.command](args)
    except (UsageError, ParameterError) as exc:
        print(f"vbi-cosim: error: {exc}", file=sys.stderr)
        return 2
