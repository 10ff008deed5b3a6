"""Periodic gaits in the long form: listed states, fixed/free/bounded offsets, closing through a jump.

Without ``jump`` the cycle ties the ends, ``x_final[s] = x_initial[s] + offset[s]``. With
``jump`` the model's transition from the last phase's mode to the first phase's mode closes it:
its guard vanishes at the end of the last phase and ``g(x_final)[s] = x_initial[s] + offset[s]``
for the listed states (g is the jump map, impact and relabelling). The offset is signed as in
the short form: how far the state advanced over the cycle (a stride is positive going forward).
A free or bounded offset is a decision variable; every listed state's offset is also a symbol
``offset.<state>`` that the terminal cost may use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from hybridopt.models import HybridModel

Offset = float | tuple[float, float]


@dataclass
class Cycle:
    """The long form of ``periodic``: states, their offsets, and whether a jump closes the cycle."""

    states: tuple[str, ...]
    offsets: dict[str, Offset]  # a number (fixed) or (lo, hi) bounds of a decision variable
    jump: bool = False
    symbols: dict[str, ca.SX] = field(default_factory=dict)  # "offset.<s>" -> symbol

    @property
    def free(self) -> list[str]:
        """Return the listed states whose offset is a decision variable."""
        return [s for s in self.states if isinstance(self.offsets[s], tuple)]

    def offset_symbols(self) -> list[ca.SX]:
        """Return the ``offset.<s>`` symbols (every state listed in the file, also those whose
        equality was dropped as redundant)."""
        return list(self.symbols.values())

    def closing(self, first_mode: str, last_mode: str) -> tuple[str, str] | None:
        """Return the transition that closes the cycle (``last -> first``) when ``jump`` is set."""
        return (last_mode, first_mode) if self.jump else None


def make_symbols(states: list[str] | tuple[str, ...]) -> dict[str, ca.SX]:
    """Return one symbol ``offset.<s>`` per state."""
    return {s: ca.SX.sym(f"offset.{s}") for s in states}


def closing_map(model: HybridModel, cycle: Cycle, first: str, last: str) -> ca.Function:
    """Return x ↦ x (no jump) or x ↦ g_{last→first}(x): what is compared with the first knot."""
    if cycle.jump:
        return model.jump_function(last, first)
    return ca.Function("identity", [model.x], [model.x])


def cycle_residual(model: HybridModel, cycle: Cycle, first: str, last: str, x0: np.ndarray,
                   xT: np.ndarray, offsets: dict[str, float]) -> tuple[float, float]:
    """Return the largest |g(x_T)[s] − x_0[s] − offset[s]| and, with a jump, |φ(x_T)| of the
    closing guard, measured with numpy on a returned trajectory."""
    post = np.asarray(closing_map(model, cycle, first, last)(xT), float).ravel()
    worst = 0.0
    for s in cycle.states:
        i = model.state_names.index(s)
        off = offsets[s] if s in offsets else float(cycle.offsets[s])
        worst = max(worst, abs(post[i] - x0[i] - off))
    guard = 0.0
    if cycle.jump:
        tr = model.transitions[(last, first)]
        if tr.guard is not None:
            guard = abs(float(model.guard_function(tr.guard)(xT)))
    return worst, guard


def redundant_states(model: HybridModel, cycle: Cycle, first: str, last: str,
                     initial: dict[str, tuple[float, float]], final: dict[str, tuple[float, float]]
                     ) -> tuple[list[str], list[tuple[str, float, float]]]:
    """Return the listed states whose cycle equality is already fixed by ``initial``/``final``.

    A state is redundant when x_0[s] is fixed and the compared component of the end state,
    ``x_T[s]`` or ``g(x_T)[s]``, depends only on states ``final`` fixes (or on none). Returns
    (consistent: can be dropped, conflicting: (state, implied offset, asked offset)). A free
    offset is never redundant: the equality then defines it.
    """
    fixed_end = {s: lo for s, (lo, hi) in final.items() if lo == hi}
    fn = closing_map(model, cycle, first, last)
    post = fn(model.x)
    drop, clash = [], []
    for s in cycle.states:
        if isinstance(cycle.offsets[s], tuple):
            continue
        start = initial.get(s)
        if start is None or start[0] != start[1]:
            continue
        i = model.state_names.index(s)
        comp = post[i]
        deps = {v.name() for v in ca.symvar(comp)}
        if not deps <= set(fixed_end):
            continue
        values = [fixed_end.get(n, 0.0) for n in model.state_names]
        implied = float(ca.Function("c", [model.x], [comp])(values)) - start[0]
        asked = float(cycle.offsets[s])
        if math.isclose(implied, asked, rel_tol=1e-12, abs_tol=1e-12):
            drop.append(s)
        else:
            clash.append((s, implied, asked))
    return drop, clash
