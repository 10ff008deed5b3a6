"""A loaded problem: the bound model plus everything the file asked for, and its solve path."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from hybridopt.models import ContactModel, HybridModel, PathConstraint
from hybridopt.solve.ipopt import build_solver, ipopt_options, solve_nlp
from hybridopt.solve.residuals import measure_hybrid
from hybridopt.solve.solution import PhaseSolution, Solution
from hybridopt.transcription.hybrid import HybridTranscription, PhaseSpec, PhaseTrajectory
from hybridopt.transcription.schemes import Scheme

WARM_START_IPOPT = {"mu_init": 1e-5, "bound_push": 1e-6, "bound_frac": 1e-6}


@dataclass
class OutputOptions:
    dir: Path
    csv: bool = True
    plot: bool = True
    animate: bool = False
    report: bool = False  # report.html


@dataclass
class Problem:
    """Everything a problem file says, validated and built (parameters bound)."""

    name: str
    source: Path | None
    method: str
    model: HybridModel | ContactModel
    scheme: Scheme | None
    phases: list[PhaseSpec]
    initial: dict[str, tuple[float, float]]
    final: dict[str, tuple[float, float]]
    periodic: dict[str, float]
    state_bounds: dict[str, tuple[float, float]]
    input_bounds: dict[str, tuple[float, float]]
    constraints: list[PathConstraint]
    running: ca.SX | None
    terminal: ca.SX | None
    T_symbol: ca.SX
    time_weight: float
    guess: str | Path = "linear"
    solver: dict[str, Any] = field(default_factory=dict)
    output: OutputOptions | None = None
    horizon: dict[str, Any] = field(default_factory=dict)
    complementarity: dict[str, Any] = field(default_factory=dict)
    sections: dict[str, Any] = field(default_factory=dict)  # further sections (e.g. tracking)

    # -- hybrid method -----------------------------------------------------------------------
    def transcribe(self) -> HybridTranscription:
        """Return the multi-phase collocation NLP of this problem."""
        return HybridTranscription(
            self.model, self.phases, self.scheme,
            initial=self.initial, final=self.final, periodic=self.periodic,
            state_bounds=self.state_bounds, input_bounds=self.input_bounds,
            constraints=self.constraints, running=self.running, terminal=self.terminal,
            T_symbol=self.T_symbol, time_weight=self.time_weight,
        )

    def initial_guess(self, tr: HybridTranscription) -> np.ndarray:
        """Return the NLP start point: the spec's linear guess, or a CSV interpolated onto knots."""
        if self.guess == "linear":
            return tr.linear_guess()
        from hybridopt.solve.guess import GuessError, guess_from_csv

        try:
            return guess_from_csv(tr, Path(self.guess))
        except (GuessError, ValueError) as exc:
            raise GuessError(f"{self.source}: guess.csv: cannot seed this problem: {exc}") from None

    def solve(self, verbose: bool = False, verify: bool = True) -> Solution:
        """Build the NLP, run Ipopt, unpack and measure the answer (and replay it, ``verify``)."""
        if self.method == "contact-implicit":
            from hybridopt.transcription.contact import solve_contact_implicit

            solution = solve_contact_implicit(self, verbose=verbose)
            if verify:
                from hybridopt.simulation.verify import attach_verification

                attach_verification(solution)  # replay through the QP time stepper; never raises
            return solution
        start = time.perf_counter()
        tr = self.transcribe()
        options = dict(self.solver)
        if self.guess != "linear":
            # a guess from an earlier solution is near a solution: start the barrier low and let
            # variables sit near their bounds, or Ipopt first pushes them away (user options win)
            options = {**WARM_START_IPOPT, **options}
        solver = build_solver(tr.w, tr.f, tr.g, ipopt_options(options, verbose))
        w0 = self.initial_guess(tr)
        build = time.perf_counter() - start
        res = solve_nlp(solver, w0, tr.lbw, tr.ubw, tr.lbg, tr.ubg, build_seconds=build)
        trajs = tr.unpack(res.w)
        residuals = measure_hybrid(self.model, self.scheme, trajs, self.constraints,
                                   self.initial, self.final, self.periodic)
        summary = {
            "problem": self.name,
            "method": self.method,
            "scheme": self.scheme.name,
            "status": res.status,
            "success": res.success,
            "objective": res.objective,
            "iterations": res.iterations,
            "build_seconds": round(res.build_seconds, 4),
            "solve_seconds": round(res.solve_seconds, 4),
            "variables": tr.n_variables,
            "constraints": tr.n_constraints,
            "phases": [
                {"phase": t.index, "mode": t.mode, "t0": float(t.t[0]), "duration": t.duration,
                 "knots": (len(t.t) - 1) // t.stride}
                for t in trajs
            ],
            "total_duration": float(sum(t.duration for t in trajs)),
            "residuals": residuals.as_dict(),
        }
        solution = self.solution_from(trajs, summary)
        if verify:
            from hybridopt.simulation.verify import attach_verification

            attach_verification(solution)  # replay through the event-based simulator; never raises
        return solution

    def solution_from(self, trajs: list[PhaseTrajectory], summary: dict[str, Any]) -> Solution:
        """Return the Solution holding ``trajs`` with state and input names attached."""
        m = self.model
        phases = []
        for t in trajs:
            k = t.knot_slice
            phases.append(PhaseSolution(
                index=t.index, mode=t.mode, t=t.t[k],
                states={n: t.X[i, k] for i, n in enumerate(m.state_names)},
                inputs={n: t.U[i, k] for i, n in enumerate(m.input_names)},
                duration=t.duration, points_t=t.t, points_X=t.X, points_U=t.U))
        return Solution(self.name, list(m.state_names), list(m.input_names), phases, summary,
                        scheme=self.scheme.name if self.scheme else self.method, problem=self)

    # -- reporting ---------------------------------------------------------------------------
    def describe(self) -> str:
        """Return the text ``hybridopt check`` prints: phases, modes, transitions, sizes."""
        m = self.model
        lines = [f"problem   {self.name}" + (f"  ({self.source})" if self.source else ""),
                 f"method    {self.method}"]
        if self.method == "contact-implicit":
            lines.append(f"model     {m.name}: coordinates {', '.join(m.coordinate_names)}; "
                         f"inputs {', '.join(m.input_names) or '(none)'}; "
                         f"contacts {', '.join(m.contacts)}")
            lines.append(f"horizon   {self.horizon.get('knots')} steps, duration "
                         f"{_fmt_duration(self.horizon.get('duration'))}")
            from hybridopt.transcription.contact import describe_contact

            lines += describe_contact(self)
            return "\n".join(lines)
        lines.append(f"model     {m.name}: states {', '.join(m.state_names)}; "
                     f"inputs {', '.join(m.input_names) or '(none)'}")
        lines.append("modes     " + "; ".join(
            f"{k} (contact: {', '.join(v.contact) or 'none'})" for k, v in m.modes.items()))
        lines.append("transitions " + "; ".join(
            f"{a}->{b}" + (f" on {t.guard}" if t.guard else "") for (a, b), t in m.transitions.items())
            if m.transitions else "transitions (none)")
        lines.append(f"scheme    {self.scheme.name}" +
                     (f" (degree {self.scheme.degree})" if self.scheme.name == "radau" else ""))
        lines.append(f"phases    {len(self.phases)}")
        for ph in self.phases:
            lines.append(f"  [{ph.index}] {ph.mode:<12} knots {ph.knots:<4} duration "
                         f"{_fmt_duration(ph.duration)}")
        tr = self.transcribe()
        lines.append(f"NLP       {tr.n_variables} variables, {tr.n_constraints} constraints")
        return "\n".join(lines)


def _fmt_duration(d: Any) -> str:
    if isinstance(d, tuple):
        return f"free in [{d[0]:g}, {d[1]:g}]"
    if d is None:
        return "?"
    return f"{d:g} (fixed)" if not (isinstance(d, float) and math.isnan(d)) else "?"
