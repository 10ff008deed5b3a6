"""What the hybrid NLP adds for a mechanical model's modes: contact holds, impulses, drift.

- :func:`entry_rows`: the position and velocity levels of the first phase's contacts
  (``Mode.entry``), held at its first point; a row whose every variable ``initial`` fixes is
  checked here instead (imposing it would be a redundant equality: Ipopt fixes those variables).
- :func:`switch_outputs`: each switch's named outputs (impulses Λ) for the summary.
- :func:`contact_drift`: the largest |φ| of an active contact and motion of its tangent
  coordinate over a phase's knots.
- :func:`leaving_function`: a release's condition, the released contacts' normal acceleration
  φ̈ ≥ 0 under the new mode's dynamics and first input (φ = φ̇ = 0 there).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from hybridopt.errors import ModelError
from hybridopt.models import HybridModel

#: a row fixed by ``initial`` must already hold to this [m, m/s]
ENTRY_TOL = 1e-9


def entry_rows(model: HybridModel, mode: str, initial: dict[str, tuple[float, float]],
               positions_only: bool = False) -> ca.Function | None:
    """Return the contact holds of ``mode`` not fixed by ``initial`` as a Function of x (or None);
    ``positions_only``: the distances alone (a closing impact gives the velocities)."""
    m = model.modes[mode]
    entry = m.entry
    if entry is None or entry.numel() == 0:
        return None
    if positions_only:
        entry = entry[:m.held_distances.numel()]
    fixed = {n: lo for n, (lo, hi) in initial.items() if lo == hi}
    index = {s.name(): s for s in ca.symvar(model.x)}
    keep = []
    for r in range(entry.numel()):
        names = [s.name() for s in ca.symvar(entry[r])]
        if names and all(n in fixed for n in names):
            syms = ca.vertcat(*[index[n] for n in names])
            value = float(ca.evalf(ca.substitute(entry[r], syms, ca.DM([fixed[n] for n in names]))))
            if abs(value) > ENTRY_TOL:
                raise ModelError(f"mode {mode!r} starts the sequence with its contacts held, but "
                                 f"'initial' puts hold {r} ({entry[r]}) at {value:.6g}, not 0")
            continue
        keep.append(entry[r])
    if not keep:
        return None
    return ca.Function("entry", [model.x], [ca.vertcat(*keep)])


def switch_outputs(model: HybridModel, trajs: list, closed: bool = False) -> list[dict[str, Any]]:
    """Return, for each switch whose transition has outputs, their values at x⁻ (and, when a
    periodic cycle closes through a jump, at the end of the last phase: ``switch`` "cycle")."""
    pairs = [(p, a, b) for p, (a, b) in enumerate(zip(trajs[:-1], trajs[1:]))]
    if closed and trajs:
        pairs.append(("cycle", trajs[-1], trajs[0]))
    out = []
    for p, a, b in pairs:
        tr = model.transitions[(a.mode, b.mode)]
        if not tr.outputs:
            continue
        fn = ca.Function("o", [model.x], [ca.vertcat(*tr.outputs.values())])
        vals = np.asarray(fn(a.X[:, -1]), float).ravel()
        entry: dict[str, Any] = {"switch": p, "transition": f"{a.mode}->{b.mode}",
                                 "t": float(a.t[-1])}
        entry.update({f"impulse {n}": float(v) for n, v in zip(tr.outputs, vals)})
        out.append(entry)
    return out


def contact_drift(model: HybridModel, mode: str, knots: np.ndarray) -> float:
    """Return max |φ| of the active contacts and max |tangent − tangent at the first knot| [m]."""
    m = model.modes[mode]
    drift = 0.0
    for expr, relative in ((m.held_distances, False), (m.held_tangents, True)):
        if expr is None or expr.numel() == 0:
            continue
        vals = np.asarray(ca.Function("h", [model.x], [expr]).map(knots.shape[1])(knots), float)
        if relative:
            vals = vals - vals[:, :1]
        drift = max(drift, float(np.max(np.abs(vals))))
    return drift


def switch_check_violation(model: HybridModel, a: str, b: str, xm: np.ndarray) -> float:
    """Return how far x⁻ misses the transition's switch checks (0 when they hold)."""
    tr = model.transitions[(a, b)]
    if tr.checks is None:
        return 0.0
    vals = np.asarray(ca.Function("chk", [model.x], [tr.checks])(xm), float).ravel()
    lo, hi = np.array(tr.checks_lo), np.array(tr.checks_hi)
    return float(max(0.0, np.max(lo - vals), np.max(vals - hi)))


def impulse_violation(model: HybridModel, a: str, b: str, xm: np.ndarray) -> float:
    """Return how far below 0 the transition's nonnegative outputs (normal impulses) are at x⁻."""
    tr = model.transitions[(a, b)]
    if not tr.nonnegative:
        return 0.0
    fn = ca.Function("imp", [model.x], [ca.vertcat(*[tr.outputs[n] for n in tr.nonnegative])])
    return float(max(0.0, -np.min(np.asarray(fn(xm), float))))


def leaving_function(model: HybridModel, a: str, b: str) -> ca.Function | None:
    """Return (x⁺, u⁺) ↦ the released contacts' normal accelerations in mode ``b`` (held ≥ 0
    at the first point of the phase a release enters), or None for a switch that releases none."""
    tr = model.transitions[(a, b)]
    if tr.leaving is None:
        return None
    return ca.Function("leaving", [model.x, model.u], [tr.leaving])


def leaving_violation(model: HybridModel, a: str, b: str, x: np.ndarray, u: np.ndarray) -> float:
    """Return how far below 0 a released contact's normal acceleration is where it is released."""
    fn = leaving_function(model, a, b)
    if fn is None:
        return 0.0
    return float(max(0.0, -np.min(np.asarray(fn(x, u), float))))
