"""Complementarity strategies: the homotopies that make an MPCC solvable by Ipopt.

Every pair is c ≥ 0 ⊥ λ ≥ 0, c a complementarity function (see ``transcription/contact.py``),
and the transcription exposes the products c·λ as ``products``. Strategies, chosen by name
from :data:`STRATEGIES`, each with its own option record (an option of another strategy is an
error in the problem file, so what ``check`` prints is what runs):

- ``penalty`` (default): min f + ρ Σ c·λ, an exact ℓ1 penalty (each product is ≥ 0); ρ starts
  at ``weight`` and is multiplied by ``weight_factor`` until the residual is below ``tol``,
  for at most ``max_stages`` stages; a penalty that stalls is followed by the relaxation
  homotopy unless ``fallback: false``;
- ``relaxation`` (Scholtes): min f s.t. c·λ ≤ σ, σ from ``start`` down by ``factor`` to ``end``.

Each stage after the first is warm-started from the last one, primal and dual. The residual is
the largest |c·λ| recomputed from the unpacked trajectory, with any violated sign.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, fields
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from hybridopt.solve.ipopt import build_solver, ipopt_options, solve_nlp
from hybridopt.solve.strategies import Outcome, Stage
from hybridopt.transcription.base import NLP

#: a penalty stage whose residual is above this fraction of the last one's counts as stalled
STALL = 0.5
#: Ipopt defaults for contact-implicit NLPs (the file's ``solver`` overrides them): the adaptive
#: barrier update is what makes the penalty fast (brick slide: 21 iterations instead of 226),
#: and no bound relaxation keeps φ ≥ 0 and the products exact instead of within 1e-8
CONTACT_IPOPT = {"mu_strategy": "adaptive", "bound_relax_factor": 0.0}
WARM_START = {
    "warm_start_init_point": "yes",
    "warm_start_bound_push": 1e-9,
    "warm_start_slack_bound_push": 1e-9,
    "warm_start_mult_bound_push": 1e-9,
    "mu_init": 1e-6,
}


class _Homotopy:
    """A sequence of parametric solves, each warm-started from the last (shared by both strategies)."""

    name: ClassVar[str]
    parameter: ClassVar[str]
    #: the kind of each option, for the problem-file check: "positive", "int" or "bool"
    kinds: ClassVar[dict[str, str]]
    tol: float

    def schedule(self) -> list[float]:
        raise NotImplementedError

    def nlp(self, tr) -> NLP:
        raise NotImplementedError

    def stalled(self, stages: list[Stage]) -> bool:
        return False

    def run(self, tr, w0: np.ndarray, solver_options: dict[str, Any] | None,
            verbose: bool = False) -> Outcome:
        return self.homotopy(tr, w0, solver_options, verbose)

    def homotopy(self, tr, w0: np.ndarray, solver_options: dict[str, Any] | None, verbose: bool,
                 first_stage: int = 1) -> Outcome:
        """Run the stages; success means Ipopt converged with the residual within ``tol``."""
        start = time.perf_counter()
        nlp = self.nlp(tr)
        base = ipopt_options({**CONTACT_IPOPT, **(solver_options or {})}, verbose)
        cold = build_solver(nlp, base, "contact")
        cost = ca.Function("cost", [tr.w], [tr.f])
        build = time.perf_counter() - start
        warm = None
        w, lam_x, lam_g = np.asarray(w0, float), None, None
        stages: list[Stage] = []
        status, met, total, solve_seconds = "not run", False, 0, 0.0
        for k, value in enumerate(self.schedule()):
            solver = cold
            if k > 0:
                if warm is None:
                    t0 = time.perf_counter()
                    user = solver_options or {}
                    warm = build_solver(nlp, {**base, **{o: v for o, v in WARM_START.items()
                                                         if o not in user}}, "contact_warm")
                    build += time.perf_counter() - t0
                solver = warm
            res = solve_nlp(solver, w, tr.lbw, tr.ubw, nlp.lbg, nlp.ubg, p=value,
                            lam_x0=lam_x, lam_g0=lam_g)
            solve_seconds += res.solve_seconds
            status = res.status
            total += max(0, res.iterations)
            w, lam_x, lam_g = res.w, res.lam_x, res.lam_g
            residual = tr.residuals(tr.unpack(w))["max_complementarity"]
            stages.append(Stage(first_stage + k, self.name, self.parameter, float(value),
                                res.iterations, status, residual, round(res.solve_seconds, 4)))
            if verbose:
                print(f"complementarity {self.name} stage {first_stage + k}: {self.parameter} = "
                      f"{value:g}, {res.iterations} iterations, {status}, residual {residual:.2e}")
            met = res.success and residual <= self.tol
            if met or self.stalled(stages):
                break
        return Outcome(self.name, w, float(cost(w)), status, met, total, build, solve_seconds,
                       tol=self.tol, stages=stages)


@dataclass(frozen=True)
class Relaxation(_Homotopy):
    """Scholtes relaxation: min f s.t. c·λ ≤ σ, σ = start, start·factor, … down to end."""

    start: float = 1e-1
    end: float = 1e-8
    factor: float = 0.1
    tol: float = 1e-7

    name: ClassVar[str] = "relaxation"
    parameter: ClassVar[str] = "sigma"
    kinds: ClassVar[dict[str, str]] = {"start": "positive", "end": "positive", "factor": "positive",
                                       "tol": "positive"}

    def schedule(self) -> list[float]:
        n = 1 + max(0, math.ceil(math.log(self.end / self.start) / math.log(self.factor) - 1e-9))
        return [max(self.end, self.start * self.factor ** k) for k in range(n)]

    def describe(self) -> str:
        return f"relaxation, sigma {self.start:g} -> {self.end:g} by x{self.factor:g}"

    def nlp(self, tr) -> NLP:
        base, p = tr.nlp(), ca.SX.sym("p")
        n = tr.products.numel()
        return NLP(base.w, base.f, ca.vertcat(base.g, tr.products - p),
                   np.concatenate([base.lbg, np.full(n, -np.inf)]),
                   np.concatenate([base.ubg, np.zeros(n)]), p)


@dataclass(frozen=True)
class Penalty(_Homotopy):
    """Exact ℓ1 penalty: min f + ρ Σ c·λ, ρ = weight, weight·weight_factor, … (max_stages)."""

    weight: float = 100.0
    weight_factor: float = 10.0
    max_stages: int = 5
    tol: float = 1e-7
    fallback: bool = True

    name: ClassVar[str] = "penalty"
    parameter: ClassVar[str] = "weight"
    kinds: ClassVar[dict[str, str]] = {"weight": "positive", "weight_factor": "positive",
                                       "max_stages": "int", "tol": "positive", "fallback": "bool"}

    def schedule(self) -> list[float]:
        return [self.weight * self.weight_factor ** k for k in range(self.max_stages)]

    def describe(self) -> str:
        return (f"penalty, weight {self.weight:g} x{self.weight_factor:g} up to {self.max_stages} "
                "stages" + (", then relaxation if it stalls" if self.fallback else ""))

    def nlp(self, tr) -> NLP:
        base, p = tr.nlp(), ca.SX.sym("p")
        return NLP(base.w, base.f + p * ca.sum1(tr.products), base.g, base.lbg, base.ubg, p)

    def stalled(self, stages: list[Stage]) -> bool:
        # a larger weight did not help: a local minimum of the penalized cost
        return len(stages) > 1 and stages[-1].residual > STALL * stages[-2].residual

    def run(self, tr, w0: np.ndarray, solver_options: dict[str, Any] | None,
            verbose: bool = False) -> Outcome:
        """Penalize; if that stalls above ``tol``, run the relaxation homotopy from ``w0``."""
        out = self.homotopy(tr, w0, solver_options, verbose)
        if out.success or not self.fallback:
            return out
        second = Relaxation(tol=self.tol).homotopy(tr, w0, solver_options, verbose,
                                                    first_stage=len(out.stages) + 1)
        second.strategy = "penalty, then relaxation"
        second.stages = out.stages + second.stages
        second.iterations += out.iterations
        second.build_seconds += out.build_seconds
        second.solve_seconds += out.solve_seconds
        return second


#: the coarsest horizon of the coarse-to-fine continuation when the file says nothing
#: (``horizon.coarse: N`` sets it, ``false`` turns the continuation off) ...
DEFAULT_COARSE_KNOTS = 25
#: ... which then runs from this many knots on: below it a cold solve is as good (the brick
#: drop at 50 knots: 80 iterations cold, 224 from 25 knots, where the penalty stalls)
AUTO_FROM_KNOTS = 100


def horizon_levels(knots: int, coarse: int | bool | None) -> list[int]:
    """Return the horizons of the coarse-to-fine continuation, ending at ``knots``.

    Each is half the next (rounded down) and at least ``coarse``: 400 knots from 25 give
    25, 50, 100, 200, 400. ``None`` (the file says nothing) means 25 from 100 knots on, else
    no continuation; ``False`` none.
    """
    levels = [knots]
    if coarse is None:
        coarse = DEFAULT_COARSE_KNOTS if knots >= AUTO_FROM_KNOTS else False
    if coarse is False:
        return levels
    while levels[0] // 2 >= int(coarse):
        levels.insert(0, levels[0] // 2)
    return levels


@dataclass(frozen=True)
class CoarseToFine:
    """Solve on a coarse horizon, interpolate onto one twice as fine, solve again, up to the file's.

    On a fine grid from a cold start the penalty homotopy wanders (the contact-implicit hopper:
    872 iterations at 50 knots, 2541 at 200, objective 2.99 and 3.27 against 2.70 at 25); started
    from the coarser answer each level is a short correction near the same local minimum (from 25
    knots: 179 iterations in all at 50, 452 at 200, 918 at 400, objectives 2.690, 2.677, 2.731).
    Every level runs the file's strategy; the stages of all levels are reported, with their
    knots. The first level starts from the linear guess (a file's CSV guess skips the continuation).
    """

    inner: Penalty | Relaxation
    levels: tuple[int, ...]

    @property
    def name(self) -> str:
        return self.inner.name

    @property
    def tol(self) -> float:
        return self.inner.tol

    def describe(self) -> str:
        return (f"{self.inner.describe()}; coarse to fine over {' -> '.join(map(str, self.levels))} "
                "knots")

    def run(self, tr, w0: np.ndarray, solver_options: dict[str, Any] | None,
            verbose: bool = False) -> Outcome:
        stages: list[Stage] = []
        total = build = seconds = 0.0
        out = previous = None
        for k, n in enumerate(self.levels):
            level = tr if n == tr.N else tr.with_knots(n)
            if k == 0:
                w = level.linear_guess()
            else:
                w = level.guess_from_trajectory(previous.unpack(out.w))
                # no bound push or barrier start of its own: from the interpolated answer the
                # adaptive barrier does best (hopper, 100 knots: 27 iterations, 303 with
                # bound_push = bound_frac = 1e-6)
            if verbose:
                print(f"coarse to fine: {n} knots")
            out = self.inner.run(level, w, solver_options, verbose)
            for s in out.stages:
                s.knots = n
                s.stage = len(stages) + 1
                stages.append(s)
            total += out.iterations
            build += out.build_seconds
            seconds += out.solve_seconds
            previous = level
        out.stages, out.iterations = stages, int(total)
        out.build_seconds, out.solve_seconds = build, seconds
        out.strategy = f"{out.strategy}, coarse to fine"
        return out


#: complementarity strategies by the name a problem file gives them
STRATEGIES: dict[str, type[_Homotopy]] = {"penalty": Penalty, "relaxation": Relaxation}
DEFAULT_STRATEGY = "penalty"


def option_names(strategy: str) -> list[str]:
    """Return the options ``strategy`` takes (besides ``strategy`` itself)."""
    return [f.name for f in fields(STRATEGIES[strategy])]
