"""The records of a multi-phase transcription: a phase of the sequence, where its variables sit,
its unpacked numbers, and where each row of a constraint group sits."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class PhaseSpec:
    """One entry of the expanded mode sequence."""

    index: int
    mode: str
    knots: int
    duration: float | tuple[float, float]
    #: interval boundaries as fractions of the duration (0 = m_0 < … < m_N = 1); None: uniform
    mesh: tuple[float, ...] | None = None

    @property
    def free(self) -> bool:
        return isinstance(self.duration, tuple)

    def duration_bounds(self) -> tuple[float, float]:
        if isinstance(self.duration, tuple):
            return self.duration
        return (float(self.duration), float(self.duration))

    def duration_guess(self) -> float:
        lo, hi = self.duration_bounds()
        return 0.5 * (lo + hi)


@dataclass
class GroupIndex:
    """Where each entry of a constraint group sits: its knot (interval, for defects; -1: none)
    and its row (a state for defects and jumps, a constraint for path groups, ``names``)."""

    knots: np.ndarray
    rows: np.ndarray
    names: list[str] | None = None


@dataclass
class PhaseTrajectory:
    """A phase's numbers: times and values at every collocation point (knots and interior)."""

    index: int
    mode: str
    t: np.ndarray  # (M,)
    X: np.ndarray  # (nx, M)
    U: np.ndarray  # (nu, M)
    duration: float
    stride: int

    @property
    def knot_slice(self) -> slice:
        return slice(None, None, self.stride)


class Phases(list):
    """The phases of an unpacked NLP vector, with its free periodic offsets (state -> value)."""

    def __init__(self, phases=(), offsets: dict[str, float] | None = None):
        super().__init__(phases)
        self.offsets = offsets or {}


@dataclass
class Layout:
    """Where one phase's variables sit in the NLP vector."""

    x: slice
    u: slice
    T: int | None
    points: int
