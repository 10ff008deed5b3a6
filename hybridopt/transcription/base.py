"""What every transcription provides: the NLP, its guesses, its inverse, its residuals.

A transcription is a reduction from a problem to an NLP ``min f(w) s.t. lbg ≤ g(w) ≤ ubg,
lbw ≤ w ≤ ubw`` together with its inverse (``unpack``: w → trajectory) and the measurement of a
trajectory against the problem's equations (``residuals``), so the reduction and its inverse
cannot disagree. The solve pipeline (``hybridopt.solve.pipeline``) drives any transcription
through this interface and nothing else.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import casadi as ca
import numpy as np

from hybridopt.output.files import TableCSV


@dataclass
class NLP:
    """``min f(w) s.t. lbg ≤ g(w) ≤ ubg`` with optional parameter ``p`` (a homotopy's ρ or σ)."""

    w: ca.SX
    f: ca.SX
    g: ca.SX
    lbg: np.ndarray
    ubg: np.ndarray
    p: ca.SX | None = None
    #: returns the NLP as Ipopt is to get it with its derivatives
    #: (:class:`~hybridopt.transcription.phase_templates.SolverForm`), or None: CasADi's own
    solver_form: Callable[[], Any] | None = None

    def as_dict(self) -> dict[str, ca.SX]:
        out = {"x": self.w, "f": self.f, "g": self.g}
        if self.p is not None:
            out["p"] = self.p
        return out


@dataclass
class PhaseArrays:
    """One phase of a solution: knot times and named state/input arrays, plus every point.

    ``states``/``inputs`` hold values at the knots (the CSV rows); ``points_t``, ``points_X``
    and ``points_U`` hold all collocation points (knots and interior points) in time order,
    ``stride`` points per interval. ``extra`` holds further named per-knot columns (e.g. contact
    forces ``ground.normal``); ``modes`` per-knot mode labels when a phase holds several.
    """

    index: int
    mode: str
    t: np.ndarray
    states: dict[str, np.ndarray]
    inputs: dict[str, np.ndarray]
    duration: float
    points_t: np.ndarray | None = None
    points_X: np.ndarray | None = None
    points_U: np.ndarray | None = None
    modes: list[str] | None = None
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    stride: int = 1

    @property
    def t0(self) -> float:
        return float(self.t[0])

    def state_matrix(self, names: list[str]) -> np.ndarray:
        """Return the knot values of ``names`` as an (n, K) array."""
        return np.array([self.states[n] for n in names])

    def input_matrix(self, names: list[str]) -> np.ndarray:
        return np.array([self.inputs[n] for n in names]) if names else np.zeros((0, len(self.t)))


class Transcription(Protocol):
    """The interface the solve pipeline uses; implemented by the hybrid and contact NLPs."""

    #: the name of the discretization written to the summary (e.g. "hermite-simpson")
    scheme_name: str
    n_variables: int
    n_constraints: int
    lbw: np.ndarray
    ubw: np.ndarray

    def nlp(self) -> NLP:
        """Return the NLP (without any complementarity term)."""

    def linear_guess(self) -> np.ndarray:
        """Return the spec's linear guess as an NLP vector."""

    def guess_from_table(self, table: TableCSV, path: Path) -> np.ndarray:
        """Return a start point interpolated from a solution table (a CSV read by ``read_csv``)."""

    def unpack(self, w: np.ndarray) -> Any:
        """Return the trajectory held in an NLP vector."""

    def residuals(self, traj: Any) -> dict[str, float]:
        """Return the largest violations of the problem's equations, measured on ``traj``."""

    def summary_fields(self, traj: Any) -> dict[str, Any]:
        """Return the summary entries that describe ``traj`` (phases, durations, schedules)."""

    def phase_arrays(self, traj: Any) -> list[PhaseArrays]:
        """Return ``traj`` as named per-phase arrays."""

    def size_lines(self) -> list[str]:
        """Return the lines ``hybridopt check`` prints about the NLP's size."""


def label_runs(labels: Sequence[str]) -> list[tuple[str, int, int]]:
    """Return the runs of equal consecutive labels as (label, first index, last index)."""
    runs: list[tuple[str, int, int]] = []
    for k, label in enumerate(labels):
        if runs and runs[-1][0] == label:
            runs[-1] = (label, runs[-1][1], k)
        else:
            runs.append((label, k, k))
    return runs


def boundary_value(b: tuple[float, float] | None) -> float | None:
    """Return the value a linear guess starts or ends at for a boundary bound (None: unset)."""
    if b is None:
        return None
    lo, hi = b
    if lo == hi:
        return lo
    if math.isfinite(lo) and math.isfinite(hi):
        return 0.5 * (lo + hi)
    if math.isfinite(lo):
        return lo
    if math.isfinite(hi):
        return hi
    return None


def midpoint(b: tuple[float, float]) -> float:
    """Return the middle of a bound, or the finite end nearest 0, or 0 when unbounded."""
    lo, hi = b
    if math.isfinite(lo) and math.isfinite(hi):
        return 0.5 * (lo + hi)
    return 0.0 if not (math.isfinite(lo) or math.isfinite(hi)) else min(max(0.0, lo), hi)
