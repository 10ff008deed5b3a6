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
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from hybridopt.models import HybridModel
from hybridopt.models.mechanical import check_start_point
from hybridopt.simulation.local_check import PhaseLocalError, estimate_block, local_errors
from hybridopt.simulation.verify import VerifyOptions, record_source, verification_block
from hybridopt.solve import refine as mesh
from hybridopt.solve.coarse_start import CoarseStart
from hybridopt.solve.diagnose import diagnose
from hybridopt.solve.forked import ForkedCopy
from hybridopt.solve.guess import initial_point
from hybridopt.solve.ipopt import SUCCESS_STATUSES
from hybridopt.solve.solution import Solution
from hybridopt.solve.strategies import Outcome
from hybridopt.transcription.base import Transcription

if TYPE_CHECKING:  # the Problem imports this module; a type only
    from hybridopt.solve.problem import Problem


#: how long the measurements' copy may take once it has the outcome (its work is the inline
#: work; a copy that takes longer is stuck, and the measurements are made here)
MEASURE_TIMEOUT = 300.0


def verify_options(problem: Problem, tolerances: dict[str, float] | None = None) -> VerifyOptions:
    """Return the verification's options: the defaults, the file's ``verify:``, then ``tolerances``."""
    given = {**(problem.sections.get("verify") or {}),
             **{k: v for k, v in (tolerances or {}).items() if v is not None}}
    return VerifyOptions(**given)


def solve(problem: Problem, verbose: bool = False, verify: bool = True,
          tr: Transcription | None = None, tolerances: dict[str, float] | None = None,
          solved: Callable[[Solution], None] | None = None, fork: bool = False) -> Solution:
    """Build the problem's NLP (or take ``tr``, built already), run its strategy, unpack,
    measure (and replay, ``verify``, with the file's tolerances updated by ``tolerances``).

    ``solved`` gets the solution once it is unpacked, before the error estimate, the diagnosis
    and the verification (the CLI hands it to the process drawing solution.png). ``fork``: work
    goes to forked copies of this process (:mod:`~hybridopt.solve.forked`): the measurements,
    whose Functions the copy builds while Ipopt runs here, and a coarse-grid start's coarse
    solve, while the fine solver is built here; same results, sooner."""
    start = time.perf_counter()
    tr = tr or problem.transcribe()
    w0 = initial_point(problem, tr)
    check_start_point(problem.model, tr.phase_arrays(tr.unpack(w0)), problem.source)
    build = time.perf_counter() - start
    options = verify_options(problem, tolerances) if verify else None
    strategy = problem.strategy(fork=fork)
    # a coarse start's copy takes the second core while the fine solver is built, where the
    # measurements' copy would warm up: the one that does needed work has it
    coarse_copy = isinstance(strategy, CoarseStart) and strategy.fork
    copy = _fork(problem, tr, w0, options) if fork and problem.refine is None and not coarse_copy else None
    try:
        outcome = strategy.run(tr, w0, problem.solver, verbose=verbose)
        if copy is not None and not copy.submit((outcome, build)):
            copy = None
        refinement = None
        if problem.refine is not None and isinstance(tr, mesh.HybridTranscription):
            first = tr
            tr, outcome, refinement = mesh.refine(problem, tr, outcome, problem.refine, verbose=verbose)
            if tr is not first:
                w0 = None  # the last round started from the previous round's solution
        traj, solution = solution_of(problem, tr, outcome, build, refinement)
        if solved is not None:
            solved(solution)
        diagnosis = diagnose(tr, outcome.w, outcome.status, w0, outcome.lam_x)
        measured = copy.result(MEASURE_TIMEOUT) if copy is not None else None
    finally:
        if copy is not None:
            copy.close()
    if measured is None:
        measured = measure(problem, tr, traj, solution, options)
    summary = solution.summary
    if measured.estimate is not None:
        summary["discretization_error"] = measured.estimate
        solution.local_errors = measured.errors
    summary["diagnosis"] = diagnosis
    if measured.verification is not None:  # the replay never raises; its verdict goes in the summary
        record_source(solution)
        summary["verification"] = measured.verification
    return solution


@dataclass
class Measured:
    """What a solve measures on its solution after the residuals."""

    errors: list[PhaseLocalError] | None  # the local errors of a hybrid plan
    estimate: dict[str, Any] | None  # summary.json's discretization_error
    verification: dict[str, Any] | None  # summary.json's verification (None: not verified)


def measure(problem: Problem, tr: Transcription, traj: Any, solution: Solution,
            options: VerifyOptions | None) -> Measured:
    """Return the local errors and their estimate (a hybrid plan) and, with ``options``, the
    verification block (the replays, and the local check on those errors)."""
    errors = estimate = None
    if isinstance(problem.model, HybridModel):
        errors = local_errors(problem.model, mesh.plan_of(tr, traj))  # the estimate and the check
        estimate = estimate_block(problem.model, errors)
    block = verification_block(solution, options, errors) if options is not None else None
    return Measured(errors, estimate, block)


def solution_of(problem: Problem, tr: Transcription, outcome: Outcome, build: float,
                refinement: list[dict[str, Any]] | None = None) -> tuple[Any, Solution]:
    """Return the unpacked trajectory of ``outcome`` and its solution (summary with residuals)."""
    traj, solution = _measured_solution(problem, tr, outcome.w)
    solution.summary = _summary(problem, tr, traj, outcome, tr.residuals(traj), build)
    if refinement is not None:
        solution.summary["refinement"] = refinement
    return traj, solution


def _measured_solution(problem: Problem, tr: Transcription, w: np.ndarray) -> tuple[Any, Solution]:
    """Return the unpacked trajectory of ``w`` and a solution of it for the measurements alone
    (its phases; no residuals or summary: the solving process makes those)."""
    traj = tr.unpack(w)
    return traj, Solution(problem.name, list(problem.model.state_names), list(problem.model.input_names),
                          tr.phase_arrays(traj), {}, scheme=tr.scheme_name, problem=problem)


def _fork(problem: Problem, tr: Transcription, w0: np.ndarray,
          options: VerifyOptions | None) -> ForkedCopy | None:
    """Start the copy that measures the solution: it first measures the start point ``w0``,
    which builds the Functions (the mode integrators and guards of the replay, the local
    re-integration of each interval) while this process builds the solver and Ipopt runs; then
    the outcome it is sent, with the code of the inline path. A copy still measuring the start
    point when Ipopt returns is ended, and the measurements are made here."""
    if not isinstance(problem.model, HybridModel):
        # a contact-implicit solution has no local errors, and its QP replay hot-starts each
        # QP from the last one: a warm-up there would change the replay's round-off
        return None

    def warm_up() -> None:
        traj, solution = _measured_solution(problem, tr, w0)
        measure(problem, tr, traj, solution, options)

    def measured(sent: tuple[Outcome, float]) -> Measured:
        traj, solution = _measured_solution(problem, tr, sent[0].w)
        return measure(problem, tr, traj, solution, options)

    return ForkedCopy.start(measured, warm_up)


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
