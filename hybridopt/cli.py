"""The ``hybridopt`` command: parse, call the library, print, set the exit code.

Exit codes: 0 converged, 1 solver failure, 2 bad file or bad arguments.
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
from collections.abc import Callable
from pathlib import Path

from hybridopt.errors import EXIT_OK, EXIT_SOLVER, HybridoptError, InputError


def _run(fn: Callable[[argparse.Namespace], int], args: argparse.Namespace) -> int:
    """Run a subcommand; every error hybridopt raises carries its own message and exit code."""
    try:
        return fn(args)
    except HybridoptError as exc:
        for m in exc.messages:
            print(f"error: {m}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_SOLVER
    except Exception as exc:  # noqa: BLE001 - the last line of defence against a traceback
        if os.environ.get("HYBRIDOPT_DEBUG"):
            traceback.print_exc()
        print(f"error: internal failure: {type(exc).__name__}: {exc} "
              "(set HYBRIDOPT_DEBUG=1 for the traceback)", file=sys.stderr)
        return EXIT_SOLVER


def _load(args: argparse.Namespace):
    from hybridopt.spec.problem_file import load_problem

    problem = load_problem(args.file, out_override=getattr(args, "out", None))
    for note in problem.notes:  # what the loader changed, e.g. a redundant periodic equality dropped
        print(note, file=sys.stderr)
    return problem


def _summary_table(summary: dict) -> str:
    r = summary.get("residuals", {})
    rows = [
        ("status", summary.get("status")),
        ("objective", f"{summary.get('objective'):.8g}"),
        ("iterations", summary.get("iterations")),
        ("build / solve [s]",
         f"{summary.get('build_seconds', 0):.3f} / {summary.get('solve_seconds', 0):.3f}"),
        ("total duration [s]", f"{summary.get('total_duration', float('nan')):.6g}"),
        ("max defect", f"{r.get('max_defect', 0):.2e}"),
        ("max guard violation", f"{r.get('max_guard_violation', 0):.2e}"),
        ("max path violation", f"{r.get('max_path_violation', 0):.2e}"),
        ("max jump violation", f"{r.get('max_jump_violation', 0):.2e}"),
    ]
    if "max_complementarity" in r and summary.get("method") == "contact-implicit":
        rows.append(("max complementarity", f"{r['max_complementarity']:.2e}"))
    v = summary.get("verification")
    if isinstance(v, dict) and "ok" in v:
        rows.append(("verification", "ok" if v["ok"] else "FAILED"))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"  {k:<{width}}  {v}" for k, v in rows)


def cmd_check(args: argparse.Namespace) -> int:
    problem = _load(args)
    print(problem.describe())
    print("ok: the file is valid")
    return EXIT_OK


def cmd_solve(args: argparse.Namespace) -> int:
    from hybridopt.solve.run import run

    done = run(args.file, out=getattr(args, "out", None), force=args.force, animate=args.animate,
               verbose=not args.quiet, report=None if args.quiet else print)
    solution = done.solution
    print()
    print(f"{done.problem.name}: {'converged' if solution.success else 'NOT CONVERGED'}")
    print(_summary_table(solution.summary))
    print("wrote " + ", ".join(str(f) for f in done.files))
    if not solution.success:
        print(f"error: the solver did not converge: {solution.summary.get('status')}", file=sys.stderr)
        return EXIT_SOLVER
    return EXIT_OK


def cmd_track(args: argparse.Namespace) -> int:
    from hybridopt.control.tracking import OUTPUT_FILES, describe, track_problem, write_outputs
    from hybridopt.output.files import OutputDir
    from hybridopt.solve.solution import output_files

    problem = _load(args)
    out = problem.output
    planned = list(OUTPUT_FILES)
    if args.solution is None:  # the trajectory is solved and written too
        planned += output_files(csv=out.csv, plot=out.plot, animate=False)
    OutputDir(out.dir, force=args.force).check(planned)
    solution, result = track_problem(problem, args.solution, verbose=not args.quiet)
    written = []
    if solution is not None:
        written += solution.write(out.dir, csv=out.csv, plot=out.plot, force=args.force)
        print(f"{problem.name}: {'converged' if solution.success else 'NOT CONVERGED'}")
        print(_summary_table(solution.summary))
        if result is None:
            print(f"error: the solver did not converge ({solution.summary.get('status')}); "
                  "nothing to track", file=sys.stderr)
            return EXIT_SOLVER
    files = write_outputs(result, out.dir, solution.summary if solution is not None else None)
    OutputDir(out.dir).record(files)
    print(f"{problem.name}: tracking")
    print(describe(result))
    print("wrote " + ", ".join(dict.fromkeys(str(f) for f in [*written, *files])))
    return EXIT_OK


def _parse_assignments(items: list[str] | None, what: str) -> dict[str, float]:
    out: dict[str, float] = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        try:
            if not sep:
                raise ValueError
            out[name.strip()] = float(value)
        except ValueError:
            raise InputError(f"{what} {item!r}: expected NAME=NUMBER") from None
    return out


def cmd_simulate(args: argparse.Namespace) -> int:
    from hybridopt.output.files import OutputDir, write_json
    from hybridopt.simulation.plans import PlanError, SimOptions, format_run, simulate_problem

    problem = _load(args)
    out = Path(problem.output.dir) if args.out else Path(problem.output.dir) / "simulation"
    OutputDir(out, force=args.force).check(["simulation.csv", "summary.json"])
    if args.duration is not None and not args.duration > 0:
        raise InputError(f"--duration must be positive, found {args.duration}")
    if args.step is not None and not args.step > 0:
        raise InputError(f"--step must be positive, found {args.step}")
    options = SimOptions(method=args.integrator, **({"step": args.step} if args.step else {}))
    qp = None
    if args.step and args.method == "time-stepping":
        from hybridopt.simulation.time_stepping import QPOptions

        qp = QPOptions(h=args.step)
    try:
        run = simulate_problem(problem, args.inputs, args.duration, args.method,
                               _parse_assignments(args.initial, "--initial"), options, qp,
                               _parse_assignments(args.input, "--input"))
    except PlanError as exc:
        if exc.argument is None:
            raise
        raise PlanError(f"--{exc.argument}: {exc}") from None
    files = [run.trajectory.to_csv(out / "simulation.csv"),
             write_json(out / "summary.json", {"problem": problem.name, **run.summary()})]
    OutputDir(out).record(files)
    print(format_run(run))
    print("wrote " + ", ".join(str(f) for f in files))
    return EXIT_OK if run.trajectory.stopped is None else EXIT_SOLVER


def cmd_verify(args: argparse.Namespace) -> int:
    from hybridopt.simulation.verify import VerifyOptions, format_block
    from hybridopt.simulation.verify_results import verify_directory

    opts = VerifyOptions(**{k: v for k, v in (("atol", args.atol), ("rtol", args.rtol)) if v is not None})
    block = verify_directory(args.dir, args.problem, opts)
    print(format_block(block))
    return EXIT_OK if block.get("ok") else EXIT_SOLVER


def cmd_schedule(args: argparse.Namespace) -> int:
    from hybridopt.output.files import write_text
    from hybridopt.solve.schedule import schedule_from, sequence_yaml

    intervals = schedule_from(args.file)
    text = sequence_yaml(intervals, slack=args.slack)
    if args.out:
        write_text(args.out, text)
        print(f"wrote {args.out}")
    else:
        print(text, end="")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="hybridopt", description=__doc__.splitlines()[0])
    from hybridopt import __version__

    p.add_argument("--version", action="version", version=f"hybridopt {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    s = sub.add_parser("solve", help="solve a problem file and write CSV, JSON and plots")
    s.add_argument("file", type=Path, help="problem file (YAML)")
    s.add_argument("--out", help="output directory (overrides output.dir)")
    s.add_argument("--animate", action="store_true", help="also write animation.gif")
    s.add_argument("--force", action="store_true", help="overwrite files hybridopt did not write")
    s.add_argument("--quiet", action="store_true", help="no Ipopt progress")
    s.set_defaults(func=cmd_solve)

    c = sub.add_parser("check", help="validate a problem file and print what it would build")
    c.add_argument("file", type=Path)
    c.set_defaults(func=cmd_check)

    k = sub.add_parser("schedule", help="write a contact-implicit solve's contact schedule as a "
                       "hybrid 'sequence:' (from its summary.json, or solving the file)")
    k.add_argument("file", type=Path, help="summary.json of a contact-implicit solve, or its YAML file")
    k.add_argument("--out", help="write the snippet here instead of printing it")
    k.add_argument("--slack", type=float, default=0.5,
                   help="each phase's duration is free in [(1-slack) d, (1+slack) d] (default 0.5)")
    k.set_defaults(func=cmd_schedule)

    k = sub.add_parser("track", help="solve (or load) a trajectory and track it with TVLQR in closed loop")
    k.add_argument("file", type=Path, help="problem file (YAML) with a `tracking:` section")
    k.add_argument("--out", help="output directory (overrides output.dir)")
    k.add_argument("--solution", help="track this solution.csv instead of solving")
    k.add_argument("--force", action="store_true", help="overwrite files hybridopt did not write")
    k.add_argument("--quiet", action="store_true", help="no Ipopt progress")
    k.set_defaults(func=cmd_track)

    m = sub.add_parser("simulate", help="simulate a problem file's model (events, or QP time stepping)")
    m.add_argument("file", type=Path, help="problem file (YAML): model, initial state, sequence")
    m.add_argument("--inputs", help="a solution.csv (or results directory) whose inputs drive the model")
    m.add_argument("--duration", type=float, help="seconds (default: the solution's, or the sum of "
                   "the fixed durations or upper bounds)")
    m.add_argument("--method", choices=["events", "time-stepping"],
                   help="events (hybrid models, default) or time-stepping (contact models, default)")
    m.add_argument("--integrator", choices=["rk45", "rk4"], default="rk45", help="event-based integrator")
    m.add_argument("--step", type=float, help="RK4 step, RK45 first step, or the time-stepping h")
    m.add_argument("--initial", action="append", metavar="NAME=VALUE", help="set an initial state")
    m.add_argument("--input", action="append", metavar="NAME=VALUE",
                   help="hold an input constant (the others at zero)")
    m.add_argument("--out", help="output directory (default: <output.dir>/simulation)")
    m.add_argument("--force", action="store_true", help="overwrite files hybridopt did not write")
    m.set_defaults(func=cmd_simulate)

    v = sub.add_parser("verify", help="replay a results directory's inputs through the simulator")
    v.add_argument("dir", type=Path, help="output directory of a solve (solution.csv, summary.json)")
    v.add_argument("--problem", type=Path, help="problem file (default: the one summary.json names)")
    v.add_argument("--atol", type=float, help="absolute state tolerance (default 1e-2)")
    v.add_argument("--rtol", type=float, help="tolerance relative to each state's largest magnitude "
                   "(default 5e-2)")
    v.set_defaults(func=cmd_verify)
    return p




def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on bad arguments, 0 on --help
        return int(exc.code or 0)
    return _run(args.func, args)


if __name__ == "__main__":
    sys.exit(main())
