"""Simulation, the library entry: planned trajectories as inputs, and simulating a problem file.

Two simulators live beside this module: :mod:`hybridopt.simulate_events` (event-based hybrid
simulation of a ``HybridModel``) and :mod:`hybridopt.simulate_qp` (time stepping with a QP per
step for a ``ContactModel``). This module adds what both need from a solve:

- :class:`Plan`: a solution's phases with every collocation point, from a :class:`Solution`
  or read back from a results directory (``collocation.csv`` when present, else
  ``solution.csv``; the scheme from ``summary.json``);
- :class:`PlanInput`: the plan's inputs interpolated as the scheme that produced them —
  piecewise-linear (trapezoidal), piecewise-quadratic through knot, midpoint and knot
  (Hermite–Simpson), the degree-(d−1) polynomial through the collocation points (Radau); from
  knots alone, piecewise-linear;
- :func:`simulate_problem`: what ``hybridopt simulate FILE`` runs.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hybridopt.errors import InputError
from hybridopt.models import ContactModel, HybridModel
from hybridopt.output.files import read_csv, read_summary
from hybridopt.simulation.events import simulate_hybrid, unique_sorted
from hybridopt.simulation.records import (
    ConstantInput,
    Event,
    InputSignal,
    ScheduledSwitch,
    SimOptions,
    Trajectory,
    ZeroInput,
)
from hybridopt.simulation.time_stepping import QPOptions, TimeStepper, simulate_time_stepping
from hybridopt.transcription.schemes import scheme_of_points

__all__ = [
    "ConstantInput", "Event", "InputSignal", "Plan", "PlanInput", "PlannedPhase", "QPOptions",
    "ScheduledSwitch", "SimOptions", "TimeStepper", "Trajectory", "ZeroInput", "simulate_hybrid",
    "simulate_problem", "simulate_time_stepping",
]


class PlanError(InputError):
    """A plan or simulation request that cannot be carried out (missing columns, unknown names).

    ``argument`` names the simulation argument at fault (``initial``, ``inputs``, ``method``,
    ``duration``), so a front end can say which of its own options it was.
    """

    def __init__(self, message: str, argument: str | None = None):
        super().__init__(message)
        self.argument = argument


@dataclass
class PlannedPhase:
    """One planned phase: every collocation point (knots every ``stride`` points)."""

    index: int
    mode: str
    points_t: np.ndarray  # (P,)
    points_X: np.ndarray  # (nx, P)
    points_U: np.ndarray  # (nu, P)
    stride: int = 1

    @property
    def t0(self) -> float:
        return float(self.points_t[0])

    @property
    def t1(self) -> float:
        return float(self.points_t[-1])

    @property
    def knot_t(self) -> np.ndarray:
        return self.points_t[:: self.stride]

    @functools.cached_property
    def knot_spacing(self) -> float:
        """The largest distance between adjacent knots of the phase (computed once: a planned
        phase's points are not changed after it is built)."""
        kt = self.knot_t
        return float(np.max(np.diff(kt))) if len(kt) > 1 else self.t1 - self.t0


@dataclass
class Plan:
    """A solved trajectory as the simulator needs it: names, scheme and planned phases."""

    state_names: list[str]
    input_names: list[str]
    scheme: str
    phases: list[PlannedPhase]
    source: str = ""  # where it came from (for messages)
    summary: dict[str, Any] = field(default_factory=dict)

    @property
    def t0(self) -> float:
        return self.phases[0].t0

    @property
    def t1(self) -> float:
        return self.phases[-1].t1

    @property
    def x0(self) -> np.ndarray:
        return self.phases[0].points_X[:, 0].copy()

    @property
    def modes(self) -> list[str]:
        return [p.mode for p in self.phases]

    @classmethod
    def from_solution(cls, solution: Any) -> Plan:
        """Build from a core :class:`~hybridopt.solution.Solution` (all collocation points)."""
        phases = []
        for ph in solution.phases:
            if ph.points_t is not None and ph.points_X is not None:
                P, stride = len(ph.points_t), ph.stride
                U = ph.points_U if ph.points_U is not None and ph.points_U.size else \
                    np.zeros((len(solution.input_names), P))
                phases.append(PlannedPhase(ph.index, ph.mode, np.asarray(ph.points_t, float),
                                           np.asarray(ph.points_X, float), np.asarray(U, float), stride))
            else:
                phases.append(PlannedPhase(
                    ph.index, ph.mode, np.asarray(ph.t, float), ph.state_matrix(solution.state_names),
                    ph.input_matrix(solution.input_names), 1))
        return cls(list(solution.state_names), list(solution.input_names), solution.scheme, phases,
                   source=f"solution {solution.name}", summary=solution.summary)

    @classmethod
    def from_files(cls, path: str | Path, model: HybridModel | ContactModel) -> Plan:
        """Read a results directory, or a ``solution.csv`` and the files beside it, for ``model``."""
        path = Path(path)
        directory = path if path.is_dir() else path.parent
        csv_path = path if path.is_file() else directory / "solution.csv"
        summary = read_summary(directory / "summary.json")
        colloc = directory / "collocation.csv"
        use_points = colloc.is_file() and csv_path.name == "solution.csv"
        source = colloc if use_points else csv_path
        if not source.is_file():
            raise PlanError(f"{source}: no such file (expected a results directory or a solution CSV)")
        try:
            table = read_csv(source)
        except ValueError as exc:
            raise PlanError(str(exc)) from None
        header = table.header
        if len(table) < 2:
            raise PlanError(f"{source}: {len(table)} row(s); a plan needs at least two (a trajectory "
                            "over time)")
        for col in ("phase", "mode", "t"):
            if col not in header:
                raise PlanError(f"{source}: column {col!r} is missing (the header is {', '.join(header)})")
        states, inputs = list(model.state_names), list(model.input_names)
        missing = [n for n in states + inputs if n not in header]
        if missing:
            raise PlanError(f"{source}: no column for {', '.join(missing)} of model {model.name}")
        phase_col = np.asarray(table.columns["phase"], dtype=float).astype(int)
        phases = []
        for p in sorted(set(phase_col.tolist())):
            rows = np.flatnonzero(phase_col == p)
            t = table.columns["t"][rows]
            X = np.array([table.columns[n][rows] for n in states]).reshape(len(states), len(rows))
            U = np.array([table.columns[n][rows] for n in inputs]).reshape(len(inputs), len(rows))
            stride = 1
            if use_points:
                kinds = [table.columns["point"][i] for i in rows]
                knots = [i for i, k in enumerate(kinds) if k == "knot"]
                if len(knots) > 1:
                    stride = knots[1] - knots[0]
            phases.append(PlannedPhase(p, table.columns["mode"][rows[0]], t, X, U, stride))
        scheme = str(summary.get("scheme", "trapezoidal")) if use_points else "knots"
        return cls(states, inputs, scheme, phases, source=str(source), summary=summary)

    def schedule(self, model: HybridModel) -> list[ScheduledSwitch]:
        """The planned times of the unguarded switches (the release rule's schedule)."""
        out = []
        for a, b in zip(self.phases, self.phases[1:]):
            tr = model.transitions.get((a.mode, b.mode))
            if tr is None:
                raise PlanError(f"the plan switches {a.mode} -> {b.mode}, which the model does not declare")
            if tr.guard is None:
                out.append(ScheduledSwitch(a.t1, a.mode, b.mode))
        return out

    def inputs(self) -> PlanInput:
        return PlanInput(self)


class PlanInput:
    """A plan's inputs as the scheme interpolates them (see the module docstring).

    Per phase: its knots ``kt`` and, per interval k, the interpolated points' times ``tt[k]``,
    inputs ``UU[:, k]`` and barycentric weights ``w[k]``; the same polynomial in the interval's
    own time s = (t − t_k)/h_k as monomial coefficients (``segment_data``, the fast stepper's).
    """

    def __init__(self, plan: Plan, _phases: list | None = None):
        self.plan = plan
        self.nu = len(plan.input_names)
        self._given = _phases
        knots_all = [ph.points_t[::ph.stride] for ph in plan.phases]
        self._ends = np.array([ph.t1 for ph in plan.phases])  # each phase's end time
        self.breakpoints = unique_sorted(np.concatenate(knots_all)) if knots_all else np.zeros(0)

    @functools.cached_property
    def _phases(self) -> list[_PhasePieces]:
        """Each phase's interpolant (built at its first use: a plan without inputs needs only
        its knots)."""
        given = self._given
        return given if given is not None else _plan_pieces(self.plan.scheme, self.plan.phases)

    @functools.cached_property
    def q(self) -> int:
        """The most coefficients of an interval's polynomial over the phases."""
        return max((p.coef.shape[2] for p in self._phases), default=1)

    def alone(self, p: int) -> PlanInput:
        """Return phase ``p``'s inputs alone (a phase replay's), sharing this one's pieces."""
        ph = self.plan.phases[p]
        return PlanInput(Plan(self.plan.state_names, self.plan.input_names, self.plan.scheme, [ph]),
                         [self._phases[p]] if self.nu else None)

    def _phase_at(self, t: float) -> int:
        for i, ph in enumerate(self.plan.phases):
            if t < ph.t1:
                return i
        return len(self.plan.phases) - 1

    def _phase(self, t: float, phase: int | None, mode: str | None) -> int:
        n = len(self.plan.phases)
        if phase is None or not 0 <= phase < n or (mode is not None and self.plan.phases[phase].mode != mode):
            return self._phase_at(t)
        return phase

    def __call__(self, t: float, phase: int | None = None, mode: str | None = None) -> np.ndarray:
        if self.nu == 0:
            return np.zeros(0)
        pp = self._phases[self._phase(t, phase, mode)]
        kt = pp.kt
        t = min(max(t, kt[0]), kt[-1])
        k = min(max(int(np.searchsorted(kt, t, side="right")) - 1, 0), pp.n - 1)
        return _barycentric(pp, k, np.array([t]))[:, 0]

    def _phases_of(self, times: np.ndarray, phase: int | None, mode: str | None) -> np.ndarray:
        """Return ``_phase(t, phase, mode)`` for every time (an int array)."""
        n = len(self.plan.phases)
        if phase is not None and 0 <= phase < n and (mode is None or self.plan.phases[phase].mode == mode):
            return np.full(times.size, phase)
        ends = self._ends
        return np.minimum(np.searchsorted(ends, times, side="right"), n - 1)  # first t < t1

    def at(self, times: np.ndarray, phase: int | None = None, mode: str | None = None) -> np.ndarray:
        """Return ``self(t, phase, mode)`` at every time of ``times`` as columns (nu × n)."""
        times = np.asarray(times, float)
        out = np.zeros((self.nu, times.size))
        if self.nu == 0 or times.size == 0:
            return out
        which = self._phases_of(times, phase, mode)
        for p in unique_sorted(which).tolist():
            cols = slice(None) if which[0] == which[-1] == p else np.flatnonzero(which == p)
            pp = self._phases[p]
            t = np.minimum(np.maximum(times[cols], pp.kt[0]), pp.kt[-1])  # np.clip, without its overhead
            k = np.minimum(np.maximum(np.searchsorted(pp.kt, t, side="right") - 1, 0), pp.n - 1)
            tt, UU, w = pp.tt[k], pp.UU[k], pp.w[k]  # (n, q), (n, nu, q), (n, q)
            if tt.shape[1] == 1:
                out[:, cols] = UU[:, :, 0].T
                continue
            d = t[:, None] - tt
            hit = d == 0
            with np.errstate(divide="ignore", invalid="ignore"):
                c = w / d
            exact = hit.any(axis=1)
            c[exact] = hit[exact].astype(float)
            out[:, cols] = (np.einsum("niq,nq->ni", UU, c) / c.sum(axis=1)[:, None]).T
        return out

    def many(self, times: np.ndarray, phase: int | None = None, mode: str | None = None) -> np.ndarray:
        """Return the inputs at an integrator step's stage times (nu × n): the polynomial of the
        interval the step starts in (the first time), on the closed interval, held (clipped)
        beyond the phase's ends."""
        times = np.asarray(times, float)
        if self.nu == 0:
            return np.zeros((0, times.size))
        pp = self._phases[self._phase(float(times[0]), phase, mode)]
        kt = pp.kt
        t = np.minimum(np.maximum(times, kt[0]), kt[-1])
        k = min(max(int(np.searchsorted(kt, t[0], side="right")) - 1, 0), pp.n - 1)
        return _barycentric(pp, k, t)

    def segment_data(self, starts: np.ndarray, ends: np.ndarray, phase: int | None = None,
                     mode: str | None = None) -> np.ndarray:
        """Return the fast stepper's data of the segments [starts_j, ends_j] (columns
        ``[t_b; t_k; 1/h_k; lo; hi; coefficients]``, see :mod:`~hybridopt.simulation.step_chunks`):
        each segment's polynomial is that of the interval its start lies in."""
        starts = np.asarray(starts, float)
        n = starts.size
        D = np.empty((5 + self.nu * self.q, n))
        D[0] = ends
        if not n:
            return D
        phases = self.plan.phases
        if phase is not None and 0 <= phase < len(phases) and (mode is None or phases[phase].mode == mode):
            parts: Any = ((phase, slice(None)),)  # all in the run's own phase
        else:
            which = self._phases_of(starts, phase, mode)
            parts = ((p, np.flatnonzero(which == p)) for p in unique_sorted(which).tolist())
        for p, cols in parts:
            pp = self._phases[p]
            k = np.searchsorted(pp.kt, starts[cols], side="right") - 1  # clipping t to the knots
            np.minimum(np.maximum(k, 0, out=k), pp.n - 1, out=k)  # and k to the intervals: the same k
            D[1:, cols] = pp.columns(self.nu, self.q)[:, k]
        return D


@dataclass
class _PhasePieces:
    """One phase's input interpolant, interval by interval (see :class:`PlanInput`)."""

    kt: np.ndarray  # knots (N + 1,)
    tt: np.ndarray  # (n, q) the interpolated points' times
    UU: np.ndarray  # (n, nu, q) their inputs
    w: np.ndarray  # (n, q) barycentric weights
    tk: np.ndarray  # (n,) interval starts
    ih: np.ndarray  # (n,) 1 / interval lengths
    coef: np.ndarray  # (n, nu, q) monomial coefficients in s = (t - t_k) * ih
    _columns: dict = field(default_factory=dict)  # by q: the segment columns' rows 1.. per interval

    @property
    def n(self) -> int:
        return len(self.tk)

    def columns(self, nu: int, q: int) -> np.ndarray:
        """Return rows 1.. of every interval's segment column, ``[t_k; 1/h_k; lo; hi; C]`` with C
        column-major (nu, q), higher powers than the phase's own zero ((4 + nu·q) × n)."""
        out = self._columns.get(q)
        if out is None:
            n, qp = self.n, self.coef.shape[2]
            out = np.zeros((4 + nu * q, n))
            out[0], out[1], out[2], out[3] = self.tk, self.ih, self.kt[0], self.kt[-1]
            out[4:4 + nu * qp] = self.coef.transpose(0, 2, 1).reshape(n, -1).T
            self._columns[q] = out
        return out


def _plan_pieces(scheme_name: str, phases: list[PlannedPhase]) -> list[_PhasePieces]:
    """Return every phase's input interpolant (:class:`_PhasePieces`); the phases of one stride
    with inputs in one pass over their intervals together (the same numbers, interval by
    interval)."""
    out: list[_PhasePieces | None] = [None] * len(phases)
    groups: dict[int, list[int]] = {}
    for i, ph in enumerate(phases):
        kt, U = ph.points_t[::ph.stride], ph.points_U
        if len(kt) < 2:  # a phase of one point
            out[i] = _PhasePieces(kt, ph.points_t[None, :1], U[None, :, :1], np.ones((1, 1)), kt[:1],
                                  np.ones(1), U[None, :, :1].copy())
        else:
            groups.setdefault(ph.stride, []).append(i)
    for s, members in groups.items():
        offsets = scheme_of_points(scheme_name, s).input_points(0)  # the same in every interval
        kts = [phases[i].points_t[::s] for i in members]
        idxs = [np.arange(len(kt) - 1)[:, None] * s + offsets[None, :] for kt in kts]
        tt = np.concatenate([phases[i].points_t[idx] for i, idx in zip(members, idxs)])  # (n, q)
        UU = np.concatenate([phases[i].points_U[:, idx].transpose(1, 0, 2)  # (n, nu, q)
                             for i, idx in zip(members, idxs)])
        tk = np.concatenate([kt[:-1] for kt in kts])
        h = np.concatenate([np.diff(kt) for kt in kts])
        if UU.shape[1]:
            w, ih, coef = _interval_polynomials(tt, UU, tk, h)
        else:  # no inputs: only the intervals are used
            w, ih = np.ones(tt.shape), 1.0 / np.where(h > 0, h, 1.0)
            coef = np.zeros((len(tt), 0, tt.shape[1]))
        lo = 0
        for i, kt in zip(members, kts):
            hi = lo + len(kt) - 1
            out[i] = _PhasePieces(kt, tt[lo:hi], UU[lo:hi], w[lo:hi], tk[lo:hi], ih[lo:hi], coef[lo:hi])
            lo = hi
    return out  # type: ignore[return-value]


def _interval_polynomials(tt: np.ndarray, UU: np.ndarray, tk: np.ndarray,
                          h: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return the intervals' barycentric weights, 1/h and monomial coefficients in their own
    time s = (t − t_k)/h_k, from the points' times ``tt`` (n, q) and inputs ``UU`` (n, nu, q)."""
    q = tt.shape[1]
    ih = 1.0 / np.where(h > 0, h, 1.0)
    if q > 1:
        diff = tt[:, :, None] - tt[:, None, :]
        diff[:, np.arange(q), np.arange(q)] = 1.0
        w = 1.0 / np.prod(diff, axis=2)
    else:
        w = np.ones((len(tt), 1))
    sn = (tt - tk[:, None]) * ih[:, None]  # the points in the interval's own time
    V = sn[:, :, None] ** np.arange(q)[None, None, :]  # (N, q, q)
    coef = np.linalg.solve(V, UU.transpose(0, 2, 1)).transpose(0, 2, 1)
    return w, ih, coef


def _barycentric(pp: _PhasePieces, k: int, t: np.ndarray) -> np.ndarray:
    """Return interval k's interpolant at times ``t`` (nu × n), exact at its points."""
    tt, UU, w = pp.tt[k], pp.UU[k], pp.w[k]
    if len(tt) == 1:
        return np.repeat(UU[:, :1], t.size, axis=1)
    d = t[:, None] - tt[None, :]
    hit = d == 0
    with np.errstate(divide="ignore", invalid="ignore"):
        c = w[None, :] / d
    exact = hit.any(axis=1)
    c[exact] = hit[exact].astype(float)
    return (UU @ c.T) / c.sum(axis=1)


# -- hybridopt simulate FILE ---------------------------------------------------------------


@dataclass
class SimulationRun:
    """A simulation of a problem file: the trajectory, how it was started, notes to print."""

    trajectory: Trajectory
    method: str
    start_mode: str
    x0: dict[str, float]
    duration: float
    notes: list[str]

    def summary(self) -> dict[str, Any]:
        out = {"method": self.method, "start_mode": self.start_mode, "initial": self.x0,
               "duration": self.duration}
        out.update(self.trajectory.summary())
        if self.notes:
            out["notes"] = self.notes
        return out


def format_run(run: SimulationRun) -> str:
    """Return what ``hybridopt simulate`` prints: start, events, settling."""
    tr = run.trajectory
    start = ", ".join(f"{k} = {v:g}" for k, v in run.x0.items())
    lines = [f"simulated {run.duration:g} s by {run.method} from mode {run.start_mode}: {start}"]
    lines += [f"note: {n}" for n in run.notes]
    shown = tr.events if len(tr.events) <= 20 else tr.events[:10] + tr.events[-10:]
    for i, e in enumerate(shown):
        if len(tr.events) > 20 and i == 10:
            lines.append(f"  ... {len(tr.events) - 20} more events ...")
        what = e.kind if not e.guard else f"guard {e.guard}" + ("" if e.kind == "guard" else f", {e.kind}")
        lines.append(f"  t = {e.t:.10g}  {e.source} -> {e.target}  ({what})")
    if not tr.events:
        lines.append("  no events")
    runs: list[list] = []
    for m in tr.mode_sequence:
        if runs and runs[-1][0] == m:
            runs[-1][1] += 1
        else:
            runs.append([m, 1])
    lines.append("mode sequence: " + " -> ".join(m if n == 1 else f"{m} (x{n})" for m, n in runs))
    if tr.settled is not None:
        lines.append(f"settled at t = {tr.settled:.10g}")
    if tr.stopped:
        lines.append(f"stopped early: {tr.stopped}")
    return "\n".join(lines)


def _start_state(problem: Any, names: list[str], overrides: dict[str, float]) -> tuple[np.ndarray, list[str]]:
    """Initial state from the problem's ``initial``: fixed values; free states at 0 (or a bound)."""
    notes, x0, free = [], [], []
    for n in names:
        if n in overrides:
            x0.append(float(overrides[n]))
            continue
        lo, hi = problem.initial.get(n, (-math.inf, math.inf))
        if lo == hi:
            x0.append(float(lo))
        else:
            b_lo, b_hi = problem.state_bounds.get(n, (-math.inf, math.inf))
            lo, hi = max(lo, b_lo), min(hi, b_hi)
            value = min(max(0.0, lo), hi)
            x0.append(value)
            free.append(f"{n} = {value:g}")
    if free:
        notes.append("initial value not fixed by the problem file, used: " + ", ".join(free))
    return np.array(x0), notes


def default_duration(problem: Any) -> float:
    """Sum of the phases' fixed durations or upper bounds (contact-implicit: the horizon)."""
    if problem.method == "contact-implicit":
        d = problem.horizon.get("duration")
        return float(d[1] if isinstance(d, (tuple, list)) else d)
    total = 0.0
    for ph in problem.phases:
        d = ph.duration
        total += float(d[1] if isinstance(d, (tuple, list)) else d)
    return total


#: the longest simulation, and the most fixed steps one may take (each QP step costs ~1 ms)
MAX_DURATION = 1e5
MAX_QP_STEPS = 20_000
MAX_RK4_STEPS = 50_000


def _step_budget(duration: float, step: float, limit: int, what: str) -> None:
    """Refuse a simulation of more than ``limit`` fixed steps (it would run for minutes)."""
    n = duration / step
    if n > limit:
        raise PlanError(f"{duration:g} s in steps of {step:g} s is {n:.3g} {what}, more than the "
                        f"{limit} a simulation takes; pass a larger --step or a shorter --duration")


def simulate_problem(
    problem: Any,
    inputs_path: str | Path | None = None,
    duration: float | None = None,
    method: str | None = None,
    initial: dict[str, float] | None = None,
    options: SimOptions | None = None,
    qp_options: QPOptions | None = None,
    constant_inputs: dict[str, float] | None = None,
) -> SimulationRun:
    """Simulate a loaded problem: its model from its ``initial`` state (or a solution's start).

    Inputs: a solution's (``inputs_path``), constants by name (others zero), or zero.
    """
    model = problem.model
    is_contact = isinstance(model, ContactModel)
    method = _simulation_method(model, method)
    overrides = dict(initial or {})
    unknown = [n for n in overrides if n not in model.state_names]
    if unknown:
        raise PlanError(f"unknown state(s) {', '.join(unknown)}; the states are: "
                        f"{', '.join(model.state_names)}", "initial")
    if inputs_path is not None and constant_inputs:
        raise PlanError("give either a solution's inputs or constant inputs, not both", "inputs")
    plan = None
    if inputs_path is not None:
        plan = Plan.from_files(inputs_path, model)
        x0 = plan.x0
        for n, v in overrides.items():
            x0[model.state_names.index(n)] = v
        t0, notes = plan.t0, []
        T = duration if duration is not None else plan.t1 - plan.t0
        signal: InputSignal = plan.inputs()
        start_mode = plan.phases[0].mode
    else:
        x0, notes = _start_state(problem, list(model.state_names), overrides)
        t0 = 0.0
        T = duration if duration is not None else default_duration(problem)
        signal = _constant_signal(model, constant_inputs, notes)
        start_mode = problem.phases[0].mode if not is_contact else "contact"
    _check_duration(T)
    if is_contact:
        qp = _qp_options(problem, qp_options)
        _step_budget(T, qp.h, MAX_QP_STEPS, "time steps")
        nq = model.nq
        traj = simulate_time_stepping(model, x0[:nq], x0[nq:], T, inputs=_TimeOnly(signal), options=qp, t0=t0)
        start_mode = traj.modes[0]
    else:
        if options is not None and options.method == "rk4":
            _step_budget(T, options.step, MAX_RK4_STEPS, "RK4 steps")
        schedule = plan.schedule(model) if plan is not None else []
        traj = simulate_hybrid(model, x0, start_mode, T, inputs=signal, schedule=schedule,
                               options=options, t0=t0)
    return SimulationRun(traj, method, start_mode, dict(zip(model.state_names, map(float, x0))), T, notes)


def _simulation_method(model: Any, method: str | None) -> str:
    """Return the simulation method: events for hybrid models, time stepping for contact models."""
    is_contact = isinstance(model, ContactModel)
    method = method or ("time-stepping" if is_contact else "events")
    if method not in ("events", "time-stepping"):
        raise PlanError(f"expected 'events' or 'time-stepping', found {method!r}", "method")
    if method == "events" and is_contact:
        raise PlanError(f"model {model.name} is a contact model; it is simulated by time stepping, "
                        "not events", "method")
    if method == "time-stepping" and not is_contact:
        raise PlanError(f"model {model.name} is a hybrid model (modes, guards); time stepping "
                        "needs a contact model (coordinates, mass, contacts)", "method")
    return method


def _constant_signal(model: Any, constant_inputs: dict[str, float] | None, notes: list[str]) -> InputSignal:
    """Return inputs held at the given constants (others zero), or all zero; say which in ``notes``."""
    if not constant_inputs:
        if model.nu:
            notes.append("no inputs given: inputs held at zero")
        return ZeroInput(model.nu)
    bad = [n for n in constant_inputs if n not in model.input_names]
    if bad:
        raise PlanError(f"unknown input(s) {', '.join(bad)}; the inputs are: "
                        f"{', '.join(model.input_names) or '(none)'}", "input")
    values = np.array([float(constant_inputs.get(n, 0.0)) for n in model.input_names])
    notes.append("constant inputs: " + ", ".join(f"{n} = {v:g}" for n, v in zip(model.input_names, values)))
    return ConstantInput(values)


def _check_duration(T: float) -> None:
    if not (math.isfinite(T) and T > 0):
        raise PlanError(f"duration must be a positive finite number of seconds, found {T}", "duration")
    if T > MAX_DURATION:
        raise PlanError(f"duration {T:g} s is longer than the {MAX_DURATION:g} s a simulation runs; "
                        "give a shorter one", "duration")


def _qp_options(problem: Any, qp_options: QPOptions | None) -> QPOptions:
    """Return the time stepper's options; its step defaults to the problem's horizon step."""
    qp = qp_options or QPOptions()
    if qp_options is None and problem.horizon.get("knots") and problem.horizon.get("duration"):
        d = problem.horizon["duration"]
        d = d[1] if isinstance(d, (tuple, list)) else d
        qp.h = float(d) / int(problem.horizon["knots"])
    return qp


class _TimeOnly:
    """Adapt an input signal to the time stepper, which asks by time only."""

    def __init__(self, signal: InputSignal):
        self.signal = signal
        self.breakpoints = getattr(signal, "breakpoints", np.zeros(0))

    def __call__(self, t: float, phase: int | None = None, mode: str | None = None) -> np.ndarray:
        return self.signal(t, None, None)
