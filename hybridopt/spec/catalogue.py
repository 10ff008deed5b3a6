"""The built-in models (``problems/``): list them, and describe one — what ``hybridopt models`` prints."""

from __future__ import annotations

import importlib
import math
import pkgutil
from dataclasses import dataclass

import casadi as ca

from hybridopt.models import ContactModel, HybridModel, MechanicalModel
from hybridopt.models.mechanical_modes import hybrid_model


class CatalogueError(ValueError):
    """A model name that is not built in, or a built-in module that does not build."""


@dataclass
class Entry:
    """One built-in model: its name (``model: NAME``), kind and one-line summary."""

    name: str
    kind: str
    summary: str


def names() -> list[str]:
    """Return the names of the built-in models, sorted."""
    import hybridopt.problems as pkg

    return sorted(m.name for m in pkgutil.iter_modules(pkg.__path__) if not m.name.startswith("_"))


def _module(name: str):
    known = names()
    if name not in known:
        raise CatalogueError(f"unknown built-in model {name!r}; built-in models are: {', '.join(known)}")
    return importlib.import_module(f"hybridopt.problems.{name}")


def build(name: str) -> HybridModel | ContactModel:
    """Return the built-in model ``name``, unbound (parameters symbolic, defaults recorded); a
    mechanical model as its hybrid model (the modes, guards and jumps derived from it)."""
    model = _module(name).build()
    if isinstance(model, MechanicalModel):
        return hybrid_model(model)
    if not isinstance(model, (HybridModel, ContactModel)):
        raise CatalogueError(f"build() of built-in model {name!r} returned {type(model).__name__}")
    return model


def _summary(module) -> str:
    """Return the first line of a module's docstring, without reST markup or the final period."""
    doc = (module.__doc__ or "").strip().splitlines()
    return doc[0].replace("``", "").rstrip(".") if doc else "(no description)"


def entries() -> list[Entry]:
    """Return one entry per built-in model: the first line of its module docstring."""
    out = []
    for n in names():
        model = build(n)
        kind = ("contact model" if isinstance(model, ContactModel) else
                "mechanical model" if getattr(model, "mechanics", None) is not None else "hybrid model")
        out.append(Entry(n, kind, _summary(_module(n))))
    return out


def listing() -> str:
    """Return the text of ``hybridopt models``: one line per built-in model."""
    rows = entries()
    width = max(len(e.name) for e in rows)
    kw = max(len(e.kind) for e in rows)
    return "\n".join(f"{e.name:<{width}}  {e.kind:<{kw}}  {e.summary}" for e in rows)


def _num(v: float) -> str:
    return "" if math.isinf(v) else f"{v:g}"


def _bounds(b: tuple[float, float]) -> str:
    lo, hi = b
    if math.isinf(lo) and math.isinf(hi):
        return "unbounded"
    return f"[{_num(lo) or '-inf'}, {_num(hi) or 'inf'}]"


def _expr(e) -> str:
    """Return a CasADi expression as text (short; long ones elided)."""
    text = str(ca.simplify(e)) if isinstance(e, ca.SX) else str(e)
    return text if len(text) <= 90 else text[:87] + "..."


def _names_table(title: str, names: list[str], bounds: dict[str, tuple[float, float]]) -> list[str]:
    if not names:
        return [f"{title}: (none)"]
    width = max(len(n) for n in names)
    return [f"{title}:"] + [f"  {n:<{width}}  {_bounds(bounds[n])}" for n in names]


def describe(name: str) -> str:
    """Return the text of ``hybridopt models NAME``: names, bounds, params, modes, transitions, drawing."""
    model = build(name)
    lines = [f"{name} — {_summary(_module(name))}", f"use it with   model: {name}", ""]
    if isinstance(model, ContactModel):
        lines.append("kind: contact model (method: contact-implicit)")
        lines += _names_table("coordinates", model.coordinate_names, model.state_bounds)
        lines += _names_table("velocities", model.velocity_names, model.state_bounds)
    else:
        lines.append("kind: hybrid model (modes, guards, transitions)")
        lines += _names_table("states", model.state_names, model.state_bounds)
    lines += _names_table("inputs", model.input_names, model.input_bounds)
    if model.param_names:
        width = max(len(n) for n in model.param_names)
        lines.append("params (override under `params:`):")
        lines += [f"  {n:<{width}}  {model.param_defaults[n]:g}" for n in model.param_names]
    else:
        lines.append("params: (none)")
    if isinstance(model, ContactModel):
        lines.append("contacts:")
        for c in model.contacts.values():
            friction = "" if c.friction is None else f", friction {_expr(c.friction)}"
            tangent = "" if c.tangent is None else f", tangent {_expr(c.tangent)}"
            lines.append(f"  {c.name}: distance {_expr(c.distance)}{tangent}{friction}")
        labels = getattr(model, "mode_labels", None)
        if isinstance(labels, dict) and labels:
            lines.append("mode labels (per knot, from the contacts with φ ≈ 0): " + "; ".join(
                f"{{{', '.join(k) or 'none'}}} -> {v}" for k, v in labels.items()))
    else:
        lines.append("guards:" if model.guards else "guards: (none)")
        lines += [f"  {g}: φ = {_expr(e)}" for g, e in model.guards.items()]
        lines.append("modes:")
        width = max(len(m) for m in model.modes)
        mech = getattr(model, "mechanics", None)
        for m in model.modes.values():
            kept = model.domain_of(m.name)  # as the transcription keeps them
            contact = f"{', '.join(m.contact)} (φ = 0)" if m.contact else "none"
            if mech is not None:
                contact = f"contacts held {', '.join(mech.modes[m.name].contacts) or 'none'}"
            lines.append(f"  {m.name:<{width}}  contact set: {contact}; "
                         f"domain (φ ≥ 0): {', '.join(kept) or 'none'}")
        lines.append("transitions:" if model.transitions else "transitions: (none)")
        for (a, b), tr in model.transitions.items():
            changed = [f"{s}⁺ = {_expr(tr.jump[i])}" for i, s in enumerate(model.state_names)
                       if not (tr.jump[i].is_symbolic() and tr.jump[i].name() == s)]
            guard = f"on guard {tr.guard} (φ = 0)" if tr.guard else "no guard (the optimizer picks the time)"
            lines.append(f"  {a} -> {b}: {guard}; jump: {', '.join(changed) or 'identity'}")
    if model.constraints:
        lines.append("path constraints:")
        for c in model.constraints:
            where = f" in {', '.join(c.modes)}" if c.modes else ""
            lines.append(f"  {c.label or _expr(c.expr)}{where}")
    if model.plot_groups:
        lines.append("plot groups: " + "; ".join(f"{t}: {', '.join(n)}"
                                                 for t, n in model.plot_groups.items()))
    d = model.drawing
    if d is None or not d.bodies:
        lines.append("drawing: (none; no x–z view or animation)")
    else:
        lines.append("drawing (x–z view, animation):")
        lines += [f"  body {b.name} at ({b.x if b.x is not None else _expr(b.x_expr)}, "
                  f"{b.z if b.z is not None else _expr(b.z_expr)}), radius {b.radius:g}" for b in d.bodies]
        lines += [f"  link {a} — {b}" for a, b in d.links]
        lines.append(f"  ground at z = {d.ground:g}" if d.ground is not None else "  no ground line")
    return "\n".join(lines)
