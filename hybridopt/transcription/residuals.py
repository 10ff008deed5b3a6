"""Measure a returned trajectory against its own equations, independently of Ipopt's numbers.

Everything here is recomputed from the unpacked per-phase arrays with numpy: the scheme's
defects with the mode's dynamics, guard values at the knots, path constraints, the jump maps
and guards at every switch, and the boundary conditions.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from hybridopt.models import HybridModel, PathConstraint
from hybridopt.transcription.mechanical import (
    contact_drift,
    impulse_violation,
    leaving_violation,
    switch_check_violation,
)
from hybridopt.transcription.periodic import Cycle, cycle_residual
from hybridopt.transcription.schemes import Scheme, point_blocks

if TYPE_CHECKING:  # hybrid.py imports this module; a type only
    from hybridopt.transcription.phases import PhaseTrajectory


@dataclass
class Residuals:
    """Largest violations of each kind of equation, in the units of the quantities involved."""

    max_defect: float = 0.0
    max_guard_violation: float = 0.0
    max_path_violation: float = 0.0
    max_jump_violation: float = 0.0
    max_boundary_violation: float = 0.0
    max_complementarity: float = 0.0
    #: mechanical modes: largest |φ| of an active contact, or motion of its tangent point [m]
    max_contact_drift: float = 0.0
    #: mechanical impacts: how far below 0 a normal impulse Λ_n is
    max_impulse_violation: float = 0.0

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}


def _excess(values: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    if values.size == 0:
        return 0.0
    below = np.where(np.isfinite(lo), lo - values, 0.0)
    above = np.where(np.isfinite(hi), values - hi, 0.0)
    return float(max(0.0, np.max(below), np.max(above)))


def _numeric(fn: ca.Function, *args) -> np.ndarray:
    return np.asarray(fn(*args), float)


def measure_hybrid(
    model: HybridModel,
    scheme: Scheme,
    trajs: list[PhaseTrajectory],
    constraints: list[PathConstraint],
    initial: dict[str, tuple[float, float]],
    final: dict[str, tuple[float, float]],
    periodic: dict[str, float],
    cycle: Cycle | None = None,
    offsets: dict[str, float] | None = None,
) -> Residuals:
    """Return the largest defect, guard, path, jump and boundary violations of ``trajs``."""
    res = Residuals()
    s = scheme.stride
    for tr in trajs:
        M = tr.X.shape[1]
        N = (M - 1) // s
        kt = tr.t[::s]
        h = np.diff(kt) if N and np.ptp(np.diff(kt)) > 1e-12 * max(1.0, tr.duration) else tr.duration / N
        F = _numeric(model.mapped(model.dynamics_function(tr.mode), M), tr.X, tr.U)
        for d in scheme.defects(h, point_blocks(tr.X, s, N), point_blocks(F, s, N)):
            res.max_defect = max(res.max_defect, float(np.max(np.abs(d))) if d.size else 0.0)
        knots = tr.X[:, ::s]
        contact = set(model.modes[tr.mode].contact)
        domain = set(model.domain_of(tr.mode))
        res.max_contact_drift = max(res.max_contact_drift, contact_drift(model, tr.mode, knots))
        for g in model.guards:
            if g not in contact and g not in domain:
                continue
            phi = _numeric(model.mapped(model.guard_function(g), N + 1), knots).ravel()
            v = np.max(np.abs(phi)) if g in contact else max(0.0, -np.min(phi))
            res.max_guard_violation = max(res.max_guard_violation, float(v))
        cons = model.constraints_for(tr.mode, constraints)
        if cons:
            cf, lo, hi = model.path_function(cons)
            vals = _numeric(cf.map(N + 1), knots, tr.U[:, ::s], tr.t[None, ::s])
            lo, hi = lo[:, None], hi[:, None]
            res.max_path_violation = max(res.max_path_violation,
                                         _excess(vals, np.broadcast_to(lo, vals.shape),
                                                 np.broadcast_to(hi, vals.shape)))
        xlo = np.array([model.state_bounds[n][0] for n in model.state_names])[:, None]
        xhi = np.array([model.state_bounds[n][1] for n in model.state_names])[:, None]
        res.max_path_violation = max(res.max_path_violation,
                                     _excess(tr.X, np.broadcast_to(xlo, tr.X.shape),
                                             np.broadcast_to(xhi, tr.X.shape)))
    for a, b in zip(trajs[:-1], trajs[1:]):
        t = model.transitions[(a.mode, b.mode)]
        xm = a.X[:, -1]
        if t.guard is not None:
            res.max_guard_violation = max(res.max_guard_violation,
                                          abs(float(_numeric(model.guard_function(t.guard), xm).item())))
        res.max_guard_violation = max(res.max_guard_violation,
                                      switch_check_violation(model, a.mode, b.mode, xm),
                                      leaving_violation(model, a.mode, b.mode, b.X[:, 0], b.U[:, 0]))
        res.max_impulse_violation = max(res.max_impulse_violation,
                                        impulse_violation(model, a.mode, b.mode, xm))
        xp = _numeric(model.jump_function(a.mode, b.mode), xm).ravel()
        res.max_jump_violation = max(res.max_jump_violation, float(np.max(np.abs(b.X[:, 0] - xp))))
    x0, xf = trajs[0].X[:, 0], trajs[-1].X[:, -1]
    for i, name in enumerate(model.state_names):
        for cond, x in ((initial, x0), (final, xf)):
            if name in cond:
                lo, hi = cond[name]
                res.max_boundary_violation = max(res.max_boundary_violation, lo - x[i], x[i] - hi)
        if name in periodic:
            res.max_boundary_violation = max(res.max_boundary_violation,
                                             abs(xf[i] - x0[i] - periodic[name]))
    if cycle is not None:
        ends, guard = cycle_residual(model, cycle, trajs[0].mode, trajs[-1].mode, x0, xf, offsets or {})
        res.max_boundary_violation = max(res.max_boundary_violation, ends)
        res.max_guard_violation = max(res.max_guard_violation, guard)
        if cycle.jump:
            res.max_guard_violation = max(res.max_guard_violation, switch_check_violation(
                model, trajs[-1].mode, trajs[0].mode, xf), leaving_violation(
                model, trajs[-1].mode, trajs[0].mode, x0, trajs[0].U[:, 0]))
            res.max_impulse_violation = max(res.max_impulse_violation, impulse_violation(
                model, trajs[-1].mode, trajs[0].mode, xf))
    res.max_boundary_violation = max(0.0, res.max_boundary_violation)
    return res
