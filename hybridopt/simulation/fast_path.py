"""The event simulator's fast path from Python: the calls of the chunks of
:mod:`~hybridopt.simulation.step_chunks` (and, through a mode's self-loop jumps, of
:mod:`~hybridopt.simulation.step_jumps`), their segments and what a call leaves to the run.

:func:`run_segments` makes one call for the simulator's run (``events._HybridRun``): the segment
ends from the run's stops (:func:`segment_ends`, the Python loop's rule), the segment columns of
its inputs, then the rows the call passed, the events it took and where it stopped; the steps
and root finding from one start in CasADi calls (:func:`step_with_guards`,
:func:`locate_crossing`) are the Python loop's own.
"""

from __future__ import annotations

import bisect
import itertools
from typing import Any

import numpy as np

from hybridopt.models import HybridModel
from hybridopt.simulation import step_chunks, step_jumps
from hybridopt.simulation.buffered import Buffered
from hybridopt.simulation.crossings import root_function, step_phi_function
from hybridopt.simulation.step_chunks import CROSSING, FROZEN, RUNNING, UNFINISHED, ModeIntegrator


class StopTable:
    """A run's stops, built once a run: the stops and each plus 1e-14 (ascending lists, searched
    by bisection), the running count of stops within 1e-14 of the one before (a window without
    any is read as it is; None when there is none at all), and which are recorded (output times
    and the end)."""

    __slots__ = ("breakpoint_array", "breakpoints", "close", "out", "plus", "stops")

    def __init__(self, stops: list[float], out_times: set[float], t_end: float, breakpoints: list[float]):
        self.breakpoints = breakpoints  # the inputs' (a plan's knots), ascending
        self.breakpoint_array: np.ndarray | None = None  # the same as an array (a jump chunk's)
        self.stops = stops
        plus = self.plus = [s + 1e-14 for s in stops]  # ascending too (rounding is monotone)
        close = [not s > p for p, s in zip(plus, stops[1:])]  # within 1e-14 of the one before
        # None where no two stops are that close (the usual case)
        self.close = list(itertools.accumulate(close, initial=0)) if any(close) else None
        # the stops equal to an output time (every output time is one of the stops), or the end
        self.out = [s in out_times or abs(s - t_end) < 1e-14 for s in stops]


def segment_ends(run: Any, i_stop: int, last: float,
                 most: int | None = None) -> tuple[list[float], list[bool]]:
    """Return the ends of the next segments from ``run.t`` (at most ``most``, by default
    ``SEGMENTS_PER_CALL``; the last at most ``last``) and whether each is a recorded time: the
    run's next stops, skipping stops within 1e-14 of the segment's start, as the Python loop
    does (lists: a few tens)."""
    C = step_chunks.SEGMENTS_PER_CALL if most is None else most
    stops, t_end, t = run.stops, run.t_end, run.t
    tab = run.stop_table
    if tab is None:
        tab = run.stop_table = StopTable(stops, run.out_set, t_end, run.breakpoint_list)
    n_stops = len(stops)
    j0 = max(i_stop, bisect.bisect_right(stops, t + 1e-14))
    m = min(C, n_stops - j0)
    close = tab.close
    if m > 0 and (close is None or close[j0 + m - 1] == close[j0]):  # none within 1e-14 of the one before
        hi = j0 + m
        # the loop's exits: the first stop at the end, or within 1e-14 of ``last``
        e = min(bisect.bisect_left(stops, t_end - 1e-14, j0, hi), bisect.bisect_left(tab.plus, last, j0, hi))
        if e < hi or m == C:
            n = e - j0 + 1 if e < hi else m
            ends = stops[j0:j0 + n]
            rec = tab.out[j0:j0 + n]
            if ends[-1] > last:
                ends[-1] = last
                rec[-1] = run.recorded(last)
            return ends, rec
    out: list[float] = []  # the loop itself, stop by stop
    cur, j = t, i_stop
    while len(out) < C and cur < t_end - 1e-14 and (not out or last > cur + 1e-14):
        while j < n_stops and stops[j] <= cur + 1e-14:
            j += 1
        cur = min(stops[j] if j < n_stops else t_end, last)
        out.append(cur)
        if cur >= last:
            break
    return out, [run.recorded(tk) for tk in out]


def call_budget() -> int:
    """Return the trial steps a fast-path call may take at most, and 8 to spare (the run takes
    the call only while its step count stays below ``max_steps`` by this much)."""
    return max(step_chunks.TRIALS_PER_CALL, step_jumps.JUMP_TRIALS_PER_CALL) + 8


def jumps_allowed(run: Any, it: ModeIntegrator) -> int:
    """Return the self-loop jumps the run's next call may take (:mod:`.step_jumps`): none for a
    run that stops at its first event or a mode without a self-loop guard; never so many that
    the run reaches ``max_events`` inside the call, nor (a plan's inputs) leaves the plan's
    phases (beyond them the inputs are found by time, which the call's columns would cost)."""
    opt = run.opt
    if opt.stop_at_event or not it.self_loop:
        return 0
    most = min(step_jumps.JUMPS_PER_CALL, opt.max_events - len(run.events) - 1)
    phases = getattr(run.inputs, "phase_count", None)
    if phases is not None:
        most = min(most, phases - 1 - run.phase)
    return max(0, most)


def run_segments(run: Any, it: Any, i_stop: int, t_sched: float,
                 h_try: float) -> tuple[float, int, float]:
    """Take the RK45 steps of the next segments of the event simulator's run
    (``events._HybridRun``, in mode integrator ``it``) in one call of the mode's chunk (through
    its self-loop jumps where the run may take them, :func:`jumps_allowed`); record the outputs
    passed and the jumps taken; return (next trial step, trial steps taken, status: DONE,
    FROZEN or UNFINISHED). The segments start at ``run.t`` and end at the run's next stops
    (skipping stops within 1e-14, as the Python loop does), at most at ``t_sched``."""
    nx, nu = run.model.nx, run.model.nu
    q = input_degree(run.inputs, nu)
    jumps = jumps_allowed(run, it)
    last_t = min(t_sched, run.t_end)
    if jumps:
        ends_a, rec = segment_ends(run, i_stop, last_t, step_jumps.JUMP_SEGMENTS_PER_CALL)
        F = _jump_chunk(run, it, q)
        _write_legs(F, run, it, h_try, ends_a, jumps)
    else:
        ends_a, rec = segment_ends(run, i_stop, last_t)
        F = _chunk(run, it, q)
        write_start(F.args[0], F.segment_columns, run.x, run.t, h_try, ends_a, run.inputs, nu,
                    run.phase, run.mode)
    n = len(ends_a)
    F.args[2][0] = n
    F.run()
    Z = F.res[0].reshape(F.width, -1, order="F")  # a view of the chunk's buffer: read before the next call
    last = Z[nx:nx + 7, -1].tolist()  # after the last trial: [t; h_try; status; trials; seg; ...]
    t_new, h_next, status, trials, done = last[0], last[1], last[2], int(last[3]), int(last[4])
    cols: list[int] = []
    times: list[float] = []
    if done:  # the trials that finish a recorded segment (the segment count steps up)
        # the count never decreases and steps by one: segment k ends at the first trial
        # whose count reaches k
        steps_up = Z[nx + 4].searchsorted(_COUNTS[1:done + 1]).tolist()
        kept = rec[:done]
        cols = [c for c, r in zip(steps_up, kept) if r]
        times = [e for e, r in zip(ends_a, kept) if r]
    before, seg_start, leg_seg = 0, run.t, 0  # trials and the start of the last jump's leg
    if jumps:
        J = F.res[2].reshape(F.jump_rows, -1, order="F")
        for g in np.flatnonzero(J[0] == 1.0).tolist():  # the jumps taken, in order
            i = bisect.bisect_left(cols, (g + 1) * F.group)  # the rows of the leg before it
            if i:
                run.record_many(times[:i], Z[:nx, cols[:i]])
                cols, times = cols[i:], times[i:]
            before, leg_seg = _jumped(run, it, J[:, g], before)
            seg_start = run.t
    if cols:
        run.record_many(times, Z[:nx, cols])
    at = None
    if status == CROSSING:
        at = crossing_at(it, nx, run.stop_table.breakpoints, F.res[1],
                         float(ends_a[done - 1]) if done > leg_seg else seg_start, t_new)
        if at is None:  # the Python loop takes that step, from the same state and trial step
            trials, status, h_next = trials - 1, FROZEN, last[5]
    if trials > before:  # the last leg's steps
        run.x, run.t = Z[:nx, -1].copy(), t_new
        run._phi_cache = None
        _off_surface(run, it)
    if at is not None:
        run.fire(it, *at)
    if status == FROZEN:  # its next step is the Python loop's
        run._python_until = float(ends_a[done])
    elif status == RUNNING:
        status = UNFINISHED
    return h_next, trials, status


def _off_surface(run: Any, it: ModeIntegrator) -> None:
    """Forget the levels the mode's guards fired at: every accepted step of a call ended with
    the guards positive (so did a crossing step, but for its own guard, whose level the event
    sets)."""
    if run.surface:
        for g in it.guard_names:
            run.surface.pop(g, None)


def _jumped(run: Any, it: ModeIntegrator, col: np.ndarray, before: int) -> tuple[int, int]:
    """Fire a jump the chunk took (its column ``col``) as the run would after the call that
    stopped at it: the state and time at the crossing step's start, the guard's event, x⁺;
    return the trials counted up to it and the segment it happened in."""
    jump = step_jumps.JumpTaken.of(col, run.model.nx, len(it.guard_names))
    if jump.trials > before:  # the steps of the leg the jump ends
        _off_surface(run, it)
    run.t, run._phi_cache = jump.t, None
    run.fire(it, jump.tau, it.guard_names[jump.guard], (jump.x_e, jump.phi_e), jump.x_plus)
    return jump.trials, jump.seg


def _write_legs(F: Buffered, run: Any, it: ModeIntegrator, h_try: float, ends: list[float],
                jumps: int) -> None:
    """Write a jump chunk's arguments: the start, each leg's segment columns (leg j's inputs
    those of the run's phase + j), the jumps allowed, the transitions' last firing times and
    the first input breakpoint after each segment's start."""
    nx, nu = run.model.nx, run.model.nu
    S = step_jumps.JUMP_SEGMENTS_PER_CALL
    z0, D = F.args[0], F.segment_columns
    write_start(z0[:nx + 7], D[:, :S], run.x, run.t, h_try, ends, run.inputs, nu, run.phase, run.mode)
    for j in range(1, jumps + 1):  # the legs after those allowed are never read
        write_columns(D[:, j * S:(j + 1) * S], run.t, ends, run.inputs, nu, run.phase + j, run.mode)
    z0[nx + 7] = 0.0
    z0[nx + 8] = jumps
    fired = run.last_fire
    z0[nx + 9:] = [fired.get((run.mode, run.mode, g), step_jumps.NEVER) for g in it.guard_names]
    tab = run.stop_table
    if tab.breakpoint_array is None:
        tab.breakpoint_array = np.array(tab.breakpoints, dtype=float)
    step_jumps.breakpoints_after(tab.breakpoint_array, [run.t, *ends[:-1]], F.args[3])


_COUNTS = np.arange(max(step_chunks.SEGMENTS_PER_CALL, step_jumps.JUMP_SEGMENTS_PER_CALL) + 1,
                    dtype=float)  # segment counts 0 … the most a call

#: rows 1-4 of a constant input's segment column (t_k = 0, 1/h = 1, lo = 0, hi = 1)
_CONSTANT_ROWS = np.array([[0.0], [1.0], [0.0], [1.0]])


def input_degree(inputs: Any, nu: int) -> int:
    """Return q, the coefficients of a segment column's polynomial, for a run's ``inputs``:
    a plan's most, else 1 (constant inputs)."""
    return int(inputs.q) if nu and hasattr(inputs, "segment_data") else 1


def write_start(z0: np.ndarray, D: np.ndarray, x: np.ndarray, t: float, h_try: float,
                ends: list[float], inputs: Any, nu: int, phase: int, mode: str) -> None:
    """Write a chunk call's start into its argument buffers: the packed state z0 = [x; t;
    h_try; RUNNING; 0; 0; h_try; 0] and the columns D of the segments from t to ``ends``
    (:func:`write_columns`)."""
    nx = len(x)
    z0[:nx] = x
    z0[nx:] = (t, h_try, RUNNING, 0.0, 0.0, h_try, 0.0)
    write_columns(D, t, ends, inputs, nu, phase, mode)


def write_columns(D: np.ndarray, t: float, ends: list[float], inputs: Any, nu: int, phase: int,
                  mode: str) -> None:
    """Write the columns D of the segments from t to ``ends``: the inputs' polynomials in
    ``phase`` and ``mode``; the columns past the last padded."""
    n = len(ends)
    if nu and hasattr(inputs, "segment_data"):
        inputs.segment_data([t, *ends[:-1]], ends, phase, mode, out=D[:, :n])
    else:  # constant inputs: every column [t_b; 0; 1; 0; 1; u]
        D[0, :n] = ends
        D[1:5, :n] = _CONSTANT_ROWS
        if nu:
            D[5:, :n] = np.asarray(inputs(float(t)), dtype=float).reshape(nu, 1)
    D[:, n:] = D[:, n - 1:n]  # padding, never reached


def chunk_of(integrators: dict, model: HybridModel, mode: str, it: ModeIntegrator, opt: Any,
             q: int) -> Buffered:
    """Return the buffered :func:`~.step_chunks.chunk_function` of ``mode`` for the simulator's
    options ``opt`` and input degree q, from the cache ``integrators`` (built once a model)."""
    trials, segments = step_chunks.TRIALS_PER_CALL, step_chunks.SEGMENTS_PER_CALL
    key = ("rk45 chunk", mode, q, opt.atol, opt.rtol, opt.max_step, opt.event_tol, trials, segments)
    F = integrators.get(key)
    if F is None:
        F = integrators[key] = _buffered_chunk(step_chunks.chunk_function(
            it.step, it.phi, it.c, model.nx, model.nu, q, opt.atol, opt.rtol, opt.max_step,
            opt.event_tol, trials, segments), segments, model.nx + 7)
    return F


def _buffered_chunk(fn: Any, columns: int, width: int) -> Buffered:
    """Return a chunk Function on buffers, with a view of its segment columns (``columns`` of
    them) and the size of its packed state."""
    F = Buffered(fn)
    F.segment_columns = F.args[1].reshape(-1, columns, order="F")  # a view of D's buffer
    F.width = width
    return F


def _chunk(run: Any, it: Any, q: int) -> Buffered:
    """Return the run's buffered chunk of its mode (built once a model)."""
    return chunk_of(run.integrators, run.model, run.mode, it, run.opt, q)


def _jump_chunk(run: Any, it: ModeIntegrator, q: int) -> Buffered:
    """Return the run's buffered :func:`~.step_jumps.jump_chunk_function` of its mode (built
    once a model and its options)."""
    opt, model = run.opt, run.model
    trials, segments = step_jumps.JUMP_TRIALS_PER_CALL, step_jumps.JUMP_SEGMENTS_PER_CALL
    key = ("rk45 jump chunk", run.mode, q, opt.atol, opt.rtol, opt.max_step, opt.event_tol,
           opt.zeno_interval, trials, segments, step_jumps.JUMPS_PER_CALL)
    F = run.integrators.get(key)
    if F is None:
        jump = model.jump_function(run.mode, run.mode)
        fn = step_jumps.jump_chunk_function(
            it.step, it.phi, jump, step_jumps.self_loops(it, run.mode), it.c, model.nx, model.nu, q,
            opt.atol, opt.rtol, opt.max_step, opt.event_tol, opt.zeno_interval, trials, segments,
            step_jumps.JUMPS_PER_CALL)
        ng = len(it.guard_names)
        F = _buffered_chunk(fn, segments * (step_jumps.JUMPS_PER_CALL + 1), model.nx + 9 + ng)
        F.jump_rows = step_jumps.jump_column_size(model.nx, ng)
        groups = F.res[2].size // F.jump_rows + 1  # a jump column after every group but the last
        F.group = F.res[0].size // F.width // groups  # the trials a group
        run.integrators[key] = F
    return F


def crossing_at(it: Any, nx: int, bps: list[float], E: np.ndarray, start: float,
                t: float) -> tuple[float, str, tuple[np.ndarray, np.ndarray]] | None:
    """Return the crossing a chunk stopped at, (τ, guard, (x_e, φ(x_e))), from its crossing
    stage's output E, or None where the Python loop must take the step itself: the root finder
    not done, τ = 0, or one of the inputs' breakpoints ``bps`` in (start, t] (the segment's
    polynomial, that of the interval its ``start`` lies in, may not be the one the Python step
    from t would take)."""
    ng = len(it.guard_names)
    if E[6] != 1.0 or not E[7] > 0.0:
        return None
    if bps and bisect.bisect_right(bps, start) != bisect.bisect_right(bps, t):
        return None
    k = 0 if ng == 1 else int(np.argmax(E[9 + nx + ng:]))  # the one-hot crossing guard
    return float(E[7]), it.guard_names[k], (E[9:9 + nx].copy(), E[9 + nx:9 + nx + ng].copy())


def segment_column(run: Any, t: float) -> tuple[np.ndarray, int]:
    """Return the segment column of the inputs' polynomial at a step from ``t`` (its interval's,
    in the run's phase and mode) and its q; kept for the steps and root finding from one start."""
    key = (t, run.phase, run.mode)
    cached = run._column
    if cached is None or cached[0] != key:
        nu = run.model.nu
        q = input_degree(run.inputs, nu)
        d = np.empty((5 + nu * q, 1))
        write_columns(d, t, [t], run.inputs, nu, run.phase, run.mode)
        cached = run._column = (key, d[:, 0], q)
    return cached[1], cached[2]


def step_with_guards(run: Any, it: Any, t: float, x: np.ndarray, h: float) -> np.ndarray:
    """Return [x_new; err; φ(x); φ(x_new)] of the run's step from (t, x) of length h (one
    buffered call of :func:`step_phi_function`)."""
    d, q = segment_column(run, t)
    key = ("rk45 step phi", run.mode, q)
    fn = run.integrators.get(key)
    if fn is None:
        fn = run.integrators[key] = Buffered(step_phi_function(
            it.step, it.phi, it.c, run.model.nx, run.model.nu, q))
    return fn.first(x, t, h, d)


def locate_crossing(run: Any, it: Any, k: int, h: float, fa: float, fb: float, level: float) -> float:
    """``events._find_root`` of φ_k(step(x, τ)) − level on [0, h] for a run's step from
    (run.t, run.x), its iterations in calls of :func:`root_function`."""
    d, q = segment_column(run, run.t)
    key = ("illinois", run.mode, q, run.opt.event_tol)
    R = run.integrators.get(key)
    if R is None:
        R = run.integrators[key] = Buffered(root_function(
            it.step, it.phi, it.c, run.model.nx, run.model.nu, q, run.opt.event_tol))
    sel = np.zeros(len(it.guard_names))
    sel[k] = 1.0
    r = np.array([0.0, h, fa, fb, 0.0, 0.0, 0.0, 0.0, level])
    while r[6] == 0:
        r = R.first(r, run.x, run.t, d, sel)
    return float(r[7])


__all__ = ["StopTable", "chunk_of", "crossing_at", "input_degree", "locate_crossing", "run_segments",
           "segment_column", "segment_ends", "step_with_guards", "write_start"]
