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
    start = time.perf_counter()
    plan = _plan(spec)
    out, axes, points = plan.out, spec.axes, plan.points
    summaries = _done(plan)
    resumed = len(summaries)
    todo = [p for p in points if p.index not in summaries]
    OutputDir(out).record([out / n for n in SWEEP_FILES])  # ours from now on, for a re-run
    run_id = uuid.uuid4().hex[:12]
    rows: dict[int, dict[str, Any]] = {}

    def accept(point: Point, summary: dict[str, Any]) -> None:
        summaries[point.index] = summary
        rows[point.index] = row_of(point, axes, summary, str(plan.dirs[point.index].relative_to(out)),
                                   plan.free_phases, plan.fields)

    for p in points:
        if p.index in summaries:
            accept(p, summaries[p.index])

    def tables(interrupted: bool) -> list[Path]:
        meta = {**plan.meta, "done": len(rows), "interrupted": interrupted,
                "converged": sum(r["success"] for r in rows.values())}
        return write_tables(out, list(rows.values()), meta)

    tables(False)
    n_local = 1 if spec.continuation else min(spec.workers or os.cpu_count() or 1, max(1, len(todo)))

    def start_workers() -> Workers:
        return dask_workers(spec.scheduler) if spec.scheduler else local_workers(n_local)

    workers: Workers | None = start_workers() if todo else None
    if todo:  # import matplotlib for sweep.png while the workers solve, not after them
        threading.Thread(target=importlib.import_module, args=("hybridopt.output.plots",),
                         daemon=True).start()
    interrupted = False
    bar = None
    described = workers.description if workers else "no workers (all points done)"
    echo(f"sweep {plan.problem_name}: {len(points)} point(s) over {', '.join(a.name for a in axes)}"
         + (f"; {resumed} already done, resuming" if resumed else "")
         + (f"; {len(todo)} to solve on {described}" if todo else "; nothing to solve"))

    def task(p: Point, guess: Path | None = None) -> PointTask:
        return PointTask(file=str(Path(spec.file).resolve()), index=p.index, label=p.label(axes),
                         overrides=[*spec.sets, *p.overrides(axes)], out=str(plan.dirs[p.index].resolve()),
                         key=plan.keys[p.index], run=run_id, guess=str(guess) if guess else None,
                         multistart=spec.multistart, seed=spec.seed, need_csv=spec.continuation,
                         force=spec.force)

    def finished(p: Point, fut: cf.Future | None) -> dict[str, Any]:
        try:
            if fut is None:
                raise cf.BrokenExecutor("its worker process died while solving it")
            summary = fut.result()
        except Exception as exc:  # noqa: BLE001 - a lost worker fails its point, not the sweep
            summary = {"status": f"error: the worker failed: {type(exc).__name__}: {exc}", "success": False}
        accept(p, summary)
        tables(False)
        if bar is not None:
            ok = sum(r["success"] for r in rows.values())
            bar.set_postfix(converged=ok, failed=len(rows) - ok, refresh=False)
            bar.update(1)
        return summary

    try:
        bar = _progress(len(points), resumed, progress and bool(todo))
        if bar is not None:
            ok = sum(r["success"] for r in rows.values())
            bar.set_postfix(converged=ok, failed=len(rows) - ok)
        if todo and spec.continuation:
            last_good: Path | None = None
            for p in snake(points, axes):
                summary = summaries.get(p.index)
                if summary is None:
                    summary = finished(p, workers.executor.submit(solve_point, task(p, last_good)))
                if summary.get("success") and (plan.dirs[p.index] / "solution.csv").is_file():
                    last_good = (plan.dirs[p.index] / "solution.csv").resolve()
        elif todo:
            pending = todo
            while pending:  # a point that kills its worker process breaks the local pool: find it
                futures = {workers.executor.submit(solve_point, task(p)): p for p in pending}
                broken = []
                for fut in cf.as_completed(futures):
                    if isinstance(fut.exception(), cf.BrokenExecutor):
                        broken.append(futures[fut])
                    else:
                        finished(futures[fut], fut)
                pending = []
                broken.sort(key=lambda p: p.index)
                if broken:
                    workers.close()
                    workers = start_workers()
                for i, p in enumerate(broken):  # one at a time in fresh workers, up to the culprit
                    fut = workers.executor.submit(solve_point, task(p))
                    if isinstance(fut.exception(), cf.BrokenExecutor):
                        finished(p, None)
                        workers.close()
                        workers = start_workers()
                        pending = broken[i + 1:]
                        break
                    finished(p, fut)
    except KeyboardInterrupt:
        interrupted = True
        if workers is not None:
            workers.stop()
            workers = None
        by_index = {p.index: p for p in points}
        for index, summary in _done(plan).items():  # finished while the interrupt was handled
            if index not in rows:
                accept(by_index[index], summary)
    finally:
        if bar is not None:
            bar.close()
        if workers is not None:
            workers.close()
    files = tables(interrupted)
    if rows:
        files.append(plot_sweep(out / "sweep.png", list(rows.values()), axes,
                                list(dict.fromkeys(["objective", *[f for f, _ in plan.fields]]))))
    ok = sum(r["success"] for r in rows.values())
    return SweepReport(out=out, total=len(points), resumed=resumed, solved=len(rows) - resumed,
                       converged=ok, failed=len(rows) - ok, interrupted=interrupted,
                       seconds=time.perf_counter() - start, workers=described, files=files)
