"""One point of a sweep, solved in a worker process (local pool or Dask worker).

The task carries the file path, the overrides and the point's directory; the worker loads,
solves (once, or multi-start), verifies, and writes the point's usual result files, with a
``sweep`` block in ``summary.json`` that lets a re-run recognise the point as done. Nothing
raises out of :func:`solve_point`: a failure is a summary with ``success: false``.
"""

from __future__ import annotations

import os
import signal
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

# imported here, at worker start, so every point after the first pays no import time
import hybridopt.output.plots  # noqa: F401 - matplotlib, for each point's solution.png
import hybridopt.transcription.contact  # noqa: F401
from hybridopt.output.files import OutputDir, write_json
from hybridopt.simulation.verify import attach_verification
from hybridopt.solve.solution import output_files
from hybridopt.spec.diagnostics import ConfigError
from hybridopt.study.overrides import Override, load_with_overrides
from hybridopt.study.starts import perturbed_guess, start_problem, start_rng

#: MUMPS (Ipopt's linear solver) is not thread-safe: one solve at a time per process, even on a
#: Dask worker that runs several threads
_SOLVE_LOCK = threading.Lock()


@dataclass
class PointTask:
    """Everything a worker needs to solve one point; paths are absolute."""

    file: str
    index: int
    label: dict[str, Any]
    overrides: list[Override]
    out: str
    key: str
    run: str
    guess: str | None = None
    multistart: int = 1
    seed: int = 0
    need_csv: bool = False
    force: bool = False  # --force: replace files hybridopt did not write


def init_worker(parent: int) -> None:
    """Start-up of a local worker process: leave Ctrl-C to the parent (pid ``parent``), and exit
    when it is gone (killed: its queued points must not be solved behind a re-run's back)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="hybridopt-parent-watch", daemon=True).start()


def _record(task: PointTask, start: float) -> dict[str, Any]:
    return {"index": task.index, "values": task.label, "key": task.key, "run": task.run,
            "worker": f"{os.uname().nodename}:{os.getpid()}", "guess": task.guess,
            "wall_seconds": round(time.perf_counter() - start, 4)}


def _write_failure(task: PointTask, status: str, start: float, errors: list[str] | None = None) -> dict:
    summary = {"problem": Path(task.file).stem, "status": status, "success": False,
               "overrides": [o.origin for o in task.overrides]}
    if errors:
        summary["errors"] = errors
    summary["sweep"] = _record(task, start)
    out = OutputDir(task.out, force=task.force)
    try:
        out.check(["summary.json"])
        path = write_json(Path(task.out) / "summary.json", summary)
        out.record([path])
    except Exception as exc:  # noqa: BLE001 - the point's directory itself is unusable
        summary["status"] += f" (and its summary could not be written: {exc})"
    return summary


def _multistart(problem, task: PointTask):
    """Solve from the problem's guess and ``multistart - 1`` perturbed ones; return the best."""
    solutions = [problem.solve(verify=False)]
    with tempfile.TemporaryDirectory(prefix="hybridopt-starts-") as tmp:
        for k in range(1, task.multistart):
            guess = perturbed_guess(problem, start_rng(task.seed, task.index, k), Path(tmp) / f"{k}.csv")
            solutions.append(start_problem(problem, guess).solve(verify=False))
    converged = [(s.summary["objective"], k) for k, s in enumerate(solutions) if s.success]
    best = min(converged)[1] if converged else 0
    objectives = [s.summary["objective"] for s in solutions]
    good = [o for o, _ in converged]
    solution = solutions[best]
    solution.summary["multistart"] = {
        "starts": task.multistart, "seed": task.seed, "converged": len(converged), "best_start": best,
        "objectives": objectives, "converged_objectives": good,
        "objective_min": min(good) if good else None, "objective_max": max(good) if good else None,
        "objective_spread": (max(good) - min(good)) if good else None,
        "iterations_total": sum(int(s.summary.get("iterations", 0)) for s in solutions),
    }
    return solution


def solve_point(task: PointTask) -> dict[str, Any]:
    """Load, solve, verify and write one point; return its summary (never raises)."""
    start = time.perf_counter()
    try:
        problem = load_with_overrides(task.file, task.overrides, out_override=task.out)
    except ConfigError as exc:
        return _write_failure(task, "invalid: " + exc.messages[0], start, exc.messages)
    except Exception as exc:  # noqa: BLE001 - one bad point never stops a sweep
        return _write_failure(task, f"error: {type(exc).__name__}: {exc}", start)
    out = problem.output
    if task.need_csv:
        out.csv = True
    if task.guess:
        problem.guess = Path(task.guess)
    try:
        with _SOLVE_LOCK:
            if task.multistart > 1:
                solution = _multistart(problem, task)
            else:
                solution = problem.solve(verify=False)
            attach_verification(solution)
            solution.summary["overrides"] = [o.origin for o in task.overrides]
            solution.summary["sweep"] = _record(task, start)
            # claim the files before writing them: a worker killed halfway leaves files a re-run
            # may replace, not "files hybridopt did not write"
            guard = OutputDir(out.dir, force=task.force)
            names = output_files(csv=out.csv, plot=out.plot, animate=out.animate)
            guard.check(names)
            guard.record([Path(out.dir) / n for n in names])
            solution.write(out.dir, csv=out.csv, plot=out.plot, animate=out.animate, force=task.force)
    except Exception as exc:  # noqa: BLE001 - one bad point never stops a sweep
        return _write_failure(task, f"error: {type(exc).__name__}: {exc}", start)
    return solution.summary
