"""Failure reports: which constraint groups are violated where, which variables sit on bounds.

The transcription records every constraint block as ``(label, start, stop)`` in
``constraint_groups`` and, in ``constraint_index``, each entry's knot (the interval, for
defects) and row (a state, a path constraint). For a point ``w`` of the NLP this module
measures each entry's violation ``max(lbg − g, g − ubg, 0)`` and reports, per group, its
largest one, named: ``phase 3 (stance) guard foot >= 0, knot 7: -0.022`` (the signed value is
``g − lbg`` below the lower bound, ``g − ubg`` above the upper one). Variables on one of their
bounds (not fixed ones) are listed by phase and name; with Ipopt's ``Infeasible_Problem_Detected``
the groups whose violation the solve did not reduce from its start point are listed too (the
returned point is where Ipopt's restoration phase, which minimizes the violation, stopped).
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import casadi as ca
import numpy as np

from hybridopt.transcription.base import Transcription

#: how many violated groups the terminal shows
SHOWN = 5
INFEASIBLE = "Infeasible_Problem_Detected"


def _groups(tr: Transcription, n: int) -> list[tuple[str, int, int, Any]]:
    groups = getattr(tr, "constraint_groups", None)
    if not groups:
        return [("constraints", 0, n, None)] if n else []
    index = getattr(tr, "constraint_index", None) or [None] * len(groups)
    return [(label, a, b, idx) for (label, a, b), idx in zip(groups, index)]


def _violations(g: np.ndarray, lbg: np.ndarray, ubg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return each entry's violation and signed excess (g − lbg below, g − ubg above)."""
    below = np.where(np.isfinite(lbg), lbg - g, -np.inf)
    above = np.where(np.isfinite(ubg), g - ubg, -np.inf)
    viol = np.maximum(np.maximum(below, above), 0.0)
    signed = np.where(below >= above, -np.maximum(below, 0.0), np.maximum(above, 0.0))
    return viol, signed


def group_violations(tr: Transcription, w: np.ndarray) -> list[dict[str, Any]]:
    """Return every constraint group's largest violation at ``w`` (largest first)."""
    nlp = tr.nlp()
    fn = ca.Function("g", [nlp.w], [nlp.g])
    g = np.asarray(fn(w), float).ravel()
    viol, signed = _violations(g, np.asarray(nlp.lbg, float), np.asarray(nlp.ubg, float))
    out = []
    for label, a, b, idx in _groups(tr, g.size):
        if b <= a:
            continue
        i = int(np.argmax(viol[a:b]))
        knot, row = (-1, 0) if idx is None else (int(idx.knots[i]), int(idx.rows[i]))
        name = idx.names[row] if idx is not None and idx.names and row < len(idx.names) else None
        where = ""
        if knot >= 0:
            where = f", {'interval' if 'defects' in label else 'knot'} {knot}"
        text = f"{label}{'' if name is None else ' ' + name}{where}: {signed[a + i]:+.3g}"
        out.append({"group": label, "knot": knot, "row": name, "value": float(signed[a + i]),
                    "violation": float(viol[a + i]), "total": float(np.sum(viol[a:b])), "text": text})
    out.sort(key=lambda d: -d["violation"])
    return out


def _variable_names(tr: Transcription) -> list[str] | None:
    """Return a name per NLP variable (``phase 0 (move) u``) and fill ``knots`` when known."""
    layouts, phases = getattr(tr, "layouts", None), getattr(tr, "phases", None)
    if layouts is None or phases is None:
        return None
    names = [""] * tr.n_variables
    model = tr.model
    for ph, lay in zip(phases, layouts):
        for sl, vars_ in ((lay.x, model.state_names), (lay.u, model.input_names)):
            for k in range(sl.start, sl.stop):
                names[k] = f"phase {ph.index} ({ph.mode}) {vars_[(k - sl.start) % len(vars_)]}"
        if lay.T is not None:
            names[lay.T] = f"phase {ph.index} ({ph.mode}) duration"
    return names


def at_bounds(tr: Transcription, w: np.ndarray, lam_x: np.ndarray | None = None) -> list[dict[str, Any]]:
    """Return the variables on a bound (not fixed ones), grouped by phase and name."""
    lbw, ubw = np.asarray(tr.lbw, float), np.asarray(tr.ubw, float)
    free = lbw < ubw
    tol = 1e-7 * (1.0 + np.abs(w))
    lower = free & np.isfinite(lbw) & (w <= lbw + tol)
    upper = free & np.isfinite(ubw) & (w >= ubw - tol)
    names = _variable_names(tr) or [f"w[{i}]" for i in range(len(w))]
    counts: dict[tuple[str, str, float], list[int]] = defaultdict(list)
    for side, mask, bound in (("lower", lower, lbw), ("upper", upper, ubw)):
        for i in np.flatnonzero(mask):
            counts[(names[i], side, float(bound[i]))].append(int(i))
    out = []
    for (name, side, bound), idx in counts.items():
        entry = {"variable": name, "side": side, "bound": bound, "points": len(idx)}
        if lam_x is not None:
            entry["max_multiplier"] = float(np.max(np.abs(lam_x[idx])))
        entry["text"] = f"{name} on its {side} bound {bound:g} at {len(idx)} point(s)"
        out.append(entry)
    out.sort(key=lambda d: -d["points"])
    return out


def diagnose(tr: Transcription, w: np.ndarray, status: str, w0: np.ndarray | None = None,
             lam_x: np.ndarray | None = None) -> dict[str, Any]:
    """Return summary.json's ``diagnosis`` block for the point ``w`` a solve returned."""
    w = np.asarray(w, float).ravel()
    groups = group_violations(tr, w)
    block: dict[str, Any] = {
        "largest_violations": [g for g in groups if g["violation"] > 0][:10],
        "at_bounds": at_bounds(tr, w, lam_x)[:10],
    }
    if status == INFEASIBLE and w0 is not None:
        start = {g["group"]: g["violation"] for g in group_violations(tr, np.asarray(w0, float))}
        block["not_reduced_by_restoration"] = [
            {**g, "at_start": start.get(g["group"], 0.0)} for g in groups
            if g["violation"] > 1e-6 and g["violation"] >= 0.5 * start.get(g["group"], 0.0)][:10]
    return block


def format_diagnosis(block: dict[str, Any], shown: int = SHOWN) -> str:
    """Return the few lines the terminal shows for a failed solve."""
    lines = []
    viol = [g for g in block.get("largest_violations", []) if g["violation"] > 1e-9]
    if viol:
        lines.append("largest constraint violations:")
        lines += [f"  {g['text']}" for g in viol[:shown]]
    else:
        lines.append("no constraint is violated at the returned point")
    bounds = block.get("at_bounds", [])
    if bounds:
        lines.append("variables on their bounds: " + "; ".join(b["text"] for b in bounds[:3]))
    stuck = block.get("not_reduced_by_restoration")
    if stuck:
        lines.append("not reduced by Ipopt's restoration phase: " + "; ".join(
            f"{g['group']} ({g['at_start']:.3g} -> {g['violation']:.3g})" for g in stuck[:3]))
    return "\n".join(lines)


__all__ = ["at_bounds", "diagnose", "format_diagnosis", "group_violations"]
