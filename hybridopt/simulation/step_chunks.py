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
        xn, err = self.step(x, U, h)
        #: the step with the watched guards at its start and end (one call instead of three)
        self.step_phi = ca.Function(f"{self.step.name()}_phi", [x, U, h],
                                    [ca.vertcat(xn, err, self.phi(x), self.phi(xn))])  # packed


#: trial steps per segment in one call, and segments per call
TRIALS_PER_SEGMENT = 4
SEGMENTS_PER_CALL = 32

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
    """Return one RK45 trial step z ↦ z' on a segment (SX)."""
    z = ca.SX.sym("z", nx + 4)
    d = ca.SX.sym("d", 5 + nu * q)
    x, t, h_try, trials = z[:nx], z[nx], z[nx + 1], z[nx + 3]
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
    done = ca.logic_not(t + h < tb - 1e-14)
    t_acc = ca.if_else(done, tb, t + h)
    h_acc = ca.fmin(h * factor, max_step)
    x_out = ca.if_else(accept, xn, x)
    t_out = ca.if_else(accept, t_acc, t)
    h_out = ca.if_else(freeze, h_try, ca.if_else(reject, h_rej, h_acc))
    status = ca.if_else(freeze, FROZEN, ca.if_else(ca.logic_and(accept, done), DONE, RUNNING))
    z_out = ca.vertcat(x_out, t_out, h_out, status, trials + ca.if_else(freeze, 0, 1))
    return ca.Function("rk45_trial", [z, d], [z_out])


def chunk_function(step: ca.Function, phi: ca.Function, c: tuple[float, ...], nx: int, nu: int,
                   q: int, atol: float, rtol: float, max_step: float,
                   trials: int = TRIALS_PER_SEGMENT, segments: int = SEGMENTS_PER_CALL) -> ca.Function:
    """Return F(z0, D) ↦ Z: ``segments`` segments (the columns of D) of at most ``trials``
    RK45 trial steps each; column j of Z is the packed state after segment j."""
    trial = _trial(step, phi, c, nx, nu, q, atol, rtol, max_step)
    zs, ds = ca.SX.sym("z", nx + 4), ca.SX.sym("d", 5 + nu * q)
    skip = ca.Function("skip", [zs, ds], [zs])
    maybe = ca.Function.if_else("maybe_trial", trial, skip)
    z = ca.MX.sym("z", nx + 4)
    d = ca.MX.sym("d", 5 + nu * q)
    st, t = z[nx + 2], z[nx]
    # entering a segment: after a finished one run again (a zero-length pad is done at once);
    # after a frozen or unfinished one stay put
    entry = ca.if_else(st == DONE, ca.if_else(t >= d[0], DONE, RUNNING), st)
    zz = ca.vertcat(z[:nx + 2], entry, z[nx + 3])
    for _ in range(trials):
        zz = maybe(zz[nx + 2] == RUNNING, zz, d)
    st = zz[nx + 2]
    zz = ca.vertcat(zz[:nx + 2], ca.if_else(st == RUNNING, UNFINISHED, st), zz[nx + 3])
    seg = ca.Function("rk45_segment", [z, d], [zz])
    return seg.mapaccum("rk45_chunk", segments)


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
    (``events._HybridRun``, in mode integrator ``it``) in one call of :func:`chunk_function`;
    record the outputs passed; return (next trial step, trial steps taken, status of the
    segment it stopped in). The segments start at ``run.t`` and end at the run's next stops
    (skipping stops within 1e-14, as the Python loop does), at most at ``t_sched``."""
    opt, C = run.opt, SEGMENTS_PER_CALL
    stops, t_end = run.stops, run.t_end
    last = min(t_sched, t_end)
    ends: list[float] = []
    cur, j = run.t, i_stop
    while len(ends) < C and cur < t_end - 1e-14 and (not ends or last > cur + 1e-14):
        while j < len(stops) and stops[j] <= cur + 1e-14:
            j += 1
        cur = min(stops[j] if j < len(stops) else t_end, last)
        ends.append(cur)
        if cur >= last:
            break
    n = len(ends)
    starts = np.array([run.t, *ends[:-1]])
    D, q = segment_columns(run, starts, np.array(ends))
    if n < C:
        D = np.hstack([D, np.repeat(D[:, -1:], C - n, axis=1)])
    nx = run.model.nx
    key = ("rk45 chunk", run.mode, q, opt.atol, opt.rtol, opt.max_step)
    F = run.integrators.get(key)
    if F is None:
        F = run.integrators[key] = chunk_function(
            it.step, it.phi, it.c, nx, run.model.nu, q, opt.atol, opt.rtol, opt.max_step)
    z0 = np.concatenate([run.x, [run.t, h_try, DONE, 0.0]])
    Z = np.asarray(F(z0, D), dtype=float)[:, :n]
    status = Z[nx + 2]
    for k in range(n):
        if status[k] != DONE:
            break
        tk = ends[k]
        if tk in run.out_set or abs(tk - t_end) < 1e-14:
            run.record(tk, Z[:nx, k])
    z = Z[:, n - 1]
    trials = int(z[nx + 3])
    if trials:
        run.x, run.t = z[:nx].copy(), float(z[nx])
        run._phi_cache = None
        for g in it.guard_names:  # every accepted step ended with the guards positive
            run.surface.pop(g, None)
    bad = np.flatnonzero(status != DONE)
    if not bad.size:
        return float(z[nx + 1]), trials, DONE
    if status[bad[0]] == FROZEN:  # its next step is the Python loop's
        run._python_until = ends[bad[0]]
    return float(z[nx + 1]), trials, float(status[bad[0]])


def locate_crossing(run: Any, it: Any, k: int, h: float, fa: float, fb: float, level: float) -> float:
    """``events._find_root`` of φ_k(step(x, τ)) − level on [0, h] for a run's step from
    (run.t, run.x), its iterations in calls of :func:`root_function`."""
    D, q = segment_columns(run, np.array([run.t]), np.array([run.t + h]))
    key = ("illinois", run.mode, q, run.opt.event_tol)
    R = run.integrators.get(key)
    if R is None:
        R = run.integrators[key] = root_function(
            it.step, it.phi, it.c, run.model.nx, run.model.nu, q, run.opt.event_tol)
    sel = np.zeros(len(it.guard_names))
    sel[k] = 1.0
    r = np.array([0.0, h, fa, fb, 0.0, 0.0, 0.0, 0.0, level])
    while r[6] == 0:
        r = np.asarray(R(r, run.x, run.t, D[:, 0], sel), dtype=float).ravel()
    return float(r[7])


__all__ = ["DONE", "FROZEN", "ROOT_ITERATIONS", "RUNNING", "SEGMENTS_PER_CALL", "TRIALS_PER_SEGMENT",
           "UNFINISHED", "ModeIntegrator", "chunk_function", "locate_crossing", "root_function",
           "run_segments", "segment_columns"]
