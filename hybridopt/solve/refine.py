"""Mesh refinement on the local error estimate (``transcription: {refine: {tol, max_rounds}}``).

After a converged solve every interval's local error ε_k (the interval re-integrated from its
own knot, :mod:`hybridopt.simulation.local_check`) is measured as
``e_k = max_j |ε_kj| / max(1, max|x_j|)``. An interval with ``e_k > tol`` is split into
``m = ⌈(e_k / tol)^{1/(p+1)}⌉`` equal pieces (2 ≤ m ≤ ``max_split``; p the scheme's order, so
that the local error, O(h^{p+1}), falls to about ``tol``); the other intervals are kept, so the
knots of a phase become non-uniform (``PhaseSpec.mesh``). The refined NLP is solved from the
last solution interpolated onto the new points (``HybridTranscription.guess_from_trajectory``,
as the coarse-grid start does; a warm start: Ipopt's barrier starts low), and
so on until every interval is within ``tol`` or ``max_rounds`` re-solves are spent. Each round
is recorded: knots, the estimate, Ipopt's iterations, the objective.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from hybridopt.simulation.local_check import ESTIMATOR, PhaseLocalError, local_errors, state_scale
from hybridopt.simulation.plans import Plan, PlannedPhase
from hybridopt.solve.strategies import Direct, Outcome
from hybridopt.spec.accuracy import RefineOptions
from hybridopt.transcription.hybrid import HybridTranscription
from hybridopt.transcription.phases import PhaseSpec, PhaseTrajectory

#: the most intervals refinement gives one phase (the problem file's own limit)
MAX_KNOTS = 10_000

if TYPE_CHECKING:  # the Problem imports the pipeline, which imports this module; a type only
    from hybridopt.solve.problem import Problem


@dataclass
class Round:
    """One solve of the refinement: its mesh size, estimate and Ipopt's record."""

    round: int
    knots: int  # intervals, summed over the phases
    phase_knots: list[int]
    estimate: float  # the largest e_k
    phase_estimates: list[float]  # the largest e_k of each phase
    iterations: int
    objective: float
    status: str

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def plan_of(tr: HybridTranscription, trajs: list[PhaseTrajectory]) -> Plan:
    """Return the trajectories of a hybrid transcription as a plan (every collocation point)."""
    model = tr.model
    return Plan(list(model.state_names), list(model.input_names), tr.scheme.name,
                [PlannedPhase(t.index, t.mode, t.t, t.X, t.U, t.stride) for t in trajs])


def interval_estimates(errors: list[PhaseLocalError], scale: np.ndarray) -> list[np.ndarray]:
    """Return e_k per interval of every phase (the refinement's measure)."""
    return [pe.interval_norms(scale) for pe in errors]


def refined_phases(phases: list[PhaseSpec], estimates: list[np.ndarray], tol: float, order: int,
                   max_split: int) -> list[PhaseSpec] | None:
    """Return the phases with every interval above ``tol`` split (None: nothing to split)."""
    out, changed = [], False
    for ph, e in zip(phases, estimates):
        mesh = np.asarray(ph.mesh, float) if ph.mesh is not None else np.linspace(0.0, 1.0, ph.knots + 1)
        points = [0.0]
        for k in range(ph.knots):
            m = 1
            if e[k] > tol:
                m = int(np.clip(np.ceil((e[k] / tol) ** (1.0 / (order + 1))), 2, max_split))
                changed = True
            points.extend(mesh[k] + (mesh[k + 1] - mesh[k]) * np.arange(1, m + 1) / m)
        points[-1] = 1.0
        out.append(replace(ph, knots=len(points) - 1, mesh=tuple(float(p) for p in points)))
    return out if changed else None


def refine(problem: Problem, tr: HybridTranscription, outcome: Outcome, options: RefineOptions,
           verbose: bool = False) -> tuple[HybridTranscription, Outcome, dict[str, Any]]:
    """Refine the mesh of a solved hybrid problem; return the last NLP, its outcome and the record."""
    rounds: list[Round] = []
    model, order = tr.model, tr.scheme.order
    converged, stopped = False, None
    for r in range(options.max_rounds + 1):
        trajs = tr.unpack(outcome.w)
        plan = plan_of(tr, trajs)
        estimates = interval_estimates(local_errors(model, plan), state_scale(plan))
        per_phase = [float(np.max(e)) if e.size else 0.0 for e in estimates]
        worst = max(per_phase, default=0.0)
        rounds.append(Round(r, sum(ph.knots for ph in tr.phases), [ph.knots for ph in tr.phases],
                            worst, per_phase, outcome.iterations, outcome.objective, outcome.status))
        converged = worst <= options.tol
        if not outcome.success or converged or r == options.max_rounds:
            break
        phases = refined_phases(tr.phases, estimates, options.tol, order, options.max_split)
        if phases is None:
            break
        if max(ph.knots for ph in phases) > MAX_KNOTS:
            stopped = f"a phase would get more than {MAX_KNOTS} intervals"
            break
        tr = replace(problem, phases=phases).transcribe()
        outcome = Direct(warm=True).run(tr, tr.guess_from_trajectory(trajs), problem.solver, verbose=verbose)
    record = {"tol": options.tol, "max_rounds": options.max_rounds, "estimator": ESTIMATOR,
              "measure": "max over states of |local error| / max(1, max|x|), per interval",
              "converged": converged, "stopped": stopped, "rounds": [x.as_dict() for x in rounds],
              "mesh": [list(ph.mesh) if ph.mesh is not None else None for ph in tr.phases]}
    return tr, outcome, record


def format_rounds(record: dict[str, Any]) -> str:
    """Return the lines the terminal shows for a refinement."""
    lines = [f"mesh refinement to local error {record['tol']:g} "
             f"({'reached' if record['converged'] else 'NOT reached'}):"]
    for r in record["rounds"]:
        lines.append(f"  round {r['round']}: {r['knots']:>5} knots, estimate {r['estimate']:.2e}, "
                     f"{r['iterations']:>4} iterations, objective {r['objective']:.10g}")
    return "\n".join(lines)


__all__ = ["Round", "format_rounds", "interval_estimates", "plan_of", "refine", "refined_phases"]
