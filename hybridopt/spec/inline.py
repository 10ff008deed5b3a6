"""Inline YAML models: build the same HybridModel / ContactModel a Python module would."""

from __future__ import annotations

from typing import Any

import casadi as ca

from hybridopt.models import ContactModel, Drawing, DrawingBody, HybridModel, ModelError
from hybridopt.spec.diagnostics import (
    Report,
    check_mapping,
    check_names,
    check_number,
)
from hybridopt.spec.expressions import (
    FUNCTIONS,
    ExpressionError,
    parse_constraint,
    parse_expression,
    referenced_names,
)
from hybridopt.spec.values import bounds as value_bounds
from hybridopt.spec.yaml_lines import FieldPath

HYBRID_KEYS = {"states", "inputs", "params", "defs", "guards", "modes", "transitions", "constraints",
               "drawing"}
CONTACT_KEYS = {"coordinates", "velocities", "inputs", "params", "mass", "forces", "contacts",
                "constraints", "drawing"}


def _declare(report: Report, path: FieldPath, value: Any, declare) -> None:
    """Declare names from a list, or a mapping name -> [lo, hi] / null."""
    if isinstance(value, dict):
        for name, b in value.items():
            # bad bounds are reported here; the name is still declared (unbounded), so that its
            # uses are not reported again as unknown names
            bounds = value_bounds(report, path + (name,), b, {})  # numbers, or expressions of pi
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


def order_entries(report: Report, path: FieldPath, value: dict, known: set[str], what: str) -> list[str]:
    """Return the names of ``value`` (name -> expression) so each comes after those it uses;
    a cycle is an error at the entry that closes it. Unknown names are left to the parser."""
    deps = {k: referenced_names(v) & set(value) for k, v in value.items()}
    order: list[str] = []
    state: dict[str, int] = {}  # 1 = on the current path, 2 = placed

    def visit(k: str, trail: list[str]) -> bool:
        if state.get(k) == 2:
            return True
        if state.get(k) == 1:
            loop = trail[trail.index(k):] + [k]
            report.error(path + (k,), f"{what} {k!r} depends on itself: {' -> '.join(loop)}")
            return False
        state[k] = 1
        ok = all([visit(d, trail + [k]) for d in sorted(deps[k])])
        state[k] = 2
        if ok:
            order.append(k)
        return ok

    for k in value:
        if k in known:
            report.error(path + (k,), f"{what} {k!r} reuses the name of a state, input or parameter")
            continue
        if k in FUNCTIONS or not isinstance(k, str) or not k.isidentifier():
            report.error(path + (k,), f"{what} name {k!r} is not a usable name")
            continue
        visit(k, [])
    return list(dict.fromkeys(order))


def _params(report: Report, path: FieldPath, value: Any, model) -> None:
    """Declare params: numbers, or expressions of the other params (derived, in dependency order)."""
    if check_mapping(report, path, value) is None:
        return
    plain = {k: v for k, v in value.items() if not isinstance(v, str)}
    for name, v in plain.items():
        num = check_number(report, path + (name,), v)
        if num is not None:
            try:
                model.param(name, num)
            except ModelError as exc:
                report.error(path + (name,), str(exc))
    derived = {k: v for k, v in value.items() if isinstance(v, str)}
    order = order_entries(report, path, derived, set(model.param_names), "param")
    for name in order:
        names = {n: model.param_symbol(n) for n in model.param_names}
        expr = expression(report, path + (name,), derived[name], names)
        if expr is None:
            continue
        defaults = ca.Function("d", [model.p], [expr])(ca.DM([model.param_defaults[n]
                                                               for n in model.param_names]))
        try:
            model.param(name, float(defaults), expr)
        except ModelError as exc:
            report.error(path + (name,), str(exc))


def _defs(report: Report, path: FieldPath, value: Any, model) -> None:
    """Declare ``defs``: named expressions of states, inputs, params and other defs."""
    if check_mapping(report, path, value) is None:
        return
    known = set(model.symbols())
    for name in order_entries(report, path, value, known, "def"):
        names = model.symbols()
        names.pop("t")
        try:
            expr = parse_expression(value[name], names)
        except ExpressionError as exc:
            report.error(path + (name,), f"def {name!r}: {exc}")
            continue
        model.defs[name] = expr


def expression(report: Report, path: FieldPath, text: Any, names: dict) -> ca.SX | None:
    """Parse one expression, recording an error at ``path`` instead of raising."""
    try:
        return parse_expression(text, names)
    except ExpressionError as exc:
        report.error(path, str(exc))
        return None


def constraint_list(report: Report, path: FieldPath, value: Any, names: dict,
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


def _drawing(report: Report, path: FieldPath, value: Any, states: list[str],
             names: dict | None = None) -> Drawing | None:
    """Parse ``drawing``: bodies at state names (or, with ``names``, expressions of the
    states), ``points: {name: [x_expr, z_expr]}``, links between them, the ground height."""
    if check_mapping(report, path, value, {"bodies", "points", "links", "ground"}) is None:
        return None
    drawing = Drawing()
    bodies, links = value.get("bodies", []) or [], value.get("links", []) or []
    for key, items in (("bodies", bodies), ("links", links)):
        if not isinstance(items, list):
            report.expected(path + (key,), f"a list of {key}", items)

    def coordinate(p: FieldPath, text: Any):
        if isinstance(text, str) and text in states:
            return text, None
        if names is None or not isinstance(text, str):
            report.expected(p, f"a state name ({', '.join(states)})" + ("" if names is None else
                            " or an expression of the states"), text)
            return None, None
        e = expression(report, p, text, names)
        return None, e

    for i, body in enumerate(bodies if isinstance(bodies, list) else []):
        p = path + ("bodies", i)
        if check_mapping(report, p, body, {"name", "x", "z", "radius", "color"}) is None:
            continue
        (xn, xe), (zn, ze) = coordinate(p + ("x",), body.get("x")), coordinate(p + ("z",), body.get("z"))
        radius = check_number(report, p + ("radius",), body.get("radius", 0.05), positive=True)
        for key in ("name", "color"):
            if key in body and not isinstance(body[key], str):
                report.expected(p + (key,), f"a {key} (text)", body[key])
        b = DrawingBody(str(body.get("name", f"body{i}")), xn, zn, radius or 0.05,
                        str(body.get("color", f"C{i}")))
        if (xe is not None or ze is not None) and names is not None:
            b.x_expr = xe if xe is not None else names[xn]
            b.z_expr = ze if ze is not None else names[zn]
        drawing.bodies.append(b)
    points = value.get("points", {}) or {}
    if check_mapping(report, path + ("points",), points) is not None:
        for name, xz in points.items():
            p = path + ("points", name)
            if not (isinstance(xz, list) and len(xz) == 2):
                report.expected(p, "[x_expr, z_expr]", xz)
                continue
            if names is None:
                report.error(p, "points placed by expressions need a hybrid model")
                continue
            ex, ez = (expression(report, p + (j,), str(v), names) for j, v in enumerate(xz))
            drawing.bodies.append(DrawingBody(str(name), None, None, 0.04, f"C{(len(drawing.bodies)) % 10}",
                                              ex, ez))
    known = {b.name for b in drawing.bodies}
    for i, link in enumerate(links if isinstance(links, list) else []):
        if not (isinstance(link, list) and len(link) == 2
                and all(isinstance(x, str) and x in known for x in link)):
            report.expected(path + ("links", i), "[body, body] naming two bodies or points", link)
        else:
            drawing.links.append((link[0], link[1]))
    if "ground" in value:
        drawing.ground = None if value["ground"] is None else check_number(report, path + ("ground",),
                                                                            value["ground"])
    return drawing


def build_hybrid(report: Report, path: FieldPath, spec: dict, name: str) -> HybridModel | None:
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
    _defs(report, path + ("defs",), spec.get("defs", {}) or {}, model)
    names = model.symbols()
    names.pop("t")
    inputs = {u.element_hash() for u in model._input_syms}
    state_only = {k: v for k, v in names.items() if k not in model.input_names
                  and not (isinstance(v, ca.SX) and {e.element_hash() for e in ca.symvar(v)} & inputs)}

    guards = _guards(report, path, spec, model, state_only)
    modes = spec["modes"]
    _modes(report, path, modes, model, names)
    _transitions(report, path, spec, model, modes, guards, state_only)

    if "constraints" in spec:
        for c, only, text in constraint_list(report, path + ("constraints",), spec["constraints"],
                                             names, list(model.modes)):
            model.add_constraint(c.expr, c.lo, c.hi, only, text)
    if "drawing" in spec:
        drawn = {k: v for k, v in state_only.items() if k in model.state_names
                 or k in model.param_names or k in model.defs}
        model.drawing = _drawing(report, path + ("drawing",), spec["drawing"], model.state_names, drawn)
    return model if report.ok else None


def _guards(report: Report, path: FieldPath, spec: dict, model: HybridModel, state_only: dict):
    """Add the inline model's guards φ(x) (expressions of the states); return the mapping given."""
    guards = spec.get("guards", {}) or {}
    if check_mapping(report, path + ("guards",), guards) is not None:
        for g, text in guards.items():
            phi = expression(report, path + ("guards", g), text, state_only)
            if phi is not None:
                try:
                    model.add_guard(g, phi)
                except ModelError as exc:
                    report.error(path + ("guards", g), str(exc))

    return guards


def _modes(report: Report, path: FieldPath, modes: Any, model: HybridModel, names: dict) -> None:
    """Add the inline model's modes: dynamics for every state, contact set, domain."""
    if check_mapping(report, path + ("modes",), modes) is not None:
        if not modes:
            report.error(path + ("modes",), "expected at least one mode, found none")
        for m, body in modes.items():
            p = path + ("modes", m)
            if check_mapping(report, p, body, {"dynamics", "contact", "domain"}) is None:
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
            domain = None
            if "domain" in body:
                domain = check_names(report, p + ("domain",), body["domain"] or []) or []
                for i, c in enumerate(domain):
                    if c not in model.guards:
                        report.error(p + ("domain", i), f"unknown guard {c!r}; guards are: "
                                     f"{', '.join(model.guards) or '(none)'}")
            if len(rhs) == model.nx and report.ok:
                try:
                    model.add_mode(m, rhs, contact_names, domain)
                except ModelError as exc:
                    report.error(p, str(exc))



def _transitions(report: Report, path: FieldPath, spec: dict, model: HybridModel, modes: Any, guards: Any,
                 state_only: dict) -> None:
    """Add the inline model's transitions: from, to, guard, jump (unnamed states carried over)."""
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


def build_contact(report: Report, path: FieldPath, spec: dict, name: str) -> ContactModel | None:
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
