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

from hybridopt.cli_arguments import build_parser
from hybridopt.errors import (
    EXIT_OK,
    EXIT_SOLVER,
    EXIT_VERIFY,
    HybridoptError,
    InputError,
    UnverifiedSolution,
    plain_text,
)
from hybridopt.solve.lifetime import keeping, started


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
    from hybridopt.output.plot_worker import PlotWorker, plot_asked

    # started first, so that matplotlib loads in the worker while CasADi loads here, unless the
    # file turns the plot off
    worker = PlotWorker.start() if plot_asked(args.file, getattr(args, "set", None)) else None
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

    started()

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
    from hybridopt.simulation.plans import PlanError
    from hybridopt.simulation.problem_run import format_run, simulate_problem
    from hybridopt.simulation.records import SimOptions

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


#: each subcommand's function, by the name build_parser gives it
COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "solve": cmd_solve, "check": cmd_check, "sweep": cmd_sweep, "schedule": cmd_schedule,
    "track": cmd_track, "simulate": cmd_simulate, "verify": cmd_verify, "models": cmd_models,
    "new": cmd_new, "plot": cmd_plot, "report": cmd_report,
}

#: commands after which the process may end without the interpreter's teardown
_QUICK_EXIT = {"solve"}


def _quick_exit(argv: list[str]) -> bool:
    """Return whether ``argv`` runs a command that ends with ``os._exit``."""
    return bool(argv) and argv[0] in _QUICK_EXIT


def main(argv: list[str] | None = None) -> int:
    return _main(argv)[0]


def _main(argv: list[str] | None) -> tuple[int, str | None]:
    """Return the exit code and the subcommand run (None: the arguments were refused, or --help)."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on bad arguments, 0 on --help
        return int(exc.code or 0), None
    return _flushed(_run(COMMANDS[args.command], args)), args.command


def entry() -> None:
    """The ``hybridopt`` program: :func:`main`, then the exit.

    After ``solve`` the process ends at once (``os._exit``) once stdout and stderr are flushed:
    its files are written and closed, its lock released and its plot worker reaped by then,
    and no ``atexit`` work is left, while the interpreter's teardown (freeing CasADi's graphs,
    the Ipopt solver, every module) costs 0.05–0.1 s. Other commands (a sweep's Dask cluster,
    for one) exit as usual. Such a process also keeps its CasADi objects to the end and
    collects no garbage while it imports its modules (:mod:`hybridopt.solve.lifetime`)."""
    if _quick_exit(sys.argv[1:]):
        keeping()
    code, command = _main(None)
    if command in _QUICK_EXIT:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        except (BrokenPipeError, OSError, ValueError):
            pass
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    entry()
