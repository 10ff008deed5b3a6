"""``run``: a problem file from start to written results — load, transcribe, solve, verify, write."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from hybridopt.output.figure_data import solution_figure
from hybridopt.output.files import OutputDir
from hybridopt.output.plot_worker import PlotWorker
from hybridopt.solve.lifetime import keep_until_exit
from hybridopt.solve.problem import Problem
from hybridopt.solve.solution import Solution, output_files
from hybridopt.spec.problem_file import load_problem


@dataclass
class Run:
    """What one run did: the problem, its solution and the files written."""

    problem: Problem
    solution: Solution
    files: list[Path] = field(default_factory=list)


def run(path: str | Path | Problem, *, out: str | None = None, force: bool = False, animate: bool = False,
        report: bool = False, verbose: bool = False, verify: bool = True,
        tolerances: dict[str, float] | None = None, show: Callable[[str], None] | None = None,
        overrides: list[str] | None = None, plot_worker: PlotWorker | None = None,
        fork: bool = False) -> Run:
    """Solve the problem file ``path`` and write its outputs (``animate``, ``report``: also the
    animation and report.html, whatever the file's ``output`` says).

    The output directory is checked before the solve (a user's file there is refused before any
    solve time is spent); the NLP is built once, for ``show`` (given the problem's description)
    and for the solve. ``tolerances`` (``atol``, ``rtol``) override the file's ``verify:`` section.
    ``path`` may be a problem loaded already (e.g. with ``--set`` overrides, which ``overrides``
    records in the summary). solution.png is drawn by ``plot_worker`` (one is started when none
    is given), a second process that loads matplotlib while this one solves; ``fork``: the
    measurements are made in a forked copy of this process (see :func:`hybridopt.solve.pipeline.solve`),
    and solution.csv and collocation.csv are written meanwhile.
    """
    problem = path if isinstance(path, Problem) else load_problem(path, out_override=out)
    opts = problem.output
    opts.animate = opts.animate or animate
    opts.report = opts.report or report
    guard = OutputDir(opts.dir, force=force)  # refused, unwritable or locked: before any solve time
    guard.check(output_files(csv=opts.csv, plot=opts.plot, animate=opts.animate, report=opts.report))
    worker = plot_worker
    if not opts.plot and worker is not None:
        worker.close()
        worker = None
    elif opts.plot and worker is None:
        worker = PlotWorker.start()
    try:
        tr = problem.transcribe()
        if show is not None:
            show(problem.describe(tr) + "\n")
        outputs = dict(csv=opts.csv, plot=opts.plot, animate=opts.animate, force=force, report=opts.report)
        tables: list[Path] | None = None

        def solved(s: Solution) -> None:
            nonlocal tables
            if worker is not None:
                worker.submit(solution_figure(s))
            if fork:  # the tables while a copy measures the solution
                tables = s.write_tables(opts.dir, **outputs)

        solution = problem.solve(verbose=verbose, verify=verify, tr=tr, tolerances=tolerances,
                                 solved=solved, fork=fork)
        if overrides:
            solution.summary["overrides"] = list(overrides)
        files = solution.write(opts.dir, **outputs, figure=worker, tables=tables)
        keep_until_exit(problem, tr)
    finally:
        if worker is not None:
            worker.close()
        guard.release()
    return Run(problem, solution, files)
