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
(*crossing*); the same call then locates the crossing (:func:`crossings.crossing_stage`) and
the simulator fires the event from it, without the Python step. A frozen or unfinished segment
leaves the state, time and trial step where the Python loop picks them up
(:mod:`~hybridopt.simulation.fast_path` makes the calls), so a run with the fast path takes the
same steps as one without it. Skipped trials (segment done, or frozen) are not evaluated (a
CasADi ``if_else`` Switch).

The packed state ``z = [x; t; h_try; status; trials; seg; h_event; above]``: status 0
running, 1 segment done, 2 frozen, 3 unfinished after ``K`` trials, 4 crossing (``h_event``
the trial step the crossing step was taken with; ``above`` 1 where every watched guard is
above zero at x). A segment's data column
``[t_b; t_k; 1/h_k; lo; hi; C (nu·q, column-major by power)]``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from hybridopt.models import HybridModel
from hybridopt.simulation.buffered import Buffered
from hybridopt.simulation.crossings import CSE, crossing_stage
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
        #: a watched guard fires the mode's self-loop (the fast path may take its jumps, :mod:`.step_jumps`)
        self.self_loop = any(self.watched[g][0] == mode for g in self.guard_names)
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


def group_step(trial: ca.Function, nx: int, rows: int, segments: int, extra: int = 0,
               legs: int = 1) -> tuple[ca.Function, int]:
    """Return the chunk's step by a group of G trials, (z, D, n) ↦ (z after the group, its G
    columns), and G (:func:`group_size`).

    The G trials are evaluated unconditionally in SX (a trial after a freeze or the last
    segment leaves the state as it is); the group is skipped (a CasADi Switch) once the run
    froze or finished. It reads the data columns of the G + 1 segments it may reach
    (seg … seg + G) from D by a parametric index. ``extra`` entries after the packed state pass
    through the trials; with ``legs`` > 1, D holds ``legs`` blocks of ``segments`` columns and
    the group reads block z[nx + 7] (a run's stretch between jumps, :mod:`.step_jumps`)."""
    G = group_size(trial)
    width = nx + 7 + extra
    zs, Ws, ns = ca.SX.sym("z", width), ca.SX.sym("W", rows, G + 1), ca.SX.sym("n")
    z, cols = zs, []
    for k in range(G):
        # the segment reached, counted from the window's first: at most k after k trials (a
        # trial moves on by one segment at most), so trial k reads one of columns 0 … k
        local = z[nx + 4] - zs[nx + 4]
        d = Ws[:, k]
        for i in range(k - 1, -1, -1):
            d = ca.if_else(local == i, Ws[:, i], d)
        # a run that froze or finished is left as it is
        z = ca.vertcat(trial(z[:nx + 7], d, ns), zs[nx + 7:]) if extra else trial(z, d, ns)
        cols.append(z)
    group = ca.Function("rk45_group", [zs, Ws, ns], [ca.horzcat(*cols)], CSE)
    # a group with its window read (the G + 1 columns it may reach, clipped, by a parametric
    # index), skipped with the read (a Switch) once the run froze or finished; a Function of
    # its own so that the chunk is one call node a group (built from Python: ~30 µs a node)
    z, D, n = ca.MX.sym("z", width), ca.MX.sym("D", rows, segments * legs), ca.MX.sym("n")
    first = ca.fmin(z[nx + 4] + ca.DM(np.repeat(np.arange(G + 1), rows)), segments - 1)
    if legs > 1:
        first = first + z[nx + 7] * segments
    W = ca.reshape(D[first * rows + ca.DM(np.tile(np.arange(rows), G + 1))], rows, G + 1)
    read = ca.Function("rk45_group_read", [z, D, n], [group(z, W, n)])
    rest = ca.Function("rk45_rest", [z, D, n], [ca.repmat(z, 1, G)])
    Zg = ca.Function.if_else("maybe_rk45_group", read, rest)(z[nx + 2] == RUNNING, z, D, n)
    return ca.Function("rk45_group_step", [z, D, n], [Zg[:, G - 1], Zg]), G


def chunk_function(step: ca.Function, phi: ca.Function, c: tuple[float, ...], nx: int, nu: int,
                   q: int, atol: float, rtol: float, max_step: float, event_tol: float,
                   trials: int = TRIALS_PER_CALL, segments: int = SEGMENTS_PER_CALL) -> ca.Function:
    """Return F(z0, D, n) ↦ (Z, E): at most ``trials`` RK45 trial steps through the first n ≤
    ``segments`` segments (the columns of D), stopping at a freeze or a crossing; column k of Z
    is the packed state ``[x; t; h_try; status; trials; seg; h_event; above]`` after trial k, E the
    crossing's (:func:`crossings.crossing_stage`, zeros when the run did not stop at one).
    The trials run in groups (:func:`group_step`)."""
    rows = 5 + nu * q
    trial = _trial(step, phi, c, nx, nu, q, atol, rtol, max_step)
    step_group, G = group_step(trial, nx, rows, segments)
    z, D, n = ca.MX.sym("z", nx + 7), ca.MX.sym("D", rows, segments), ca.MX.sym("n")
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


__all__ = ["CROSSING", "CSE", "DONE", "FROZEN", "RUNNING", "SEGMENTS_PER_CALL", "TRIALS_PER_CALL",
           "UNFINISHED", "ModeIntegrator", "chunk_function", "group_size", "group_step"]
