"""The event simulator's CasADi Functions: each mode's step (:class:`ModeIntegrator`) and the
fast path, many adaptive Dormand–Prince steps in one call.

A *segment* is the stretch between two consecutive stops of the simulation (output times,
input breakpoints, a scheduled switch, the end), in one mode and inside one interval of the
plan's inputs, so the input there is one polynomial ``u(s) = Σ_m C_m s^m`` of the interval's
own time ``s = (clip(t, lo, hi) − t_k) / h_k``. :func:`chunk_function` returns a Function that
runs the simulator's RK45 step control (the same error norm, step factors and limits as
``_HybridRun.accept``) over ``C`` segments, at most ``K`` trial steps each, and stops
(*freezes*) before the first trial step the Python loop must see itself:

- an accepted step that ends with a watched guard at φ ≤ 0 (a surface, two guards, a guard
  that started at or below zero),
- a non-finite state or error, or a step size underflow.

An accepted step that ends with exactly one watched guard below zero, from a state with every
watched guard above zero (the others still above zero), stops the run at its start too
(*crossing*); the same
call then locates the crossing (:func:`crossings.crossing_stage`) and the simulator fires the
event from it, without the Python step. A frozen or unfinished segment leaves the state, time
and trial step where the Python loop picks them up, so a run with the fast path takes the same
steps as one without it. Skipped trials (segment done, or frozen) are not evaluated (a CasADi
``if_else`` Switch).

The packed state ``z = [x; t; h_try; status; trials; seg; h_event; above]``: status 0
running, 1 segment done, 2 frozen, 3 unfinished after ``K`` trials, 4 crossing (``h_event``
the trial step the crossing step was taken with; ``above`` 1 where every watched guard is
above zero at x). A segment's data column
``[t_b; t_k; 1/h_k; lo; hi; C (nu·q, column-major by power)]``.
"""

from __future__ import annotations

import bisect
import itertools
from typing import Any

import casadi as ca
import numpy as np

from hybridopt.models import HybridModel
from hybridopt.simulation.buffered import Buffered
from hybridopt.simulation.crossings import (
    ROOT_ITERATIONS,
    crossing_stage,
    root_function,
    step_phi_function,
)
from hybridopt.simulation.crossings import stage_inputs as _stage_inputs

# Dormand–Prince 5(4) tableau
_DP_C = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0)
_DP_A = (
    (),
    (1 / 5,),
    (3 / 40, 9 / 40),
    (44 / 45, -56 / 15, 32 / 9),
    (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
    (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
    (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84),
)
_DP_B5 = (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0.0)
_DP_B4 = (5179 / 57600, 0.0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100, 1 / 40)
_RK4_C = (0.0, 0.5, 1.0)

#: SX Functions with their common subexpressions computed once (the same values, ~8 % fewer
#: instructions in a trial step: repeated constants, the step's shared terms)
CSE = {"cse": True}


class ModeIntegrator:
    """One mode's stepping Functions (state, stage inputs, step length) and watched guards."""

    def __init__(self, model: HybridModel, mode: str, method: str):
        f = model.dynamics_function(mode)
        x = ca.SX.sym("x", model.nx)
        h = ca.SX.sym("h")
        nu = model.nu
        if method == "rk4":
            U = ca.SX.sym("U", nu, 3)
            k1 = f(x, U[:, 0])
            k2 = f(x + h / 2 * k1, U[:, 1])
            k3 = f(x + h / 2 * k2, U[:, 1])
            k4 = f(x + h * k3, U[:, 2])
            xn = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            self.step = ca.Function(f"rk4_{mode}", [x, U, h], [xn, ca.DM.zeros(model.nx)], CSE)
            self.c = _RK4_C
        elif method == "rk45":
            U = ca.SX.sym("U", nu, 6)
            ks = []
            for i in range(7):
                xi = x + h * sum((a * k for a, k in zip(_DP_A[i], ks)), ca.SX.zeros(model.nx))
                ks.append(f(xi, U[:, min(i, 5)]))
            x5 = x + h * sum((b * k for b, k in zip(_DP_B5, ks)), ca.SX.zeros(model.nx))
            x4 = x + h * sum((b * k for b, k in zip(_DP_B4, ks)), ca.SX.zeros(model.nx))
            self.step = ca.Function(f"dp45_{mode}", [x, U, h], [x5, x5 - x4], CSE)
            self.c = _DP_C
        else:
            raise ValueError(f"unknown integration method {method!r}; use 'rk45' or 'rk4'")
        self.f = f
        contact = set(model.modes[mode].contact)
        #: guard name -> list of (target, transition) that it can fire
        self.watched: dict[str, list[str]] = {}
        self.unguarded: list[str] = []
        for (src, dst), tr in model.transitions.items():
            if src != mode:
                continue
            if tr.guard is None:
                self.unguarded.append(dst)
            elif tr.guard not in contact:
                self.watched.setdefault(tr.guard, []).append(dst)
        self.guard_names = list(self.watched)
        phis = [model.guards[g] for g in self.guard_names]
        self.phi = ca.Function(f"phi_{mode}", [model.x], [ca.vertcat(*phis) if phis else ca.DM.zeros(0)])
        #: the same Functions called from Python through bound buffers (:mod:`.buffered`)
        self.call_step = Buffered(self.step)
        self.call_phi = Buffered(self.phi)


#: trial steps a call (at most), segments a call (at most), and the SX work of a trial group
TRIALS_PER_CALL = 64
SEGMENTS_PER_CALL = 48
GROUP_INSTRUCTIONS = 2400

RUNNING, DONE, FROZEN, UNFINISHED, CROSSING = 0.0, 1.0, 2.0, 3.0, 4.0


def _trial(step: ca.Function, phi: ca.Function, c: tuple[float, ...], nx: int, nu: int, q: int,
           atol: float, rtol: float, max_step: float) -> ca.Function:
    """Return one RK45 trial step (z, d, n) ↦ z' in segment ``seg`` of data column d (SX).

    z = [x; t; h_try; status; trials; seg; h_event; above]; a run that is not RUNNING is left
    as it is; a segment entered at its end (zero length) is passed without a step; an accepted
    step that reaches the segment's end moves on to segment seg + 1, and status becomes DONE
    when that was the last of n. An accepted step that ends with exactly one watched guard
    below zero, all above zero at its start (``above`` = 1; the others still above zero),
    stops the run where the step starts (CROSSING, h_try the accepted step's next, h_event the
    trial's own h_try): :func:`crossings.crossing_stage` locates it; any other step that ends
    with a guard at or below zero freezes the run. Each entry of z' is one selection between
    its value in z and the step's (the three cases are exclusive), so a trial costs the step
    and its control, not three copies of the state."""
    z = ca.SX.sym("z", nx + 7)
    d = ca.SX.sym("d", 5 + nu * q)
    n = ca.SX.sym("n")
    x, t, h_try, status_in, trials, seg = z[:nx], z[nx], z[nx + 1], z[nx + 2], z[nx + 3], z[nx + 4]
    tb = d[0]
    go = status_in == RUNNING
    passing = t >= tb  # the segment entered at its end
    stepping = ca.logic_and(go, ca.logic_not(passing))
    h = ca.fmin(h_try, tb - t)
    xn, err = step(x, _stage_inputs(d, t, h, c, nu, q), h)
    scale = atol + rtol * ca.fmax(ca.fabs(x), ca.fabs(xn))
    e = ca.mmax(ca.fabs(err) / scale)
    finite = ca.logic_and(e < ca.inf, ca.mmax(ca.fabs(xn)) < ca.inf)  # False for NaN too
    factor = ca.fmin(5.0, ca.fmax(0.2, 0.9 * e ** -0.2))  # e = 0: 0.9·inf, so 5
    reject = e > 1.0
    h_rej = h * ca.fmin(factor, 0.5)
    g = phi(xn)
    ng = g.numel()
    on_guard = ca.mmin(g) <= 0 if ng else ca.SX(0)
    if ng:  # one guard crossed, all above zero where the step started, the others still
        below = g < 0
        simple = ca.logic_and(ca.logic_and(ca.sum1(below) == 1, ca.sum1(g > 0) == ng - 1),
                              z[nx + 6] == 1)
    else:
        simple = ca.SX(0)
    crossing = ca.logic_and(ca.logic_and(finite, ca.logic_not(reject)), simple)
    freeze = ca.logic_or(ca.logic_not(finite), ca.if_else(
        reject, h_rej < 1e-14, ca.logic_and(on_guard, ca.logic_not(simple))))
    accept = ca.logic_and(ca.logic_and(ca.logic_not(freeze), ca.logic_not(reject)),
                          ca.logic_not(crossing))
    done = ca.logic_and(accept, ca.logic_not(t + h < tb - 1e-14))
    moved = ca.logic_and(stepping, accept)  # the state moves to the step's end
    t_acc = ca.if_else(done, tb, t + h)
    h_acc = ca.fmin(h * factor, max_step)
    h_out = ca.if_else(freeze, h_try, ca.if_else(reject, h_rej, h_acc))
    status_step = ca.if_else(freeze, FROZEN, ca.if_else(crossing, CROSSING,
                                                        ca.if_else(seg + done >= n, DONE, RUNNING)))
    status_pass = ca.if_else(seg + 1 >= n, DONE, RUNNING)
    out = ca.vertcat(
        ca.if_else(moved, xn, x),
        ca.if_else(moved, t_acc, t),
        ca.if_else(stepping, h_out, h_try),
        ca.if_else(go, ca.if_else(passing, status_pass, status_step), status_in),
        trials + ca.logic_and(stepping, ca.logic_not(freeze)),
        seg + ca.logic_and(go, ca.logic_or(passing, done)),
        ca.if_else(ca.logic_and(stepping, crossing), h_try, z[nx + 5]),
        ca.if_else(moved, 1, z[nx + 6]))  # an accepted step ends above every guard
    return ca.Function("rk45_trial", [z, d, n], [out], CSE)


def group_size(trial: ca.Function) -> int:
    """Trials a group evaluates unconditionally (in SX): about ``GROUP_INSTRUCTIONS`` of work,
    against the ~0.3 µs a skipped group (a Switch) costs; 1 for expensive dynamics."""
    return int(min(8, max(1, GROUP_INSTRUCTIONS // max(1, trial.n_instructions()))))


def chunk_function(step: ca.Function, phi: ca.Function, c: tuple[float, ...], nx: int, nu: int,
                   q: int, atol: float, rtol: float, max_step: float, event_tol: float,
                   trials: int = TRIALS_PER_CALL, segments: int = SEGMENTS_PER_CALL) -> ca.Function:
    """Return F(z0, D, n) ↦ (Z, E): at most ``trials`` RK45 trial steps through the first n ≤
    ``segments`` segments (the columns of D), stopping at a freeze or a crossing; column k of Z
    is the packed state ``[x; t; h_try; status; trials; seg; h_event; above]`` after trial k, E the
    crossing's (:func:`crossings.crossing_stage`, zeros when the run did not stop at one).

    The trials run in groups of G (:func:`group_size`) evaluated unconditionally in SX (a trial
    after a freeze or the last segment leaves the state as it is); a group is skipped (a
    CasADi Switch) once the run froze or finished. A group reads the data columns of the G + 1
    segments it may reach (seg … seg + G) from D by a parametric index."""
    rows = 5 + nu * q
    trial = _trial(step, phi, c, nx, nu, q, atol, rtol, max_step)
    G = group_size(trial)
    zs, Ws, ns = ca.SX.sym("z", nx + 7), ca.SX.sym("W", rows, G + 1), ca.SX.sym("n")
    z, cols = zs, []
    for k in range(G):
        # the segment reached, counted from the window's first: at most k after k trials (a
        # trial moves on by one segment at most), so trial k reads one of columns 0 … k
        local = z[nx + 4] - zs[nx + 4]
        d = Ws[:, k]
        for i in range(k - 1, -1, -1):
            d = ca.if_else(local == i, Ws[:, i], d)
        z = trial(z, d, ns)  # a run that froze or finished is left as it is
        cols.append(z)
    group = ca.Function("rk45_group", [zs, Ws, ns], [ca.horzcat(*cols)], CSE)
    # a group with its window read (the G + 1 columns it may reach, clipped, by a parametric
    # index), skipped with the read (a Switch) once the run froze or finished; a Function of
    # its own so that the chunk is one call node a group (built from Python: ~30 µs a node)
    z, D, n = ca.MX.sym("z", nx + 7), ca.MX.sym("D", rows, segments), ca.MX.sym("n")
    first = ca.fmin(z[nx + 4] + ca.DM(np.repeat(np.arange(G + 1), rows)), segments - 1)
    W = ca.reshape(D[first * rows + ca.DM(np.tile(np.arange(rows), G + 1))], rows, G + 1)
    read = ca.Function("rk45_group_read", [z, D, n], [group(z, W, n)])
    rest = ca.Function("rk45_rest", [z, D, n], [ca.repmat(z, 1, G)])
    Zg = ca.Function.if_else("maybe_rk45_group", read, rest)(z[nx + 2] == RUNNING, z, D, n)
    step_group = ca.Function("rk45_group_step", [z, D, n], [Zg[:, G - 1], Zg])
    z0 = ca.MX.sym("z0", nx + 7)
    g0 = phi(z0[:nx])  # whether every watched guard is above zero at the start
    zk, out = ca.vertcat(z0[:nx + 6], ca.mmin(g0) > 0 if g0.numel() else 0), []
    for _ in range(-(-trials // G)):
        zk, Zg = step_group(zk, D, n)
        out.append(Zg)
    if phi.size1_out(0):
        stage = crossing_stage(step, phi, c, nx, nu, q, event_tol, segments)
        none = ca.Function("no_crossing", [z, D], [ca.DM.zeros(stage.size1_out(0))])
        E = ca.Function.if_else("maybe_crossing", stage, none)(zk[nx + 2] == CROSSING, zk, D)
    else:  # no watched guard: never a crossing
        E = ca.MX(ca.DM.zeros(9 + nx))
    return ca.Function("rk45_chunk", [z0, D, n], [ca.horzcat(*out), E])


def segment_columns(run: Any, starts: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, int]:
    """Return the segment columns of a run's inputs (a plan's, or constant) and their q."""
    nu, n = run.model.nu, len(starts)
    inputs = run.inputs
    if nu and hasattr(inputs, "segment_data"):
        return inputs.segment_data(starts, ends, run.phase, run.mode), int(inputs.q)
    D = np.zeros((5 + nu, n))
    D[0], D[2], D[4] = ends, 1.0, 1.0
    if nu:
        D[5:] = np.asarray(inputs(float(starts[0])), dtype=float).reshape(nu, 1)
    return D, 1


class StopTable:
    """A run's stops, built once a run: the stops and each plus 1e-14 (ascending lists, searched
    by bisection), the running count of stops within 1e-14 of the one before (a window without
    any is read as it is), and which are recorded (output times and the end)."""

    __slots__ = ("breakpoints", "close", "out", "plus", "stops")

    def __init__(self, stops: list[float], out_times: set[float], t_end: float, breakpoints: list[float]):
        self.breakpoints = breakpoints  # the inputs' (a plan's knots), ascending
        self.stops = stops
        plus = self.plus = [s + 1e-14 for s in stops]  # ascending too (rounding is monotone)
        self.close = list(itertools.accumulate((not s > p for p, s in zip(plus, stops[1:])), initial=0))
        # the stops equal to an output time (every output time is one of the stops), or the end
        self.out = [s in out_times or abs(s - t_end) < 1e-14 for s in stops]


def segment_ends(run: Any, i_stop: int, last: float) -> tuple[list[float], list[bool]]:
    """Return the ends of the next segments from ``run.t`` (at most ``SEGMENTS_PER_CALL``, the
    last at most ``last``) and whether each is a recorded time: the run's next stops, skipping
    stops within 1e-14 of the segment's start, as the Python loop does (lists: a few tens)."""
    C, stops, t_end, t = SEGMENTS_PER_CALL, run.stops, run.t_end, run.t
    tab = run.stop_table
    if tab is None:
        tab = run.stop_table = StopTable(stops, run.out_set, t_end, run.breakpoint_list)
    n_stops = len(stops)
    j0 = max(i_stop, bisect.bisect_right(stops, t + 1e-14))
    m = min(C, n_stops - j0)
    if m > 0 and tab.close[j0 + m - 1] == tab.close[j0]:  # consecutive stops, none within 1e-14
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


def run_segments(run: Any, it: Any, i_stop: int, t_sched: float,
                 h_try: float) -> tuple[float, int, float]:
    """Take the RK45 steps of up to ``SEGMENTS_PER_CALL`` segments of the event simulator's run
    (``events._HybridRun``, in mode integrator ``it``), at most ``TRIALS_PER_CALL`` trials, in
    one call of :func:`chunk_function`; record the outputs passed; return (next trial step,
    trial steps taken, status: DONE, FROZEN or UNFINISHED). The segments start at ``run.t``
    and end at the run's next stops (skipping stops within 1e-14, as the Python loop does), at
    most at ``t_sched``."""
    ends_a, rec = segment_ends(run, i_stop, min(t_sched, run.t_end))
    n = len(ends_a)
    nx = run.model.nx
    F = _chunk(run, it, input_degree(run.inputs, run.model.nu))
    write_start(F.args[0], F.segment_columns, run.x, run.t, h_try, ends_a, run.inputs,
                run.model.nu, run.phase, run.mode)
    F.args[2][0] = n
    F.run()
    Z = F.res[0].reshape(nx + 7, -1, order="F")  # a view of the chunk's buffer: read before the next call
    last = Z[nx:, -1].tolist()  # the packed state after the last trial: [t; h_try; status; trials; seg; ...]
    t_new, h_next, status, trials, done = last[0], last[1], last[2], int(last[3]), int(last[4])
    if done:  # the trials that finish a recorded segment (the segment count steps up)
        # the count never decreases and steps by one: segment k ends at the first trial
        # whose count reaches k
        steps_up = Z[nx + 4].searchsorted(_COUNTS[1:done + 1]).tolist()
        kept = rec[:done]
        cols = [c for c, r in zip(steps_up, kept) if r]
        times = [e for e, r in zip(ends_a, kept) if r]
        if cols:
            run.record_many(times, Z[:nx, cols])
    at = None
    if status == CROSSING:
        at = crossing_at(it, nx, run.stop_table.breakpoints, F.res[1],
                         float(ends_a[done - 1]) if done else run.t, t_new)
        if at is None:  # the Python loop takes that step, from the same state and trial step
            trials, status, h_next = trials - 1, FROZEN, last[5]
    if trials:
        run.x, run.t = Z[:nx, -1].copy(), t_new
        run._phi_cache = None
        # every accepted step ended with the guards positive; so did the crossing step, but for
        # its own guard, whose level the event sets
        if run.surface:
            for g in it.guard_names:
                run.surface.pop(g, None)
    if at is not None:
        run.fire(it, *at)
    if status == FROZEN:  # its next step is the Python loop's
        run._python_until = float(ends_a[done])
    elif status == RUNNING:
        status = UNFINISHED
    return h_next, trials, status


_COUNTS = np.arange(SEGMENTS_PER_CALL + 1, dtype=float)  # segment counts 0 … the most a call

#: rows 1-4 of a constant input's segment column (t_k = 0, 1/h = 1, lo = 0, hi = 1)
_CONSTANT_ROWS = np.array([[0.0], [1.0], [0.0], [1.0]])


def input_degree(inputs: Any, nu: int) -> int:
    """Return q, the coefficients of a segment column's polynomial, for a run's ``inputs``:
    a plan's most, else 1 (constant inputs)."""
    return int(inputs.q) if nu and hasattr(inputs, "segment_data") else 1


def write_start(z0: np.ndarray, D: np.ndarray, x: np.ndarray, t: float, h_try: float,
                ends: list[float], inputs: Any, nu: int, phase: int, mode: str) -> None:
    """Write a chunk call's start into its argument buffers: the packed state z0 = [x; t;
    h_try; RUNNING; 0; 0; h_try; 0] and the columns D of the segments from t to ``ends`` (the
    inputs' polynomials in ``phase`` and ``mode``; the columns past the last padded)."""
    nx, n = len(x), len(ends)
    z0[:nx] = x
    z0[nx:] = (t, h_try, RUNNING, 0.0, 0.0, h_try, 0.0)
    if nu and hasattr(inputs, "segment_data"):
        inputs.segment_data([t, *ends[:-1]], ends, phase, mode, out=D[:, :n])
    else:  # constant inputs: every column [t_b; 0; 1; 0; 1; u] (as segment_columns)
        D[0, :n] = ends
        D[1:5, :n] = _CONSTANT_ROWS
        if nu:
            D[5:, :n] = np.asarray(inputs(float(t)), dtype=float).reshape(nu, 1)
    D[:, n:] = D[:, n - 1:n]  # padding, never reached


def chunk_of(integrators: dict, model: HybridModel, mode: str, it: ModeIntegrator, opt: Any,
             q: int) -> Buffered:
    """Return the buffered :func:`chunk_function` of ``mode`` for the simulator's options
    ``opt`` and input degree q, from the cache ``integrators`` (built once a model)."""
    key = ("rk45 chunk", mode, q, opt.atol, opt.rtol, opt.max_step, opt.event_tol,
           TRIALS_PER_CALL, SEGMENTS_PER_CALL)
    F = integrators.get(key)
    if F is None:
        F = integrators[key] = Buffered(chunk_function(
            it.step, it.phi, it.c, model.nx, model.nu, q, opt.atol, opt.rtol, opt.max_step,
            opt.event_tol, TRIALS_PER_CALL, SEGMENTS_PER_CALL))
        F.segment_columns = F.args[1].reshape(-1, SEGMENTS_PER_CALL, order="F")  # a view of D's buffer
    return F


def _chunk(run: Any, it: Any, q: int) -> Buffered:
    """Return the run's buffered :func:`chunk_function` of its mode (built once a model)."""
    return chunk_of(run.integrators, run.model, run.mode, it, run.opt, q)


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
        D, q = segment_columns(run, np.array([t]), np.array([t]))
        cached = run._column = (key, D[:, 0].copy(), q)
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


__all__ = ["CROSSING", "DONE", "FROZEN", "ROOT_ITERATIONS", "RUNNING", "SEGMENTS_PER_CALL", "TRIALS_PER_CALL",
           "UNFINISHED", "ModeIntegrator", "chunk_function", "chunk_of", "crossing_at", "input_degree",
           "locate_crossing", "root_function", "run_segments", "segment_column", "segment_columns",
           "segment_ends", "step_phi_function", "step_with_guards", "write_start"]
