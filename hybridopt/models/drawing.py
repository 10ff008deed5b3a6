"""How a planar model is drawn: point bodies, links between them, the ground line.

A body sits at two state names, or at two expressions of the states (``x_expr``, ``z_expr``,
symbolic until the model is bound), so models in angle coordinates can be drawn too.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np


@dataclass
class DrawingBody:
    """A point body drawn as a disc at ``(x, z)``: state names, or expressions of the states."""

    name: str
    x: str | None
    z: str | None
    radius: float = 0.05
    color: str = "C0"
    x_expr: Any = None  # ca.SX of the states (and params until bound)
    z_expr: Any = None


@dataclass
class Drawing:
    """How to draw a planar model: bodies (discs), links between them, and the ground height."""

    bodies: list[DrawingBody] = field(default_factory=list)
    links: list[tuple[str, str]] = field(default_factory=list)
    ground: float | None = 0.0
    _fn: Any = None  # x -> every body's (x, z), built by :meth:`bound`

    def bound(self, state: ca.SX, substitute) -> Drawing:
        """Return a copy whose expression bodies are evaluated by one Function of the state."""
        out = Drawing(list(self.bodies), list(self.links), self.ground)
        if any(b.x_expr is not None for b in self.bodies):
            names = [state[i].name() for i in range(state.numel())]
            coords = []
            for b in self.bodies:
                if b.x_expr is not None:
                    coords += [substitute(b.x_expr), substitute(b.z_expr)]
                else:
                    coords += [state[names.index(b.x)], state[names.index(b.z)]]
            out._fn = ca.Function("drawing", [state], [ca.vertcat(*coords)])
        return out

    def positions(self, state_names: list[str], X: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Return each body's x and z over the columns of a state matrix X (nx × K)."""
        X = np.asarray(X, float).reshape(len(state_names), -1)
        if self._fn is not None:
            P = np.asarray(self._fn.map(X.shape[1])(X), float)
            return {b.name: (P[2 * i], P[2 * i + 1]) for i, b in enumerate(self.bodies)}
        idx = {n: i for i, n in enumerate(state_names)}
        return {b.name: (X[idx[b.x]], X[idx[b.z]]) for b in self.bodies}
