"""A loaded problem: the bound model plus everything the file asked for."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca

from hybridopt.models import ContactModel, HybridModel, PathConstraint
from hybridopt.solve import pipeline
from hybridopt.solve.coarse_start import CoarseStart, coarse_knots
from hybridopt.solve.guess import initial_point
from hybridopt.solve.solution import Solution
from hybridopt.solve.strategies import Direct
from hybridopt.transcription.base import Transcription
from hybridopt.transcription.hybrid import HybridTranscription
from hybridopt.transcription.periodic import Cycle
from hybridopt.transcription.phases import PhaseSpec
from hybridopt.transcription.schemes import Scheme


def transcription_class(method: str) -> type:
    """Return the transcription of ``method`` (the contact-implicit one is imported when named)."""
    if method == "hybrid":
        return HybridTranscription
    from hybridopt.transcription.contact import ContactTranscription

    return {"contact-implicit": ContactTranscription}[method]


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
    #: the complementarity strategy (contact-implicit), from ``hybridopt.solve.complementarity``
    complementarity: Any = None
    sections: dict[str, Any] = field(default_factory=dict)  # further sections (e.g. tracking)
    cycle: Cycle | None = None  # the long form of `periodic` (free offsets, closing jump)
    notes: list[str] = field(default_factory=list)  # what the loader changed (printed by the CLI)
    guess_spec: dict[str, Any] | None = None  # `guess: {simulate: ...}`
    #: mesh refinement (``transcription.refine``), a ``spec.accuracy.RefineOptions``, or None
    refine: Any = None
    #: ``transcription.invariants``: how a held contact guard is imposed ("algebraic", "knots", "once")
    invariants: str = "algebraic"
    #: ``transcription.coarse``: knots of the coarse-grid start, False for none, None by the rule
    coarse: int | bool | None = None

    def transcribe(self) -> Transcription:
        """Return the NLP of this problem (the transcription of its method)."""
        return transcription_class(self.method).from_problem(self)

    def strategy(self, fork: bool = False):
        """Return how the NLP is solved: the complementarity strategy, or one direct solve
        (``fork``: a coarse-grid start solves its coarse NLP in a forked copy of the process)."""
        if self.complementarity is None:
            knots = coarse_knots([ph.knots for ph in self.phases], self.coarse)
            if knots is not None and self.guess == "linear":
                return CoarseStart(tuple(knots), fork=fork)
            # a CSV guess is near a solution: Ipopt starts with a small barrier parameter
            return Direct(warm=self.guess not in ("linear", "simulate"))
        from hybridopt.solve.complementarity import CoarseToFine, horizon_levels

        levels = horizon_levels(self.horizon["knots"], self.horizon.get("coarse"))
        if len(levels) > 1 and self.guess == "linear":
            return CoarseToFine(self.complementarity, tuple(levels))
        return self.complementarity

    def solve(self, verbose: bool = False, verify: bool = True,
              tr: Transcription | None = None, tolerances: dict[str, float] | None = None,
              solved: Callable[[Solution], None] | None = None, fork: bool = False) -> Solution:
        """Build the NLP, run Ipopt, unpack and measure the answer (and replay it, ``verify``,
        with the file's ``verify:`` tolerances updated by ``tolerances``); ``solved`` is called
        with the solution as soon as it is unpacked, before the measurements; ``fork``: they
        are made in a forked copy of the process that prepares them while Ipopt runs."""
        return pipeline.solve(self, verbose=verbose, verify=verify, tr=tr, tolerances=tolerances,
                              solved=solved, fork=fork)

    # -- reporting ---------------------------------------------------------------------------
    def describe(self, tr: Transcription | None = None) -> str:
        """Return the text ``hybridopt check`` prints: phases, modes, transitions, sizes.

        ``tr`` is the problem's transcription when the caller has built it already.
        """
        m = self.model
        lines = [f"problem   {self.name}" + (f"  ({self.source})" if self.source else ""),
                 f"method    {self.method}"]
        if self.method == "contact-implicit":
            lines.append(f"model     {m.name}: coordinates {', '.join(m.coordinate_names)}; "
                         f"inputs {', '.join(m.input_names) or '(none)'}; "
                         f"contacts {', '.join(m.contacts)}")
            lines.append(f"horizon   {self.horizon.get('knots')} steps, duration "
                         f"{_fmt_duration(self.horizon.get('duration'))}")
            strategy = self.strategy()
            lines.append(f"strategy  {strategy.describe()}; complementarity tol {strategy.tol:g}")
        else:
            lines.append(f"model     {m.name}: states {', '.join(m.state_names)}; "
                         f"inputs {', '.join(m.input_names) or '(none)'}")
            mech = getattr(m, "mechanics", None)  # a mechanical model's modes hold contact sets

            def held(k: str, v) -> str:
                if mech is not None:
                    return f"contacts held: {', '.join(mech.modes[k].contacts) or 'none'}"
                return f"contact: {', '.join(v.contact) or 'none'}"

            lines.append("modes     " + "; ".join(
                f"{k} ({held(k, v)}; domain: "
                f"{', '.join(m.domain_of(k)) or 'none'})" for k, v in m.modes.items()))
            lines.append("transitions " + "; ".join(
                f"{a}->{b}" + (f" on {t.guard}" if t.guard else "") for (a, b), t in m.transitions.items())
                if m.transitions else "transitions (none)")
            lines.append(f"scheme    {self.scheme.describe()}")
            strategy = self.strategy()
            if isinstance(strategy, CoarseStart):
                lines.append(f"strategy  {strategy.describe()} (transcription.coarse)")
            if self.refine is not None:
                lines.append(f"refine    to local error {self.refine.tol:g}, at most "
                             f"{self.refine.max_rounds} round(s)")
            lines.append(f"phases    {len(self.phases)}")
            for ph in self.phases:
                lines.append(f"  [{ph.index}] {ph.mode:<12} knots {ph.knots:<4} duration "
                             f"{_fmt_duration(ph.duration)}")
        tr = tr or self.transcribe()
        lines += tr.size_lines()
        if self.cycle is not None:
            c = self.cycle
            lines.append(f"periodic  {', '.join(c.states) or '(none)'}"
                         + (f" through {self.phases[-1].mode}->{self.phases[0].mode}" if c.jump else "")
                         + (f"; free offsets {', '.join(c.free)}" if c.free else ""))
        if self.guess != "linear":
            w0 = initial_point(self, tr)  # opens and checks the guess (GuessError: exit 2)
            if self.method == "hybrid":
                durations = ", ".join(f"{t.duration:.4g}" for t in tr.unpack(w0))
                what = "simulated through the sequence" if self.guess == "simulate" else f"csv {self.guess}"
                lines.append(f"guess     {what}; phase durations {durations}")
            else:
                lines.append(f"guess     csv {self.guess}")
        return "\n".join(lines)


def _fmt_duration(d: Any) -> str:
    if isinstance(d, tuple):
        return f"free in [{d[0]:g}, {d[1]:g}]"
    if d is None:
        return "?"
    return f"{d:g} (fixed)" if not (isinstance(d, float) and math.isnan(d)) else "?"
