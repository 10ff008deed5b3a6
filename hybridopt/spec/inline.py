"""Inline YAML models: build the same HybridModel / ContactModel a Python module would."""

from __future__ import annotations

from typing import Any

import casadi as ca

from hybridopt.models import ContactModel, Drawing, DrawingBody, HybridModel, ModelError
from hybridopt.spec.diagnostics import (
    Report,
    check_bounds,
    check_mapping,
    check_names,
    check_number,
)
from hybridopt.spec.expressions import ExpressionError, parse_constraint, parse_expression
from hybridopt.spec.yaml_lines import Path

HYBRID_KEYS = {"states", "inputs", "params", "guards", "modes", "transitions", "constraints", "drawing"}
CONTACT_KEYS = {"coordinates", "velocities", "inputs", "params", "mass", "forces", "contacts",
                "constraints", "drawing"}


def _declare(report: Report, path: Path, value: Any, declare) -> None:
    """Declare names from a list, or a mapping name -> [lo, hi] / null."""
    if isinstance(value, dict):
        for name, b in value.items():
            bounds = check_bounds(report, path + (name,), b)
            if bounds is None:
                continue
            try:
                declare(name, bounds)
            except ModelError as exc:
                report.error(path + (name,), str(exc))
    else:
        names = check_names(report, path, value)
        for i, name in enumerate(names or []):
            try:
                declare(name, None)
            except ModelError as exc:
                report.error(path + (i,), str(exc))


def _params(report: Report, path: Path, value: Any, model) -> None:
    if check_mapping(report, path, value) is None:
        return
    for name, v in value.items():
        num = check_number(report, path + (name,), v)
        if num is not None:
            try:
                model.param(name, num)
            except ModelError as exc:
                report.error(path + (name,), str(exc))


def expression(report: Report, path: Path, text: Any, names: dict) -> ca.SX | None:
    """Parse one expression, recording an error at ``path`` instead of raising."""
    try:
        return parse_expression(text, names)
    except ExpressionError as exc:
        report.error(path, str(exc))
        return None


def constraint_list(report: Report, path: Path, value: Any, names: dict,
                    modes: list[str] | None) -> list[tuple[Any, tuple[str, ...] | None, str]]:
    """Parse ``constraints``: strings or ``{expr, modes}``; return (Constraint, modes, text)."""
    out = []
    if not isinstance(value, list):
        report.expected(path, "a list of constraint strings", value)
        return out
    for i, item in enumerate(value):
        p = path + (i,)
        only = None
        if isinstance(item, dict):
            check_mapping(report, p, item, {"expr", "modes"})
            if "expr" not in item:
                report.error(p, "missing key 'expr' (the constraint string)")
                continue
            if "modes" in item:
                only = check_names(report, p + ("modes",), item["modes"])
                for j, m in enumerate(only or []):
                    if modes is not None and m not in modes:
                        report.error(p + ("modes", j), f"unknown mode {m!r}; modes are: {', '.join(modes)}")
                only = tuple(only) if only else None
            text, p = item["expr"], p + ("expr",)
        else:
            text = item
        if not isinstance(text, str):
            report.expected(p, "a constraint string such as 'x <= 1'", text)
            continue
        try:
            out.append((parse_constraint(text, names), only, text))
        except ExpressionError as exc:
            report.error(p, str(exc))
    return out


def _drawing(report: Report, path: Path, value: Any, states: list[str]) -> Drawing | None:
    if check_mapping(report, path, value, {"bodies", "links", "ground"}) is None:
        return None
    drawing = Drawing()
    bodies, links = value.get("bodies", []) or [], value.get("links", []) or []
    for key, items in (("bodies", bodies), ("links", links)):
        if not isinstance(items, list):
            report.expected(path + (key,), f"a list of {key}", items)
    for i, body in enumerate(bodies if isinstance(bodies, list) else []):
        p = path + ("bodies", i)
        if check_mapping(report, p, body, {"name", "x", "z", "radius", "color"}) is None:
            continue
        for key in ("x", "z"):
            if not isinstance(body.get(key), str) or body.get(key) not in states:
                report.expected(p + (key,), f"a state name ({', '.join(states)})", body.get(key))
        radius = check_number(report, p + ("radius",), body.get("radius", 0.05), positive=True)
        for key in ("name", "color"):
            if key in body and not isinstance(body[key], str):
                report.expected(p + (key,), f"a {key} (text)", body[key])
        drawing.bodies.append(DrawingBody(str(body.get("name", f"body{i}")), body.get("x"), body.get("z"),
                                          radius or 0.05, str(body.get("color", f"C{i}"))))
    names = {b.name for b in drawing.bodies}
    for i, link in enumerate(links if isinstance(links, list) else []):
        if not (isinstance(link, list) and len(link) == 2
                and all(isinstance(x, str) and x in names for x in link)):
            report.expected(path + ("links", i), "[body, body] naming two bodies", link)
        else:
            drawing.links.append((link[0], link[1]))
    if "ground" in value:
        drawing.ground = None if value["ground"] is None else check_number(report, path + ("ground",),
                                                                            value["ground"])
    return drawing


def build_hybrid(report: Report, path: Path, spec: dict, name: str) -> HybridModel | None:
    """Build a HybridModel from an inline mapping, recording every error in ``report``."""
    check_mapping(report, path, spec, HYBRID_KEYS)
    model = HybridModel(name)
    for key in ("states", "modes"):
        if key not in spec:
            report.error(path, f"inline model is missing {key!r}")
    if not report.ok:
        return None
    _declare(report, path + ("states",), spec["states"], model.state)
    _declare(report, path + ("inputs",), spec.get("inputs", []) or [], model.input)
    _params(report, path + ("params",), spec.get("params", {}) or {}, model)
    names = model.symbols()
    names.pop("t")
    state_only = {k: v for k, v in names.items() if k not in model.input_names}

    guards = spec.get("guards", {}) or {}
    if check_mapping(report, path + ("guards",), guards) is not None:
        for g, text in guards.items():
            phi = expression(report, path + ("guards", g), text, state_only)
            if phi is not None:
                try:
                    model.add_guard(g, phi)
                except ModelError as exc:
                    report.error(path + ("guards", g), str(exc))

    modes = spec["modes"]
    if check_mapping(report, path + ("modes",), modes) is not None:
        if not modes:
            report.error(path + ("modes",), "expected at least one mode, found none")
        for m, body in modes.items():
            p = path + ("modes", m)
            if check_mapping(report, p, body, {"dynamics", "contact"}) is None:
                continue
            dyn = body.get("dynamics")
            if check_mapping(report, p + ("dynamics",), dyn) is None:
                continue
            rhs = {}
            for s in model.state_names:
                if s not in dyn:
                    report.error(p + ("dynamics",), f"missing dynamics entry for state {s!r}")
            for s, text in dyn.items():
                if s not in model.state_names:
                    report.error(p + ("dynamics", s), f"unknown state {s!r}; states are: "
                                 f"{', '.join(model.state_names)}")
                    continue
                e = expression(report, p + ("dynamics", s), text, names)
                if e is not None:
                    rhs[s] = e
            contact = body.get("contact", []) or []
            contact_names = check_names(report, p + ("contact",), contact) or []
            for i, c in enumerate(contact_names):
                if c not in model.guards:
                    report.error(p + ("contact", i), f"unknown guard {c!r}; guards are: "
                                 f"{', '.join(model.guards) or '(none)'}")
            if len(rhs) == model.nx and report.ok:
                try:
                    model.add_mode(m, rhs, contact_names)
                except ModelError as exc:
                    report.error(p, str(exc))

    transitions = spec.get("transitions", []) or []
    if not isinstance(transitions, list):
        report.expected(path + ("transitions",), "a list of {from, to, guard, jump}", transitions)
        transitions = []
    for i, tr in enumerate(transitions):
        p = path + ("transitions", i)
        if check_mapping(report, p, tr, {"from", "to", "guard", "jump"}) is None:
            continue
        ok = True
        declared_modes = modes if isinstance(modes, dict) else {}
        for key in ("from", "to"):
            v = tr.get(key)
            if isinstance(v, str) and v in model.modes:
                continue
            ok = False
            if v is None:
                report.error(p, f"missing {key!r}")
            elif not isinstance(v, str):
                report.expected(p + (key,), f"a mode name ({', '.join(map(str, declared_modes))})", v)
            elif v not in declared_modes:  # a declared mode that failed to build has its own error
                report.error(p + (key,), f"unknown mode {v!r}; modes are: "
                             f"{', '.join(map(str, declared_modes)) or '(none)'}")
        guard = tr.get("guard")
        declared_guards = guards if isinstance(guards, dict) else {}
        if guard is not None and not (isinstance(guard, str) and guard in model.guards):
            ok = False
            if not isinstance(guard, str):
                report.expected(p + ("guard",), f"a guard name ({', '.join(model.guards) or 'none'})",
                                guard)
            elif guard not in declared_guards:
                report.error(p + ("guard",), f"unknown guard {guard!r}; guards are: "
                             f"{', '.join(model.guards) or '(none)'}")
        jump = tr.get("jump", {}) or {}
        parsed = {}
        if check_mapping(report, p + ("jump",), jump) is not None:
            for s, text in jump.items():
                if s not in model.state_names:
                    report.error(p + ("jump", s), f"unknown state {s!r}; states are: "
                                 f"{', '.join(model.state_names)}")
                    ok = False
                    continue
                e = expression(report, p + ("jump", s), text, state_only)
                if e is None:
                    ok = False
                parsed[s] = e
        if ok:
            try:
                model.add_transition(tr["from"], tr["to"], guard, parsed)
            except ModelError as exc:
                report.error(p, str(exc))

    if "constraints" in spec:
        for c, only, text in constraint_list(report, path + ("constraints",), spec["constraints"],
                                             names, list(model.modes)):
            model.add_constraint(c.expr, c.lo, c.hi, only, text)
    if "drawing" in spec:
        model.drawing = _drawing(report, path + ("drawing",), spec["drawing"], model.state_names)
    return model if report.ok else None


def build_contact(report: Report, path: Path, spec: dict, name: str) -> ContactModel | None:
    """Build a ContactModel from an inline mapping, recording every error in ``report``."""
    check_mapping(report, path, spec, CONTACT_KEYS)
    model = ContactModel(name)
    for key in ("coordinates", "velocities", "mass", "forces", "contacts"):
        if key not in spec:
            report.error(path, f"inline contact model is missing {key!r}")
    if not report.ok:
        return None
    _declare(report, path + ("coordinates",), spec["coordinates"], model.coordinate)
    _declare(report, path + ("velocities",), spec["velocities"], model.velocity)
    _declare(report, path + ("inputs",), spec.get("inputs", []) or [], model.input)
    _params(report, path + ("params",), spec.get("params", {}) or {}, model)
    if model.nq != len(model.velocity_names):
        report.error(path + ("velocities",), f"expected one velocity per coordinate ({model.nq}), "
                     f"found {len(model.velocity_names)}")
        return None
    names = model.symbols()
    names.pop("t")
    q_only = {k: v for k, v in names.items() if k not in model.velocity_names + model.input_names}

    mass = spec["mass"]
    if (not isinstance(mass, list) or len(mass) != model.nq
            or not all(isinstance(r, list) and len(r) == model.nq for r in mass)):
        report.expected(path + ("mass",), f"a {model.nq}x{model.nq} matrix (list of rows)", mass)
    else:
        rows = [[expression(report, path + ("mass", i, j), e, q_only) for j, e in enumerate(r)]
                for i, r in enumerate(mass)]
        if report.ok:
            model.set_mass(rows)
            why = model.mass_problem()
            if why:
                report.error(path + ("mass",), f"expected a symmetric positive definite matrix: {why}")

    forces = spec["forces"]
    if check_mapping(report, path + ("forces",), forces) is not None:
        parsed = {}
        for v, text in forces.items():
            if v not in model.velocity_names:
                report.error(path + ("forces", v), f"unknown velocity {v!r}; velocities are: "
                             f"{', '.join(model.velocity_names)}")
                continue
            parsed[v] = expression(report, path + ("forces", v), text, names)
        if report.ok:
            model.set_forces(parsed)

    contacts = spec["contacts"]
    if check_mapping(report, path + ("contacts",), contacts) is not None:
        if not contacts:
            report.error(path + ("contacts",), "expected at least one contact, found none")
        for c, body in contacts.items():
            p = path + ("contacts", c)
            if check_mapping(report, p, body, {"distance", "tangent", "friction"}) is None:
                continue
            if "distance" not in body:
                report.error(p, "missing 'distance' (the signed distance phi(q) >= 0)")
                continue
            dist = expression(report, p + ("distance",), body["distance"], q_only)
            tan = None
            if body.get("tangent") is not None:
                tan = expression(report, p + ("tangent",), body["tangent"], q_only)
            mu = None
            if body.get("friction") is not None:
                mu = expression(report, p + ("friction",), body["friction"],
                                {k: v for k, v in names.items() if k in model.param_names})
                if mu is not None and mu.is_constant() and float(ca.evalf(mu)) < 0:
                    report.error(p + ("friction",), f"expected a friction coefficient >= 0, "
                                 f"found {float(ca.evalf(mu))}")
            if report.ok:
                model.add_contact(c, dist, tan, mu)
    if "constraints" in spec:
        for con, _only, text in constraint_list(report, path + ("constraints",), spec["constraints"],
                                                names, None):
            model.add_constraint(con.expr, con.lo, con.hi, None, text)
    if "drawing" in spec:
        model.drawing = _drawing(report, path + ("drawing",), spec["drawing"], model.state_names)
    return model if report.ok else None
