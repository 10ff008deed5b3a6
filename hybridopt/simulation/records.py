"""The records of an event-based simulation: input signals, scheduled switches, events, options
and the simulated trajectory (:mod:`~hybridopt.simulation.events` produces them)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from hybridopt.output.files import write_csv


class InputSignal(Protocol):
    """Inputs over time: ``u(t, phase, mode)``; ``breakpoints`` are times where u has kinks."""

    breakpoints: np.ndarray

    def __call__(self, t: float, phase: int | None = None, mode: str | None = None) -> np.ndarray: ...


@dataclass
class ZeroInput:
    """u(t) = 0."""

    nu: int
    breakpoints: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __call__(self, t: float, phase: int | None = None, mode: str | None = None) -> np.ndarray:
        return np.zeros(self.nu)


@dataclass
class ConstantInput:
    """u(t) = constant values."""

    values: np.ndarray
    breakpoints: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __call__(self, t: float, phase: int | None = None, mode: str | None = None) -> np.ndarray:
        return np.asarray(self.values, dtype=float).ravel()


@dataclass
class ScheduledSwitch:
    """An unguarded transition ``source → target`` released at time ``t``."""

    t: float
    source: str
    target: str


@dataclass
class Event:
    """One switch found by the simulation: time, guard (None if scheduled), modes, kind."""

    t: float
    guard: str | None
    source: str
    target: str
    kind: str  # "guard" | "scheduled" | "settle" | "release"

    def to_dict(self) -> dict:
        return {"t": self.t, "guard": self.guard, "from": self.source, "to": self.target, "kind": self.kind}


@dataclass
class SimOptions:
    """Integrator and event options (times in seconds)."""

    method: str = "rk45"  # "rk45" (adaptive Dormand–Prince) or "rk4" (fixed step)
    step: float = 1e-3  # RK4 step; RK45 initial step
    max_step: float = math.inf  # RK45 largest step
    rtol: float = 1e-10
    atol: float = 1e-12
    event_tol: float = 1e-12  # width of the bracket around a guard crossing
    guard_tol: float = 1e-9  # penetration that counts as a crossing when starting on a surface
    zeno_interval: float = 1e-3  # successive impacts closer than this settle into contact
    output_dt: float | None = None  # sample spacing of the output; default duration / 200
    output_times: Sequence[float] | None = None  # explicit sample times instead of a grid
    max_events: int = 10_000
    max_steps: int = 200_000  # integrator steps (accepted or not) before the run stops
    record_inputs: bool = True  # False: the rows' inputs are not evaluated (Trajectory.u all NaN)
    #: end the run at its first guard, scheduled or settle event (a phase replay checks no more)
    stop_at_event: bool = False


@dataclass
class Trajectory:
    """Simulated rows (``t``, mode, states, inputs) and the events found."""

    state_names: list[str]
    input_names: list[str]
    t: np.ndarray
    modes: list[str]
    phases: np.ndarray  # stretch index per row: the number of switches before it
    x: np.ndarray  # (rows, nx)
    u: np.ndarray  # (rows, nu)
    events: list[Event]
    settled: float | None = None  # time of the first settle event
    stopped: str | None = None  # why the simulation ended early, if it did
    extra: dict[str, np.ndarray] = field(default_factory=dict)  # more columns (contact forces)

    def state(self, name: str) -> np.ndarray:
        return self.x[:, self.state_names.index(name)]

    @property
    def mode_sequence(self) -> list[str]:
        """Modes visited, one entry per stretch between switches (self-loops repeat)."""
        seq = [self.modes[0]] if self.modes else []
        for ev in self.events:
            if ev.kind != "settle":
                seq.append(ev.target)
        return seq

    def to_csv(self, path: str | Path) -> Path:
        """Write ``t, mode, states..., inputs..., extra...`` one row per sample, atomically."""
        names = list(self.extra)
        rows = ([float(self.t[i]), self.modes[i], *map(float, self.x[i]), *map(float, self.u[i]),
                 *(float(self.extra[n][i]) for n in names)] for i in range(len(self.t)))
        return write_csv(path, ["t", "mode", *self.state_names, *self.input_names, *names], rows)

    def summary(self) -> dict:
        return {
            "t_start": float(self.t[0]) if len(self.t) else None,
            "t_end": float(self.t[-1]) if len(self.t) else None,
            "mode_sequence": self.mode_sequence,
            "events": [e.to_dict() for e in self.events],
            "settled": self.settled,
            "stopped": self.stopped,
        }
