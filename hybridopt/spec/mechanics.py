"""Inline ``model: {mechanics: .., modes: .., transitions: ..}``: the MechanicalModel of a YAML file.

Every error names the field path (``model.mechanics.mass[1]``) and its line; nothing is built
numerically here. :func:`for_method` turns the model into the HybridModel or the ContactModel
that the file's method needs.
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from hybridopt.models import ContactModel, HybridModel, ModelError
from hybridopt.models.mechanical import MechanicalModel
from hybridopt.models.mechanical_modes import contact_model, hybrid_model
from hybridopt.spec.diagnostics import Report, check_mapping, check_names, check_number
from hybridopt.spec.inline import _declare, _drawing, _params, constraint_list, expression
from hybridopt.spec.yaml_lines import FieldPath

MODEL_KEYS = {"mechanics", "modes", "transitions"}
MECH_KEYS = {"coordinates", "velocities", "inputs", "params", "defs", "mass", "kinetic", "potential",
             "forces", "contacts", "guards", "points", "links", "constraints", "drawing",
             "stabilization"}
CONTACT_KEYS = {"position", "distance", "tangent", "friction"}
TRANSITION_KEYS = {"from", "to", "impact", "release", "restitution", "relabel", "guard"}


def _try(report: Report, path: FieldPath, fn, *args, **kwargs) -> bool:
    """Call a model declaration, recording its ModelError at ``path``; return whether it worked."""
    try:
        fn(*args, **kwargs)
        return True
    except ModelError as exc:
        report.error(path, str(exc))
        return False


def _mass(report: Report, path: FieldPath, value: Any, model: MechanicalModel, names: dict) -> None:
    n = model.nq
    if not isinstance(value, list) or not all(isinstance(r, list) for r in value):
        report.expected(path, f"a {n}x{n} matrix (a list of {n} rows)", value)
        return
    if len(value) != n:
        report.error(path, f"expected a square {n}x{n} matrix (one row per coordinate), "
                     f"found {len(value)} row(s)")
        return
    for i, r in enumerate(value):
        if len(r) != n:
            report.error(path + (i,), f"expected {n} entries (one per coordinate; the mass matrix "
                         f"is square), found {len(r)}")
    if not report.ok:
        return
    rows = [[expression(report, path + (i, j), e, names) for j, e in enumerate(r)]
            for i, r in enumerate(value)]
    if report.ok:
        _try(report, path, model.set_mass, rows)


def _contacts(report: Report, path: FieldPath, value: Any, model: MechanicalModel, q_names: dict,
              p_names: dict) -> None:
    if check_mapping(report, path, value) is None:
        return
    for c, body in value.items():
        p = path + (c,)
        if check_mapping(report, p, body, CONTACT_KEYS) is None:
            continue
        mu = None
        if body.get("friction") is not None:
            mu = expression(report, p + ("friction",), body["friction"], p_names)
        if "position" in body:
            pos = body["position"]
            if not isinstance(pos, list) or len(pos) != 2:
                report.expected(p + ("position",), "two expressions [x(q), z(q)] (the point's "
                                "horizontal position and height above the ground z = 0)", pos)
                continue
            xz = [expression(report, p + ("position", i), e, q_names) for i, e in enumerate(pos)]
            if report.ok:
                _try(report, p, model.add_contact, c, xz, friction=mu)
        elif "distance" in body:
            d = expression(report, p + ("distance",), body["distance"], q_names)
            tn = None
            if body.get("tangent") is not None:
                tn = expression(report, p + ("tangent",), body["tangent"], q_names)
            if report.ok:
                _try(report, p, model.add_contact, c, distance=d, tangent=tn, friction=mu)
        else:
            report.error(p, "expected 'position: [x, z]' or 'distance' (and 'tangent')")


def _mechanics(report: Report, path: FieldPath, spec: dict, name: str) -> MechanicalModel | None:
    check_mapping(report, path, spec, MECH_KEYS)
    model = MechanicalModel(name)
    for key in ("coordinates", "velocities"):
        if key not in spec:
            report.error(path, f"mechanics is missing {key!r}")
    if "mass" not in spec and "kinetic" not in spec:
        report.error(path, "mechanics needs 'mass' (M(q), a matrix) or 'kinetic' (T(q, q-dot))")
    if not report.ok:
        return None
    _declare(report, path + ("coordinates",), spec["coordinates"], model.coordinate)
    _declare(report, path + ("velocities",), spec["velocities"], model.velocity)
    if not report.ok:
        return None
    if len(model.velocity_names) != model.nq:
        report.error(path + ("velocities",), f"expected one velocity per coordinate, in the same "
                     f"order ({model.nq}: {', '.join(model.coordinate_names)}), found "
                     f"{len(model.velocity_names)}")
        return None
    _declare(report, path + ("inputs",), spec.get("inputs", []) or [], model.input)
    _params(report, path + ("params",), spec.get("params", {}) or {}, model)
    p_names = dict(zip(model.param_names, model._param_syms))
    defs = spec.get("defs", {}) or {}
    if check_mapping(report, path + ("defs",), defs) is not None:
        for d, text in defs.items():
            e = expression(report, path + ("defs", d), text, model.symbols())
            if e is not None:
                _try(report, path + ("defs", d), model.add_def, d, e)
    names = model.symbols()
    names.pop("t")
    qv_names = {k: v for k, v in names.items() if k not in model.input_names}
    q_names = {k: v for k, v in qv_names.items() if k not in model.velocity_names}
    if "mass" in spec:
        if "kinetic" in spec:
            report.error(path + ("kinetic",), "give 'mass' or 'kinetic', not both")
        _mass(report, path + ("mass",), spec["mass"], model, q_names)
    elif "kinetic" in spec:
        T = expression(report, path + ("kinetic",), spec["kinetic"], qv_names)
        if T is not None:
            _try(report, path + ("kinetic",), model.set_kinetic, T)
    if "potential" in spec:
        V = expression(report, path + ("potential",), spec["potential"], q_names)
        if V is not None:
            _try(report, path + ("potential",), model.set_potential, V)
    forces = spec.get("forces", {}) or {}
    if check_mapping(report, path + ("forces",), forces) is not None:
        parsed = {}
        for v, text in forces.items():
            if v not in model.velocity_names:
                report.error(path + ("forces", v), f"unknown velocity {v!r}; forces are given per "
                             f"velocity: {', '.join(model.velocity_names)}")
                continue
            parsed[v] = expression(report, path + ("forces", v), text, names)
        if report.ok:
            _try(report, path + ("forces",), model.set_forces, parsed)
    _contacts(report, path + ("contacts",), spec.get("contacts", {}) or {}, model, q_names, p_names)
    guards = spec.get("guards", {}) or {}
    if check_mapping(report, path + ("guards",), guards) is not None:
        for g, text in guards.items():
            e = expression(report, path + ("guards", g), text, qv_names)
            if e is not None:
                _try(report, path + ("guards", g), model.add_guard, g, e)
    points = spec.get("points", {}) or {}
    if check_mapping(report, path + ("points",), points) is not None:
        for n, pos in points.items():
            if not isinstance(pos, list) or len(pos) != 2:
                report.expected(path + ("points", n), "two expressions [x(q), z(q)]", pos)
                continue
            xz = [expression(report, path + ("points", n, i), e, q_names) for i, e in enumerate(pos)]
            if report.ok:
                _try(report, path + ("points", n), model.add_point, n, xz)
    for i, link in enumerate(spec.get("links", []) or []):
        if not (isinstance(link, list) and len(link) == 2 and all(k in model.points for k in link)):
            report.expected(path + ("links", i), f"[point, point] naming two points "
                            f"({', '.join(model.points) or 'none declared'})", link)
        else:
            model.add_link(link[0], link[1])
    if "drawing" in spec:
        model.drawing = _drawing(report, path + ("drawing",), spec["drawing"], model.state_names,
                                 qv_names)
    if "stabilization" in spec:
        alpha = check_number(report, path + ("stabilization",), spec["stabilization"],
                             nonnegative=True)
        model.stabilization = alpha or 0.0
    return model


def _modes(report: Report, path: FieldPath, value: Any, model: MechanicalModel) -> None:
    if check_mapping(report, path, value) is None:
        return
    if not value:
        report.error(path, "expected at least one mode (a contact set), found none")
    for m, body in value.items():
        p = path + (m,)
        if check_mapping(report, p, body or {}, {"contacts", "domain"}) is None:
            continue
        body = body or {}
        contacts = check_names(report, p + ("contacts",), body.get("contacts", []) or []) or []
        ok = True
        for i, c in enumerate(contacts):
            if c not in model.contacts:
                report.error(p + ("contacts", i), f"unknown contact {c!r}; contacts are: "
                             f"{', '.join(model.contacts) or '(none)'}")
                ok = False
        domain = None
        if "domain" in body:
            domain = check_names(report, p + ("domain",), body["domain"]) or []
            for i, g in enumerate(domain):
                if g not in model.contacts and g not in model.guards:
                    report.error(p + ("domain", i), f"unknown guard {g!r}; guards are: "
                                 f"{', '.join([*model.contacts, *model.guards]) or '(none)'}")
                    ok = False
        if ok:
            _try(report, p, model.add_mode, m, contacts, domain)


def _contact_list(report: Report, path: FieldPath, value: Any, model: MechanicalModel) -> list[str] | None:
    names = check_names(report, path, value or [])
    if names is None:
        return None
    bad = False
    for i, c in enumerate(names):
        if c not in model.contacts:
            report.error(path + (i,), f"unknown contact {c!r}; contacts are: "
                         f"{', '.join(model.contacts) or '(none)'}")
            bad = True
    return None if bad else names


def _transitions(report: Report, path: FieldPath, value: Any, model: MechanicalModel) -> None:
    if not isinstance(value, list):
        report.expected(path, "a list of {from, to, impact, release, relabel}", value)
        return
    qv = {k: v for k, v in model.symbols().items() if k in model.state_names or k in model.defs}
    params = dict(zip(model.param_names, model._param_syms))
    for i, tr in enumerate(value):
        p = path + (i,)
        if check_mapping(report, p, tr, TRANSITION_KEYS) is None:
            continue
        ok = True
        for key in ("from", "to"):
            if tr.get(key) not in model.modes:
                report.error(p + (key,) if key in tr else p,
                             f"missing {key!r}" if key not in tr else
                             f"unknown mode {tr.get(key)!r}; modes are: {', '.join(model.modes)}")
                ok = False
        impact = _contact_list(report, p + ("impact",), tr.get("impact"), model)
        release = _contact_list(report, p + ("release",), tr.get("release"), model)
        e = 0.0
        if "restitution" in tr:
            e = expression(report, p + ("restitution",), tr["restitution"], params)
            if e is not None and e.is_constant() and not 0.0 <= float(ca.evalf(e)) <= 1.0:
                report.expected(p + ("restitution",), "a restitution coefficient in [0, 1]",
                                tr["restitution"])
        relabel = {}
        rl = tr.get("relabel", {}) or {}
        if check_mapping(report, p + ("relabel",), rl) is not None:
            for s, text in rl.items():
                if s not in model.state_names:
                    report.error(p + ("relabel", s), f"unknown state {s!r}; states are: "
                                 f"{', '.join(model.state_names)}")
                    continue
                relabel[s] = expression(report, p + ("relabel", s), text, qv)
        guard = tr.get("guard")
        if guard is not None and guard not in model.guards and guard not in model.contacts:
            report.error(p + ("guard",), f"unknown guard {guard!r}; guards are: "
                         f"{', '.join([*model.contacts, *model.guards]) or '(none)'}")
            ok = False
        if ok and impact is not None and release is not None and report.ok:
            _try(report, p, model.add_transition, tr["from"], tr["to"], impact, release,
                 e, relabel, guard)


def build_mechanical(report: Report, path: FieldPath, spec: dict, name: str,
                     method: str) -> MechanicalModel | None:
    """Build the MechanicalModel of an inline ``model`` mapping with ``mechanics:``."""
    check_mapping(report, path, spec, MODEL_KEYS)
    mech_spec = spec["mechanics"]
    if check_mapping(report, path + ("mechanics",), mech_spec) is None:
        return None
    model = _mechanics(report, path + ("mechanics",), mech_spec, name)
    if model is None or not report.ok:
        return None
    if "modes" in spec:  # contact-implicit uses them only to label the discovered schedule
        _modes(report, path + ("modes",), spec["modes"], model)
    elif method != "contact-implicit":
        report.error(path, "a mechanical model for method 'hybrid' needs 'modes' (contact sets)")
        return None
    if method != "contact-implicit" and report.ok:
        _transitions(report, path + ("transitions",), spec.get("transitions", []) or [], model)
    if "constraints" in mech_spec and report.ok:
        modes = list(model.modes) if model.modes else None
        for c, only, text in constraint_list(report, path + ("mechanics", "constraints"),
                                             mech_spec["constraints"], model.symbols(), modes):
            model.add_constraint(c.expr, c.lo, c.hi, only, text)
    return model if report.ok else None


def for_method(report: Report, model: MechanicalModel, method: str) -> HybridModel | ContactModel | None:
    """Return the HybridModel (``hybrid``) or ContactModel (``contact-implicit``) of ``model``."""
    try:
        return contact_model(model) if method == "contact-implicit" else hybrid_model(model)
    except ModelError as exc:
        report.error(("model",), str(exc))
        return None
