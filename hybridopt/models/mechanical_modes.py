"""A mechanical model as the two models the methods solve: a HybridModel and a ContactModel.

Hybrid: states x = (q, q̇); one mode per declared contact set A with

    q' = q̇,   q̇' = q̈_A(q, q̇, u)            (the KKT solve of ``MechanicalModel.constrained``)

and the contact forces λ as named outputs ``<contact>.normal`` / ``<contact>.tangent`` (0 where
the contact is inactive), usable in costs and constraints and written to the CSV. In mode A:
λ_n ≥ 0 and −μ λ_n ≤ λ_t ≤ μ λ_n at every knot (model path constraints); every contact's
distance is a guard, and the inactive contacts' distances (and no active one's) are the mode's
domain unless the mode names one.

Index reduction: the contact constraint φ_A(q) = 0 holds at acceleration level in the dynamics
(J q̈ + J̇ q̇ = 0); its position and velocity levels (φ_A = 0, J_A q̇ = 0) are imposed once, at
the first point of the phase that starts the sequence (``Mode.entry``), except rows already
fixed by ``initial``. Every transition establishes them for the next phase by construction: an
impact's guard puts the impacting contact on the ground and its map gives J q̇⁺ = 0 for the
whole new set; contacts that persist were held through the phase before; a release keeps a
subset. Nothing is imposed twice, so the KKT matrix of the NLP keeps full rank (a fixed final
value the last phase's holds already imply is the transcription's to leave out:
``transcription/algebraic.py``). The drift of
the held points (|φ| and the tangent's motion) is measured in the residuals.

Transitions: ``impact: [c..]`` has guard φ_c (the first impacting contact; the others' φ = 0 as
switch checks) unless it names its own, jump = the impact map then the ``relabel`` map; the
normal impulses Λ_n are reported in the summary and checked after the solve (``residuals.
max_impulse_violation``: a plastic impact reached from φ > 0 has Λ_n ≥ 0, and imposing it as
an NLP row cost Ipopt's linear algebra 40 % on the hopper); ``release: [c..]`` has no guard and
the identity jump.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from hybridopt.models.contact import ContactModel
from hybridopt.models.drawing import Drawing, DrawingBody
from hybridopt.models.hybrid import HybridModel, Mode, Transition
from hybridopt.models.mechanical import MechanicalModel, check_mass_at
from hybridopt.models.symbols import ModelError, PathConstraint, _as_sx


class MechanicalHybridModel(HybridModel):
    """The HybridModel of a mechanical model; binding re-derives it from the bound mechanics."""

    def __init__(self, mechanics: MechanicalModel):
        super().__init__(mechanics.name)
        self.mechanics = mechanics

    def bind(self, overrides=None) -> HybridModel:
        """Return the model derived from the mechanics with parameters bound (numbers fold)."""
        return hybrid_model(self.mechanics.bind(overrides))


def _adopt(model, mech: MechanicalModel) -> None:
    """Declare the mechanics' names in ``model``, reusing its symbols (so expressions carry over)."""
    for name, sym in zip(mech.param_names, mech._param_syms):
        model.param(name, mech.param_defaults[name])
        model._param_syms[-1] = sym
    model.param_values = None if mech.param_values is None else dict(mech.param_values)
    model.t = mech.t


def _state_decls(model, mech: MechanicalModel) -> None:
    """Declare coordinates, velocities and inputs in ``model`` with the mechanics' symbols."""
    if isinstance(model, HybridModel):
        kinds = [(mech.coordinate_names, mech._q, model.state, model._state_syms),
                 (mech.velocity_names, mech._v, model.state, model._state_syms),
                 (mech.input_names, mech._u, model.input, model._input_syms)]
    else:
        kinds = [(mech.coordinate_names, mech._q, model.coordinate, model._q),
                 (mech.velocity_names, mech._v, model.velocity, model._v),
                 (mech.input_names, mech._u, model.input, model._u)]
    for names, syms, declare, target in kinds:
        for name, sym in zip(names, syms):
            bounds = (mech.input_bounds if declare == model.input else mech.state_bounds)[name]
            declare(name, bounds)
            target[-1] = sym


def _drawing(mech: MechanicalModel, state: ca.SX) -> Drawing | None:
    """Return the model's drawing, else a skeleton of its named points and links (expression
    bodies, evaluated by one Function of the state once the model is bound)."""
    drawing = mech.drawing
    if drawing is None and mech.points:
        bodies = [DrawingBody(n, None, None, 0.03, f"C{i % 10}", x_expr=px, z_expr=pz)
                  for i, (n, (px, pz)) in enumerate(mech.points.items())]
        drawing = Drawing(bodies=bodies, links=list(mech.links), ground=0.0)
    if drawing is not None and mech.param_values is not None:
        drawing = drawing.bound(state, lambda e: e)
    return drawing


def hybrid_model(mech: MechanicalModel) -> HybridModel:
    """Return the HybridModel of ``mech``: one mode per contact set, derived guards and jumps."""
    if mech.mass is None:
        raise ModelError(f"mechanical model {mech.name!r} has no mass matrix (give `mass` or `kinetic`)")
    if not mech.modes:
        raise ModelError(f"mechanical model {mech.name!r} declares no modes (contact sets)")
    bound = mech.param_values is not None or not mech.param_names
    hm = MechanicalHybridModel(mech) if not bound else HybridModel(mech.name)
    hm.mechanics = mech  # type: ignore[attr-defined]  # the description it was derived from
    _adopt(hm, mech)
    _state_decls(hm, mech)
    hm.defs = dict(mech.defs)  # type: ignore[attr-defined]
    x, v = hm.x, mech.v
    for c, k in mech.contacts.items():
        hm.add_guard(c, k.distance)
    for g, e in mech.guards.items():
        hm.add_guard(g, e)
    labels = []
    for c, k in mech.contacts.items():
        labels.append(f"{c}.normal")
        if k.has_tangent_row:
            labels.append(f"{c}.tangent")
    hm.outputs = {n: ca.SX.sym(n) for n in labels}

    for name, md in mech.modes.items():
        sol = mech.constrained(md.contacts)
        hm.add_mode(name, ca.vertcat(v, sol.qdd))
        mode = hm.modes[name]
        mode.outputs = dict(sol.forces)
        if md.contacts:
            phi, _ = mech.contact_rows(md.contacts)
            J = ca.jacobian(phi, mech.q)
            mode.entry = ca.vertcat(*[mech.contacts[c].distance for c in md.contacts], ca.mtimes(J, v))
            mode.held_distances = ca.vertcat(*[mech.contacts[c].distance for c in md.contacts])
            tans = [mech.contacts[c].tangent for c in md.contacts if mech.contacts[c].has_tangent_row]
            mode.held_tangents = ca.vertcat(*tans) if tans else None
        mode.domain = md.domain if md.domain is not None else tuple(  # type: ignore[attr-defined]
            c for c in mech.contacts if c not in md.contacts)
        for c in md.contacts:
            lam_n = sol.forces[f"{c}.normal"]
            hm.add_constraint(lam_n, lo=0.0, modes=(name,), label=f"{c}.normal >= 0")
            k = mech.contacts[c]
            if k.has_tangent_row:
                mu, lam_t = _as_sx(k.friction), sol.forces[f"{c}.tangent"]
                hm.add_constraint(mu * lam_n - lam_t, lo=0.0, modes=(name,),
                                  label=f"{c}.tangent <= mu {c}.normal")
                hm.add_constraint(mu * lam_n + lam_t, lo=0.0, modes=(name,),
                                  label=f"-mu {c}.normal <= {c}.tangent")

    for (a, b), tr in mech.transitions.items():
        e = float(ca.evalf(_as_sx(tr.restitution))) if bound else 0.0
        src = mech.modes[a].contacts
        after = [c for c in mech.contacts
                 if (c in src and c not in tr.release) or (c in tr.impact and not e)]
        imp = mech.impact(after, tr.impact, e) if tr.impact else None
        post = ca.vertcat(mech.q, imp.v_plus) if imp else ca.vertcat(mech.q, v)
        if tr.relabel:
            syms = mech._q + mech._v
            mapped = ca.vertcat(*[tr.relabel.get(s, sym) for s, sym in zip(mech.state_names, syms)])
            post = ca.substitute(mapped, x, post)
        guard = tr.guard if tr.guard is not None else (tr.impact[0] if tr.impact else None)
        hm.add_transition(a, b, guard=guard)
        t = hm.transitions[(a, b)]
        t.jump = post
        # an impact with a guard of its own does not put the contact on the ground; with
        # Baumgarte stabilization the holds' position error decays instead (a cycle closed
        # through it is contracted onto the contact manifold), so it needs no position row
        t.holds = "velocity" if tr.guard is not None and not mech.stabilization else "all"
        checks, lo, hi, names = [], [], [], []
        if tr.guard is None:
            for c in tr.impact[1:]:
                checks.append(mech.contacts[c].distance)
                lo.append(0.0)
                hi.append(0.0)
                names.append(f"{c} distance == 0")
        if imp is not None:
            t.outputs = dict(imp.impulses)
            t.nonnegative = tuple(f"{c}.normal" for c in tr.impact if f"{c}.normal" in imp.impulses)
        if checks:
            t.checks, t.checks_lo, t.checks_hi = ca.vertcat(*checks), tuple(lo), tuple(hi)
            t.check_labels = tuple(names)
        if tr.release and not tr.impact:
            # on the ground and at rest there (φ = 0, φ̇ = 0), a released contact leaves only if
            # the new mode accelerates it away: φ̈ = ∂φ̇/∂x · f⁺(x, u) ≥ 0, φ̇ = ∂φ/∂x · f⁺.
            # (Released at an impact, it leaves with the impact's velocity instead.)
            f_after = hm.modes[b].rhs
            rows = []
            for c in tr.release:
                rate = ca.mtimes(ca.jacobian(mech.contacts[c].distance, x), f_after)
                rows.append(ca.mtimes(ca.jacobian(rate, x), f_after))
            t.leaving = ca.vertcat(*rows)
            t.leaving_labels = tuple(f"{c} leaves the ground (normal acceleration >= 0)" for c in tr.release)

    for c in mech.constraints:
        hm.constraints.append(PathConstraint(c.expr, c.lo, c.hi, c.modes, c.label))
    hm.drawing = _drawing(mech, hm.x)
    if bound:
        mass_fn = mech.mass_check()
        hm.guess_checks.append(lambda X, where="the guess": check_mass_at(mass_fn, X, where))
    return hm


def contact_model(mech: MechanicalModel) -> ContactModel:
    """Return the ContactModel of ``mech`` for ``method: contact-implicit``: the same M(q), the
    forces τ − C(q, q̇) q̇ − ∇V, and the contacts (modes and transitions are not used)."""
    if mech.mass is None:
        raise ModelError(f"mechanical model {mech.name!r} has no mass matrix (give `mass` or `kinetic`)")
    if not mech.contacts:
        raise ModelError(f"mechanical model {mech.name!r} has no contacts; method "
                         "'contact-implicit' needs at least one")
    cm = ContactModel(mech.name)
    _adopt(cm, mech)
    _state_decls(cm, mech)
    cm.mass = mech.mass
    cm.forces = mech.bias()
    for c, k in mech.contacts.items():
        cm.add_contact(c, k.distance, k.tangent, k.friction)
    for c in mech.constraints:
        cm.constraints.append(PathConstraint(c.expr, c.lo, c.hi, None, c.label))
    for name, md in mech.modes.items():
        cm.label_contact_set(md.contacts, name)
    cm.drawing = _drawing(mech, cm.x)
    return cm


def random_states(mech: MechanicalModel, n: int, seed: int = 0) -> np.ndarray:
    """Return n random states (q, q̇) within finite bounds (else in [−1, 1]) for tests and checks."""
    rng = np.random.default_rng(seed)
    cols = []
    for name in mech.state_names:
        lo, hi = mech.state_bounds[name]
        lo = lo if math.isfinite(lo) else -1.0
        hi = hi if math.isfinite(hi) else 1.0
        cols.append(rng.uniform(lo, hi, n))
    return np.array(cols)


__all__ = ["MechanicalHybridModel", "Mode", "Transition", "contact_model", "hybrid_model",
           "random_states"]
