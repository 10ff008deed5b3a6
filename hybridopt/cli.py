"""The ``hybridopt`` command: parse, call the library, print, set the exit code.

Exit codes: 0 converged, 1 solver failure (a sweep: some point failed, or it was interrupted),
2 bad file or bad arguments.
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
from collections.abc import Callable
from pathlib import Path

EXIT_OK, EXIT_SOLVER, EXIT_INPUT = 0, 1, 2


class InputError(Exception):
    """Bad input detected outside the problem-file loader (paths, options)."""


def _fail_input(messages: list[str]) -> int:
    for m in messages:
        print(f"error: {m}", file=sys.stderr)
    return EXIT_INPUT


def _run(fn: Callable[[argparse.Namespace], int], args: argparse.Namespace) -> int:
    """Run a subcommand, turning known failures into messages and exit codes."""
    from hybridopt.output.files import OutputError
    from hybridopt.solve.guess import GuessError
    from hybridopt.spec.problem_file import ConfigError

    try:
        return fn(args)
    except ConfigError as exc:
        return _fail_input(exc.messages)
    except (OutputError, GuessError, InputError) as exc:
        return _fail_input([str(exc)])
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_SOLVER
    except Exception as exc:  # noqa: BLE001 - the last line of defence against a traceback
        if os.environ.get("HYBRIDOPT_DEBUG"):
            traceback.print_exc()
        print(f"error: internal failure: {type(exc).__name__}: {exc} "
              "(set HYBRIDOPT_DEBUG=1 for the traceback)", file=sys.stderr)
        return EXIT_SOLVER


def _overrides(args: argparse.Namespace) -> list:
    from hybridopt.study.overrides import OverrideError, parse_set

    try:
        return [parse_set(text) for text in getattr(args, "set", None) or []]
    except OverrideError as exc:
        raise InputError(str(exc)) from None


def _load(args: argparse.Namespace):
    from hybridopt.study.overrides import load_with_overrides

    return load_with_overrides(args.file, _overrides(args), out_override=getattr(args, "out", None))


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
    from hybridopt.output.files import OutputDir
    from hybridopt.solve.solution import output_files

    problem = _load(args)
    out = problem.output
    if args.animate:
        out.animate = True
    planned = output_files(csv=out.csv, plot=out.plot, animate=out.animate)
    OutputDir(out.dir, force=args.force).check(planned)  # refuse before spending solve time
    if not args.quiet:
        print(problem.describe())
        print()
    try:
        solution = problem.solve(verbose=not args.quiet)
    except RuntimeError as exc:
        text = str(exc)
        if "option" in text.lower() or "nlpsol" in text.lower():
            raise InputError(f"{problem.source}: solver: Ipopt refused the options: "
                             f"{text.splitlines()[-1] if text else text}") from None
        raise
    if args.set:
        solution.summary["overrides"] = [o.origin for o in _overrides(args)]
    files = solution.write(out.dir, csv=out.csv, plot=out.plot, animate=out.animate, force=args.force)
    print()
    print(f"{problem.name}: {'converged' if solution.success else 'NOT CONVERGED'}")
    print(_summary_table(solution.summary))
    print("wrote " + ", ".join(str(f) for f in files))
    if not solution.success:
        print(f"error: the solver did not converge: {solution.summary.get('status')}", file=sys.stderr)
        return EXIT_SOLVER
    return EXIT_OK


def cmd_track(args: argparse.Namespace) -> int:
    from hybridopt.control.lqr import LQRError
    from hybridopt.control.tracking import OUTPUT_FILES, TrackingError, describe, track_problem, write_outputs
    from hybridopt.output.files import OutputDir
    from hybridopt.solve.solution import output_files

    problem = _load(args)
    out = problem.output
    planned = list(OUTPUT_FILES)
    if args.solution is None:  # the trajectory is solved and written too
        planned += output_files(csv=out.csv, plot=out.plot, animate=False)
    OutputDir(out.dir, force=args.force).check(planned)
    try:
        solution, result = track_problem(problem, args.solution, verbose=not args.quiet)
    except (TrackingError, LQRError) as exc:
        raise InputError(str(exc)) from None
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
    except (PlanError, ValueError) as exc:
        raise InputError(str(exc)) from None
    files = [run.trajectory.to_csv(out / "simulation.csv"),
             write_json(out / "summary.json", {"problem": problem.name, **run.summary()})]
    OutputDir(out).record(files)
    print(format_run(run))
    print("wrote " + ", ".join(str(f) for f in files))
    return EXIT_OK if run.trajectory.stopped is None else EXIT_SOLVER


def cmd_verify(args: argparse.Namespace) -> int:
    from hybridopt.simulation.plans import PlanError
    from hybridopt.simulation.verify import VerifyOptions, format_block
    from hybridopt.simulation.verify_results import verify_directory

    opts = VerifyOptions(**{k: v for k, v in (("atol", args.atol), ("rtol", args.rtol)) if v is not None})
    try:
        block = verify_directory(args.dir, args.problem, opts)
    except PlanError as exc:
        raise InputError(str(exc)) from None
    print(format_block(block))
    return EXIT_OK if block.get("ok") else EXIT_SOLVER


def cmd_schedule(args: argparse.Namespace) -> int:
    from hybridopt.output.files import write_text
    from hybridopt.transcription.contact import schedule_from, sequence_yaml

    try:
        intervals = schedule_from(args.file)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    except RuntimeError as exc:  # the contact-implicit solve did not converge
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_SOLVER
    text = sequence_yaml(intervals, slack=args.slack)
    if args.out:
        write_text(args.out, text)
        print(f"wrote {args.out}")
    else:
        print(text, end="")
    return EXIT_OK


def cmd_sweep(args: argparse.Namespace) -> int:
    from hybridopt.study.executors import ExecutorError
    from hybridopt.study.grid import parse_vary
    from hybridopt.study.overrides import OverrideError
    from hybridopt.study.sweep import SweepSpec, run_sweep

    try:
        spec = SweepSpec(file=args.file, axes=[parse_vary(v) for v in args.vary or []],
                         sets=_overrides(args), out=args.out, workers=args.workers,
                         scheduler=args.scheduler, continuation=args.continuation,
                         multistart=args.multistart, seed=args.seed, plot=args.plot or [],
                         force=args.force)
        report = run_sweep(spec, progress=not args.quiet and sys.stdout.isatty())
    except (OverrideError, ExecutorError) as exc:
        raise InputError(str(exc)) from None
    print(f"{report.done} of {report.total} point(s) done ({report.resumed} from an earlier run, "
          f"{report.solved} solved now in {report.seconds:.1f} s): {report.converged} converged, "
          f"{report.failed} failed")
    print("wrote " + ", ".join(str(f) for f in report.files))
    if report.interrupted:
        print(f"interrupted: {report.total - report.done} point(s) left; run the same command "
              "again to resume", file=sys.stderr)
        return EXIT_SOLVER
    return EXIT_OK if report.failed == 0 else EXIT_SOLVER


def _add_set(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--set", action="append", metavar="PATH=VALUE",
                        help="override a field of the file (value read as YAML), e.g. params.k=16000, "
                        "sequence[0].knots=40; repeatable")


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
    _add_set(s)
    s.set_defaults(func=cmd_solve)

    c = sub.add_parser("check", help="validate a problem file and print what it would build")
    c.add_argument("file", type=Path)
    _add_set(c)
    c.set_defaults(func=cmd_check)

    w = sub.add_parser("sweep", help="solve a grid of variants of a problem file (in parallel, "
                       "on a Dask cluster, or as a continuation) and tabulate them")
    w.add_argument("file", type=Path, help="problem file (YAML)")
    w.add_argument("--vary", action="append", metavar="PATH=LO:HI:N",
                   help="a grid axis: N values from LO to HI, or PATH=v1,v2,...; P1,P2=... sets "
                   "several fields to each value; repeatable (the grid is their product)")
    _add_set(w)
    w.add_argument("--out", type=Path, help="sweep directory (default: <output.dir>_sweep)")
    w.add_argument("--workers", type=int, help="local worker processes (default: the CPU count)")
    w.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the points on the Dask cluster at ADDRESS (e.g. tcp://127.0.0.1:8786)")
    w.add_argument("--continuation", action="store_true",
                   help="solve the points in order, each warm-started from the last converged one")
    w.add_argument("--multistart", type=int, default=1, metavar="N",
                   help="per point, N solves (the file's guess and N-1 perturbed ones); keep the best")
    w.add_argument("--seed", type=int, default=0, help="random seed of the multi-start guesses")
    w.add_argument("--plot", action="append", metavar="FIELD",
                   help="also plot this sweep.csv column or summary.json field (e.g. "
                   "total_duration, phases[1].duration); repeatable")
    w.add_argument("--force", action="store_true", help="overwrite files hybridopt did not write")
    w.add_argument("--quiet", action="store_true", help="no progress bar")
    w.set_defaults(func=cmd_sweep)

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
