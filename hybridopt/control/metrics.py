"""Tracking error metrics for any model: per state (reduced error), position and attitude when declared."""

from __future__ import annotations

from typing import Any

import numpy as np

from hybridopt.control import quaternion as qt
from hybridopt.control.lqr import StateLayout


def state_errors(layout: StateLayout, X: np.ndarray, Xref: np.ndarray) -> np.ndarray:
    """Return Δx̃ (n, nr) row by row: x − x̄, and the 3-parameter attitude error per quaternion."""
    return np.array([layout.error(x, r) for x, r in zip(X, Xref)]).reshape(len(X), layout.nr)


def per_state(layout: StateLayout, E: np.ndarray) -> dict[str, dict[str, float]]:
    """Return {"final": {name: |Δx̃|}, "peak": {name: max |Δx̃|}} over the rows of E."""
    if len(E) == 0:
        return {"final": {}, "peak": {}}
    A = np.abs(E)
    return {"final": {n: float(A[-1, j]) for j, n in enumerate(layout.reduced_names)},
            "peak": {n: float(np.nanmax(A[:, j])) for j, n in enumerate(layout.reduced_names)}}


def position_error(X: np.ndarray, Xref: np.ndarray, position: list[int]) -> np.ndarray | None:
    """Return |r − r̄| over the rows, or None when the model declares no position states."""
    if not position:
        return None
    return np.linalg.norm(X[:, position] - Xref[:, position], axis=1)


def attitude_error_deg(layout: StateLayout, X: np.ndarray, Xref: np.ndarray) -> np.ndarray | None:
    """Return the largest quaternion rotation angle [deg] over the rows, or None without quaternions."""
    if not layout.quaternions:
        return None
    att = np.zeros(len(X))
    for g in layout.quaternions:
        idx = layout.quaternion_indices(g)
        ang = [qt.angle(x[idx], r[idx]) for x, r in zip(X, Xref)]
        att = np.maximum(att, np.degrees(ang))
    return att


def geometric(layout: StateLayout, X: np.ndarray, Xref: np.ndarray, position: list[int]) -> dict[str, Any]:
    """Return start/final/peak position and attitude errors, only for what the model declares."""
    out: dict[str, Any] = {}
    pos = position_error(X, Xref, position)
    if pos is not None and len(pos):
        out.update(initial_position_error=float(pos[0]), final_position_error=float(pos[-1]),
                   peak_position_error=float(np.nanmax(pos)))
    att = attitude_error_deg(layout, X, Xref)
    if att is not None and len(att):
        out.update(initial_attitude_error_deg=float(att[0]), final_attitude_error_deg=float(att[-1]),
                   peak_attitude_error_deg=float(np.nanmax(att)))
    return out


def largest(errors: dict[str, float], k: int = 3) -> str:
    """Return the ``k`` largest entries of a name -> error mapping as text."""
    items = sorted(errors.items(), key=lambda kv: -kv[1])[:k]
    return ", ".join(f"{n} {v:.3g}" for n, v in items)
