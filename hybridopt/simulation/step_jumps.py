"""The fast path through a mode's self-loop jumps: a bounce, a heel strike, in the same call.

A mode with a guarded transition back to itself (the ball's bounce) spends its run between
crossings of that guard; :func:`jump_chunk_function` takes those jumps inside the chunk's call
(:mod:`~hybridopt.simulation.step_chunks`), so that a dribble of several bounces is one call,
not one a flight. After a group of trials that stopped at a crossing, the *jump stage* locates
it (the chunk's own :func:`~hybridopt.simulation.crossings.crossing_stage`) and, where the event
simulator would fire it as a plain jump and resume on the fast path from the same numbers,
applies the jump map x⁺ = g(x⁻) (the model's own Function) and lets the trials go on from
(t_e, x⁺) with the same trial step: the next *leg*, whose inputs are those of the next phase
(D holds one block of segment columns a leg). It does so only where all of these hold, and
otherwise leaves the run at the crossing for the simulator, as the chunk without jumps does:

- the root finder converged, τ > 0, and the guard crossed is one whose transition is the
  mode's self-loop;
- no repeat within ``zeno_interval`` of that transition's last firing (that settles);
- t_e = t + τ at least 1e-14 before the segment's end, and no input breakpoint in
  (segment start, t_e] (the next call would start a segment at t_e with the polynomial of the
  interval t_e lies in; it is then the segment's own);
- jumps left (a run that stops at its first event, or at ``max_events``, takes none here).

The packed state is the chunk's ``[x; t; h_try; status; trials; seg; h_event; above]`` and
``[leg; jumps left; the last firing time of each watched guard's transition]``; a column a
group records each jump taken: ``[taken; t; τ; x_e; φ(x_e); guard (one-hot); x⁺; trials; seg]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from hybridopt.simulation.crossings import crossing_stage
from hybridopt.simulation.step_chunks import CROSSING, RUNNING, _trial, group_step

#: jumps a call takes at most, and its trial steps and segments (a leg's block of columns)
JUMPS_PER_CALL = 4
JUMP_TRIALS_PER_CALL = 128
JUMP_SEGMENTS_PER_CALL = 96
#: the last firing time of a transition that has not fired (its repeat cannot settle)
NEVER = -1e300


def jump_column_size(nx: int, ng: int) -> int:
    """Rows of a jump's column: taken, t, τ, x_e, φ(x_e), guard, x⁺, trials, seg."""
    return 3 + 2 * nx + 2 * ng + 2


@dataclass
class JumpTaken:
    """A jump a chunk took, read off its column: the crossing step's start t and τ into it, the
    state and watched guards at the crossing, the guard crossed (its index), x⁺, the trials
    counted up to it and the segment it happened in."""

    t: float
    tau: float
    x_e: np.ndarray
    phi_e: np.ndarray
    guard: int
    x_plus: np.ndarray
    trials: int
    seg: int

    @classmethod
    def of(cls, col: np.ndarray, nx: int, ng: int) -> JumpTaken:
        """Read a jump's column (``jump_column_size(nx, ng)`` rows; copies of its vectors)."""
        sel = col[3 + nx + ng:3 + nx + 2 * ng]
        return cls(float(col[1]), float(col[2]), col[3:3 + nx].copy(), col[3 + nx:3 + nx + ng].copy(),
                   0 if ng == 1 else int(np.argmax(sel)), col[3 + nx + 2 * ng:3 + 2 * nx + 2 * ng].copy(),
                   int(col[3 + 2 * nx + 2 * ng]), int(col[4 + 2 * nx + 2 * ng]))


def jump_chunk_function(step: ca.Function, phi: ca.Function, jump: ca.Function, loops: list[float],
                        c: tuple[float, ...], nx: int, nu: int, q: int, atol: float, rtol: float,
                        max_step: float, event_tol: float, zeno_interval: float,
                        trials: int = JUMP_TRIALS_PER_CALL, segments: int = JUMP_SEGMENTS_PER_CALL,
                        jumps: int = JUMPS_PER_CALL) -> ca.Function:
    """Return F(z0, D, n, b) ↦ (Z, E, J): the chunk (``step_chunks.chunk_function``) through
    up to ``jumps`` self-loop jumps. D: ``jumps`` + 1 blocks of ``segments`` columns (leg j's
    inputs in block j), n the segments, b the first input breakpoint after each segment's start
    (inf: none); ``loops``: 1 for the watched guards whose transition is the self-loop;
    ``jump``: x⁻ ↦ x⁺. Z: the packed state after each trial; E: the crossing the run stopped at
    (as the chunk's); J: a column a group, the jump taken after it (zeros where none)."""
    rows, ng, legs = 5 + nu * q, phi.size1_out(0), jumps + 1
    trial = _trial(step, phi, c, nx, nu, q, atol, rtol, max_step)
    step_group, G = group_step(trial, nx, rows, segments, 2 + ng, legs)
    stage = crossing_stage(step, phi, c, nx, nu, q, event_tol, segments * legs)
    width = nx + 9 + ng
    z, D, b = ca.MX.sym("z", width), ca.MX.sym("D", rows, segments * legs), ca.MX.sym("b", segments)

    def staged(zz: ca.MX) -> ca.MX:
        """The crossing stage of the run's leg (its segment index into the leg's block)."""
        return stage(ca.vertcat(zz[:nx + 4], zz[nx + 7] * segments + zz[nx + 4], zz[nx + 5:nx + 7]), D)

    E = staged(z)
    t, h_try, seg, leg, left, fired = z[nx], z[nx + 1], z[nx + 4], z[nx + 7], z[nx + 8], z[nx + 9:]
    tau, x_e, phi_e, sel = E[7], E[9:9 + nx], E[9 + nx:9 + nx + ng], E[9 + nx + ng:]
    t_e = t + tau  # as the simulator's fire: its time plus τ
    k = ca.fmin(seg, segments - 1)
    t_b = D[(leg * segments + k) * rows]
    last = ca.dot(sel, fired)
    ok = ca.logic_and(ca.logic_and(E[6] == 1, tau > 0), ca.logic_and(
        ca.logic_and(t_e < t_b - 1e-14, b[k] > t_e),
        ca.logic_and(ca.dot(sel, ca.DM(loops)) == 1, ca.logic_not(t_e - last < zeno_interval))))
    x_plus = jump(x_e)
    g_plus = phi(x_plus)
    jumped = ca.vertcat(x_plus, t_e, h_try, RUNNING, z[nx + 3], seg, h_try,
                        ca.mmin(g_plus) > 0 if ng else 0, leg + 1, left - 1,
                        ca.if_else(sel > 0.5, ca.repmat(t_e, ng, 1), fired))
    column = ca.vertcat(1, t, tau, x_e, phi_e, sel, x_plus, z[nx + 3], seg)
    take = ca.Function("rk45_jump", [z, D, b], [ca.if_else(ok, jumped, z), ok * column])
    none = ca.Function("rk45_no_jump", [z, D, b], [z, ca.DM.zeros(column.numel())])
    maybe_jump = ca.Function.if_else("maybe_rk45_jump", take, none)
    z0, n = ca.MX.sym("z0", width), ca.MX.sym("n")
    g0 = phi(z0[:nx])  # whether every watched guard is above zero at the start
    zk = ca.vertcat(z0[:nx + 6], ca.mmin(g0) > 0 if ng else 0, z0[nx + 7:])
    out, cols = [], []
    groups = -(-trials // G)
    for i in range(groups):
        zk, Zg = step_group(zk, D, n)
        out.append(Zg)
        if i < groups - 1:  # after the last group, a crossing is left to the simulator
            zk, col = maybe_jump(ca.logic_and(zk[nx + 2] == CROSSING, zk[nx + 8] > 0), zk, D, b)
            cols.append(col)
    nothing = ca.Function("no_crossing", [z, D], [ca.DM.zeros(stage.size1_out(0))])
    at = ca.Function("leg_crossing", [z, D], [staged(z)])
    E_end = ca.Function.if_else("maybe_crossing", at, nothing)(zk[nx + 2] == CROSSING, zk, D)
    return ca.Function("rk45_jump_chunk", [z0, D, n, b], [ca.horzcat(*out), E_end, ca.horzcat(*cols)])


def self_loops(it: Any, mode: str) -> list[float]:
    """Return 1 for each watched guard of the mode integrator ``it`` whose transition (the one
    the simulator fires) is ``mode``'s self-loop, else 0."""
    return [1.0 if it.watched[g][0] == mode else 0.0 for g in it.guard_names]


def breakpoints_after(bps: np.ndarray, starts: list[float], out: np.ndarray) -> None:
    """Write the first of the ascending breakpoints ``bps`` after each segment start (inf: none)
    into ``out``."""
    k = np.searchsorted(bps, starts, side="right")
    n = len(starts)
    out[:n] = np.inf
    inside = k < len(bps)
    out[:n][inside] = bps[k[inside]]
    out[n:] = np.inf


__all__ = ["JUMPS_PER_CALL", "JUMP_SEGMENTS_PER_CALL", "JUMP_TRIALS_PER_CALL", "NEVER", "JumpTaken",
           "breakpoints_after", "jump_chunk_function", "jump_column_size", "self_loops"]
