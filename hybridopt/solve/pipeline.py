"""One solve pipeline for every method: transcribe → guess → solve (→ refine) → measure → verify.

``solve(problem)`` drives any transcription through the :class:`~hybridopt.transcription.base.Transcription`
interface and any strategy (a direct Ipopt solve or a complementarity homotopy), builds the one
summary both methods share (with the discretization error estimate of a hybrid solution and
the diagnosis of the returned point: largest violations by constraint group, variables on
bounds), refines the mesh when the file asks (``transcription.refine``) and attaches the
verification. ``run(path)`` adds loading and writing around it.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from hybridopt.models import HybridModel
from hybridopt.models.mechanical import check_start_point
from hybridopt.simulation.local_check import estimate_block, local_errors
from hybridopt.simulation.verify import VerifyOptions, attach_verification
from hybridopt.solve import refine as mesh
from hybridopt.solve.diagnose import diagnose
from hybridopt.solve.guess import initial_point
from hybridopt.solve.ipopt import SUCCESS_STATUSES
from hybridopt.solve.solution import Solution
from hybridopt.solve.strategies import Outcome
from hybridopt.transcription.base import Transcription

if TYPE_CHECKING:  # the Problem imports this module; a type only
    from hybridopt.solve.problem import Problem


def verify_options(problem: Problem, tolerances: dict[str, float] | None = None) -> VerifyOptions:
    """Return the verification's options: the defaults, the file's ``verify:``, then ``tolerances``."""
    given = {**(problem.sections.get("verify") or {}),
             **{k: v for k, v in (tolerances or {}).items() if v is not None}}
    return VerifyOptions(**given)


def solve(problem: Problem, verbose: bool = False, verify: bool = True,
          tr: Transcription | None = None, tolerances: dict[str, float] | None = None,
          solved: Callable[[Solution], None] | None = None) -> Solution:
    """Build the problem's NLP (or take ``tr``, built already), run its strategy, unpack,
    measure (and replay, ``verify``, with the file's tolerances updated by ``tolerances``).

    ``solved`` gets the solution once it is unpacked, before the error estimate, the diagnosis
    and the verification (the CLI hands it to the process drawing solution.png)."""
    start = time.perf_counter()
    tr = tr or problem.transcribe()
    w0 = initial_point(problem, tr)
    check_start_point(problem.model, tr.phase_arrays(tr.unpack(w0)), problem.source)
    build = time.perf_counter() - start
    outcome = problem.strategy().run(tr, w0, problem.solver, verbose=verbose)
    refinement = None
    if problem.refine is not None and isinstance(tr, mesh.HybridTranscription):
        first = tr
        tr, outcome, refinement = mesh.refine(problem, tr, outcome, problem.refine, verbose=verbose)
        if tr is not first:
            w0 = None  # the last round started from the previous round's solution
    traj = tr.unpack(outcome.w)
    residuals = tr.residuals(traj)
    summary = _summary(problem, tr, traj, outcome, residuals, build)
    if refinement is not None:
        summary["refinement"] = refinement
    solution = Solution(problem.name, list(problem.model.state_names), list(problem.model.input_names),
                        tr.phase_arrays(traj), summary, scheme=tr.scheme_name, problem=problem)
    if solved is not None:
        solved(solution)
    errors = None
    if isinstance(problem.model, HybridModel):
        errors = local_errors(problem.model, mesh.plan_of(tr, traj))  # the estimate and the check
        summary["discretization_error"] = estimate_block(problem.model, errors)
        solution.local_errors = errors
    summary["diagnosis"] = diagnose(tr, outcome.w, outcome.status, w0, outcome.lam_x)
    if verify:  # the replay never raises; its verdict goes in the summary
        attach_verification(solution, verify_options(problem, tolerances), errors)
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
    if outcome.coarse_start is not None:
        summary["coarse_start"] = outcome.coarse_start
    return summary
