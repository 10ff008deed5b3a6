"""Reference trajectories and start states for tracking: Hermite interpolation, perturbations.

Shared by single-phase tracking (:mod:`hybridopt.control.tracking`) and tracking through
switches (:mod:`hybridopt.control.hybrid_tracking`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from hybridopt.control import quaternion as qt
from hybridopt.control.lqr import StateLayout
from hybridopt.errors import InputError


class TrackingError(InputError):
    """A tracking request this model or trajectory cannot serve, explained in words."""


@dataclass
class Reference:
    """A reference trajectory through points (t[i], X[:, i], U[:, i]) of one mode."""

    t: np.ndarray  # (M,)
    X: np.ndarray  # (nx, M)
    U: np.ndarray  # (nu, M)
    F: np.ndarray  # (nx, M) slopes f(X, U)

    @classmethod
    def from_points(cls, f: ca.Function, t: np.ndarray, X: np.ndarray, U: np.ndarray) -> Reference:
        """Return the reference through the given points, dropping repeated times."""
        t = np.asarray(t, float)
        keep = np.concatenate([[True], np.diff(t) > 1e-12])
        t, X, U = t[keep], np.asarray(X, float)[:, keep], np.asarray(U, float)[:, keep]
        F = np.array(f.map(len(t))(X, U))
        return cls(t, X, U, F)

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    def sample(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return X (n, nx) and U (n, nu) at ``times`` (clamped to the reference's span)."""
        times = np.clip(np.asarray(times, float), self.t[0], self.t[-1])
        i = np.clip(np.searchsorted(self.t, times, side="right") - 1, 0, len(self.t) - 2)
        h = self.t[i + 1] - self.t[i]
        s = (times - self.t[i]) / h
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
        h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
        X = (h00 * self.X[:, i] + h10 * h * self.F[:, i] + h01 * self.X[:, i + 1]
             + h11 * h * self.F[:, i + 1])
        U = (1 - s) * self.U[:, i] + s * self.U[:, i + 1]
        return X.T, U.T


def position_indices(model: Any) -> list[int]:
    """Return the indices of the model's position states (``model.position``, else x, y, z)."""
    names = model.position or [n for n in ("x", "y", "z") if n in model.state_names]
    return [model.state_names.index(n) for n in names]


def apply_values(layout: StateLayout, x: np.ndarray, values: dict[str, Any], absolute: bool) -> np.ndarray:
    """Set (``absolute``) or add state values; rotate quaternion groups by {roll, pitch, yaw}°."""
    x = np.array(x, float)
    for key, v in values.items():
        if key in layout.quaternions:
            idx = layout.quaternion_indices(key)
            rot = qt.from_euler(*(np.radians(v.get(a, 0.0)) for a in ("roll", "pitch", "yaw")))
            x[idx] = rot if absolute else qt.multiply(x[idx], rot)
        else:
            i = layout.names.index(key)
            x[i] = v if absolute else x[i] + v
    return x


def hover_state(layout: StateLayout, values: dict[str, Any]) -> np.ndarray:
    """Return the state of ``values`` with every other state 0 and quaternions the identity."""
    x = np.zeros(layout.nx)
    for g in layout.quaternions:
        x[layout.quaternion_indices(g)[0]] = 1.0
    return apply_values(layout, x, values, absolute=True)


def input_weights(R: float | dict[str, float], input_names: list[str]) -> np.ndarray:
    """Return the diagonal input cost of a number or a mapping input name -> weight (others 1)."""
    if isinstance(R, dict):
        return np.diag([float(R.get(n, 1.0)) for n in input_names])
    return float(R) * np.eye(len(input_names))


def normalize_quaternions(layout: StateLayout, X: np.ndarray) -> np.ndarray:
    """Return rows of X (n, nx) with every quaternion group scaled to unit norm."""
    X = np.array(X, float)
    for g in layout.quaternions:
        idx = layout.quaternion_indices(g)
        X[:, idx] /= np.linalg.norm(X[:, idx], axis=1, keepdims=True)
    return X
