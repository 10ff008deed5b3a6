"""Ipopt through ``casadi.nlpsol``: options, status, timing."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from hybridopt.errors import InputError, plain_text
from hybridopt.transcription.base import NLP

#: Ipopt statuses that count as a converged solve
SUCCESS_STATUSES = {"Solve_Succeeded", "Solved_To_Acceptable_Level"}

DEFAULT_IPOPT = {
    "sb": "yes",  # no banner
    "print_level": 5,
    "print_user_options": "no",
    "max_iter": 3000,
}


@dataclass
class NLPResult:
    """Ipopt's answer and how it got there."""

    w: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    objective: float
    status: str
    success: bool
    iterations: int
    solve_seconds: float
    stats: dict[str, Any] = field(default_factory=dict)


def ipopt_options(user: dict[str, Any] | None, verbose: bool = True) -> dict[str, Any]:
    """Return Ipopt options: the defaults, then the problem file's ``solver`` mapping."""
    opts = dict(DEFAULT_IPOPT)
    if not verbose:
        opts["print_level"] = 0
    opts.update(user or {})
    return opts


def refused_options(options: dict[str, Any]) -> str | None:
    """Return why Ipopt refuses ``options`` (its own last line), or None if it takes them."""
    x = ca.SX.sym("x")
    try:
        s = ca.nlpsol("probe", "ipopt", {"x": x, "f": x**2},
                      {"ipopt": {**options, "print_level": 0, "sb": "yes", "max_iter": 0},
                       "print_time": False})
        s(x0=0)
    except RuntimeError as exc:
        lines = [plain_text(ln) for ln in str(exc).splitlines() if plain_text(ln)]
        return lines[-1] if lines else "unknown option or wrong value type"
    return None


def build_solver(nlp: NLP, options: dict[str, Any], name: str = "solver") -> ca.Function:
    """Return an Ipopt ``nlpsol`` for ``nlp`` (an SX NLP); refused options are an InputError."""
    form = nlp.solver_form() if nlp.solver_form is not None and nlp.p is None else None
    problem, extra = nlp.as_dict(), {}
    if form is not None:
        problem, extra = {"x": form.x, "f": form.f, "g": form.g}, form.functions
    try:
        return ca.nlpsol(name, "ipopt", problem, {"ipopt": options, "print_time": False, **extra})
    except RuntimeError:
        why = refused_options(options)
        if why is None:
            raise
        raise InputError(f"solver: Ipopt refused the options: {why}") from None


def solve_nlp(
    solver: ca.Function,
    x0: np.ndarray,
    lbx: np.ndarray,
    ubx: np.ndarray,
    lbg: np.ndarray,
    ubg: np.ndarray,
    *,
    p: float | None = None,
    lam_x0: np.ndarray | None = None,
    lam_g0: np.ndarray | None = None,
) -> NLPResult:
    """Run ``solver`` from ``x0`` (and multipliers, for a warm start); return status and timing."""
    args = dict(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    if p is not None:
        args["p"] = p
    if lam_x0 is not None:
        args["lam_x0"] = lam_x0
    if lam_g0 is not None:
        args["lam_g0"] = lam_g0
    start = time.perf_counter()
    sol = solver(**args)
    elapsed = time.perf_counter() - start
    stats = solver.stats()
    status = str(stats.get("return_status", "unknown"))
    return NLPResult(
        w=np.asarray(sol["x"]).ravel(),
        lam_x=np.asarray(sol["lam_x"]).ravel(),
        lam_g=np.asarray(sol["lam_g"]).ravel(),
        objective=float(sol["f"]),
        status=status,
        success=status in SUCCESS_STATUSES and bool(stats.get("success", True)),
        iterations=int(stats.get("iter_count", -1)),
        solve_seconds=elapsed,
        stats={k: v for k, v in stats.items() if isinstance(v, (int, float, str, bool))},
    )
