"""``hybridopt sweep``: one solve per grid point, in parallel or along a continuation chain.

Before any solve, the file with its ``--set`` overrides, and every value of every axis, are
checked like a file (errors name the argument). Each point's result directory is
``OUT/points/NNN``; its ``summary.json`` carries a key of the sweep's settings and the point's
values, and a re-run counts a point with a matching key as done. ``sweep.csv`` and
``sweep.json`` are rewritten atomically after every point, so an interrupted sweep (Ctrl-C, or
the process killed) leaves valid tables of the points finished so far.
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import importlib
import json
import os
import sys
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hybridopt.output.files import OutputDir
from hybridopt.study.executors import Workers, dask_workers, local_workers
from hybridopt.study.grid import Axis, Point, check_axes, grid, probe_points, snake
from hybridopt.study.outputs import plot_sweep, row_of, write_tables
from hybridopt.study.overrides import FieldPath, Override, OverrideError, load_with_overrides, parse_path
from hybridopt.study.worker import PointTask, solve_point

SWEEP_FILES = ["sweep.csv", "sweep.json", "sweep.png"]


@dataclass
class SweepSpec:
    """What ``hybridopt sweep`` was asked to do."""

    file: Path
    axes: list[Axis]
    sets: list[Override] = field(default_factory=list)
    out: Path | None = None
    workers: int | None = None
    scheduler: str | None = None
    continuation: bool = False
    multistart: int = 1
    seed: int = 0
    plot: list[str] = field(default_factory=list)
    force: bool = False


@dataclass
class SweepReport:
    """How a sweep went: counts, where the tables are, and whether it was interrupted."""

    out: Path
    total: int
    resumed: int
    solved: int
    converged: int
    failed: int
    interrupted: bool
    seconds: float
    workers: str
    files: list[Path]

    @property
    def done(self) -> int:
        return self.resumed + self.solved


@dataclass
class _Plan:
    problem_name: str
    points: list[Point]
    out: Path
    keys: dict[int, str]
    dirs: dict[int, Path]
    free_phases: list[int]
    fields: list[tuple[str, FieldPath]]
    meta: dict[str, Any]


def _plan(spec: SweepSpec) -> _Plan:
    if not spec.axes:
        raise OverrideError("sweep: give at least one --vary PATH=LO:HI:N")
    if spec.multistart < 1:
        raise OverrideError(f"--multistart {spec.multistart}: expected a number of starts >= 1")
    if spec.continuation and spec.multistart > 1:
        raise OverrideError("--continuation and --multistart do not combine: a continuation starts "
                            "each point from the last one, a multi-start from random guesses")
    if spec.workers is not None and spec.workers < 1:
        raise OverrideError(f"--workers {spec.workers}: expected at least 1 worker")
    check_axes(spec.axes, spec.sets)
    fields = [(f, parse_path(f, f"--plot {f}")) for f in spec.plot]
    base = load_with_overrides(spec.file, spec.sets)  # the file and its --set, checked first
    points = grid(spec.axes)
    for p in probe_points(points, spec.axes):  # every value of every axis, checked like a file
        load_with_overrides(spec.file, [*spec.sets, *p.overrides(spec.axes)])
    out = Path(spec.out) if spec.out else Path(f"{base.output.dir}_sweep")
    OutputDir(out, force=spec.force).check(SWEEP_FILES)
    common = [hashlib.sha256(Path(spec.file).read_bytes()).hexdigest(), [s.origin for s in spec.sets],
              spec.multistart, spec.seed, spec.continuation]
    width = len(str(len(points) - 1))
    keys = {p.index: hashlib.sha256(json.dumps([*common, [repr(v) for v in p.values],
                                                [a.name for a in spec.axes]]).encode()).hexdigest()[:20]
            for p in points}
    dirs = {p.index: out / "points" / f"{p.index:0{width}d}" for p in points}
    free = [ph.index for ph in base.phases if isinstance(ph.duration, tuple)]
    meta = {"file": str(spec.file), "problem": base.name, "axes": [a.name for a in spec.axes],
            "vary": [{"name": a.name, "argument": a.argument, "values": list(a.values)} for a in spec.axes],
            "set": [s.origin for s in spec.sets], "continuation": spec.continuation,
            "multistart": spec.multistart, "seed": spec.seed, "points": len(points)}
    return _Plan(base.name, points, out, keys, dirs, free, fields, meta)


def _done(plan: _Plan) -> dict[int, dict[str, Any]]:
    """Return the summaries of points a previous run of the same sweep finished."""
    found = {}
    for p in plan.points:
        try:
            summary = json.loads((plan.dirs[p.index] / "summary.json").read_text())
        except (OSError, ValueError):
            continue
        if isinstance(summary, dict) and (summary.get("sweep") or {}).get("key") == plan.keys[p.index]:
            found[p.index] = summary
    return found


def _progress(total: int, initial: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="point", desc="sweep", file=sys.stderr,
                dynamic_ncols=True, smoothing=0.1)


def run_sweep(spec: SweepSpec, progress: bool = False,
              echo: Callable[[str], None] = print) -> SweepReport:
    """Solve every point of the grid not already done; write the tables and the plot."""
    return _SweepRun(spec, echo).run(progress)


class _SweepRun:
    """One run of a sweep: the points already done, the workers, the rows written as points finish."""

    def __init__(self, spec: SweepSpec, echo: Callable[[str], None]):
        self.start = time.perf_counter()
        self.spec, self.echo = spec, echo
        self.plan = _plan(spec)
        self.summaries = _done(self.plan)
        self.resumed = len(self.summaries)
        self.todo = [p for p in self.plan.points if p.index not in self.summaries]
        self.run_id = uuid.uuid4().hex[:12]
        self.rows: dict[int, dict[str, Any]] = {}
        self.bar = None
        self.workers: Workers | None = None
        self.n_local = 1 if spec.continuation else min(spec.workers or os.cpu_count() or 1,
                                                       max(1, len(self.todo)))

    # -- rows and tables ---------------------------------------------------------------------
    def accept(self, point: Point, summary: dict[str, Any]) -> None:
        plan = self.plan
        self.summaries[point.index] = summary
        self.rows[point.index] = row_of(point, self.spec.axes, summary,
                                        str(plan.dirs[point.index].relative_to(plan.out)),
                                        plan.free_phases, plan.fields)

    def tables(self, interrupted: bool) -> list[Path]:
        meta = {**self.plan.meta, "done": len(self.rows), "interrupted": interrupted,
                "converged": sum(r["success"] for r in self.rows.values())}
        return write_tables(self.plan.out, list(self.rows.values()), meta)

    def tally(self) -> None:
        if self.bar is not None:
            ok = sum(r["success"] for r in self.rows.values())
            self.bar.set_postfix(converged=ok, failed=len(self.rows) - ok, refresh=False)

    # -- workers -----------------------------------------------------------------------------
    def start_workers(self) -> Workers:
        spec = self.spec
        return dask_workers(spec.scheduler) if spec.scheduler else local_workers(self.n_local)

    def task(self, p: Point, guess: Path | None = None) -> PointTask:
        spec, plan = self.spec, self.plan
        return PointTask(file=str(Path(spec.file).resolve()), index=p.index, label=p.label(spec.axes),
                         overrides=[*spec.sets, *p.overrides(spec.axes)],
                         out=str(plan.dirs[p.index].resolve()), key=plan.keys[p.index], run=self.run_id,
                         guess=str(guess) if guess else None, multistart=spec.multistart,
                         seed=spec.seed, need_csv=spec.continuation, force=spec.force)

    def finished(self, p: Point, fut: cf.Future | None) -> dict[str, Any]:
        try:
            if fut is None:
                raise cf.BrokenExecutor("its worker process died while solving it")
            summary = fut.result()
        except Exception as exc:  # noqa: BLE001 - a lost worker fails its point, not the sweep
            summary = {"status": f"error: the worker failed: {type(exc).__name__}: {exc}", "success": False}
        self.accept(p, summary)
        self.tables(False)
        self.tally()
        if self.bar is not None:
            self.bar.update(1)
        return summary

    def continuation(self) -> None:
        """Solve the points along the grid, each from the last converged one's solution."""
        last_good: Path | None = None
        for p in snake(self.plan.points, self.spec.axes):
            summary = self.summaries.get(p.index)
            if summary is None:
                summary = self.finished(p, self.workers.executor.submit(solve_point, self.task(p, last_good)))
            if summary.get("success") and (self.plan.dirs[p.index] / "solution.csv").is_file():
                last_good = (self.plan.dirs[p.index] / "solution.csv").resolve()

    def in_parallel(self) -> None:
        """Solve the points independently; a point that kills its worker process is found and failed."""
        pending = self.todo
        while pending:
            futures = {self.workers.executor.submit(solve_point, self.task(p)): p for p in pending}
            broken = []
            for fut in cf.as_completed(futures):
                if isinstance(fut.exception(), cf.BrokenExecutor):
                    broken.append(futures[fut])
                else:
                    self.finished(futures[fut], fut)
            pending = []
            broken.sort(key=lambda p: p.index)
            if broken:
                self.restart_workers()
            for i, p in enumerate(broken):  # one at a time in fresh workers, up to the culprit
                fut = self.workers.executor.submit(solve_point, self.task(p))
                if isinstance(fut.exception(), cf.BrokenExecutor):
                    self.finished(p, None)
                    self.restart_workers()
                    pending = broken[i + 1:]
                    break
                self.finished(p, fut)

    def restart_workers(self) -> None:
        self.workers.close()
        self.workers = self.start_workers()

    # -- the run -----------------------------------------------------------------------------
    def run(self, progress: bool) -> SweepReport:
        spec, plan = self.spec, self.plan
        out, axes, points, todo = plan.out, spec.axes, plan.points, self.todo
        OutputDir(out).record([out / n for n in SWEEP_FILES])  # ours from now on, for a re-run
        for p in points:
            if p.index in self.summaries:
                self.accept(p, self.summaries[p.index])
        self.tables(False)
        self.workers = self.start_workers() if todo else None
        if todo:  # import matplotlib for sweep.png while the workers solve, not after them
            threading.Thread(target=importlib.import_module, args=("hybridopt.output.plots",),
                             daemon=True).start()
        interrupted = False
        described = self.workers.description if self.workers else "no workers (all points done)"
        self.echo(f"sweep {plan.problem_name}: {len(points)} point(s) over {', '.join(a.name for a in axes)}"
                  + (f"; {self.resumed} already done, resuming" if self.resumed else "")
                  + (f"; {len(todo)} to solve on {described}" if todo else "; nothing to solve"))
        try:
            self.bar = _progress(len(points), self.resumed, progress and bool(todo))
            self.tally()
            if todo and spec.continuation:
                self.continuation()
            elif todo:
                self.in_parallel()
        except KeyboardInterrupt:
            interrupted = True
            if self.workers is not None:
                self.workers.stop()
                self.workers = None
            by_index = {p.index: p for p in points}
            for index, summary in _done(plan).items():  # finished while the interrupt was handled
                if index not in self.rows:
                    self.accept(by_index[index], summary)
        finally:
            if self.bar is not None:
                self.bar.close()
            if self.workers is not None:
                self.workers.close()
        files = self.tables(interrupted)
        rows = self.rows
        if rows:
            files.append(plot_sweep(out / "sweep.png", list(rows.values()), axes,
                                    list(dict.fromkeys(["objective", *[f for f, _ in plan.fields]]))))
        ok = sum(r["success"] for r in rows.values())
        return SweepReport(out=out, total=len(points), resumed=self.resumed, solved=len(rows) - self.resumed,
                           converged=ok, failed=len(rows) - ok, interrupted=interrupted,
                           seconds=time.perf_counter() - self.start, workers=described, files=files)
