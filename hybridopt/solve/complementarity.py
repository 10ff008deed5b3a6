"""Complementarity strategies: the homotopy loops that make an MPCC solvable by Ipopt.

Every pair is c ≥ 0 ⊥ λ ≥ 0, c a complementarity function (see ``transcribe/contact.py``).

- ``penalty`` (default): min f + ρ Σ c·λ, an exact ℓ1 penalty (each product is ≥ 0); ρ starts
  at ``weight`` and is multiplied by ``weight_factor`` until the residual is below ``tol``,
  for at most ``max_stages`` stages;
- ``relaxation`` (Scholtes): min f s.t. c·λ ≤ σ, σ from ``start`` down by ``factor`` to ``end``.

Each stage after the first is warm-started from the last one, primal and dual. The residual is
the largest |c·λ| recomputed from the unpacked trajectory, with any violated sign.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from hybridopt.solve.ipopt import SUCCESS_STATUSES, ipopt_options

DEFAULTS = {
    "penalty": {"weight": 100.0, "weight_factor": 10.0, "max_stages": 5, "tol": 1e-7},
    "relaxation": {"start": 1e-1, "end": 1e-8, "factor": 0.1, "tol": 1e-7},
}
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


@dataclass
class Stage:
    """One solve of the homotopy: its parameter (ρ or σ), Ipopt's count and the residual after."""

    stage: int
    strategy: str
    parameter: str
    value: float
    iterations: int
    status: str
    residual: float
    seconds: float

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class Outcome:
    """The last stage's point and the record of every stage."""

    strategy: str
    tol: float
    w: np.ndarray
    objective: float
    status: str
    success: bool
    iterations: int
    build_seconds: float
    solve_seconds: float
    stages: list[Stage] = field(default_factory=list)


def settings(options: dict[str, Any]) -> dict[str, Any]:
    """Return the strategy's settings: its defaults overridden by the file's ``complementarity``."""
    strategy = options.get("strategy", "penalty")
    out = dict(DEFAULTS[strategy])
    out.update({k: v for k, v in options.items() if v is not None})
    out["strategy"] = strategy
    if strategy == "relaxation" and "max_stages" not in options:
        out["max_stages"] = 1 + max(0, math.ceil(math.log(out["end"] / out["start"])
                                                 / math.log(out["factor"]) - 1e-9))
    return out


def _schedule(cfg: dict[str, Any]) -> list[float]:
    n = int(cfg["max_stages"])
    if cfg["strategy"] == "penalty":
        return [cfg["weight"] * cfg["weight_factor"] ** k for k in range(n)]
    return [max(cfg["end"], cfg["start"] * cfg["factor"] ** k) for k in range(n)]


def run_strategy(tr, w0: np.ndarray, options: dict[str, Any], solver_options: dict[str, Any] | None,
                 verbose: bool = False) -> Outcome:
    """Solve the NLP of ``tr`` (a ContactTranscription) from ``w0`` with the chosen strategy.

    A penalty that stalls above ``tol`` (a local minimum of the penalized cost: the residual no
    longer falls when ρ grows) is followed by the relaxation homotopy from ``w0``, unless the
    file says ``fallback: false``.
    """
    cfg = settings(options)
    out = _homotopy(tr, cfg, w0, solver_options, verbose)
    if cfg["strategy"] == "penalty" and not out.success and cfg.get("fallback", True):
        relax = settings({"strategy": "relaxation", "tol": cfg["tol"]})
        second = _homotopy(tr, relax, w0, solver_options, verbose, first_stage=len(out.stages) + 1)
        second.strategy = "penalty, then relaxation"
        second.stages = out.stages + second.stages
        second.iterations += out.iterations
        second.build_seconds += out.build_seconds
        second.solve_seconds += out.solve_seconds
        out = second
    return out


def _homotopy(tr, cfg: dict[str, Any], w0: np.ndarray, solver_options: dict[str, Any] | None,
              verbose: bool, first_stage: int = 1) -> Outcome:
    """Run one strategy's stages; success means Ipopt converged with the residual within tol."""
    strategy, tol = cfg["strategy"], float(cfg["tol"])
    start = time.perf_counter()
    nlp, lbg, ubg = tr.nlp(strategy)
    base = ipopt_options({**CONTACT_IPOPT, **(solver_options or {})}, verbose)
    cold = ca.nlpsol("contact", "ipopt", nlp, {"ipopt": base, "print_time": False})
    cost = ca.Function("cost", [tr.w], [tr.f])
    build = time.perf_counter() - start
    warm = None
    w, lam_x, lam_g = np.asarray(w0, float), None, None
    stages: list[Stage] = []
    status, ok, met, total, solve_seconds = "not run", False, False, 0, 0.0
    for k, value in enumerate(_schedule(cfg)):
        solver = cold
        args = dict(x0=w, p=value, lbx=tr.lbw, ubx=tr.ubw, lbg=lbg, ubg=ubg)
        if k > 0:
            if warm is None:
                t0 = time.perf_counter()
                opts = dict(base)
                opts.update({k2: v for k2, v in WARM_START.items() if k2 not in (solver_options or {})})
                warm = ca.nlpsol("contact_warm", "ipopt", nlp, {"ipopt": opts, "print_time": False})
                build += time.perf_counter() - t0
            solver = warm
            args.update(lam_x0=lam_x, lam_g0=lam_g)
        t0 = time.perf_counter()
        sol = solver(**args)
        seconds = time.perf_counter() - t0
        solve_seconds += seconds
        stats = solver.stats()
        status = str(stats.get("return_status", "unknown"))
        ok = status in SUCCESS_STATUSES
        iters = int(stats.get("iter_count", -1))
        total += max(0, iters)
        w = np.asarray(sol["x"]).ravel()
        lam_x, lam_g = np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel()
        residual = tr.residuals(tr.unpack(w))["max_complementarity"]
        stages.append(Stage(first_stage + k, strategy, "weight" if strategy == "penalty" else "sigma",
                            float(value), iters, status, residual, round(seconds, 4)))
        if verbose:
            print(f"complementarity {strategy} stage {first_stage + k}: "
                  f"{stages[-1].parameter} = {value:g}, {iters} iterations, {status}, "
                  f"residual {residual:.2e}")
        met = ok and residual <= tol
        if met:
            break
        if strategy == "penalty" and k > 0 and residual > STALL * stages[-2].residual:
            break  # a larger weight did not help: a local minimum of the penalized cost
    return Outcome(strategy, tol, w, float(cost(w)), status, met, total, build, solve_seconds, stages)
