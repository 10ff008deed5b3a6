"""Which names share a plot panel: the model's declared groups, then positions, velocities, ...

A model may declare ``plot_groups`` (see :meth:`hybridopt.models.symbols._Symbols.set_plot_groups`);
the names it leaves out are sorted into default panels. A hybrid model's dynamics tell positions
from velocities (ẋ = v in some mode makes x a position and v its velocity); a contact model says
so itself (coordinates, velocities); otherwise the name decides (``vx``, ``w`` are velocities,
``th``, ``phi`` angles). Angles get their own panel, inputs and contact forces theirs.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from hybridopt.models import ContactModel, HybridModel

_ANGLE = re.compile(r"^(th|theta|phi|psi|alpha|beta|gamma|yaw|pitch|roll|ang|angle|q\d)(_?\w*)?$")
_VELOCITY = re.compile(r"^(v[a-z0-9_]*|w[a-z0-9_]*|omega\w*|\w+_?dot|d[a-z]\w*)$")
_POSITION = re.compile(r"^(x|y|z|r|pos|p)([a-z0-9_]*)$")


@dataclass
class Panel:
    """One panel of a plot: a title, the names drawn in it, and what they are."""

    title: str
    names: list[str]
    kind: str  # "states", "inputs" or "forces"


def _derivative_pairs(model: HybridModel) -> tuple[set[str], set[str]]:
    """Return (positions, velocities): states s with ṡ = v (a state symbol) in some mode."""
    positions, velocities = set(), set()
    names = set(model.state_names)
    for mode in model.modes.values():
        for i, s in enumerate(model.state_names):
            e = mode.rhs[i]
            if e.is_symbolic() and e.name() in names and e.name() != s:
                positions.add(s)
                velocities.add(e.name())
    return positions, velocities


def _kind_of_state(name: str, positions: set[str], velocities: set[str], states: Sequence[str]) -> str:
    if name in velocities:
        return "velocities"
    if name in positions:
        return "angles" if _ANGLE.match(name) else "positions"
    if _ANGLE.match(name):
        return "angles"
    if _VELOCITY.match(name) and (not name.startswith("d") or name[1:] in states):
        return "velocities"
    if _POSITION.match(name):
        return "positions"
    return "other states"


def panels(state_names: Sequence[str], input_names: Sequence[str], force_names: Sequence[str],
           model: Any = None, only: Sequence[str] | None = None) -> list[Panel]:
    """Return the panels for these names: declared groups first, then the default ones.

    ``only`` keeps just those names (in panel order); empty panels are dropped.
    """
    states, inputs, forces = list(state_names), list(input_names), list(force_names)
    kind = {**{n: "states" for n in states}, **{n: "inputs" for n in inputs},
            **{n: "forces" for n in forces}}
    out: list[Panel] = []
    placed: set[str] = set()
    declared = model.plot_groups if isinstance(model, (HybridModel, ContactModel)) else {}
    for title, names in declared.items():
        present = [n for n in names if n in kind]
        if present:
            kinds = {kind[n] for n in present}
            out.append(Panel(title, present, kinds.pop() if len(kinds) == 1 else "states"))
            placed.update(present)
    positions: set[str] = set()
    velocities: set[str] = set()
    if isinstance(model, ContactModel):
        positions, velocities = set(model.coordinate_names), set(model.velocity_names)
    elif isinstance(model, HybridModel):
        positions, velocities = _derivative_pairs(model)
    default: dict[str, list[str]] = {}
    for n in states:
        if n not in placed:
            default.setdefault(_kind_of_state(n, positions, velocities, states), []).append(n)
    for title in ("positions", "angles", "velocities", "other states"):
        if title in default:
            out.append(Panel(title, default[title], "states"))
    rest_forces = [n for n in forces if n not in placed]
    if rest_forces:
        out.append(Panel("contact forces", rest_forces, "forces"))
    rest_inputs = [n for n in inputs if n not in placed]
    if rest_inputs:
        out.append(Panel("inputs", rest_inputs, "inputs"))
    if only is not None:
        keep = set(only)
        out = [Panel(p.title, [n for n in p.names if n in keep], p.kind) for p in out]
        out = [p for p in out if p.names]
    return out

