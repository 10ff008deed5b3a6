"""``--vary``: the axes of a sweep and the grid of points they span.

``--vary PATH=LO:HI:N`` is N evenly spaced numbers from LO to HI; ``--vary PATH=v1,v2,v3`` lists the
values (read as YAML). ``--vary P1,P2=...`` sets several fields to the same value (the hopper's
body and foot end points: ``final.xb,final.xf=1:2:5``). Points are numbered in grid order, the
first axis slowest; a continuation walks them in snake order, so each point neighbours the last.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hybridopt.study.overrides import FieldPath, Override, OverrideError, parse_path, parse_value

MAX_POINTS = 100_000


@dataclass(frozen=True)
class Axis:
    """One varied quantity: the field path(s) it sets and its values."""

    name: str  # the argument's left-hand side, as given: "params.k" or "final.xb,final.xf"
    paths: tuple[FieldPath, ...]
    values: tuple[Any, ...]
    argument: str  # "--vary params.k=1:2:3"


@dataclass(frozen=True)
class Point:
    """One point of the grid: its number, its grid coordinates and the value on every axis."""

    index: int
    coords: tuple[int, ...]
    values: tuple[Any, ...]

    def overrides(self, axes: list[Axis]) -> list[Override]:
        """Return the overrides that make this point's problem from the file."""
        return [Override(path, v, f"{axis.argument} (value {v!r})")
                for axis, v in zip(axes, self.values) for path in axis.paths]

    def label(self, axes: list[Axis]) -> dict[str, Any]:
        return {axis.name: v for axis, v in zip(axes, self.values)}


def _number(text: str, what: str, origin: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise OverrideError(f"{origin}: expected LO:HI:N with numbers, found {what} {text!r}") from None
    if not math.isfinite(value):
        raise OverrideError(f"{origin}: expected a finite {what}, found {text!r}")
    return value


def _is_int(text: str) -> bool:
    try:
        int(text)
    except ValueError:
        return False
    return True


def parse_vary(text: str) -> Axis:
    """Return the axis of one ``--vary PATH=LO:HI:N`` or ``--vary PATH=v1,v2,...`` argument."""
    origin = f"--vary {text}"
    left, sep, right = text.partition("=")
    if not sep or not right.strip():
        raise OverrideError(f"{origin}: expected PATH=LO:HI:N or PATH=v1,v2,... (e.g. "
                            "params.k=1000:4000:4), found no values after '='")
    paths = tuple(parse_path(p, origin) for p in left.split(","))
    if len(set(paths)) != len(paths):
        raise OverrideError(f"{origin}: a field appears twice before '='")
    right = right.strip()
    if ":" in right and not right.startswith(("[", "{")):
        parts = right.split(":")
        if len(parts) != 3:
            raise OverrideError(f"{origin}: expected LO:HI:N (three parts), found {len(parts)} part(s)")
        lo = _number(parts[0], "LO", origin)
        hi = _number(parts[1], "HI", origin)
        try:
            n = int(parts[2])
        except ValueError:
            raise OverrideError(f"{origin}: expected N, the number of points, as a whole number, "
                                f"found {parts[2]!r}") from None
        if n < 1:
            raise OverrideError(f"{origin}: expected N >= 1 points, found {n}")
        if n == 1 and lo != hi:
            raise OverrideError(f"{origin}: one point cannot span LO = {lo:g} to HI = {hi:g}; "
                                "use N >= 2 or LO = HI")
        values = tuple(float(v) for v in np.linspace(lo, hi, n))
        whole = all(_is_int(t) for t in parts[:2]) and (n == 1 or (int(hi) - int(lo)) % (n - 1) == 0)
        if whole:  # 10:40:4 is 10, 20, 30, 40 for a knot count, not 10.0, ...
            values = tuple(int(round(v)) for v in values)
    else:
        values = tuple(parse_value(v, origin) for v in right.split(","))
    if len(set(map(repr, values))) != len(values):
        raise OverrideError(f"{origin}: a value appears twice")
    return Axis(left.strip(), paths, values, origin)


def check_axes(axes: list[Axis], sets: list[Override]) -> None:
    """Refuse axes that set the same field twice, or a field a ``--set`` also sets."""
    seen: dict[FieldPath, str] = {s.path: s.origin for s in sets}
    for axis in axes:
        for p in axis.paths:
            if p in seen:
                raise OverrideError(f"{axis.argument}: the field is also set by {seen[p]}")
            seen[p] = axis.argument
    total = math.prod(len(a.values) for a in axes)
    if total > MAX_POINTS:
        raise OverrideError(f"the grid has {total} points; at most {MAX_POINTS} in one sweep")


def grid(axes: list[Axis]) -> list[Point]:
    """Return every point of the grid, the first axis slowest."""
    shape = [range(len(a.values)) for a in axes]
    return [Point(i, c, tuple(a.values[j] for a, j in zip(axes, c)))
            for i, c in enumerate(itertools.product(*shape))]


def snake(points: list[Point], axes: list[Axis]) -> list[Point]:
    """Return the points in boustrophedon order: every step changes one coordinate by one."""
    dims = [len(a.values) for a in axes]
    by_coords = {p.coords: p for p in points}

    def walk(depth: int) -> list[tuple[int, ...]]:
        if depth == len(dims):
            return [()]
        inner = walk(depth + 1)
        out = []
        for j in range(dims[depth]):
            out += [(j, *tail) for tail in (inner if j % 2 == 0 else inner[::-1])]
        return out

    return [by_coords[c] for c in walk(0)]


def probe_points(points: list[Point], axes: list[Axis]) -> list[Point]:
    """Return points that together take every axis through every value (to check before a sweep)."""
    chosen: dict[int, Point] = {}
    for k, axis in enumerate(axes):
        for j in range(len(axis.values)):
            coords = tuple(j if i == k else 0 for i in range(len(axes)))
            p = next(q for q in points if q.coords == coords)
            chosen.setdefault(p.index, p)
    return [chosen[i] for i in sorted(chosen)]
