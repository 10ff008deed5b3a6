"""Saltation matrices: how a state perturbation is carried across a switch of a hybrid system.

At a guarded switch ``a → b`` with guard φ, jump map g and vector fields f⁻ = f_a(x⁻, u⁻) and
f⁺ = f_b(g(x⁻), u⁺), a perturbation δx⁻ just before the *planned* switch becomes, to first
order, δx⁺ = Ξ δx⁻ just after it, with

    Ξ = D_xg + (f⁺ − D_xg f⁻) D_xφ / (D_xφ f⁻)

(Kong, Payne, Zhu & Johnson, "Saltation Matrices: The Essential Tool for Linearizing Hybrid
Dynamical Systems", Proc. IEEE 2024). The second term accounts for the switch happening
earlier or later (δt = −D_xφ δx⁻ / (D_xφ f⁻)); the *naive* Jacobian D_xg alone ignores it.
A guardless (scheduled) switch happens at the planned time whatever the state, so its
correction is zero and Ξ = D_xg (the identity for a lift-off whose jump is the identity).
All derivatives come from CasADi on the bound model's symbolic guard, jump and dynamics.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from hybridopt.models import HybridModel


class SaltationError(ValueError):
    """A switch whose saltation matrix is undefined (the flow grazes the guard), in words."""


@dataclass
class Switch:
    """One planned switch of a hybrid trajectory, with its naive and saltation update matrices."""

    index: int  # the switch between phase ``index`` and ``index + 1``
    t: float
    source: str
    target: str
    guard: str | None
    x_minus: np.ndarray
    x_plus: np.ndarray
    jump_jacobian: np.ndarray  # D_xg (the naive update)
    saltation: np.ndarray  # Ξ
    guard_rate: float | None  # D_xφ · f⁻ (negative for a crossing from φ > 0); None if guardless

    def matrix(self, saltation: bool = True) -> np.ndarray:
        """Return Ξ, or the naive D_xg with ``saltation=False``."""
        return self.saltation if saltation else self.jump_jacobian

    def to_dict(self) -> dict:
        return {"index": self.index, "t": self.t, "from": self.source, "to": self.target,
                "guard": self.guard, "guard_rate": self.guard_rate}


def saltation_function(model: HybridModel, source: str, target: str) -> ca.Function:
    """Return Ξ(x⁻, u⁻, u⁺) -> (Ξ, D_xg, D_xφ f⁻) for the transition ``source → target``.

    For a guardless transition the correction is zero: Ξ = D_xg and the rate output is 0.
    """
    key = ("saltation", source, target)
    cache = model._functions
    if key in cache:
        return cache[key]
    if (source, target) not in model.transitions:
        raise SaltationError(f"the model has no transition {source} -> {target}")
    tr = model.transitions[(source, target)]
    x, u_minus = model.x, model.u
    u_plus = ca.SX.sym("u_plus", model.nu)
    jump = model.jump_function(source, target)
    Dg = ca.jacobian(tr.jump, x)
    if tr.guard is None:
        Xi, rate = Dg, ca.SX(0)
    else:
        f_minus = model.dynamics_function(source)(x, u_minus)
        f_plus = model.dynamics_function(target)(jump(x), u_plus)
        Dphi = ca.jacobian(model.guards[tr.guard], x)
        rate = ca.mtimes(Dphi, f_minus)
        Xi = Dg + ca.mtimes(f_plus - ca.mtimes(Dg, f_minus), Dphi) / rate
    fn = ca.Function(f"saltation_{source}_{target}", [x, u_minus, u_plus], [Xi, Dg, rate],
                     ["x_minus", "u_minus", "u_plus"], ["saltation", "jump_jacobian", "guard_rate"])
    cache[key] = fn
    return fn


def saltation_matrix(model: HybridModel, source: str, target: str, x_minus: Sequence[float],
                     u_minus: Sequence[float] | None = None, u_plus: Sequence[float] | None = None,
                     saltation: bool = True) -> np.ndarray:
    """Return Ξ (or the naive D_xg) of ``source → target`` at the pre-switch state ``x_minus``."""
    nu = model.nu
    um = np.zeros(nu) if u_minus is None else np.asarray(u_minus, float)
    up = um if u_plus is None else np.asarray(u_plus, float)
    Xi, Dg, rate = saltation_function(model, source, target)(np.asarray(x_minus, float), um, up)
    tr = model.transitions[(source, target)]
    if tr.guard is not None:
        _check_rate(float(rate), source, target, tr.guard)
    return np.array(Xi if saltation else Dg)


def _check_rate(rate: float, source: str, target: str, guard: str) -> None:
    if not np.isfinite(rate) or abs(rate) < 1e-9:
        raise SaltationError(
            f"switch {source} -> {target}: the flow grazes guard {guard!r} (D_xφ·f⁻ = {rate:.3g}), "
            "so the switch time is not differentiable and the saltation matrix is undefined")


def plan_switches(model: HybridModel, phases: Sequence) -> list[Switch]:
    """Return every switch between consecutive planned phases, with its Ξ and D_xg.

    ``phases`` are objects with ``mode``, ``points_t``, ``points_X`` (nx × P) and ``points_U``
    (nu × P), e.g. :class:`hybridopt.simulation.plans.PlannedPhase`; the switch uses the last
    point of one phase (x⁻, u⁻) and the first input of the next (u⁺).
    """
    out = []
    for i, (a, b) in enumerate(zip(phases, phases[1:])):
        if (a.mode, b.mode) not in model.transitions:
            raise SaltationError(f"the plan switches {a.mode} -> {b.mode} after phase {i}, "
                                 "which the model does not declare")
        tr = model.transitions[(a.mode, b.mode)]
        xm = np.asarray(a.points_X[:, -1], float)
        um = np.asarray(a.points_U[:, -1], float) if model.nu else np.zeros(0)
        up = np.asarray(b.points_U[:, 0], float) if model.nu else np.zeros(0)
        Xi, Dg, rate = saltation_function(model, a.mode, b.mode)(xm, um, up)
        if tr.guard is not None:
            _check_rate(float(rate), a.mode, b.mode, tr.guard)
        xp = np.array(model.jump_function(a.mode, b.mode)(xm)).ravel()
        out.append(Switch(i, float(a.points_t[-1]), a.mode, b.mode, tr.guard, xm, xp, np.array(Dg),
                          np.array(Xi), float(rate) if tr.guard is not None else None))
    return out
