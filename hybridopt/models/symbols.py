"""What every model shares: named symbols, parameters and their binding, path constraints."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from hybridopt.errors import ModelError
from hybridopt.models.drawing import Drawing

Bounds = tuple[float, float]
Number = float | int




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
        self.param_exprs: dict[str, ca.SX] = {}  # derived params: expressions of earlier params
        self.t = ca.SX.sym("t")
        self.constraints: list[PathConstraint] = []
        self.drawing: Drawing | None = None
        #: unit quaternions among the states (group -> (w, x, y, z) state names), for LQR on
        #: reduced Jacobians and attitude errors in tracking
        self.quaternions: dict[str, tuple[str, str, str, str]] = {}
        #: the states that are a body's world position, for tracking's position error
        self.position: tuple[str, ...] = ()
        self.plot_groups: dict[str, tuple[str, ...]] = {}  # panel title -> names; see set_plot_groups
        self._taken: set[str] = {"t", "T", "pi"}

    def add_quaternion(self, group: str, components: Sequence[str]) -> None:
        """Declare that four states (w, x, y, z) form the unit quaternion ``group``."""
        comps = tuple(components)
        if len(comps) != 4:
            raise ModelError(f"quaternion {group!r}: expected 4 state names (w, x, y, z), found {len(comps)}")
        unknown = [c for c in comps if c not in self.state_names]
        if unknown:
            raise ModelError(f"quaternion {group!r}: unknown state(s) {', '.join(unknown)}")
        taken = {c for g in self.quaternions.values() for c in g}
        if taken & set(comps) or len(set(comps)) != 4:
            raise ModelError(f"quaternion {group!r}: a state belongs to two quaternions")
        self.quaternions[group] = comps  # type: ignore[assignment]

    def set_position(self, names: Sequence[str]) -> None:
        """Declare the states that hold a body's world position (for tracking errors in metres)."""
        unknown = [n for n in names if n not in self.state_names]
        if unknown:
            raise ModelError(f"position: unknown state(s) {', '.join(unknown)}")
        self.position = tuple(names)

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

    def param(self, name: str, default: Number, expr: ca.SX | None = None) -> ca.SX:
        """Declare a parameter with a default value; return its symbol. With ``expr`` (an
        expression of earlier parameters) it is derived: evaluated again when binding."""
        self._claim(name)
        if expr is not None:
            self.param_exprs[name] = _as_sx(expr)
        s = ca.SX.sym(name)
        self.param_names.append(name)
        self.param_defaults[name] = float(default)
        self._param_syms.append(s)
        return s

    @property
    def p(self) -> ca.SX:
        return _column(self._param_syms)

    def param_symbol(self, name: str) -> ca.SX:
        """Return the symbol of parameter ``name`` (for expressions of parameters)."""
        return self._param_syms[self.param_names.index(name)]

    def path_function(self, cons: Sequence[PathConstraint]) -> tuple[ca.Function, np.ndarray, np.ndarray]:
        """Return c(x, u, t) stacking the expressions of ``cons``, and their lower and upper bounds."""
        fn = ca.Function("c", [self.x, self.u, self.t], [ca.vertcat(*[c.expr for c in cons])])
        return fn, np.array([c.lo for c in cons]), np.array([c.hi for c in cons])

    def resolved_params(self, overrides: Mapping[str, Number] | None = None) -> dict[str, float]:
        """Return the defaults merged with ``overrides``; an unknown name is a ModelError."""
        values = dict(self.param_defaults)
        for k, v in (overrides or {}).items():
            if k not in values:
                known = ", ".join(self.param_names) or "(none)"
                raise ModelError(f"unknown parameter {k!r}; the model's parameters are: {known}")
            values[k] = float(v)
        # derived params, in order, from the values above (an override of one replaces it)
        for k, expr in self.param_exprs.items():
            if k in (overrides or {}):
                continue
            earlier = [n for n in self.param_names if n != k]
            f = ca.Function("p", [_column([self.param_symbol(n) for n in earlier])], [expr])
            values[k] = float(f(ca.DM([values[n] for n in earlier])))
        return values

    def _substitute(self, expr: ca.SX, values: Mapping[str, float]) -> ca.SX:
        if not self._param_syms:
            return expr
        pv = ca.DM([values[n] for n in self.param_names])
        return ca.substitute(_as_sx(expr), self.p, pv)

    def plottable_names(self) -> list[str]:
        """Return the names a plot panel may show: states and inputs."""
        return [*self.state_names, *self.input_names]

    def set_plot_groups(self, groups: Mapping[str, Sequence[str]]) -> None:
        """Declare how plots group names into panels: title -> names (each name in one panel).

        Names left out are grouped by the plots' defaults (positions, velocities, angles, ...).
        """
        if not isinstance(groups, Mapping):
            raise ModelError(f"plot groups must be a mapping title -> names, found {type(groups).__name__}")
        known = self.plottable_names()
        seen: dict[str, str] = {}
        out: dict[str, tuple[str, ...]] = {}
        for title, names in groups.items():
            if not isinstance(title, str) or not title.strip():
                raise ModelError(f"plot group title must be a non-empty string, found {title!r}")
            if isinstance(names, str) or not isinstance(names, Sequence) or not names:
                raise ModelError(f"plot group {title!r}: expected a non-empty list of names, found {names!r}")
            for n in names:
                if n not in known:
                    raise ModelError(f"plot group {title!r}: unknown name {n!r}; "
                                     f"the model's names are: {', '.join(known)}")
                if n in seen:
                    raise ModelError(f"plot group {title!r}: {n!r} is already in group {seen[n]!r}")
                seen[n] = title
            out[title] = tuple(names)
        self.plot_groups = out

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




class _MechanicalSymbols(_Symbols):
    """Coordinates q, their velocities v (= q̇, same order) and inputs: what the contact and the
    mechanical model kinds declare alike."""

    def __init__(self, name: str):
        super().__init__(name)
        self.coordinate_names: list[str] = []
        self.velocity_names: list[str] = []
        self.input_names: list[str] = []
        self.state_bounds: dict[str, Bounds] = {}
        self.input_bounds: dict[str, Bounds] = {}
        self._q: list[ca.SX] = []
        self._v: list[ca.SX] = []
        self._u: list[ca.SX] = []

    def coordinate(self, name: str, bounds: Sequence[Number | None] | None = None) -> ca.SX:
        """Declare a generalized coordinate with optional ``(lo, hi)`` bounds; return its symbol."""
        return self._declare(name, bounds, self.coordinate_names, self._q, self.state_bounds)

    def velocity(self, name: str, bounds: Sequence[Number | None] | None = None) -> ca.SX:
        """Declare the velocity of the coordinate of the same rank; return its symbol."""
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
    def x(self) -> ca.SX:
        return ca.vertcat(self.q, self.v)

    @property
    def nq(self) -> int:
        return len(self.coordinate_names)

    @property
    def nu(self) -> int:
        return len(self.input_names)

    @property
    def state_names(self) -> list[str]:
        return self.coordinate_names + self.velocity_names

    def _named_expressions(self) -> dict[str, ca.SX]:
        """Further names for expressions (a mechanical model's defs); none by default."""
        return {}

    def symbols(self) -> dict[str, ca.SX | float]:
        """Return name -> symbol for coordinates, velocities, inputs, params (numbers once bound),
        named expressions, and t."""
        table: dict[str, ca.SX | float] = {}
        table.update(zip(self.coordinate_names, self._q))
        table.update(zip(self.velocity_names, self._v))
        table.update(zip(self.input_names, self._u))
        if self.param_values is not None:
            table.update(self.param_values)
        else:
            table.update(zip(self.param_names, self._param_syms))
        table.update(self._named_expressions())
        table["t"] = self.t
        return table
