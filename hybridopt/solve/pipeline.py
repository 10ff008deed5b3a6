"""One solve pipeline for every method: transcribe → guess → solve → measure → verify.

``solve(problem)`` drives any transcription through the :class:`~hybridopt.transcription.base.Transcription`
interface and any strategy (a direct Ipopt solve or a complementarity homotopy), builds the one
summary both methods share, and attaches the verification replay. ``run(path)`` adds loading
and writing around it.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

from hybridopt.models.mechanical import check_start_point
from hybridopt.simulation.verify import attach_verification
from hybridopt.solve.guess import initial_point
from hybridopt.solve.ipopt import SUCCESS_STATUSES
from hybridopt.solve.solution import Solution
from hybridopt.solve.strategies import Outcome
from hybridopt.transcription.base import Transcription

if TYPE_CHECKING:  # the Problem imports this module; a type only
    from hybridopt.solve.problem import Problem


def solve(problem: Problem, verbose: bool = False, verify: bool = True,
          tr: Transcription | None = None) -> Solution:
    """Build the problem's NLP (or take ``tr``, built already), run its strategy, unpack,
    measure (and replay, ``verify``)."""
    start = time.perf_counter()
    tr = tr or problem.transcribe()
    w0 = initial_point(problem, tr)
    check_start_point(problem.model, tr.phase_arrays(tr.unpack(w0)), problem.source)
    build = time.perf_counter() - start
    outcome = problem.strategy().run(tr, w0, problem.solver, verbose=verbose)
    traj = tr.unpack(outcome.w)
    residuals = tr.residuals(traj)
    summary = _summary(problem, tr, traj, outcome, residuals, build)
    solution = Solution(problem.name, list(problem.model.state_names), list(problem.model.input_names),
                        tr.phase_arrays(traj), summary, scheme=tr.scheme_name, problem=problem)
    if verify:
        attach_verification(solution)  # the replay never raises; its verdict goes in the summary
    return solution


def _summary(problem: Problem, tr: Transcription, traj: Any, outcome: Outcome,
             residuals: dict[str, float], build: float) -> dict[str, Any]:
    """Return summary.json's content: status, objective, sizes, phases, residuals, stages."""
    success, status = outcome.success, outcome.status
    comp = residuals.get("max_complementarity")
    if outcome.tol is not None and comp is not None and comp > outcome.tol:
        success = False
        if status in SUCCESS_STATUSES:
            status = (f"complementarity residual {comp:.3g} above tol {outcome.tol:g} after "
                      f"{len(outcome.stages)} stage(s)")
    summary: dict[str, Any] = {
        "problem": problem.name,
        "method": problem.method,
        "scheme": tr.scheme_name,
        "status": status,
        "success": success,
        "objective": outcome.objective,
        "iterations": outcome.iterations,
        "build_seconds": round(build + outcome.build_seconds, 4),
        "solve_seconds": round(outcome.solve_seconds, 4),
        "variables": tr.n_variables,
        "constraints": tr.n_constraints,
    }
    fields = tr.summary_fields(traj)
    schedule = fields.pop("contact_schedule", None)
    summary.update(fields)
    summary["residuals"] = residuals
    if outcome.stages:
        summary["complementarity"] = {"strategy": outcome.strategy, "tol": outcome.tol,
                                      "residual": comp, "stages": [s.as_dict() for s in outcome.stages]}
    if schedule is not None:
        summary["contact_schedule"] = schedule
    return summary
