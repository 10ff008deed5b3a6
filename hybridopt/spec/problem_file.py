"""Loading a problem file: YAML → checked fields → model → :class:`~hybridopt.problem.Problem`.

Every field of ``spec/config.md`` is checked before anything numeric is built; all errors of a
file are collected and raised together as one :class:`ConfigError`, each naming the file, the
field path (``sequence[2].knots``), the line, what was expected and what was found.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import casadi as ca

from hybridopt.models import HybridModel, PathConstraint
from hybridopt.output.files import ReadError, plain_name_problem, read_regular
from hybridopt.solve.ipopt import refused_options
from hybridopt.solve.problem import OutputOptions, Problem
from hybridopt.spec import inline
from hybridopt.spec.accuracy import check_refine, check_verify
from hybridopt.spec.diagnostics import (
    ConfigError,
    Report,
    check_bounds,
    check_int,
    check_mapping,
    check_number,
    is_number,
)
from hybridopt.spec.model_field import resolve_model
from hybridopt.spec.numbers import check_finite, check_inside_bounds
from hybridopt.spec.periodic import check_cycle, drop_redundant, is_long_form, parse_periodic
from hybridopt.spec.solver_options import check_solver
from hybridopt.spec.values import bounds as value_bounds
from hybridopt.spec.values import constant, number_or_bounds
from hybridopt.spec.yaml_lines import MAX_BYTES, Document, YAMLProblem, load_text
from hybridopt.transcription.hybrid import INVARIANTS
from hybridopt.transcription.phases import PhaseSpec
from hybridopt.transcription.schemes import SCHEMES, make_scheme

__all__ = ["ConfigError", "load_problem", "SECTION_CHECKS"]

TOP_KEYS = {"name", "model", "params", "method", "transcription", "sequence", "horizon", "initial",
            "final", "periodic", "bounds", "constraints", "cost", "guess", "complementarity",
            "solver", "output"}
METHODS = ("hybrid", "contact-implicit")
MAX_KNOTS = 10_000  # per phase (or horizon steps)
MAX_PHASES = 500
MAX_VARIABLES = 2_000_000
DEFAULT_KNOTS = 20

#: further top-level sections: name -> check(report, value, model) returning the parsed value
SECTION_CHECKS: dict[str, Callable[[Report, Any, Any], Any]] = {}


def _check_tracking(*args: Any) -> Any:
    """``tracking`` (``hybridopt track``: reference, perturb, Q, R, ...), checked when present."""
    from hybridopt.spec.tracking import check_tracking

    return check_tracking(*args)


SECTION_CHECKS["tracking"] = _check_tracking
SECTION_CHECKS["verify"] = check_verify  # tolerances of the verification: {atol, rtol}


def _read(path: Path, report: Report) -> Document | None:
    try:  # a regular file of at most MAX_BYTES: a FIFO or /dev/zero is refused, not read
        raw = read_regular(path, MAX_BYTES, "a problem file")
    except ReadError as exc:
        report.error((), exc.reason)
        return None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        report.error((), "expected UTF-8 text, found undecodable bytes")
        return None
    try:
        doc = load_text(text)
    except YAMLProblem as exc:
        line = f" (line {exc.line})" if exc.line else ""
        where = f"{path}: " + (".".join(map(str, exc.path)) + line if exc.path else f"(file){line}")
        report.messages.append(f"{where}: {exc}")
        return None
    if doc.data is None:
        report.error((), "expected a mapping of problem fields, found an empty file")
        return None
    if not isinstance(doc.data, dict):
        report.doc = doc
        report.expected((), "a mapping of problem fields at the top level", doc.data)
        return None
    return doc


def _expand_sequence(report: Report, value: Any, path: tuple, default_knots: int,
                     modes: dict, out: list, depth: int = 0) -> None:
    if not isinstance(value, list) or not value:
        report.expected(path, "a non-empty list of phases", value)
        return
    for i, item in enumerate(value):
        p = path + (i,)
        if not isinstance(item, dict):
            report.expected(p, "a phase {mode, knots, duration} or {repeat, phases}", item)
            continue
        if "repeat" in item:
            check_mapping(report, p, item, {"repeat", "phases"})
            n = check_int(report, p + ("repeat",), item["repeat"], 1, MAX_PHASES)
            if depth > 5:
                report.error(p, "repeat nested deeper than 5 levels")
                continue
            if n is None or "phases" not in item:
                if "phases" not in item:
                    report.error(p, "missing key 'phases' (the phases to repeat)")
                continue
            block: list = []
            _expand_sequence(report, item["phases"], p + ("phases",), default_knots, modes, block,
                             depth + 1)
            for _ in range(n):
                out.extend(dict(b) for b in block)
                if len(out) > MAX_PHASES:
                    report.error(p, f"expected at most {MAX_PHASES} phases in all, found more")
                    return
            continue
        check_mapping(report, p, item, {"mode", "knots", "duration"})
        mode = item.get("mode")
        if mode is None:
            report.error(p, "missing key 'mode'")
        elif not isinstance(mode, str):
            report.expected(p + ("mode",), f"a mode name ({', '.join(modes)})", mode)
        elif mode not in modes:
            report.error(p + ("mode",), f"unknown mode {mode!r}; the model's modes are: "
                         f"{', '.join(modes)}")
        knots = check_int(report, p + ("knots",), item.get("knots", default_knots), 1, MAX_KNOTS)
        duration = _duration(report, p + ("duration",), item.get("duration"))
        out.append({"mode": mode, "knots": knots, "duration": duration, "path": p})
        if len(out) > MAX_PHASES:
            report.error(p, f"expected at most {MAX_PHASES} phases in all, found more")
            return


def _duration(report: Report, path: tuple, value: Any):
    if value is None:
        report.error(path[:-1], "missing key 'duration' (a number, or [lo, hi] for a free duration)")
        return None
    if is_number(value):
        return check_number(report, path, value, positive=True)
    b = check_bounds(report, path, value)
    if b is None:
        return None
    if not (b[0] > 0 and math.isfinite(b[1])):
        report.expected(path, "[lo, hi] with 0 < lo <= hi < inf", value)
        return None
    return b if b[0] < b[1] else b[0]


def _boundary(report: Report, key: str, value: Any, states: list[str], consts: dict) -> dict:
    out: dict[str, tuple[float, float]] = {}
    if value is None:
        return out
    if check_mapping(report, (key,), value) is None:
        return out
    for s, v in value.items():
        p = (key, s)
        if s not in states:
            report.error(p, f"unknown state {s!r}; states are: {', '.join(states)}")
            continue
        b = number_or_bounds(report, p, v, consts)
        if b is not None:
            out[s] = b
    return out


def _bounds(report: Report, value: Any, model, consts: dict) -> tuple[dict, dict]:
    sb, ib = dict(model.state_bounds), dict(model.input_bounds)
    if value is None or check_mapping(report, ("bounds",), value, {"states", "inputs"}) is None:
        return sb, ib
    for key, table, names in (("states", sb, model.state_names), ("inputs", ib, model.input_names)):
        section = value.get(key, {}) or {}
        if check_mapping(report, ("bounds", key), section) is None:
            continue
        for n, b in section.items():
            if n not in names:
                report.error(("bounds", key, n), f"unknown {key[:-1]} {n!r}; {key} are: "
                             f"{', '.join(names) or '(none)'}")
                continue
            parsed = value_bounds(report, ("bounds", key, n), b, consts)
            if parsed is not None:
                table[n] = parsed
    return sb, ib


def _names_used(text: Any, candidates: set[str]) -> list[str]:
    """Return which of ``candidates`` (dotted names too) the expression text mentions."""
    if not isinstance(text, str):
        return []
    return sorted(c for c in candidates if re.search(rf"(?<![\w.]){re.escape(c)}(?![\w.])", text))


def _cost(report: Report, value: Any, model, T_sym, offsets: dict | None = None) -> tuple[Any, Any, float]:
    if value is None:
        return None, None, 0.0
    if check_mapping(report, ("cost",), value, {"running", "terminal", "time"}) is None:
        return None, None, 0.0
    names = model.symbols()
    running = terminal = None
    if "running" in value:
        running = inline.expression(report, ("cost", "running"), value["running"], names)
    if "terminal" in value:
        # the final state's functions only: no inputs, no t, nothing that depends on them (a
        # mechanical model's contact forces are such outputs, functions of x and u per mode)
        moving = {e.element_hash() for e in [model.t, *ca.symvar(model.u)]}
        outputs = getattr(model, "outputs", None) or {}
        tnames = {k: v for k, v in names.items() if k not in model.input_names and k != "t"
                  and k not in outputs
                  and not (isinstance(v, ca.SX) and {e.element_hash() for e in ca.symvar(v)} & moving)}
        tnames["T"] = T_sym
        tnames.update({f"offset.{k}": sym for k, sym in (offsets or {}).items()})
        used = _names_used(value["terminal"], set(names) - set(tnames))
        if used:
            kind = ("a contact force (a function of the state and the inputs)" if used[0] in outputs
                    else "an input, t, or a name that depends on them")
            report.error(("cost", "terminal"), f"{used[0]!r} is {kind}; a terminal cost is a function "
                         "of the final state, T, the params and the periodic offsets (offset.<state>)")
        else:
            terminal = inline.expression(report, ("cost", "terminal"), value["terminal"], tnames)
    weight = 0.0
    if "time" in value:
        weight = check_number(report, ("cost", "time"), value["time"], nonnegative=True) or 0.0
    return running, terminal, weight


def _simulate_guess(report: Report, value: Any, model, consts: dict, method: str) -> dict:
    """Check ``guess: {simulate: {initial: {state: v}, inputs: {input: v}}}``; return numbers."""
    path = ("guess", "simulate")
    out: dict[str, dict[str, float]] = {"initial": {}, "inputs": {}}
    if method != "hybrid":
        report.error(path, "a simulated guess runs the event simulator: method 'hybrid' only")
        return out
    if value is None:
        value = {}
    if check_mapping(report, path, value, {"initial", "inputs"}) is None:
        return out
    for key, names in (("initial", model.state_names), ("inputs", model.input_names)):
        section = value.get(key, {}) or {}
        if check_mapping(report, path + (key,), section) is None:
            continue
        for n, v in section.items():
            if n not in names:
                report.error(path + (key, n), f"unknown {'state' if key == 'initial' else 'input'} "
                             f"{n!r}; known: {', '.join(names) or '(none)'}")
                continue
            c = constant(report, path + (key, n), v, consts)
            if c is not None:
                out[key][n] = c
    return out


def _solver(report: Report, value: Any) -> dict:
    out = check_solver(report, value)  # the allow-list, types and ranges: spec/solver_options.py
    if out and report.ok and refused_options(out):  # Ipopt's own word, for what the list misses
        report.error(("solver",), f"Ipopt does not accept these options: {refused_options(out)}")
    return out


def _output(report: Report, value: Any, name: str, out_override: str | None) -> OutputOptions:
    opts = OutputOptions(dir=Path("results") / name)
    if value is not None and check_mapping(report, ("output",), value,
                                           {"dir", "csv", "plot", "animate", "report"}) is not None:
        if "dir" in value:
            if isinstance(value["dir"], str) and value["dir"]:
                opts.dir = Path(value["dir"])
            else:
                report.expected(("output", "dir"), "a directory path", value["dir"])
        for key in ("csv", "plot", "animate", "report"):
            if key in value:
                if isinstance(value[key], bool):
                    setattr(opts, key, value[key])
                else:
                    report.expected(("output", key), "true or false", value[key])
    if out_override:
        opts.dir = Path(out_override)
    return opts


def _complementarity(report: Report, value: Any):
    """Return the complementarity strategy the file names, built with its own options only."""
    from hybridopt.solve.complementarity import DEFAULT_STRATEGY, STRATEGIES, option_names

    path = ("complementarity",)
    if value is None:
        return STRATEGIES[DEFAULT_STRATEGY]()
    if not isinstance(value, dict):
        report.expected(path, "a mapping {strategy: ..., options}", value)
        return None
    strategy = value.get("strategy", DEFAULT_STRATEGY)
    if not isinstance(strategy, str) or strategy not in STRATEGIES:
        report.expected(path + ("strategy",), " or ".join(repr(s) for s in STRATEGIES), strategy)
        return None
    cls = STRATEGIES[strategy]
    allowed = {"strategy", *option_names(strategy)}
    for k in value:
        if k not in allowed:
            owner = [s for s in STRATEGIES if k in option_names(s)]
            why = (f"{k!r} is an option of strategy {owner[0]!r}, not of {strategy!r}" if owner
                   else f"unknown key {k!r}")
            takes = ", ".join(sorted(allowed - {"strategy"}))
            report.error(path + (k,), f"{why}; {strategy!r} takes {takes}")
    options = {}
    for k, kind in cls.kinds.items():
        if k not in value:
            continue
        if kind == "positive":
            options[k] = check_number(report, path + (k,), value[k], positive=True)
        elif kind == "int":
            options[k] = check_int(report, path + (k,), value[k], 1, 100)
        elif not isinstance(value[k], bool):
            report.expected(path + (k,), "true or false", value[k])
        else:
            options[k] = value[k]
    if not report.ok:
        return None
    return cls(**options)


def _horizon(report: Report, value: Any) -> dict:
    if value is None:
        report.error((), "method 'contact-implicit' needs a 'horizon' mapping {knots, duration}")
        return {}
    if check_mapping(report, ("horizon",), value, {"knots", "duration", "coarse"}) is None:
        return {}
    knots = check_int(report, ("horizon", "knots"), value.get("knots", DEFAULT_KNOTS), 1, MAX_KNOTS)
    duration = _duration(report, ("horizon", "duration"), value.get("duration"))
    coarse = value.get("coarse")
    if coarse is not None and coarse is not False:
        coarse = check_int(report, ("horizon", "coarse"), coarse, 2, MAX_KNOTS)
    return {"knots": knots, "duration": duration, "coarse": coarse}


def load_problem(path: str | Path, out_override: str | None = None,
                 edit: Callable[[Document, Report], None] | None = None) -> Problem:
    """Read, check and build the problem in ``path``; raise :class:`ConfigError` on any error.

    ``edit`` changes the parsed document before any check (``--set`` overrides), so an edited
    field is checked exactly like one in the file. Every error found is reported together.
    """
    path = Path(path)
    report = Report(str(path))
    doc = _read(path, report)
    report.raise_if_any()
    report.doc = doc
    if edit is not None:
        edit(doc, report)
        report.raise_if_any()
    data = doc.data
    check_finite(report, data)  # no .nan, .inf or out-of-range integer anywhere (spec/numbers.py)
    report.raise_if_any()
    report.unknown_keys((), data, TOP_KEYS | set(SECTION_CHECKS))

    name, method = _name_and_method(report, data, path)
    scheme_name, default_knots, degree, refine = _transcription(report, data, method)
    invariants = _invariants(report, data)
    coarse = _coarse(report, data, method)
    output = _output(report, data.get("output"), name, out_override)
    solver = _solver(report, data.get("solver"))
    guess, guess_spec = _guess(report, data, path)

    # the model needs a valid method; name errors further down need the model
    # a fresh report: the model's builders ask "any errors yet?" about the model alone
    model_report = Report(report.file, doc)
    model = resolve_model(model_report, data, path.parent, name, method)
    report.messages += model_report.messages
    if model is None:
        report.raise_if_any()

    T_sym = ca.SX.sym("T")
    phases, horizon, complementarity = _timeline(report, data, model, method, default_knots)
    consts = dict(model.param_values or {})
    initial, final, periodic, cycle, notes = _ends(report, data, model, method, phases, consts)
    state_bounds, input_bounds = _bounds(report, data.get("bounds"), model, consts)
    check_inside_bounds(report, "initial", initial, state_bounds)
    check_inside_bounds(report, "final", final, state_bounds)
    if guess == "simulate":
        guess_spec = _simulate_guess(report, guess_spec, model, consts, method)
    names = model.symbols()
    modes = list(model.modes) if isinstance(model, HybridModel) else None
    constraints = [PathConstraint(c.expr, c.lo, c.hi, only, text) for c, only, text in
                   inline.constraint_list(report, ("constraints",), data.get("constraints", []) or [],
                                          names, modes)]
    # offset.<s>: the long form's symbols, or a fixed offset's number (the short form, and a
    # long form without jump or free offsets, which is read as the short form)
    running, terminal, time_weight = _cost(report, data.get("cost"), model, T_sym,
                                           cycle.symbols if cycle else periodic)
    sections = {key: check(report, data[key], model) for key, check in SECTION_CHECKS.items()
                if key in data}
    _check_size(report, phases, make_scheme(scheme_name, degree), model)
    report.raise_if_any()

    return Problem(
        name=name, source=path, method=method, model=model,
        scheme=make_scheme(scheme_name, degree) if method == "hybrid" else None,
        phases=phases, initial=initial, final=final, periodic=periodic,
        state_bounds=state_bounds, input_bounds=input_bounds, constraints=constraints,
        running=running, terminal=terminal, T_symbol=T_sym, time_weight=time_weight,
        guess=guess, solver=solver, output=output, horizon=horizon,
        complementarity=complementarity, sections=sections, refine=refine, invariants=invariants,
        cycle=cycle, notes=notes, guess_spec=guess_spec, coarse=coarse,
    )


def _name_and_method(report: Report, data: dict, path: Path) -> tuple[str, str]:
    """Return the problem's name (a plain file name: it names ``results/<name>``) and method."""
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not name:
        report.expected(("name",), "a non-empty name", name)
        name = path.stem
    elif "name" in data and plain_name_problem(name):  # it names results/<name>: output/files.py
        report.error(("name",), plain_name_problem(name))
        name = path.stem
    method = data.get("method", "hybrid")
    if method not in METHODS:
        report.expected(("method",), "'hybrid' or 'contact-implicit'", method)
        method = "hybrid"
    return name, method


def _transcription(report: Report, data: dict, method: str):
    """Return the ``transcription`` section: scheme name, default knots, Radau degree, refine."""
    tr = data.get("transcription", {}) or {}
    scheme_name, default_knots, degree, refine = "hermite-simpson", DEFAULT_KNOTS, 3, None
    if check_mapping(report, ("transcription",), tr, {"scheme", "knots", "degree", "refine",
                                                          "invariants", "coarse"}) is None:
        return scheme_name, default_knots, degree, refine
    refine = check_refine(report, tr.get("refine"))
    scheme_name = tr.get("scheme", scheme_name)
    if scheme_name not in SCHEMES:
        report.expected(("transcription", "scheme"), f"one of {', '.join(SCHEMES)}", scheme_name)
        scheme_name = "hermite-simpson"
    default_knots = check_int(report, ("transcription", "knots"), tr.get("knots", DEFAULT_KNOTS),
                              1, MAX_KNOTS) or DEFAULT_KNOTS
    degree = check_int(report, ("transcription", "degree"), tr.get("degree", 3), 1, 9) or 3
    if refine is not None and method != "hybrid":
        report.error(("transcription", "refine"), "mesh refinement needs method 'hybrid' (a "
                     "contact-implicit horizon has one fixed step)")
    return scheme_name, default_knots, degree, refine


def _invariants(report: Report, data: dict) -> str:
    """Return ``transcription.invariants``: how a contact guard the mode keeps is imposed."""
    tr = data.get("transcription", {}) or {}
    value = tr.get("invariants", INVARIANTS[0]) if isinstance(tr, dict) else INVARIANTS[0]
    if value not in INVARIANTS:
        report.expected(("transcription", "invariants"), f"one of {', '.join(INVARIANTS)}", value)
        return INVARIANTS[0]
    return value


def _coarse(report: Report, data: dict, method: str) -> int | bool | None:
    """Return ``transcription.coarse``: the coarse-grid start's knots, False, or None (the rule)."""
    tr = data.get("transcription", {}) or {}
    value = tr.get("coarse") if isinstance(tr, dict) else None
    if value is None or value is False:
        return value
    if method != "hybrid":
        report.error(("transcription", "coarse"), "a coarse-grid start is for method 'hybrid' (a "
                     "contact-implicit problem sets horizon.coarse)")
        return None
    return check_int(report, ("transcription", "coarse"), value, 2, MAX_KNOTS)


def _guess(report: Report, data: dict, path: Path) -> tuple[str | Path, Any]:
    """Return the ``guess``: "linear", "simulate" (with its mapping) or an existing CSV's path."""
    g = data.get("guess", "linear")
    if g == "linear":
        return "linear", None
    if isinstance(g, dict) and "simulate" in g:
        check_mapping(report, ("guess",), g, {"simulate"})
        return "simulate", g["simulate"]
    if isinstance(g, dict) and check_mapping(report, ("guess",), g, {"csv"}) is not None:
        csv = g.get("csv")
        if not isinstance(csv, str):
            report.expected(("guess", "csv"), "a path to a solution CSV", csv)
            return "linear", None
        found = next((c for c in (path.parent / csv, Path(csv)) if c.is_file()), None)
        if found is None:
            report.error(("guess", "csv"), f"expected an existing CSV file, found no file at {csv}")
            return "linear", None
        return found, None
    if not isinstance(g, dict):
        report.expected(("guess",), "'linear', {csv: PATH} or {simulate: {initial, inputs}}", g)
    return "linear", None


def _timeline(report: Report, data: dict, model, method: str, default_knots: int):
    """Return the mode sequence (hybrid) or the horizon and complementarity (contact-implicit)."""
    phases: list[PhaseSpec] = []
    if method != "hybrid":
        if "sequence" in data:
            report.error(("sequence",), "method 'contact-implicit' finds the contact schedule "
                         "itself; remove 'sequence' (or use method 'hybrid')")
        return phases, _horizon(report, data.get("horizon")), _complementarity(
            report, data.get("complementarity"))
    for key in ("horizon", "complementarity"):
        if key in data:
            report.error((key,), f"{key!r} belongs to method 'contact-implicit'; this file's "
                         "method is 'hybrid'")
    if "sequence" not in data:
        report.error((), "method 'hybrid' needs a 'sequence' of phases")
        return phases, {}, None
    expanded: list = []
    _expand_sequence(report, data["sequence"], ("sequence",), default_knots, model.modes, expanded)
    if report.ok:
        for i, (a, b) in enumerate(zip(expanded[:-1], expanded[1:])):
            if (a["mode"], b["mode"]) not in model.transitions:
                known = ", ".join(f"{x}->{y}" for x, y in model.transitions) or "(none)"
                report.error(b["path"], f"phase {i + 1} switches {a['mode']}->{b['mode']}, "
                             f"but the model declares no such transition; it has: {known}")
        phases = [PhaseSpec(i, e["mode"], e["knots"], e["duration"]) for i, e in enumerate(expanded)]
    return phases, {}, None


def _ends(report: Report, data: dict, model, method: str, phases: list[PhaseSpec], consts: dict):
    """Return ``initial``, ``final``, the short-form periodic offsets, the long-form cycle, and
    the loader's notes (a redundant periodic equality dropped)."""
    states = list(model.state_names)
    initial = _boundary(report, "initial", data.get("initial"), states, consts)
    final = _boundary(report, "final", data.get("final"), states, consts)
    periodic, cycle = parse_periodic(report, data.get("periodic"), model, consts)
    notes: list[str] = []
    if method != "hybrid" and cycle is not None:
        report.error(("periodic",), "the long form (jump, free or bounded offsets) belongs to method "
                     "'hybrid'; contact-implicit files give a list or state -> number")
        cycle = None
    if phases and report.ok:
        first, last = phases[0].mode, phases[-1].mode
        if cycle is not None:
            check_cycle(report, cycle, model, first, last)
        if report.ok:
            periodic = drop_redundant(report, periodic, cycle, model, first, last, initial, final, notes,
                                      is_long_form(data.get("periodic")))
    return initial, final, periodic, cycle, notes


def _check_size(report: Report, phases: list[PhaseSpec], scheme, model) -> None:
    """Refuse sizes that would exhaust memory before any of it is spent."""
    n_var = sum((ph.knots * scheme.stride + 1) * (model.nx + model.nu) for ph in phases)
    if n_var > MAX_VARIABLES:
        report.error(("sequence",), f"expected at most {MAX_VARIABLES} NLP variables, found "
                     f"{n_var} from the knot counts; use fewer knots")

