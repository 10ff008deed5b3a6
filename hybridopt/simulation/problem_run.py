"""What ``hybridopt simulate FILE`` runs: a problem file's model from its initial state, driven by a
solution's inputs (a :class:`~hybridopt.simulation.plans.Plan`) or by constant ones."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hybridopt.models import ContactModel
from hybridopt.simulation.events import simulate_hybrid
from hybridopt.simulation.plans import Plan, PlanError
from hybridopt.simulation.records import ConstantInput, InputSignal, SimOptions, Trajectory, ZeroInput
from hybridopt.simulation.time_stepping import QPOptions, simulate_time_stepping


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
