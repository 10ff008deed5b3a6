"""Symbolic models: :class:`HybridModel` (modes, guards, jumps) and :class:`ContactModel`.

A model knows physics and nothing of knots. Both kinds are built the same way from a Python
module in ``problems/`` (a ``build()`` function returning the model) and from an inline YAML
model, so either source gives the same object.

Parameters stay symbolic until :meth:`bind` substitutes numbers (defaults merged with the
problem file's ``params``); everything downstream works on a bound model.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca

from hybridopt.models.symbols import Bounds, ModelError, Number, PathConstraint, _as_sx, _column, _Symbols


@dataclass
class Mode:
    """One continuous mode: ``x' = f(x, u)`` with the guards held at zero (its contact set).

    ``domain`` names the guards kept φ ≥ 0 in the mode; None means the guards of the
    transitions that leave it (see :meth:`HybridModel.domain_of`).

    Mechanical models (``hybridopt.models.mechanical_modes``) also give: ``outputs``, the mode's
    value of each named output (contact forces λ, functions of x and u); ``entry``, functions of
    x held at zero at the first point of a phase that starts the sequence (the contact holds
    at position and velocity level; every transition into the mode establishes them);
    ``held``, the contact points' distances (0) and tangents (constant) whose drift is measured.
    """

    name: str
    rhs: ca.SX
    contact: tuple[str, ...] = ()
    domain: tuple[str, ...] | None = None
    outputs: dict[str, ca.SX] = field(default_factory=dict)
    entry: ca.SX | None = None
    held_distances: ca.SX | None = None
    held_tangents: ca.SX | None = None


@dataclass
class Transition:
    """A switch ``source -> target``: optional guard φ(x⁻) = 0, jump map x⁺ = g(x⁻).

    ``checks`` (functions of x⁻ with bounds ``checks_lo`` ≤ · ≤ ``checks_hi``, e.g. an impact's
    normal impulse ≥ 0) are imposed at the switch; ``outputs`` (e.g. impulses) are reported.
    """

    source: str
    target: str
    guard: str | None
    jump: ca.SX
    checks: ca.SX | None = None
    checks_lo: tuple[float, ...] = ()
    checks_hi: tuple[float, ...] = ()
    check_labels: tuple[str, ...] = ()
    outputs: dict[str, ca.SX] = field(default_factory=dict)
    #: which of the target mode's entry holds the switch establishes: "all" (position and
    #: velocity: an impact through its contacts' distance) or "velocity" (an impact with a
    #: guard of its own leaves the position to the guard)
    holds: str = "all"
    #: outputs that must be ≥ 0 (an impact's normal impulses), checked on the solution
    nonnegative: tuple[str, ...] = ()
    #: functions of (x⁺, u⁺) held ≥ 0 at the first point of the phase the switch enters, e.g. a
    #: released contact's normal acceleration in the new mode, φ̈ = ∂(∇φ·f⁺)/∂x · f⁺ ≥ 0 (φ = 0 and
    #: φ̇ = 0 there: a contact that would accelerate into the ground cannot be released)
    leaving: ca.SX | None = None
    leaving_labels: tuple[str, ...] = ()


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
        #: named outputs (e.g. ``foot.normal``): a placeholder symbol each, replaced in every
        #: mode by that mode's expression (see :meth:`in_mode`)
        self.outputs: dict[str, ca.SX] = {}
        #: checks of a start point's states (nx × points) returning a message or None
        self.guess_checks: list = []
        self.defs: dict[str, ca.SX] = {}  # named intermediate expressions (inline ``defs:``)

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
        table.update(self.outputs)
        table.update(self.defs)
        table["t"] = self.t
        return table

    def in_mode(self, expr: ca.SX, mode: str) -> ca.SX:
        """Return ``expr`` with every output placeholder replaced by its value in ``mode``."""
        if not self.outputs or not ca.depends_on(expr, ca.vertcat(*self.outputs.values())):
            return expr
        values = self.modes[mode].outputs
        names = list(self.outputs)
        return ca.substitute(expr, ca.vertcat(*[self.outputs[n] for n in names]),
                             ca.vertcat(*[_as_sx(values.get(n, 0.0)) for n in names]))

    def output_function(self, mode: str) -> ca.Function | None:
        """Return ``y(x, u)`` stacking the mode's outputs in the order of :attr:`outputs` (None if none)."""
        if not self.outputs:
            return None
        key = ("y", mode)
        if key not in self._functions:
            values = self.modes[mode].outputs
            self._functions[key] = ca.Function(
                f"y_{mode}", [self.x, self.u], [ca.vertcat(*[_as_sx(values.get(n, 0.0))
                                                             for n in self.outputs])])
        return self._functions[key]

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
        domain: Iterable[str] | None = None,
    ) -> None:
        """Add a mode with ``x' = dynamics`` (a full vector, or a mapping state -> expression).

        ``domain`` (guard names) replaces the default domain, the guards of the transitions
        leaving the mode.
        """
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
        if domain is not None:
            domain = tuple(domain)
            for c in domain:
                if c not in self.guards:
                    raise ModelError(f"mode {name!r}: domain guard {c!r} is not declared")
        self._check_depends(
            rhs, allowed=set(self._state_syms) | set(self._input_syms) | set(self._param_syms),
            what=f"dynamics of mode {name!r}", allowed_text="states, inputs and parameters")
        self.modes[name] = Mode(name, rhs, contact, domain)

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

    def domain_of(self, mode: str) -> tuple[str, ...]:
        """Return the guards kept φ ≥ 0 in ``mode``: its ``domain``, else the guards of the
        transitions leaving it; guards of its contact set (held at zero) are left out."""
        m = self.modes[mode]
        if m.domain is not None:
            names = m.domain
        else:
            names = tuple(dict.fromkeys(t.guard for (a, _), t in self.transitions.items()
                                        if a == mode and t.guard is not None))
        return tuple(g for g in names if g not in m.contact)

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
        out.modes = {k: replace(m, rhs=sub(m.rhs)) for k, m in self.modes.items()}
        out.defs = {k: sub(d) for k, d in self.defs.items()}
        if self.drawing is not None:
            out.drawing = self.drawing.bound(self.x, sub)
        out.guards = {k: sub(g) for k, g in self.guards.items()}
        out.transitions = {
            k: replace(t, jump=sub(t.jump)) for k, t in self.transitions.items()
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

    def constraints_for(self, mode: str, also: Sequence[PathConstraint] = ()) -> list[PathConstraint]:
        """Return the path constraints that apply in ``mode``: the model's, then those of ``also``
        (named outputs replaced by their values in ``mode``)."""
        return [replace(c, expr=self.in_mode(c.expr, mode)) for c in [*self.constraints, *also]
                if c.modes is None or mode in c.modes]


