"""How an NLP is solved: the record of a solve (stages, outcome) and the one-shot direct solve.

A strategy takes a transcription and a start point and returns an :class:`Outcome`. The hybrid
NLP is solved directly (one Ipopt run); contact-implicit NLPs by a complementarity homotopy
(``hybridopt.solve.complementarity``), whose stages share this record.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from hybridopt.solve.ipopt import build_solver, ipopt_options, solve_nlp
from hybridopt.solve.lifetime import keep_until_exit
from hybridopt.transcription.base import NLP, Transcription

#: Ipopt options for a start from an earlier solution (the file's ``solver`` overrides them): the
#: point is near a solution, so start the barrier low and let variables sit near their bounds,
#: or Ipopt first pushes them away
WARM_START_IPOPT = {"mu_init": 1e-5, "bound_push": 1e-6, "bound_frac": 1e-6}


@dataclass
class Stage:
    """One solve of a homotopy: its parameter (ρ or σ), Ipopt's count and the residual after."""

    stage: int
    strategy: str
    parameter: str
    value: float
    iterations: int
    status: str
    residual: float
    seconds: float
    knots: int | None = None  # the horizon, in a coarse-to-fine continuation

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class Outcome:
    """The last point a strategy reached and the record of how."""

    strategy: str
    w: np.ndarray
    objective: float
    status: str
    success: bool
    iterations: int
    build_seconds: float
    solve_seconds: float
    tol: float | None = None
    stages: list[Stage] = field(default_factory=list)
    lam_x: np.ndarray | None = None  # the bound multipliers of the last solve, when known
    coarse_start: dict[str, Any] | None = None  # the coarse-grid solve that gave the start


@dataclass(frozen=True)
class Direct:
    """One Ipopt solve of the transcription's NLP (the hybrid method)."""

    warm: bool = False  # the start point is an earlier solution

    name = "direct"

    def describe(self) -> str:
        return "one Ipopt solve" + (" from a warm start" if self.warm else "")

    def run(self, tr: Transcription, w0: np.ndarray, solver_options: dict[str, Any] | None,
            verbose: bool = False, built: Built | None = None) -> Outcome:
        """Solve from ``w0`` (with ``built``, the solver :meth:`build` returned for ``tr``)."""
        built = built or self.build(tr, solver_options, verbose)
        res = solve_nlp(built.solver, w0, tr.lbw, tr.ubw, built.nlp.lbg, built.nlp.ubg)
        keep_until_exit(built)
        return Outcome(self.name, res.w, res.objective, res.status, res.success, res.iterations,
                       built.seconds, res.solve_seconds, lam_x=res.lam_x)

    def build(self, tr: Transcription, solver_options: dict[str, Any] | None,
              verbose: bool = False) -> Built:
        """Return the Ipopt solver of ``tr``'s NLP with this solve's options."""
        start = time.perf_counter()
        # what the transcription asks of Ipopt (e.g. the algebraic rule's start multipliers), under
        # the file's own options
        options = {**getattr(tr, "solver_defaults", {}), **(solver_options or {})}
        if self.warm:
            options = {**WARM_START_IPOPT, **options}
        nlp = tr.nlp()
        solver = build_solver(nlp, ipopt_options(options, verbose))
        return Built(nlp, solver, time.perf_counter() - start)


@dataclass
class Built:
    """An NLP's Ipopt solver, and the seconds its build took."""

    nlp: NLP
    solver: Any
    seconds: float
