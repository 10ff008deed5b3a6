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

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hybridopt.errors import InputError
from hybridopt.models import ContactModel, HybridModel
from hybridopt.output.files import read_csv, read_summary
from hybridopt.simulation.events import (
    ConstantInput,
    Event,
    InputSignal,
    ScheduledSwitch,
    SimOptions,
    Trajectory,
    ZeroInput,
    simulate_hybrid,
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

    @property
    def knot_spacing(self) -> float:
        """The largest distance between adjacent knots of the phase."""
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
    """A plan's inputs as the scheme interpolates them (see the module docstring)."""

    def __init__(self, plan: Plan):
        self.plan = plan
        self.nu = len(plan.input_names)
        self._pieces: list[tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray, np.ndarray]]]] = []
        knots_all = []
        for ph in plan.phases:
            s = ph.stride
            scheme = scheme_of_points(plan.scheme, s)
            kt = ph.points_t[::s]
            knots_all.append(kt)
            pieces = []
            for k in range(len(kt) - 1):
                idx = scheme.input_points(k)
                tt = ph.points_t[idx]
                UU = ph.points_U[:, idx]
                # barycentric weights of the interval's points
                w = np.array([1.0 / np.prod([tt[j] - tt[m] for m in range(len(tt)) if m != j])
                              for j in range(len(tt))]) if len(tt) > 1 else np.ones(1)
                pieces.append((tt, UU, w))
            if not pieces:  # a phase of one point
                pieces.append((ph.points_t[:1], ph.points_U[:, :1], np.ones(1)))
            self._pieces.append((kt, pieces))
        self.breakpoints = np.unique(np.concatenate(knots_all)) if knots_all else np.zeros(0)

    def _phase_at(self, t: float) -> int:
        for i, ph in enumerate(self.plan.phases):
            if t < ph.t1:
                return i
        return len(self.plan.phases) - 1

    def __call__(self, t: float, phase: int | None = None, mode: str | None = None) -> np.ndarray:
        if self.nu == 0:
            return np.zeros(0)
        n = len(self.plan.phases)
        if phase is None or not 0 <= phase < n or (mode is not None and self.plan.phases[phase].mode != mode):
            phase = self._phase_at(t)
        kt, pieces = self._pieces[phase]
        t = min(max(t, kt[0]), kt[-1])
        k = min(max(int(np.searchsorted(kt, t, side="right")) - 1, 0), len(pieces) - 1)
        tt, UU, w = pieces[k]
        if len(tt) == 1:
            return UU[:, 0].copy()
        d = t - tt
        hit = np.flatnonzero(d == 0)
        if hit.size:
            return UU[:, hit[0]].copy()
        c = w / d
        return UU @ c / np.sum(c)


    def many(self, times: np.ndarray, phase: int | None = None, mode: str | None = None) -> np.ndarray:
        """Return the inputs at several times of one phase as columns (nu × n): the barycentric
        interpolant of each interval evaluated for all its times at once (an integrator's stages)."""
        times = np.asarray(times, float)
        if self.nu == 0:
            return np.zeros((0, times.size))
        n = len(self.plan.phases)
        if phase is None or not 0 <= phase < n or (mode is not None and self.plan.phases[phase].mode != mode):
            phase = self._phase_at(float(times[0]))
        kt, pieces = self._pieces[phase]
        t = np.clip(times, kt[0], kt[-1])
        ks = np.clip(np.searchsorted(kt, t, side="right") - 1, 0, len(pieces) - 1)
        out = np.empty((self.nu, t.size))
        for k in ((ks[0],) if ks[0] == ks[-1] else np.unique(ks)):  # stages: mostly one interval
            cols = np.flatnonzero(ks == k)
            tt, UU, w = pieces[k]
            if len(tt) == 1:
                out[:, cols] = UU[:, :1]
                continue
            d = t[cols, None] - tt[None, :]  # (n_k, points)
            hit = d == 0
            with np.errstate(divide="ignore", invalid="ignore"):
                c = w[None, :] / d
            exact = hit.any(axis=1)
            c[exact] = hit[exact].astype(float)
            out[:, cols] = (UU @ c.T) / c.sum(axis=1)
        return out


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
