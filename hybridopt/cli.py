"""The ``hybridopt`` command: parse, call the library, print, set the exit code.

Exit codes: 0 converged (and verified), 1 solver failure (a sweep: some point failed, or it
was interrupted), 2 bad file or bad arguments, 3 converged but the solution failed its
verification.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import traceback
from collections.abc import Callable
from pathlib import Path

from hybridopt.errors import (
    EXIT_OK,
    EXIT_SOLVER,
    EXIT_VERIFY,
    HybridoptError,
    InputError,
    UnverifiedSolution,
    plain_text,
)

_ran: Callable | None = None  # the subcommand main() ran last (for entry's exit)


def _run(fn: Callable[[argparse.Namespace], int], args: argparse.Namespace) -> int:
    """Run a subcommand; every error hybridopt raises carries its own message and exit code."""
    global _ran
    _ran = fn
    try:
        return fn(args)
    except HybridoptError as exc:
        for m in exc.messages:
            print(f"error: {m}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_SOLVER
    except BrokenPipeError:  # the reader has gone (`hybridopt check FILE | head`): stop quietly
        return _reader_gone()
    except Exception as exc:  # noqa: BLE001 - the last line of defence against a traceback
        if os.environ.get("HYBRIDOPT_DEBUG"):
            traceback.print_exc()
        print(f"error: internal failure: {type(exc).__name__}: {plain_text(str(exc))} "
              "(set HYBRIDOPT_DEBUG=1 for the traceback)", file=sys.stderr)
        return EXIT_SOLVER


def _flushed(code: int) -> int:
    """Return ``code`` once stdout is flushed; a reader that has gone makes it exit 1 quietly
    (a pipe is block-buffered: most output reaches it only here, not in the command)."""
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        return _reader_gone()
    return code


def _reader_gone() -> int:
    # what is still buffered would fail again when the interpreter flushes stdout at exit
    os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return EXIT_SOLVER


def _overrides(args: argparse.Namespace) -> list:
    from hybridopt.study.overrides import OverrideError, parse_set

    try:
        return [parse_set(text) for text in getattr(args, "set", None) or []]
    except OverrideError as exc:
        raise InputError(str(exc)) from None


def _load(args: argparse.Namespace):
    from hybridopt.study.overrides import load_with_overrides

    problem = load_with_overrides(args.file, _overrides(args), out_override=getattr(args, "out", None))
    for note in problem.notes:  # what the loader changed, e.g. a redundant periodic equality dropped
        print(note, file=sys.stderr)
    return problem


def _summary_table(summary: dict) -> str:
    r = summary.get("residuals", {})
    rows = [
        ("status", summary.get("status")),
        ("objective", f"{summary.get('objective'):.8g}"),
        ("iterations", summary.get("iterations")),
    ]
    cs = summary.get("coarse_start")
    if isinstance(cs, dict):  # the iterations above count the coarse solve too
        rows.append(("  coarse start", f"{'/'.join(map(str, cs['knots']))} knots: {cs['iterations']} "
                     f"iterations, {cs['status']}; the fine grid from {cs.get('fine_start')}"))
    rows += [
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
    est = summary.get("discretization_error")
    if isinstance(est, dict):
        rows.append(("max local error", f"{est.get('max_local_error', 0):.2e}"))
    v = summary.get("verification")
    if isinstance(v, dict) and "ok" in v:
        rows.append(("verification", "ok" if v["ok"] else "FAILED"))
        for key in ("local", "phase_replay"):
            if isinstance(v.get(key), dict):
                rows.append((f"  {key.replace('_', ' ')}", v[key]["message"]))
        if isinstance(v.get("global"), dict):
            g = v["global"]
            rows.append(("  global replay", f"{g['status']}: max drift {g['max_drift']:.2e}, growth rate "
                         f"{g['growth_rate']:.3g} 1/s"))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"  {k:<{width}}  {v}" for k, v in rows)


def cmd_check(args: argparse.Namespace) -> int:
    problem = _load(args)
    print(problem.describe())
    print("ok: the file is valid")
    return EXIT_OK


def cmd_solve(args: argparse.Namespace) -> int:
    from hybridopt.output.plot_worker import PlotWorker

    # started first, so that matplotlib loads in the worker while CasADi loads here; closed
    # unused when the problem file turns the plot off
    worker = PlotWorker.start()
    try:
        return _solve(args, worker)
    finally:
        if worker is not None:
            worker.close()


def _solve(args: argparse.Namespace, worker) -> int:
    from hybridopt.simulation.verify import format_block
    from hybridopt.solve.diagnose import format_diagnosis
    from hybridopt.solve.refine import format_rounds
    from hybridopt.solve.run import run

    tolerances = {"atol": args.atol, "rtol": args.rtol}
    done = run(_load(args), force=args.force, animate=args.animate, report=args.report,
               verbose=not args.quiet, verify=not args.no_verify, tolerances=tolerances,
               show=None if args.quiet else print,
               overrides=[o.origin for o in _overrides(args)] if args.set else None,
               plot_worker=worker, fork=True)
    solution = done.solution
    summary = solution.summary
    print()
    print(f"{done.problem.name}: {'converged' if solution.success else 'NOT CONVERGED'}")
    print(_summary_table(summary))
    if "refinement" in summary:
        print(format_rounds(summary["refinement"]))
    print("wrote " + ", ".join(str(f) for f in done.files))
    if not solution.success:
        print(format_diagnosis(summary.get("diagnosis", {})))
        print(f"error: the solver did not converge: {summary.get('status')}", file=sys.stderr)
        return EXIT_SOLVER
    v = summary.get("verification")
    if isinstance(v, dict) and v.get("ok") is False:
        print(format_block(v))
        raise UnverifiedSolution(f"the solve converged but the solution failed its verification: "
                                 f"{v.get('message')}")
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
    guard = OutputDir(out.dir, force=args.force)
    guard.begin(OUTPUT_FILES, replace=False)  # beside the solution files just written
    files = write_outputs(result, out.dir, solution.summary if solution is not None else None)
    guard.commit(files)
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
        if not math.isfinite(out[name.strip()]):
            raise InputError(f"{what} {item!r}: expected a finite number")
    return out


def cmd_simulate(args: argparse.Namespace) -> int:
    from hybridopt.output.files import OutputDir, write_json
    from hybridopt.simulation.plans import PlanError, SimOptions, format_run, simulate_problem

    problem = _load(args)
    out = Path(problem.output.dir) if args.out else Path(problem.output.dir) / "simulation"
    guard = OutputDir(out, force=args.force)
    guard.check(["simulation.csv", "summary.json"])
    for flag, v in (("--duration", args.duration), ("--step", args.step)):
        if v is not None and not (math.isfinite(v) and v > 0):
            raise InputError(f"{flag} must be a positive finite number of seconds, found {v}")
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
    guard.begin(["simulation.csv", "summary.json"])
    files = [run.trajectory.to_csv(out / "simulation.csv"),
             write_json(out / "summary.json", {"problem": problem.name, **run.summary()})]
    guard.commit(files)
    print(format_run(run))
    print("wrote " + ", ".join(str(f) for f in files))
    return EXIT_OK if run.trajectory.stopped is None else EXIT_SOLVER


def cmd_verify(args: argparse.Namespace) -> int:
    from hybridopt.output.files import read_summary
    from hybridopt.simulation.verify import VerifyOptions, format_block
    from hybridopt.simulation.verify_results import verify_directory

    for flag, v in (("--atol", args.atol), ("--rtol", args.rtol)):
        if v is not None and not (math.isfinite(v) and v >= 0):
            raise InputError(f"{flag} must be a finite number >= 0, found {v}")
    opts = VerifyOptions(**{k: v for k, v in (("atol", args.atol), ("rtol", args.rtol)) if v is not None})
    block = verify_directory(args.dir, args.problem, opts)
    print(format_block(block))
    if block.get("ok"):
        return EXIT_OK
    # as for `solve`: a converged solution that fails its verification is exit 3
    return EXIT_VERIFY if read_summary(Path(args.dir) / "summary.json").get("success") else EXIT_SOLVER


def cmd_schedule(args: argparse.Namespace) -> int:
    from hybridopt.output.files import OutputDir, write_text
    from hybridopt.solve.schedule import schedule_from, sequence_yaml

    intervals = schedule_from(args.file)
    text = sequence_yaml(intervals, slack=args.slack)
    if args.out:  # the output rules of a solve: never over a user's file, journaled, locked
        out = Path(args.out)
        guard = OutputDir(out.parent, force=args.force)
        guard.begin([out.name], replace=False)
        guard.commit([write_text(out, text)])
        print(f"wrote {args.out}")
    else:
        print(text, end="")
    return EXIT_OK


def cmd_models(args: argparse.Namespace) -> int:
    from hybridopt.spec import catalogue

    if args.name is None:
        print(catalogue.listing())
        print("\nmore about one: hybridopt models NAME; use one in a problem file: model: NAME")
        return EXIT_OK
    try:
        print(catalogue.describe(args.name))
    except catalogue.CatalogueError as exc:
        raise InputError(f"NAME: {exc}") from None
    return EXIT_OK


def cmd_new(args: argparse.Namespace) -> int:
    from hybridopt.output import templates

    if args.list:
        if args.template or args.file:
            raise InputError("--list takes no TEMPLATE or FILE")
        print(templates.listing())
        return EXIT_OK
    if not args.template:
        raise InputError(f"TEMPLATE is missing; templates are: {', '.join(templates.names())}")
    if not args.file:
        raise InputError("FILE is missing: the problem file to write, e.g. mywalker.yaml")
    try:
        path = templates.write(args.template, args.file)
    except templates.TemplateError as exc:
        raise InputError(str(exc)) from None
    print(f"wrote {path} (template {args.template}); next: hybridopt solve {path}")
    return EXIT_OK


def _result(directory: Path):
    from hybridopt.errors import ResultError
    from hybridopt.output.results import load_result

    try:
        return load_result(directory)
    except ResultError as exc:
        raise InputError(f"DIR: {exc}") from None


def _target(out: str | None, default: Path, suffix: str, force: bool) -> Path:
    """Return where to write (``--out`` or the default), refusing a file hybridopt did not write."""
    from hybridopt.output.files import OutputDir, OutputError

    path = Path(out) if out else default
    if path.suffix != suffix:
        raise InputError(f"--out: expected a {suffix} file name, found {str(path)!r}")
    if path.is_dir():
        raise InputError(f"--out: {path} is a directory; give a file name ending in {suffix}")
    try:
        OutputDir(path.parent, force=force).check([path.name])
    except OutputError as exc:
        raise InputError(f"--out: {exc}" if out else str(exc)) from None
    return path


def cmd_plot(args: argparse.Namespace) -> int:
    from hybridopt.output.files import OutputDir
    from hybridopt.output.plots import plot_solution

    solution = _result(args.dir)
    names = None
    if args.states is not None:
        names = [n.strip() for n in args.states.split(",") if n.strip()]
        known = [*solution.state_names, *solution.input_names, *solution.extra_names()]
        unknown = [n for n in names if n not in known]
        if not names or unknown:
            raise InputError(f"--states: unknown name(s) {', '.join(map(repr, unknown)) or '(none given)'}; "
                             f"the result has: {', '.join(known)}")
    path = _target(args.out, Path(args.dir) / "solution.png", ".png", args.force)
    written = plot_solution(solution, path, names)
    OutputDir(path.parent).record([written])
    print(f"wrote {written}")
    return EXIT_OK


def cmd_report(args: argparse.Namespace) -> int:
    from hybridopt.errors import ResultError
    from hybridopt.output.files import OutputDir
    from hybridopt.output.results import report_directory

    if not Path(args.dir).is_dir():  # before --out's directory is prepared
        raise InputError(f"DIR: {args.dir}: not a directory (expected the output directory of a solve "
                         "or sweep)")
    path = _target(args.out, Path(args.dir) / "report.html", ".html", args.force)
    try:
        written = report_directory(args.dir, out=path)
    except ResultError as exc:
        raise InputError(f"DIR: {exc}") from None
    OutputDir(path.parent).record([written])
    print(f"wrote {written} (one file; open it in a web browser, no network needed: "
          f"{written.resolve().as_uri()})")
    return EXIT_OK


DESCRIPTION = """\
hybridopt plans motions of systems that make and break contact — legged robots, bouncing
balls, sliding bricks — and vehicles such as quadrotors. You describe the problem in a YAML
file (the model, the sequence of modes, what it costs, what must hold); hybridopt solves it
as one optimization, replays the answer in a simulator to check it, and writes the
trajectory (CSV), a summary (JSON), plots and an HTML report."""

EPILOG = """\
start here:
  hybridopt models                          the built-in models
  hybridopt new legged mywalker.yaml        a commented problem file to start from
  hybridopt solve mywalker.yaml             solve it: results/mywalker/
  hybridopt report results/mywalker         look at it: results/mywalker/report.html

exit codes: 0 done, 1 the solver or a check failed, 2 bad file or bad arguments.
`hybridopt COMMAND --help` explains each command with an example."""


def _sub(sub, name: str, help: str, example: str) -> argparse.ArgumentParser:
    return sub.add_parser(name, help=help, description=help[0].upper() + help[1:] + ".",
                          epilog="example:\n" + example,
                          formatter_class=argparse.RawDescriptionHelpFormatter)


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
    p = argparse.ArgumentParser(prog="hybridopt", description=DESCRIPTION, epilog=EPILOG,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    from hybridopt import __version__

    p.add_argument("--version", action="version", version=f"hybridopt {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    _add_solving(sub)
    _add_simulating(sub)
    _add_looking(sub)
    return p


def _add_solving(sub) -> None:
    """solve, check, sweep."""
    s = _sub(sub, "solve", "solve a problem file and write CSV, JSON and plots",
             "  hybridopt solve configs/hopper.yaml --animate --report\n"
             "  (writes results/hopper/: solution.csv, summary.json, solution.png, animation.gif,\n"
             "  report.html)")
    s.add_argument("file", type=Path, help="problem file (YAML)")
    s.add_argument("--out", help="output directory (overrides output.dir)")
    s.add_argument("--animate", action="store_true", help="also write animation.gif")
    s.add_argument("--report", action="store_true", help="also write report.html (as output.report: true)")
    s.add_argument("--force", action="store_true", help="overwrite files hybridopt did not write")
    s.add_argument("--quiet", action="store_true", help="no Ipopt progress")
    s.add_argument("--no-verify", action="store_true", help="skip the verification (local check and replays)")
    s.add_argument("--atol", type=float, help="verification: absolute state tolerance (default: the "
                   "file's verify.atol, else 1e-2)")
    s.add_argument("--rtol", type=float, help="verification: tolerance relative to each state's largest "
                   "magnitude (default: the file's verify.rtol, else 5e-2)")
    _add_set(s)
    s.set_defaults(func=cmd_solve)

    c = _sub(sub, "check", "validate a problem file and print what it would build",
             "  hybridopt check configs/ball.yaml      (phases, modes, transitions, NLP size; no solve)\n"
             "  hybridopt check configs/hopper.yaml --set params.m1=6 --set transcription.scheme=radau")
    c.add_argument("file", type=Path, help="problem file (YAML)")
    _add_set(c)
    c.set_defaults(func=cmd_check)

    w = _sub(sub, "sweep", "solve a grid of variants of a problem file (in parallel, on a Dask "
             "cluster, or as a continuation) and tabulate them",
             "  hybridopt sweep tests/data/block_move.yaml --vary final.x=0.5:2:4 --vary "
             "sequence[0].duration=1,2 --out study")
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


def _add_simulating(sub) -> None:
    """schedule, track, simulate, verify."""
    k = _sub(sub, "schedule", "write a contact-implicit solve's contact schedule as a "
             "hybrid 'sequence:' (from its summary.json, or solving the file)",
             "  hybridopt schedule results/brick_push/summary.json --out sequence.yaml")
    k.add_argument("file", type=Path, help="summary.json of a contact-implicit solve, or its YAML file")
    k.add_argument("--out", help="write the snippet here instead of printing it")
    k.add_argument("--force", action="store_true", help="overwrite a file hybridopt did not write")
    k.add_argument("--slack", type=float, default=0.5,
                   help="each phase's duration is free in [(1-slack) d, (1+slack) d] (default 0.5)")
    k.set_defaults(func=cmd_schedule)

    k = _sub(sub, "track", "solve (or load) a trajectory and track it with TVLQR in closed loop",
             "  hybridopt track configs/quadrotor.yaml\n"
             "  hybridopt track configs/quadrotor.yaml --solution results/quadrotor/solution.csv")
    k.add_argument("file", type=Path, help="problem file (YAML) with a `tracking:` section")
    k.add_argument("--out", help="output directory (overrides output.dir)")
    k.add_argument("--solution", help="track this solution.csv instead of solving")
    k.add_argument("--force", action="store_true", help="overwrite files hybridopt did not write")
    k.add_argument("--quiet", action="store_true", help="no Ipopt progress")
    k.set_defaults(func=cmd_track)

    m = _sub(sub, "simulate", "simulate a problem file's model (events, or QP time stepping)",
             "  hybridopt simulate configs/ball.yaml --duration 6\n"
             "  hybridopt simulate configs/hopper.yaml --inputs results/hopper/solution.csv")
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

    v = _sub(sub, "verify", "replay a results directory's inputs through the simulator",
             "  hybridopt verify results/hopper --atol 1e-3")
    v.add_argument("dir", type=Path, help="output directory of a solve (solution.csv, summary.json)")
    v.add_argument("--problem", type=Path, help="problem file (default: the one summary.json names, "
                   "whose Python model code, if any, is not run)")
    v.add_argument("--atol", type=float, help="absolute state tolerance (default 1e-2)")
    v.add_argument("--rtol", type=float, help="tolerance relative to each state's largest magnitude "
                   "(default 5e-2)")
    v.set_defaults(func=cmd_verify)


def _add_looking(sub) -> None:
    """models, new, plot, report."""
    o = _sub(sub, "models", "list the built-in models, or describe one (names, bounds, modes, ...)",
             "  hybridopt models            one line per model\n"
             "  hybridopt models hopper     states, inputs, params, modes, transitions, drawing")
    o.add_argument("name", nargs="?", metavar="NAME", help="a built-in model (as in `model: NAME`)")
    o.set_defaults(func=cmd_models)

    n = _sub(sub, "new", "write a commented, working problem file from a template",
             "  hybridopt new --list\n"
             "  hybridopt new legged mywalker.yaml && hybridopt solve mywalker.yaml")
    n.add_argument("template", nargs="?", metavar="TEMPLATE", help="template name (see --list)")
    n.add_argument("file", nargs="?", metavar="FILE", help="the problem file to write (never overwritten)")
    n.add_argument("--list", action="store_true", help="list the templates")
    n.set_defaults(func=cmd_new)

    g = _sub(sub, "plot", "redraw solution.png of a results directory (all states, or some)",
             "  hybridopt plot results/hopper\n"
             "  hybridopt plot results/hopper --states xb,zb,F --out hop.png")
    g.add_argument("dir", type=Path, metavar="DIR", help="output directory of a solve")
    g.add_argument("--states", metavar="A,B,C", help="only these states/inputs/contact forces")
    g.add_argument("--out", help="write here instead of DIR/solution.png (a .png file)")
    g.add_argument("--force", action="store_true", help="overwrite a file hybridopt did not write")
    g.set_defaults(func=cmd_plot)

    r = _sub(sub, "report", "write report.html: summary, verification, phases and interactive plots",
             "  hybridopt report results/hopper     (then open results/hopper/report.html)")
    r.add_argument("dir", type=Path, metavar="DIR", help="output directory of a solve (or of a sweep)")
    r.add_argument("--out", help="write here instead of DIR/report.html (an .html file)")
    r.add_argument("--force", action="store_true", help="overwrite a file hybridopt did not write")
    r.set_defaults(func=cmd_report)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on bad arguments, 0 on --help
        return int(exc.code or 0)
    return _flushed(_run(args.func, args))


#: commands after which the process may end without the interpreter's teardown
_QUICK_EXIT = {cmd_solve}


def entry() -> None:
    """The ``hybridopt`` program: :func:`main`, then the exit.

    After ``solve`` the process ends at once (``os._exit``) once stdout and stderr are flushed:
    its files are written and closed, its lock released and its plot worker reaped by then,
    and no ``atexit`` work is left, while the interpreter's teardown (freeing CasADi's graphs,
    the Ipopt solver, every module) costs 0.05–0.1 s. Other commands (a sweep's Dask cluster,
    for one) exit as usual."""
    code = main()
    if _ran in _QUICK_EXIT:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        except (BrokenPipeError, OSError, ValueError):
            pass
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    entry()
