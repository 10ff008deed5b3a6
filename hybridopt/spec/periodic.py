"""The problem file's ``periodic`` section: the short forms and the long form (states, offset, jump).

Short forms (a list of states, or state -> offset) give ``x_final[s] = x_initial[s] + offset``
as before. The long form ``{states: all | [..], offset: {s: number | free | [lo, hi]}, jump:
true}`` becomes a :class:`~hybridopt.transcription.periodic.Cycle` when it closes through a jump
or has an offset that is not a number; otherwise it is the same as the short form.
Equalities already fixed by ``initial`` and ``final`` are dropped with a note, or refused when
they contradict them (a redundant equality would make the KKT matrix singular).
"""

from __future__ import annotations

import math
from typing import Any

from hybridopt.models import HybridModel
from hybridopt.spec.diagnostics import Report, check_mapping, check_names
from hybridopt.spec.values import constant, number_or_bounds
from hybridopt.transcription.periodic import Cycle, make_symbols, redundant_states

LONG_KEYS = {"states", "offset", "jump"}


def _offsets_short(report: Report, value: Any, states: list[str], consts: dict) -> dict[str, float]:
    out: dict[str, float] = {}
    if isinstance(value, list):
        for i, s in enumerate(check_names(report, ("periodic",), value) or []):
            if s not in states:
                report.error(("periodic", i), f"unknown state {s!r}; states are: {', '.join(states)}")
            else:
                out[s] = 0.0
    elif check_mapping(report, ("periodic",), value) is not None:
        for s, off in value.items():
            if s not in states:
                report.error(("periodic", s), f"unknown state {s!r}; states are: {', '.join(states)}")
                continue
            if off == "free" or isinstance(off, list):
                shown = "free" if off == "free" else off
                report.error(("periodic", s), f"a free or bounded offset needs the long form: "
                             f"periodic: {{states: [{s}], offset: {{{s}: {shown}}}}}")
                continue
            c = constant(report, ("periodic", s), off, consts)
            if c is not None:
                out[s] = c
    return out


def is_long_form(value: Any) -> bool:
    """Return whether ``periodic`` is written in the long form (a mapping with ``states``)."""
    return isinstance(value, dict) and "states" in value


def parse_periodic(report: Report, value: Any, model: HybridModel, consts: dict[str, float]
                   ) -> tuple[dict[str, float], Cycle | None]:
    """Return (short-form equalities, long-form cycle or None) of the ``periodic`` section."""
    states = list(model.state_names)
    if value is None:
        return {}, None
    if not is_long_form(value):
        return _offsets_short(report, value, states, consts), None
    check_mapping(report, ("periodic",), value, LONG_KEYS)
    listed = value.get("states")
    if listed == "all":
        names = list(states)
    else:
        names = []
        for i, s in enumerate(check_names(report, ("periodic", "states"), listed) or []):
            if s not in states:
                report.error(("periodic", "states", i), f"unknown state {s!r}; states are: "
                             f"{', '.join(states)}")
            else:
                names.append(s)
    jump = value.get("jump", False)
    if not isinstance(jump, bool):
        report.expected(("periodic", "jump"), "true or false", jump)
        jump = False
    offsets: dict[str, Any] = dict.fromkeys(names, 0.0)
    raw = value.get("offset", {}) or {}
    if check_mapping(report, ("periodic", "offset"), raw) is not None:
        for s, off in raw.items():
            p = ("periodic", "offset", s)
            if s not in names:
                report.error(p, f"offset for state {s!r}, which periodic.states does not list; "
                             f"listed: {', '.join(names) or '(none)'}")
                continue
            if off == "free":
                offsets[s] = (-math.inf, math.inf)
                continue
            b = number_or_bounds(report, p, off, consts)
            if b is not None:
                offsets[s] = b[0] if b[0] == b[1] else b
    if not jump and all(not isinstance(v, tuple) for v in offsets.values()):
        return {s: float(v) for s, v in offsets.items()}, None
    return {}, Cycle(tuple(names), offsets, jump, make_symbols(names))


def check_cycle(report: Report, cycle: Cycle, model: HybridModel, first: str, last: str,
                line_path: tuple = ("periodic", "jump")) -> None:
    """Record an error when ``jump: true`` has no transition from the last mode to the first."""
    if cycle.jump and (last, first) not in model.transitions:
        known = ", ".join(f"{a}->{b}" for a, b in model.transitions) or "(none)"
        report.error(line_path, f"jump: true closes the cycle through the transition {last}->{first} "
                     f"(last phase's mode to the first's), but the model declares none; it has: {known}")


def drop_redundant(report: Report, periodic: dict[str, float], cycle: Cycle | None,
                   model: HybridModel, first: str, last: str, initial: dict, final: dict,
                   notes: list[str], long_form: bool = False) -> dict[str, float]:
    """Drop periodic equalities that ``initial``/``final`` already fix (with a note); refuse
    those that contradict them. Returns the short-form equalities that remain."""
    kept = dict(periodic)
    if periodic:
        short = Cycle(tuple(periodic), dict(periodic), False)
        drop, clash = redundant_states(model, short, first, last, initial, final)
        for s in drop:
            kept.pop(s)
            notes.append(f"note: periodic {s}: initial and final already fix it; the equality is dropped")
        for s, implied, asked in clash:
            where = ("periodic", "states") if long_form else ("periodic", s)
            report.error(where, f"initial and final fix {s} with offset {implied:g}, "
                         f"periodic asks {asked:g}; remove one of them")
    if cycle is not None:
        drop, clash = redundant_states(model, cycle, first, last, initial, final)
        for s in drop:
            cycle.states = tuple(x for x in cycle.states if x != s)
            notes.append(f"note: periodic {s}: initial and final already fix it"
                         + (" through the jump" if cycle.jump else "") + "; the equality is dropped")
        for s, implied, asked in clash:
            report.error(("periodic", "states"), f"initial and final fix {s} with offset {implied:g}"
                         + (" through the jump" if cycle.jump else "")
                         + f", periodic asks {asked:g}; remove one of them")
    return kept
