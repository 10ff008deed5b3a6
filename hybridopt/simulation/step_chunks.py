"""The event simulator's CasADi Functions: each mode's step (:class:`ModeIntegrator`) and the
fast path, many adaptive Dormand–Prince steps in one call.

A *segment* is the stretch between two consecutive stops of the simulation (output times,
input breakpoints, a scheduled switch, the end), in one mode and inside one interval of the
plan's inputs, so the input there is one polynomial ``u(s) = Σ_m C_m s^m`` of the interval's
own time ``s = (clip(t, lo, hi) − t_k) / h_k``. :func:`chunk_function` returns a Function that
runs the simulator's RK45 step control (the same error norm, step factors and limits as
``_HybridRun.accept``) over ``C`` segments, at most ``K`` trial steps each, and stops
(*freezes*) before the first trial step the Python loop must see itself:

- an accepted step that ends with a watched guard at φ ≤ 0 (a crossing to locate, a surface),
- a non-finite state or error, or a step size underflow.

A frozen or unfinished segment leaves the state, time and trial step where the Python loop
picks them up, so a run with the fast path takes the same steps as one without it. Skipped
trials (segment done, or frozen) are not evaluated (a CasADi ``if_else`` Switch).

The packed state ``z = [x; t; h_try; status; trials]``: status 0 running, 1 segment done,
2 frozen, 3 unfinished after ``K`` trials. A segment's data column
``[t_b; t_k; 1/h_k; lo; hi; C (nu·q, column-major by power)]``.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from hybridopt.models import HybridModel
from hybridopt.simulation.buffered import Buffered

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
            self.step = ca.Function(f"rk4_{mode}", [x, U, h], [xn, ca.DM.zeros(model.nx)])
            self.c = _RK4_C
        elif method == "rk45":
            U = ca.SX.sym("U", nu, 6)
            ks = []
            for i in range(7):
                xi = x + h * sum((a * k for a, k in zip(_DP_A[i], ks)), ca.SX.zeros(model.nx))
                ks.append(f(xi, U[:, min(i, 5)]))
            x5 = x + h * sum((b * k for b, k in zip(_DP_B5, ks)), ca.SX.zeros(model.nx))
            x4 = x + h * sum((b * k for b, k in zip(_DP_B4, ks)), ca.SX.zeros(model.nx))
            self.step = ca.Function(f"dp45_{mode}", [x, U, h], [x5, x5 - x4])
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

RUNNING, DONE, FROZEN, UNFINISHED = 0.0, 1.0, 2.0, 3.0


def _stage_inputs(d: ca.SX, t: ca.SX, h: ca.SX, c: tuple[float, ...], nu: int, q: int) -> ca.SX:
    """Return the inputs at the stages t + c_i h of a segment's polynomial (nu × stages)."""
    if not nu:
        return ca.SX(0, len(c))
    coef = ca.reshape(d[5:], nu, q)
    lo, hi, tk, ih = d[3], d[4], d[1], d[2]
    cols = []
    for ci in c:
        s = (ca.fmin(ca.fmax(t + ci * h, lo), hi) - tk) * ih
        u = coef[:, q - 1]
        for m in range(q - 2, -1, -1):  # Horner
            u = u * s + coef[:, m]
        cols.append(u)
    return ca.horzcat(*cols)


def _trial(step: ca.Function, phi: ca.Function, c: tuple[float, ...], nx: int, nu: int, q: int,
           atol: float, rtol: float, max_step: float) -> ca.Function:
    """Return one RK45 trial step (z, d, n) ↦ z' in segment ``seg`` of data column d (SX).

    z = [x; t; h_try; status; trials; seg]; an accepted step that reaches the segment's end
    moves on to segment seg + 1, and status becomes DONE when that was the last of n."""
    z = ca.SX.sym("z", nx + 5)
    d = ca.SX.sym("d", 5 + nu * q)
    n = ca.SX.sym("n")
    x, t, h_try, trials, seg = z[:nx], z[nx], z[nx + 1], z[nx + 3], z[nx + 4]
    tb = d[0]
    h = ca.fmin(h_try, tb - t)
    xn, err = step(x, _stage_inputs(d, t, h, c, nu, q), h)
    scale = atol + rtol * ca.fmax(ca.fabs(x), ca.fabs(xn))
    e = ca.mmax(ca.fabs(err) / scale)
    finite = ca.logic_and(e < ca.inf, ca.mmax(ca.fabs(xn)) < ca.inf)  # False for NaN too
    factor = ca.fmin(5.0, ca.fmax(0.2, 0.9 * e ** -0.2))  # e = 0: 0.9·inf, so 5
    reject = e > 1.0
    h_rej = h * ca.fmin(factor, 0.5)
    g = phi(xn)
    on_guard = ca.mmin(g) <= 0 if g.numel() else ca.SX(0)
    freeze = ca.logic_or(ca.logic_not(finite), ca.if_else(reject, h_rej < 1e-14, on_guard))
    accept = ca.logic_and(ca.logic_not(freeze), ca.logic_not(reject))
    done = ca.logic_and(accept, ca.logic_not(t + h < tb - 1e-14))
    t_acc = ca.if_else(done, tb, t + h)
    h_acc = ca.fmin(h * factor, max_step)
    x_out = ca.if_else(accept, xn, x)
    t_out = ca.if_else(accept, t_acc, t)
    h_out = ca.if_else(freeze, h_try, ca.if_else(reject, h_rej, h_acc))
    seg_out = seg + ca.if_else(done, 1, 0)
    status = ca.if_else(freeze, FROZEN, ca.if_else(seg_out >= n, DONE, RUNNING))
    stepped = ca.vertcat(x_out, t_out, h_out, status, trials + ca.if_else(freeze, 0, 1), seg_out)
    # a segment entered at its end (zero length) is done without a step
    passed = ca.vertcat(x, t, h_try, ca.if_else(seg + 1 >= n, DONE, RUNNING), trials, seg + 1)
    return ca.Function("rk45_trial", [z, d, n], [ca.if_else(t >= tb, passed, stepped)])


def group_size(trial: ca.Function) -> int:
    """Trials a group evaluates unconditionally (in SX): about ``GROUP_INSTRUCTIONS`` of work,
    against the ~0.3 µs a skipped group (a Switch) costs; 1 for expensive dynamics."""
    return int(min(8, max(1, GROUP_INSTRUCTIONS // max(1, trial.n_instructions()))))


def chunk_function(step: ca.Function, phi: ca.Function, c: tuple[float, ...], nx: int, nu: int,
                   q: int, atol: float, rtol: float, max_step: float, trials: int = TRIALS_PER_CALL,
                   segments: int = SEGMENTS_PER_CALL) -> ca.Function:
    """Return F(z0, D, n) ↦ Z: at most ``trials`` RK45 trial steps through the first n ≤
    ``segments`` segments (the columns of D), stopping at a freeze; column k of Z is the packed
    state ``[x; t; h_try; status; trials; seg]`` after trial k.

    The trials run in groups of G (:func:`group_size`) evaluated unconditionally in SX (a trial
    after a freeze or the last segment leaves the state as it is); a group is skipped (a
    CasADi Switch) once the run froze or finished. A group reads the data columns of the G + 1
    segments it may reach (seg … seg + G) from D by a parametric index."""
    rows = 5 + nu * q
    trial = _trial(step, phi, c, nx, nu, q, atol, rtol, max_step)
    G = group_size(trial)
    zs, Ws, ns = ca.SX.sym("z", nx + 5), ca.SX.sym("W", rows, G + 1), ca.SX.sym("n")
    z, cols = zs, []
    for _ in range(G):
        local = z[nx + 4] - zs[nx + 4]  # the segment reached, counted from the window's first
        d = Ws[:, G]
        for i in range(G - 1, -1, -1):
            d = ca.if_else(local == i, Ws[:, i], d)
        z = ca.if_else(z[nx + 2] == RUNNING, trial(z, d, ns), z)
        cols.append(z)
    group = ca.Function("rk45_group", [zs, Ws, ns], [ca.horzcat(*cols)])
    # a group with its window read (the G + 1 columns it may reach, clipped, by a parametric
    # index), skipped with the read (a Switch) once the run froze or finished; a Function of
    # its own so that the chunk is one call node a group (built from Python: ~30 µs a node)
    z, D, n = ca.MX.sym("z", nx + 5), ca.MX.sym("D", rows, segments), ca.MX.sym("n")
    first = ca.fmin(z[nx + 4] + ca.DM(np.repeat(np.arange(G + 1), rows)), segments - 1)
    W = ca.reshape(D[first * rows + ca.DM(np.tile(np.arange(rows), G + 1))], rows, G + 1)
    read = ca.Function("rk45_group_read", [z, D, n], [group(z, W, n)])
    rest = ca.Function("rk45_rest", [z, D, n], [ca.repmat(z, 1, G)])
    Zg = ca.Function.if_else("maybe_rk45_group", read, rest)(z[nx + 2] == RUNNING, z, D, n)
    step_group = ca.Function("rk45_group_step", [z, D, n], [Zg[:, G - 1], Zg])
    z0 = ca.MX.sym("z0", nx + 5)
    zk, out = z0, []
    for _ in range(-(-trials // G)):
        zk, Zg = step_group(zk, D, n)
        out.append(Zg)
    return ca.Function("rk45_chunk", [z0, D, n], [ca.horzcat(*out)])


#: Illinois iterations in one call of the root function, and the most in all (as ``_find_root``)
ROOT_ITERATIONS = 16
ROOT_MAX_ITERATIONS = 300


def root_function(step: ca.Function, phi: ca.Function, c: tuple[float, ...], nx: int, nu: int,
                  q: int, tol: float, iterations: int = ROOT_ITERATIONS) -> ca.Function:
    """Return R(r, x, t, d, sel) ↦ r': ``iterations`` steps of ``events._find_root`` (Illinois,
    every third a bisection, to ``tol``) for φ_sel(step(x, τ)) − level = 0 on [a, b].

    ``r = [a; b; fa; fb; side; i; state; τ; level]``, state 0 running, 1 done (τ the root);
    ``sel`` one-hot over the mode's watched guards; the step from (t, x) of length τ is the
    simulator's, its stage inputs from the segment column ``d``.
    """
    r = ca.SX.sym("r", 9)
    x, t, d = ca.SX.sym("x", nx), ca.SX.sym("t"), ca.SX.sym("d", 5 + nu * q)
    ng = phi.size1_out(0)
    sel = ca.SX.sym("sel", ng)
    a, b, fa, fb, side, i, level = r[0], r[1], r[2], r[3], r[4], r[5], r[8]
    conv = b - a <= tol
    cc = (a * fb - b * fa) / (fb - fa)
    bis = ca.logic_or(ca.fmod(i, 3) == 2, ca.logic_not(ca.logic_and(a < cc, cc < b)))
    cc = ca.if_else(bis, 0.5 * (a + b), cc)
    side = ca.if_else(bis, 0, side)
    xn, _ = step(x, _stage_inputs(d, t, cc, c, nu, q), cc)
    fc = ca.dot(sel, phi(xn)) - level
    pos, neg = fc > 0, fc < 0
    a2, fa2 = ca.if_else(pos, cc, a), ca.if_else(pos, fc, fa)
    fb2 = ca.if_else(ca.logic_and(pos, side == -1), 0.5 * fb, fb)
    b2, fb2 = ca.if_else(neg, cc, b), ca.if_else(neg, fc, fb2)
    fa2 = ca.if_else(ca.logic_and(neg, side == 1), 0.5 * fa2, fa2)
    side2 = ca.if_else(pos, -1, ca.if_else(neg, 1, side))
    i2 = i + 1
    hit = ca.logic_and(ca.logic_not(pos), ca.logic_not(neg))  # fc = 0 (or NaN): c is the answer
    last = i2 >= ROOT_MAX_ITERATIONS
    stepped = ca.vertcat(a2, b2, fa2, fb2, side2, i2, ca.logic_or(hit, last),
                         ca.if_else(hit, cc, 0.5 * (a2 + b2)), level)
    finished = ca.vertcat(a, b, fa, fb, side, i, 1, 0.5 * (a + b), level)
    it = ca.Function("illinois", [r, x, t, d, sel], [ca.if_else(conv, finished, stepped)])
    skip = ca.Function("skip", [r, x, t, d, sel], [r])
    maybe = ca.Function.if_else("maybe_illinois", it, skip)
    rm, xm, tm = ca.MX.sym("r", 9), ca.MX.sym("x", nx), ca.MX.sym("t")
    dm, sm = ca.MX.sym("d", 5 + nu * q), ca.MX.sym("sel", ng)
    out = rm
    for _ in range(iterations):
        out = maybe(out[6] == 0, out, xm, tm, dm, sm)
    return ca.Function("illinois_chunk", [rm, xm, tm, dm, sm], [out])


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


def run_segments(run: Any, it: Any, i_stop: int, t_sched: float,
                 h_try: float) -> tuple[float, int, float]:
    """Take the RK45 steps of up to ``SEGMENTS_PER_CALL`` segments of the event simulator's run
    (``events._HybridRun``, in mode integrator ``it``), at most ``TRIALS_PER_CALL`` trials, in
    one call of :func:`chunk_function`; record the outputs passed; return (next trial step,
    trial steps taken, status: DONE, FROZEN or UNFINISHED). The segments start at ``run.t``
    and end at the run's next stops (skipping stops within 1e-14, as the Python loop does), at
    most at ``t_sched``."""
    opt, C = run.opt, SEGMENTS_PER_CALL
    stops, t_end = run.stops, run.t_end  # stops: a list of floats
    last = min(t_sched, t_end)
    ends: list[float] = []
    cur, j, n_stops = run.t, i_stop, len(stops)
    while len(ends) < C and cur < t_end - 1e-14 and (not ends or last > cur + 1e-14):
        while j < n_stops and stops[j] <= cur + 1e-14:
            j += 1
        cur = min(stops[j] if j < n_stops else t_end, last)
        ends.append(cur)
        if cur >= last:
            break
    n = len(ends)
    ends_a = np.array(ends)
    starts = np.empty(n)
    starts[0] = run.t
    starts[1:] = ends_a[:-1]
    D, q = segment_columns(run, starts, ends_a)
    nx = run.model.nx
    key = ("rk45 chunk", run.mode, q, opt.atol, opt.rtol, opt.max_step, TRIALS_PER_CALL, C)
    F = run.integrators.get(key)
    if F is None:
        F = run.integrators[key] = Buffered(chunk_function(
            it.step, it.phi, it.c, nx, run.model.nu, q, opt.atol, opt.rtol, opt.max_step,
            TRIALS_PER_CALL, C))
    z0, Dbuf = F.args[0], F.args[1].reshape(D.shape[0], C, order="F")  # views of the bound buffers
    z0[:nx] = run.x
    z0[nx:] = (run.t, h_try, RUNNING, 0.0, 0.0)
    Dbuf[:, :n] = D
    Dbuf[:, n:] = D[:, -1:]  # padding, never reached
    F.args[2][0] = n
    F.run()
    Z = F.res[0].reshape(nx + 5, -1, order="F").copy()  # not a view: the buffer is the chunk's
    z = Z[:, -1]
    done = int(z[nx + 4])  # segments finished
    if done:
        seg = Z[nx + 4]
        ended = np.empty(seg.size, dtype=bool)  # the trials that finish a segment
        ended[0] = seg[0] != 0.0
        np.not_equal(seg[1:], seg[:-1], out=ended[1:])
        cols = np.flatnonzero(ended)
        out_set = run.out_set
        ts, keep = [], []
        for k, s_k in zip(cols.tolist(), seg[cols].tolist()):
            tk = ends[int(s_k) - 1]
            if tk in out_set or abs(tk - t_end) < 1e-14:
                ts.append(tk)
                keep.append(k)
        if ts:
            run.record_many(ts, Z[:nx, keep])
    trials = int(z[nx + 3])
    h_next = float(z[nx + 1])
    if trials:
        run.x, run.t = z[:nx].copy(), float(z[nx])
        run._phi_cache = None
        for g in it.guard_names:  # every accepted step ended with the guards positive
            run.surface.pop(g, None)
    status = float(z[nx + 2])
    if status == FROZEN:  # its next step is the Python loop's
        run._python_until = ends[done]
    elif status == RUNNING:
        status = UNFINISHED
    return h_next, trials, status


def step_phi_function(step: ca.Function, phi: ca.Function, c: tuple[float, ...], nx: int, nu: int,
                      q: int) -> ca.Function:
    """Return (x, t, h, d) ↦ [x_new; err; φ(x); φ(x_new)]: one step from (t, x) of length h,
    its stage inputs from the segment column d (as the fast path's trials), the watched guards
    at both ends."""
    x, t, h, d = ca.SX.sym("x", nx), ca.SX.sym("t"), ca.SX.sym("h"), ca.SX.sym("d", 5 + nu * q)
    xn, err = step(x, _stage_inputs(d, t, h, c, nu, q), h)
    return ca.Function("rk45_step_phi", [x, t, h, d], [ca.vertcat(xn, err, phi(x), phi(xn))])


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


__all__ = ["DONE", "FROZEN", "ROOT_ITERATIONS", "RUNNING", "SEGMENTS_PER_CALL", "TRIALS_PER_CALL",
           "UNFINISHED", "ModeIntegrator", "chunk_function", "locate_crossing", "root_function",
           "run_segments", "segment_column", "segment_columns", "step_phi_function", "step_with_guards"]
