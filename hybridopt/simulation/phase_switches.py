"""Each phase replay's first switch, read off the event simulator's fast-path calls.

A phase replay (:func:`~hybridopt.simulation.local_check.phase_replays`) reads no more of its
run than the events up to the first switch and why the run stopped, if it did. Where the event
simulator's fast-path calls (:func:`~hybridopt.simulation.step_chunks.chunk_function`) decide
these alone, they are made here without the rest of the run (no rows recorded, no jump, no
trajectory):

- a call stopped at a plain crossing it located (:func:`fast_path.crossing_at`): the run
  fires that guard at t + τ, a ``guard`` event (a fresh run has fired nothing, so it cannot
  settle), and ends there (``stop_at_event``);
- the calls passed every segment to the run's end: no event; or to its scheduled switch, which
  the run releases at its next step (a ``scheduled`` event);
- a call that ran out of trial steps or segments is followed by the next, from where it ended.

The calls are the run's own, with the same arguments (the start, the stops, the segment ends
and columns are computed by the simulator's own functions), in the order and under the step
count ``_HybridRun.run`` makes them, so the events are those
:func:`~hybridopt.simulation.events.simulate_hybrid` finds. A run whose next step is not a
fast-path call (a freeze, a crossing the call does not locate, a step size underflow, the step
budget) is left to ``simulate_hybrid`` (None), which runs it from the start.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from hybridopt.models import HybridModel
from hybridopt.simulation import events, fast_path, step_chunks
from hybridopt.simulation.buffered import Buffered
from hybridopt.simulation.records import Event, InputSignal, ScheduledSwitch, SimOptions


@dataclass
class PhaseRun:
    """One phase replay to run: from ``x0`` in ``mode`` at ``t0`` for ``duration`` seconds,
    with its inputs, schedule and options (``stop_at_event``)."""

    x0: np.ndarray
    mode: str
    t0: float
    duration: float
    inputs: InputSignal
    schedule: list[ScheduledSwitch]
    options: SimOptions


class _Start:
    """What the fast path reads of a run (``fast_path.segment_ends``): its stops and time."""

    __slots__ = ("breakpoint_list", "out_set", "stop_table", "stops", "t", "t_end")

    def __init__(self, run: PhaseRun):
        self.t, self.t_end = run.t0, run.t0 + run.duration
        self.breakpoint_list, self.stops, _, self.out_set = events.run_stops(
            run.options, run.t0, run.duration, run.inputs)
        self.stop_table = None

    recorded = events._HybridRun.recorded  # whether a segment's end is recorded: the run's own rule


@dataclass
class _Call:
    """A phase replay's fast-path calls: where the run stands before the next one (state,
    time, trial step, the loop's step count and stop index), its scheduled switch."""

    run: PhaseRun
    start: _Start
    it: step_chunks.ModeIntegrator
    F: Buffered
    pending: ScheduledSwitch | None
    x: np.ndarray
    h_try: float
    steps: int = 0
    i_stop: int = 0


#: what :func:`_next_call` returns for a run whose next step is another fast-path call
_CONTINUE = "continue"


def first_switches(model: HybridModel, runs: list[PhaseRun]) -> list[tuple[list[Event], str | None] | None]:
    """Return, for each run (``stop_at_event``), its events and why it stopped (None: it did
    not) as ``simulate_hybrid`` gives them, where its fast-path calls decide them; None for a
    run that needs the simulator's own loop."""
    integrators = events._integrators(model)
    out: list[tuple[list[Event], str | None] | None] = []
    for run in runs:
        call = _first_call(model, integrators, run)
        result = None if call is None else _next_call(model, call)
        while result is _CONTINUE:
            result = _next_call(model, call)
        out.append(result)
    return out


def _first_call(model: HybridModel, integrators: dict, run: PhaseRun) -> _Call | None:
    """Return the run before its first fast-path call, or None where its first step is not the
    fast path's (or the run cannot start as ``_HybridRun.run`` would)."""
    opt = run.options
    if not (events.FAST_PATH and opt.method == "rk45" and opt.stop_at_event and opt.max_events >= 1
            and run.duration > 1e-14):
        return None
    if model.nu and not hasattr(run.inputs, "segment_data"):
        return None
    it = events.mode_integrator(integrators, model, run.mode, opt.method)
    pending = None
    if run.schedule and run.schedule[0].source == run.mode:
        pending = run.schedule[0]
        if pending.target not in it.unguarded:
            return None  # the simulator raises
    F = fast_path.chunk_of(integrators, model, run.mode, it, opt,
                           fast_path.input_degree(run.inputs, model.nu))
    return _Call(run, _Start(run), it, F, pending, run.x0, opt.step)


def _next_call(model: HybridModel, call: _Call) -> tuple[list[Event], str | None] | str | None:
    """Make the run's next fast-path call (the loop's next iteration, as ``_HybridRun.run``
    takes it); return the events and stop reason it decides, ``_CONTINUE`` where the next step
    is another such call, or None where it is the Python loop's."""
    run, start, opt = call.run, call.start, call.run.options
    steps = call.steps + 1
    if steps > opt.max_steps or not steps + fast_path.call_budget() < opt.max_steps:
        return None
    t_sched = math.inf
    if call.pending is not None:
        if call.pending.t <= start.t + 1e-14:  # released now
            return [Event(start.t, None, run.mode, call.pending.target, "scheduled")], None
        t_sched = call.pending.t
    call.i_stop = bisect.bisect_right(start.stops, start.t + 1e-14, call.i_stop)
    ends, _ = fast_path.segment_ends(start, call.i_stop, min(t_sched, start.t_end))
    if not ends:
        return None
    F, nx = call.F, model.nx
    fast_path.write_start(F.args[0], F.segment_columns, call.x, start.t, call.h_try, ends,
                          run.inputs, model.nu, 0, run.mode)
    F.args[2][0] = len(ends)
    F.run()
    z = F.res[0][-(nx + 7):]  # the packed state after the last trial
    t_new, h_next, status, trials, done = z[nx:nx + 5].tolist()
    if not trials:
        return None
    if status == step_chunks.CROSSING:
        seg_start = float(ends[int(done) - 1]) if done else start.t
        at = fast_path.crossing_at(call.it, nx, start.breakpoint_list, F.res[1], seg_start, t_new)
        if at is None:
            return None
        tau, g = at[0], at[1]  # fired from the crossing step's start: a fresh run cannot settle
        return [Event(t_new + tau, g, run.mode, call.it.watched[g][0], "guard")], None
    if status not in (step_chunks.DONE, step_chunks.RUNNING):  # frozen: the Python loop's step
        return None
    if t_new >= start.t_end - 1e-14:  # the loop ends
        return [], None
    call.x, call.h_try, call.steps = z[:nx].copy(), h_next, steps + int(trials) - 1
    start.t = t_new
    return _CONTINUE


__all__ = ["PhaseRun", "first_switches"]
