"""A guard crossing inside an RK45 step of the event simulator's fast path, in CasADi.

The step with the watched guards at both ends (:func:`step_phi_function`), the Illinois root
finder of ``events._find_root`` (:func:`root_function`), and the chunk's *crossing stage*
(:func:`crossing_stage`): when a chunk's trial step is accepted and ends with exactly one
watched guard below zero, from a state with every watched guard above zero (every other one
still above zero), the chunk stops there (status CROSSING) and this stage, in the same call, computes what
the Python loop would: the step again with its guards, the root τ of that guard on [0, h] by
the same Illinois iterations (at most ``CROSSING_ROOT_CALLS`` × ``ROOT_ITERATIONS``), and the
state and guards at the crossing, step(x, τ). The simulator fires the event from these values
(or, when the root needs more iterations or the step's inputs are not the segment's, takes the
step in Python from the same state: the same numbers either way).

A segment's data column ``d = [t_b; t_k; 1/h_k; lo; hi; C (nu·q, column-major by power)]``
(:mod:`~hybridopt.simulation.step_chunks`).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

#: SX Functions with their common subexpressions computed once (the same values, ~8 % fewer
#: instructions in a trial step: repeated constants, the step's shared terms)
CSE = {"cse": True}


def stage_inputs(d: ca.SX, t: ca.SX, h: ca.SX, c: tuple[float, ...], nu: int, q: int) -> ca.SX:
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


def step_phi_function(step: ca.Function, phi: ca.Function, c: tuple[float, ...], nx: int, nu: int,
                      q: int) -> ca.Function:
    """Return (x, t, h, d) ↦ [x_new; err; φ(x); φ(x_new)]: one step from (t, x) of length h,
    its stage inputs from the segment column d (as the fast path's trials), the watched guards
    at both ends."""
    x, t, h, d = ca.SX.sym("x", nx), ca.SX.sym("t"), ca.SX.sym("h"), ca.SX.sym("d", 5 + nu * q)
    xn, err = step(x, stage_inputs(d, t, h, c, nu, q), h)
    return ca.Function("rk45_step_phi", [x, t, h, d], [ca.vertcat(xn, err, phi(x), phi(xn))], CSE)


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
    xn, _ = step(x, stage_inputs(d, t, cc, c, nu, q), cc)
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
    it = ca.Function("illinois", [r, x, t, d, sel], [ca.if_else(conv, finished, stepped)], CSE)
    skip = ca.Function("skip", [r, x, t, d, sel], [r])
    maybe = ca.Function.if_else("maybe_illinois", it, skip)
    rm, xm, tm = ca.MX.sym("r", 9), ca.MX.sym("x", nx), ca.MX.sym("t")
    dm, sm = ca.MX.sym("d", 5 + nu * q), ca.MX.sym("sel", ng)
    out = rm
    for _ in range(iterations):
        out = maybe(out[6] == 0, out, xm, tm, dm, sm)
    return ca.Function("illinois_chunk", [rm, xm, tm, dm, sm], [out])


#: root-finder calls (of ``ROOT_ITERATIONS`` each) the crossing stage makes at most
CROSSING_ROOT_CALLS = 2


def crossing_stage(step: ca.Function, phi: ca.Function, c: tuple[float, ...], nx: int, nu: int,
                   q: int, tol: float, segments: int) -> ca.Function:
    """Return S(z, D) ↦ [r; x_e; φ(x_e); sel]: the crossing of the step a chunk stopped at.

    ``z = [x; t; h_try; status; trials; seg; h_event; above]`` is the chunk's packed state (the step's
    start, ``h_event`` the trial step it was taken with), ``D`` its segment columns; the step
    is h = min(h_event, t_b − t) in segment ``seg``'s inputs, as the trial's. ``sel`` is the
    crossing guard (one-hot: the guard below zero at the step's end), ``r`` the root finder's
    state after at most ``CROSSING_ROOT_CALLS`` calls (``r[6]`` = 1: converged, τ = ``r[7]``),
    x_e = step(x, τ) and φ(x_e) as the simulator's ``fire`` computes them."""
    rows, ng = 5 + nu * q, phi.size1_out(0)
    sp = step_phi_function(step, phi, c, nx, nu, q)
    root = root_function(step, phi, c, nx, nu, q, tol)
    x_s, t_s, d_s, s_s = ca.MX.sym("x", nx), ca.MX.sym("t"), ca.MX.sym("d", rows), ca.MX.sym("sel", ng)
    r_s = ca.MX.sym("r", 9)
    skip = ca.Function("root_done", [r_s, x_s, t_s, d_s, s_s], [r_s])
    maybe_root = ca.Function.if_else("maybe_illinois_chunk", root, skip)
    z, D = ca.MX.sym("z", nx + 7), ca.MX.sym("D", rows, segments)
    x, t = z[:nx], z[nx]
    seg = ca.fmin(z[nx + 4], segments - 1)
    d = D[seg * rows + ca.DM(np.arange(rows))]  # the segment's column, by a parametric index
    h = ca.fmin(z[nx + 5], d[0] - t)
    out = sp(x, t, h, d)
    g_old, g_new = out[2 * nx:2 * nx + ng], out[2 * nx + ng:]
    sel = g_new < 0
    r = ca.vertcat(0, h, ca.dot(sel, g_old), ca.dot(sel, g_new), 0, 0, 0, 0, 0)
    r = root(r, x, t, d, sel)
    for _ in range(CROSSING_ROOT_CALLS - 1):
        r = maybe_root(r[6] == 0, r, x, t, d, sel)
    at = sp(x, t, r[7], d)
    return ca.Function("crossing_stage", [z, D], [ca.vertcat(r, at[:nx], at[2 * nx + ng:], sel)])


__all__ = ["CROSSING_ROOT_CALLS", "CSE", "ROOT_ITERATIONS", "ROOT_MAX_ITERATIONS", "crossing_stage",
           "root_function", "stage_inputs", "step_phi_function"]
