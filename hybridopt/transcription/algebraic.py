"""``invariants: algebraic``: a held contact guard stays at every knot, the defects it implies go.

For a linear contact guard φ = c·x + b that mode m keeps (:mod:`~hybridopt.transcription.invariants`)
the rows φ(x_k) = 0 at the knots stay, and the coordinate they fix is algebraic in m: the defect
row (in the scheme's last, knot-to-knot block) of a state i with c_i ≠ 0 is left out —

- order 1 (∇φ·f ≡ 0): c·(defect) = φ_{k+1} − φ_k is implied by the knot rows;
- order 2 (ψ = ∇φ·f = d·x + e, ∇ψ·f ≡ 0; i with d_i = 0): the d-defects keep ψ at its start
  value, ψ(x_0) = 0 (given by the jump or ``initial``, else added), so φ's defects hold with
  φ = 0 at the knots; φ's coordinate is never computed from ψ through a division by h;
- where the phase starts, the knot row φ(x_0) = 0 is left out when the switch (φ∘g ≡ φ_guard)
  or the fixed ``initial`` values give it.

A fixed ``final`` value the last phase already implies keeps its bound, and the row it makes
dependent goes: the knot row at the end (φ pinned; for a guard the dynamics hold without a
contact set, as a mechanical mode's contacts, the first defect of φ's coordinate), the first
defect of ψ's coordinate (ψ pinned), or the first defect of a state the mode keeps constant at
a value the start gives. Ipopt's least-squares estimate of the constraint multipliers fails on the
redundant NLP (it starts from y = 0); the full-rank one keeps that start
(:data:`SOLVER_DEFAULTS`), so the path does not change for the worse.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from hybridopt.models import HybridModel
from hybridopt.transcription.invariants import Invariants

#: Ipopt options of an NLP whose implied rows were left out: start from y = 0, as Ipopt did on
#: the redundant NLP (its least-squares multiplier estimate fails there)
SOLVER_DEFAULTS = {"constr_mult_init_max": 0.0}


@dataclass
class PhaseRows:
    """What the algebraic rule changes in one phase's rows."""

    #: defect entries left out: (scheme block, state, interval)
    omit_defects: set[tuple[int, int, int]] = field(default_factory=set)
    #: knot rows of a contact guard left out: guard -> knots
    omit_knots: dict[str, set[int]] = field(default_factory=dict)
    #: rows added at the phase's first point: (label, function of x)
    start_rows: list[tuple[str, ca.Function]] = field(default_factory=list)

    @property
    def empty(self) -> bool:
        return not (self.omit_defects or any(self.omit_knots.values()) or self.start_rows)


def _gradient(fn: ca.Function, x: ca.SX) -> np.ndarray:
    return np.asarray(ca.evalf(ca.jacobian(fn(x), x)), float).ravel()


def _pinned(inv: Invariants, fn: ca.Function, final: dict[int, float]) -> int | None:
    """Return the state a fixed final value pins through ``fn(x) = 0``, or None."""
    for i, v in final.items():
        if inv.pins(fn, i, v):
            return i
    return None


def plan(model: HybridModel, modes: list[str], knots: list[int], blocks: int,
         initial: dict[int, float], final: dict[int, float],
         inv: Invariants | None = None) -> list[PhaseRows]:
    """Return, per phase (``modes[p]`` over ``knots[p]`` intervals, ``blocks`` defect blocks a
    interval), the rows the algebraic rule leaves out or adds; ``initial``/``final``: the fixed
    values (state index -> value) of the first/last point."""
    inv = inv or Invariants(model)
    x = inv.x
    last_block = blocks - 1
    out = []

    memo: dict[tuple, bool] = {}

    def given(p: int, fn: ca.Function, tag: float | None = None) -> bool:
        key = (modes[p - 1], modes[p], fn.name(), tag) if p > 0 else (fn.name(), tag)
        if key not in memo:
            memo[key] = (inv.given_by_switch(fn, modes[p - 1], modes[p]) if p > 0
                         else inv.given_by_values(fn, initial))
        return memo[key]

    coord: dict[tuple[int, str], tuple[int, int | None]] = {}  # (phase, guard) -> (i of φ, j of ψ)
    for p, (mode, N) in enumerate(zip(modes, knots)):
        rows = PhaseRows()
        for g in model.modes[mode].contact:
            h = inv.held(mode, g)
            if h.order == 0:
                continue
            c = _gradient(h.phi, x)
            if h.order == 1:
                i = int(np.flatnonzero(c)[0])
                rows.omit_defects |= {(last_block, i, k) for k in range(N)}
                coord[(p, g)] = (i, None)
            else:
                d = _gradient(h.rate, x)
                cand = [j for j in np.flatnonzero(d) if c[j] == 0]
                own = [i for i in np.flatnonzero(c) if d[i] == 0]
                if not cand or not own:
                    continue  # no coordinate to make algebraic: the knot rows stay as they are
                i, j = int(own[0]), int(cand[0])
                rows.omit_defects |= {(last_block, i, k) for k in range(N)}
                if not given(p, h.rate):
                    rows.start_rows.append((f"{g} rate", h.rate))
                coord[(p, g)] = (i, j)
            if given(p, h.phi):
                rows.omit_knots.setdefault(g, set()).add(0)
        out.append(rows)

    # the last phase: fixed final values it already implies
    p, mode, rows = len(modes) - 1, modes[-1], out[-1]
    handled: set[int] = set()
    for g in model.guards:
        h = inv.held(mode, g)
        if h.order == 0:
            continue
        contact = (p, g) in coord
        if not contact and (g in model.modes[mode].contact or not given(p, h.phi)
                            or (h.order == 2 and not given(p, h.rate))):
            continue  # the dynamics keep φ only from a start that gives φ (and ψ)
        i = _pinned(inv, h.phi, final)
        if i is not None:
            handled.add(i)
            if contact:
                rows.omit_knots.setdefault(g, set()).add(knots[-1])
            else:
                rows.omit_defects.add((last_block, i, 0))
        if h.order == 2:
            j = _pinned(inv, h.rate, final)
            if j is None:
                continue
            handled.add(j)
            rows.omit_defects.add((last_block, j, 0))
    for s, v in final.items():
        if s in handled or not inv.constant_state(mode, s):
            continue
        if given(p, ca.Function(f"state_{s}", [x], [x[s] - v]), v):
            rows.omit_defects.add((last_block, s, 0))
    return out
