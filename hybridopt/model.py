"""Symbolic models: :class:`HybridModel` (modes, guards, jumps) and :class:`ContactModel`.

A model knows physics and nothing of knots. Both kinds are built the same way from a Python
module in ``problems/`` (a ``build()`` function returning the model) and from an inline YAML
model, so either source gives the same object.

Parameters stay symbolic until :meth:`bind` substitutes numbers (defaults merged with the
problem file's ``params``); everything downstream works on a bound model.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca

Bounds = tuple[float, float]
Number = float | int


class ModelError(ValueError):
    """A model definition that is inconsistent (unknown name, wrong dependency, ...)."""


def _bounds(value: Sequence[Number | None] | None) -> Bounds:
    if value is None:
        return (-math.inf, math.inf)
    lo, hi = value
    lo = -math.inf if lo is None else float(lo)
    hi = math.inf if hi is None else float(hi)
    if lo > hi:
        raise ModelError(f"lower bound {lo} exceeds upper bound {hi}")
    return (lo, hi)


def _column(syms: list[ca.SX]) -> ca.SX:
    return ca.vertcat(*syms) if syms else ca.SX(0, 1)


def _as_sx(value: Any) -> ca.SX:
    if isinstance(value, ca.SX):
        return value
    return ca.SX(value)


@dataclass
class Mode:
    """One continuous mode: ``x' = f(x, u)`` with the guards held at zero (its contact set)."""

    name: str
    rhs: ca.SX
    contact: tuple[str, ...] = ()


@dataclass
class Transition:
    """A switch ``source -> target``: optional guard φ(x⁻) = 0, jump map x⁺ = g(x⁻)."""

    source: str
    target: str
    guard: str | None
    jump: ca.SX


@dataclass
class PathConstraint:
    """``lo <= expr(x, u, t) <= hi`` wherever one of ``modes`` holds (all modes if None)."""

    expr: ca.SX
    lo: float
    hi: float
    modes: tuple[str, ...] | None = None
    label: str = ""


class _Symbols:
    """Named scalar symbols shared by both model kinds."""

    def __init__(self, name: str):
        self.name = name
        self.param_names: list[str] = []
        self.param_defaults: dict[str, float] = {}
        self._param_syms: list[ca.SX] = []
        self.param_values: dict[str, float] | None = None
        self.t = ca.SX.sym("t")
        self.constraints: list[PathConstraint] = []
        self.drawing: Drawing | None = None
        self._taken: set[str] = {"t", "T", "pi"}

    def _claim(self, name: str) -> None:
        if not name.isidentifier():
            raise ModelError(f"{name!r} is not a valid name (letters, digits, underscore)")
        if name in self._taken:
            raise ModelError(f"name {name!r} is used twice or reserved")
        self._taken.add(name)

    def _declare(self, name: str, bounds, names: list[str], syms: list[ca.SX],
                 table: dict[str, Bounds]) -> ca.SX:
        """Claim ``name``, make its symbol, record it and its bounds; return the symbol."""
        self._claim(name)
        s = ca.SX.sym(name)
        names.append(name)
        table[name] = _bounds(bounds)
        syms.append(s)
        return s

    def param(self, name: str, default: Number) -> ca.SX:
        """Declare a parameter with a default value; return its symbol."""
        self._claim(name)
        s = ca.SX.sym(name)
        self.param_names.append(name)
        self.param_defaults[name] = float(default)
        self._param_syms.append(s)
        return s

    @property
    def p(self) -> ca.SX:
        return _column(self._param_syms)

    def param_symbol(self, name: str) -> ca.SX:
        return self._param_syms[self.param_names.index(name)]

    def resolved_params(self, overrides: Mapping[str, Number] | None = None) -> dict[str, float]:
        """Return the defaults merged with ``overrides``; an unknown name is a ModelError."""
        values = dict(self.param_defaults)
        for k, v in (overrides or {}).items():
            if k not in values:
                known = ", ".join(self.param_names) or "(none)"
                raise ModelError(f"unknown parameter {k!r}; the model's parameters are: {known}")
            values[k] = float(v)
        return values

    def _substitute(self, expr: ca.SX, values: Mapping[str, float]) -> ca.SX:
        if not self._param_syms:
            return expr
        pv = ca.DM([values[n] for n in self.param_names])
        return ca.substitute(_as_sx(expr), self.p, pv)

    def add_constraint(
        self,
        expr: ca.SX,
        lo: Number = -math.inf,
        hi: Number = math.inf,
        modes: Iterable[str] | None = None,
        label: str = "",
    ) -> None:
        """Add a model path constraint ``lo <= expr <= hi``, optionally only in ``modes``."""
        self.constraints.append(
            PathConstraint(_as_sx(expr), float(lo), float(hi), tuple(modes) if modes else None, label)
        )


class HybridModel(_Symbols):
    """Named states and inputs with bounds, parameters, modes, guards φ and transitions."""

    kind = "hybrid"

    def __init__(self, name: str = "model"):
        super().__init__(name)
        self.state_names: list[str] = []
        self.input_names: list[str] = []
        self.state_bounds: dict[str, Bounds] = {}
        self.input_bounds: dict[str, Bounds] = {}
        self._state_syms: list[ca.SX] = []
        self._input_syms: list[ca.SX] = []
        self.modes: dict[str, Mode] = {}
        self.guards: dict[str, ca.SX] = {}
        self.transitions: dict[tuple[str, str], Transition] = {}
        self._functions: dict[tuple, ca.Function] = {}

    # -- declaration -------------------------------------------------------------------------
    def state(self, name: str, bounds: Sequence[Number | None] | None = None) -> ca.SX:
        """Declare a state with optional ``(lo, hi)`` bounds; return its symbol."""
        return self._declare(name, bounds, self.state_names, self._state_syms, self.state_bounds)

    def input(self, name: str, bounds: Sequence[Number | None] | None = None) -> ca.SX:
        """Declare an input with optional ``(lo, hi)`` bounds; return its symbol."""
        return self._declare(name, bounds, self.input_names, self._input_syms, self.input_bounds)

    @property
    def x(self) -> ca.SX:
        return _column(self._state_syms)

    @property
    def u(self) -> ca.SX:
        return _column(self._input_syms)

    @property
    def nx(self) -> int:
        return len(self.state_names)

    @property
    def nu(self) -> int:
        return len(self.input_names)

    def symbols(self) -> dict[str, ca.SX | float]:
        """Return name -> symbol for states, inputs, ``t`` and parameters (numbers once bound)."""
        table: dict[str, ca.SX | float] = {}
        table.update(zip(self.state_names, self._state_syms))
        table.update(zip(self.input_names, self._input_syms))
        if self.param_values is not None:
            table.update(self.param_values)
        else:
            table.update(zip(self.param_names, self._param_syms))
        table["t"] = self.t
        return table

    def add_guard(self, name: str, phi: ca.SX) -> None:
        """Add a guard function φ(x); a mode's contact set holds it at zero."""
        phi = _as_sx(phi)
        self._check_depends(phi, allowed=set(self._state_syms) | set(self._param_syms),
                            what=f"guard {name!r}", allowed_text="states and parameters")
        if name in self.guards:
            raise ModelError(f"guard {name!r} declared twice")
        self.guards[name] = phi

    def add_mode(
        self,
        name: str,
        dynamics: Mapping[str, Any] | ca.SX | Sequence[Any],
        contact: Iterable[str] = (),
    ) -> None:
        """Add a mode with ``x' = dynamics`` (a full vector, or a mapping state -> expression)."""
        if name in self.modes:
            raise ModelError(f"mode {name!r} declared twice")
        if isinstance(dynamics, Mapping):
            missing = [s for s in self.state_names if s not in dynamics]
            extra = [k for k in dynamics if k not in self.state_names]
            if missing:
                raise ModelError(f"mode {name!r}: dynamics missing for state(s) {', '.join(missing)}")
            if extra:
                raise ModelError(f"mode {name!r}: dynamics given for unknown state(s) {', '.join(extra)}")
            rhs = ca.vertcat(*[_as_sx(dynamics[s]) for s in self.state_names])
        elif isinstance(dynamics, ca.SX):
            rhs = dynamics
        else:
            rhs = ca.vertcat(*[_as_sx(d) for d in dynamics])
        if rhs.shape != (self.nx, 1):
            raise ModelError(f"mode {name!r}: dynamics has shape {rhs.shape}, expected ({self.nx}, 1)")
        contact = tuple(contact)
        for c in contact:
            if c not in self.guards:
                raise ModelError(f"mode {name!r}: contact guard {c!r} is not declared")
        self._check_depends(
            rhs, allowed=set(self._state_syms) | set(self._input_syms) | set(self._param_syms),
            what=f"dynamics of mode {name!r}", allowed_text="states, inputs and parameters")
        self.modes[name] = Mode(name, rhs, contact)

    def add_transition(
        self,
        source: str,
        target: str,
        guard: str | None = None,
        jump: Mapping[str, Any] | None = None,
    ) -> None:
        """Add ``source -> target``; the jump maps named states, the others carry over."""
        for m in (source, target):
            if m not in self.modes:
                raise ModelError(f"transition {source}->{target}: unknown mode {m!r}")
        if guard is not None and guard not in self.guards:
            raise ModelError(f"transition {source}->{target}: unknown guard {guard!r}")
        if (source, target) in self.transitions:
            raise ModelError(f"transition {source}->{target} declared twice")
        jump = dict(jump or {})
        for k in jump:
            if k not in self.state_names:
                raise ModelError(f"transition {source}->{target}: jump of unknown state {k!r}")
        post = ca.vertcat(*[_as_sx(jump.get(s, sym)) for s, sym in zip(self.state_names, self._state_syms)])
        self._check_depends(post, allowed=set(self._state_syms) | set(self._param_syms),
                            what=f"jump map {source}->{target}", allowed_text="states and parameters")
        self.transitions[(source, target)] = Transition(source, target, guard, post)

    def _check_depends(self, expr: ca.SX, allowed: set, what: str, allowed_text: str) -> None:
        allowed_ids = {s.element_hash() for s in allowed}
        bad = [s.name() for s in ca.symvar(expr) if s.element_hash() not in allowed_ids]
        if bad:
            raise ModelError(f"{what} may depend on {allowed_text} only, found {', '.join(bad)}")

    # -- binding -----------------------------------------------------------------------------
    def bind(self, overrides: Mapping[str, Number] | None = None) -> HybridModel:
        """Return a copy with parameters replaced by numbers (defaults merged with overrides)."""
        values = self.resolved_params(overrides)
        out = HybridModel(self.name)
        out.__dict__.update({k: v for k, v in self.__dict__.items() if k != "_functions"})
        out._functions = {}
        out.param_values = values
        sub = lambda e: self._substitute(e, values)  # noqa: E731
        out.modes = {k: Mode(m.name, sub(m.rhs), m.contact) for k, m in self.modes.items()}
        out.guards = {k: sub(g) for k, g in self.guards.items()}
        out.transitions = {
            k: Transition(t.source, t.target, t.guard, sub(t.jump)) for k, t in self.transitions.items()
        }
        out.constraints = [
            PathConstraint(sub(c.expr), c.lo, c.hi, c.modes, c.label) for c in self.constraints
        ]
        return out

    def _require_bound(self) -> None:
        if self.param_values is None and self.param_names:
            raise ModelError("call bind() before asking for numeric functions")

    # -- functions (bound models) ------------------------------------------------------------
    def dynamics_function(self, mode: str) -> ca.Function:
        """Return ``f_mode(x, u) -> x'`` as one CasADi Function."""
        self._require_bound()
        key = ("f", mode)
        if key not in self._functions:
            self._functions[key] = ca.Function(
                f"f_{mode}", [self.x, self.u], [self.modes[mode].rhs], ["x", "u"], ["xdot"]
            )
        return self._functions[key]

    def guard_function(self, guard: str) -> ca.Function:
        """Return ``phi(x) -> scalar`` for a named guard."""
        self._require_bound()
        key = ("phi", guard)
        if key not in self._functions:
            self._functions[key] = ca.Function(f"phi_{guard}", [self.x], [self.guards[guard]], ["x"], ["phi"])
        return self._functions[key]

    def jump_function(self, source: str, target: str) -> ca.Function:
        """Return ``g(x⁻) -> x⁺`` for the transition ``source -> target``."""
        self._require_bound()
        key = ("g", source, target)
        if key not in self._functions:
            tr = self.transitions[(source, target)]
            self._functions[key] = ca.Function(f"g_{source}_{target}", [self.x], [tr.jump], ["x"], ["xplus"])
        return self._functions[key]

    def mapped(self, fn: ca.Function, n: int) -> ca.Function:
        """Return ``fn.map(n)``, built once per function and count."""
        key = ("map", fn.name(), n)
        if key not in self._functions:
            self._functions[key] = fn.map(n)
        return self._functions[key]

    def constraints_for(self, mode: str) -> list[PathConstraint]:
        """Return the model's path constraints that apply in ``mode``."""
        return [c for c in self.constraints if c.modes is None or mode in c.modes]


@dataclass
class Contact:
    """One contact: signed distance φ(q) ≥ 0, optional tangent coordinate and friction coefficient."""

    name: str
    distance: ca.SX
    tangent: ca.SX | None = None
    friction: ca.SX | float | None = None


class ContactModel(_Symbols):
    """Coordinates q, velocities v (= q'), inputs, mass matrix M(q), forces(q, v, u), contacts."""

    kind = "contact"

    def __init__(self, name: str = "model"):
        super().__init__(name)
        self.coordinate_names: list[str] = []
        self.velocity_names: list[str] = []
        self.input_names: list[str] = []
        self.state_bounds: dict[str, Bounds] = {}
        self.input_bounds: dict[str, Bounds] = {}
        self._q: list[ca.SX] = []
        self._v: list[ca.SX] = []
        self._u: list[ca.SX] = []
        self.mass: ca.SX | None = None
        self.forces: ca.SX | None = None
        self.contacts: dict[str, Contact] = {}

    def coordinate(self, name: str, bounds: Sequence[Number | None] | None = None) -> ca.SX:
        """Declare a generalized coordinate; return its symbol."""
        return self._declare(name, bounds, self.coordinate_names, self._q, self.state_bounds)

    def velocity(self, name: str, bounds: Sequence[Number | None] | None = None) -> ca.SX:
        """Declare a generalized velocity (the derivative of the coordinate of the same rank)."""
        return self._declare(name, bounds, self.velocity_names, self._v, self.state_bounds)

    def input(self, name: str, bounds: Sequence[Number | None] | None = None) -> ca.SX:
        """Declare an input; return its symbol."""
        return self._declare(name, bounds, self.input_names, self._u, self.input_bounds)

    @property
    def q(self) -> ca.SX:
        return _column(self._q)

    @property
    def v(self) -> ca.SX:
        return _column(self._v)

    @property
    def u(self) -> ca.SX:
        return _column(self._u)

    @property
    def state_names(self) -> list[str]:
        return self.coordinate_names + self.velocity_names

    @property
    def x(self) -> ca.SX:
        return ca.vertcat(self.q, self.v)

    @property
    def nq(self) -> int:
        return len(self.coordinate_names)

    @property
    def nu(self) -> int:
        return len(self.input_names)

    def symbols(self) -> dict[str, ca.SX | float]:
        table: dict[str, ca.SX | float] = {}
        table.update(zip(self.coordinate_names, self._q))
        table.update(zip(self.velocity_names, self._v))
        table.update(zip(self.input_names, self._u))
        if self.param_values is not None:
            table.update(self.param_values)
        else:
            table.update(zip(self.param_names, self._param_syms))
        table["t"] = self.t
        return table

    def set_mass(self, mass: ca.SX | Sequence[Sequence[Any]]) -> None:
        """Set the mass matrix M(q) (nq × nq, symmetric positive definite)."""
        if not isinstance(mass, ca.SX):
            mass = ca.vertcat(*[ca.horzcat(*[_as_sx(e) for e in row]) for row in mass])
        if mass.shape != (self.nq, self.nq):
            raise ModelError(f"mass matrix has shape {mass.shape}, expected ({self.nq}, {self.nq})")
        self.mass = mass

    def set_forces(self, forces: Mapping[str, Any] | ca.SX | Sequence[Any]) -> None:
        """Set the non-contact generalized forces (mapping velocity name -> expression, or a vector)."""
        if isinstance(forces, Mapping):
            extra = [k for k in forces if k not in self.velocity_names]
            if extra:
                raise ModelError(f"forces given for unknown velocity(ies) {', '.join(extra)}")
            forces = ca.vertcat(*[_as_sx(forces.get(n, 0.0)) for n in self.velocity_names])
        elif not isinstance(forces, ca.SX):
            forces = ca.vertcat(*[_as_sx(f) for f in forces])
        if forces.shape != (self.nq, 1):
            raise ModelError(f"forces have shape {forces.shape}, expected ({self.nq}, 1)")
        self.forces = forces

    def add_contact(
        self,
        name: str,
        distance: ca.SX,
        tangent: ca.SX | None = None,
        friction: ca.SX | float | None = None,
    ) -> None:
        """Add a contact with signed distance φ(q) ≥ 0 and optional Coulomb friction."""
        if name in self.contacts:
            raise ModelError(f"contact {name!r} declared twice")
        if friction is not None and not isinstance(friction, ca.SX) and float(friction) < 0:
            raise ModelError(f"contact {name!r}: friction coefficient must be >= 0, found {friction}")
        self.contacts[name] = Contact(name, _as_sx(distance),
                                      None if tangent is None else _as_sx(tangent), friction)

    def bind(self, overrides: Mapping[str, Number] | None = None) -> ContactModel:
        """Return a copy with parameters replaced by numbers."""
        values = self.resolved_params(overrides)
        out = ContactModel(self.name)
        out.__dict__.update(self.__dict__)
        out.param_values = values
        sub = lambda e: None if e is None else self._substitute(e, values)  # noqa: E731
        out.mass = sub(self.mass)
        out.forces = sub(self.forces)
        out.contacts = {}
        for k, c in self.contacts.items():
            mu = c.friction
            if mu is not None:
                mu = float(ca.evalf(sub(_as_sx(mu))))
                if mu < 0:
                    raise ModelError(f"contact {k!r}: friction coefficient must be >= 0, found {mu}")
            out.contacts[k] = Contact(c.name, sub(c.distance), sub(c.tangent), mu)
        out.constraints = [
            PathConstraint(sub(c.expr), c.lo, c.hi, c.modes, c.label) for c in self.constraints
        ]
        return out


@dataclass
class DrawingBody:
    """A point body drawn as a disc at ``(x, z)`` given by state names."""

    name: str
    x: str
    z: str
    radius: float = 0.05
    color: str = "C0"


@dataclass
class Drawing:
    """How to draw a planar model: bodies (discs), links between them, and the ground height."""

    bodies: list[DrawingBody] = field(default_factory=list)
    links: list[tuple[str, str]] = field(default_factory=list)
    ground: float | None = 0.0
