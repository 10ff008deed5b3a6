"""``run``: a problem file from start to written results — load, transcribe, solve, verify, write."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from hybridopt.output.files import OutputDir
from hybridopt.solve.problem import Problem
from hybridopt.solve.solution import Solution, output_files
from hybridopt.spec.problem_file import load_problem


@dataclass
class Run:
    """What one run did: the problem, its solution and the files written."""

    problem: Problem
    solution: Solution
    files: list[Path] = field(default_factory=list)


def run(path: str | Path, *, out: str | None = None, force: bool = False, animate: bool = False,
        verbose: bool = False, verify: bool = True,
        report: Callable[[str], None] | None = None) -> Run:
    """Solve the problem file ``path`` and write its outputs.

    The output directory is checked before the solve (a user's file there is refused before any
    solve time is spent); the NLP is built once, for ``report`` (the problem's description,
    when given) and for the solve.
    """
    problem = load_problem(path, out_override=out)
    opts = problem.output
    if animate:
        opts.animate = True
    guard = OutputDir(opts.dir, force=force)  # refused, unwritable or locked: before any solve time
    guard.check(output_files(csv=opts.csv, plot=opts.plot, animate=opts.animate))
    try:
        tr = problem.transcribe()
        if report is not None:
            report(problem.describe(tr) + "\n")
        solution = problem.solve(verbose=verbose, verify=verify, tr=tr)
        files = solution.write(opts.dir, csv=opts.csv, plot=opts.plot, animate=opts.animate, force=force)
    finally:
        guard.release()
    return Run(problem, solution, files)
