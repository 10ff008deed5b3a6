"""Guesses: an earlier solution's (or a simulation's) CSV interpolated onto a new problem's
points, or a run of the event-based simulator through the file's mode sequence."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hybridopt.output.files import read_csv
from hybridopt.simulation.events import ConstantInput, SimOptions, simulate_hybrid
from hybridopt.transcription.hybrid import HybridTranscription, PhaseTrajectory


class GuessError(ValueError):
    """A guess file that cannot seed this problem (missing columns, no rows)."""


def guess_from_csv(tr: HybridTranscription, path: Path) -> np.ndarray:
    """Return the NLP start point interpolated from a solution CSV.

    With as many phases in the CSV as in the problem, each phase is interpolated on its own
    normalized time (so a change of knot count or scheme keeps the switches aligned) and its
    duration is taken over; otherwise the whole CSV is interpolated on time since the start.
    """
    table = read_csv(path)
    model = tr.model
    needed = ["t", *model.state_names, *model.input_names]
    missing = [n for n in needed if n not in table.columns]
    if missing:
        raise GuessError(f"{path}: guess CSV lacks column(s) {', '.join(missing)}")
    if len(table) == 0:
        raise GuessError(f"{path}: guess CSV has no rows")
    t = table.columns["t"]
    if "phase" in table.columns:
        phase = table.columns["phase"].astype(int)
    else:
        # a `hybridopt simulate` CSV: a row before and one after every event share their time
        phase = np.concatenate([[0], np.cumsum(np.diff(t) == 0)]).astype(int)
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
        raise GuessError(f"{path}: guess CSV column t is not finite and non-decreasing")
    names = model.state_names + model.input_names
    values = np.array([table.columns[n] for n in names])
    ids = list(dict.fromkeys(phase.tolist()))
    trajs = []
    if len(ids) == len(tr.phases):
        for ph, pid in zip(tr.phases, ids):
            rows = phase == pid
            tp = t[rows]
            dur = float(tp[-1] - tp[0]) if len(tp) > 1 else ph.duration_guess()
            lo, hi = ph.duration_bounds()
            dur = min(max(dur, lo), hi)
            frac_src = (tp - tp[0]) / (tp[-1] - tp[0]) if len(tp) > 1 else np.zeros(1)
            frac = tr.fractions(ph)
            V = np.array([np.interp(frac, frac_src, v[rows]) for v in values])
            trajs.append(_trajectory(tr, ph, V, dur))
    else:
        total_src = float(t[-1] - t[0])
        guesses = [ph.duration_guess() for ph in tr.phases]
        scale = total_src / sum(guesses) if sum(guesses) > 0 else 1.0
        t0 = 0.0
        for ph, g in zip(tr.phases, guesses):
            lo, hi = ph.duration_bounds()
            dur = min(max(g * scale, lo), hi)
            tp = t0 + dur * tr.fractions(ph)
            V = np.array([np.interp(tp, t - t[0], v) for v in values])
            trajs.append(_trajectory(tr, ph, V, dur))
            t0 += dur
    return tr.pack(trajs)


def _trajectory(tr: HybridTranscription, ph, V: np.ndarray, duration: float) -> PhaseTrajectory:
    nx = tr.nx
    return PhaseTrajectory(ph.index, ph.mode, duration * tr.fractions(ph), V[:nx], V[nx:],
                           duration, tr.scheme.stride)


def guess_from_simulation(tr: HybridTranscription, x0: np.ndarray, inputs: np.ndarray) -> np.ndarray:
    """Return the NLP start point from the event simulator run through the file's sequence.

    Phase p runs its mode from the state the previous phase left (after the planned jump) with
    constant ``inputs`` until its first guard event or the upper bound of its duration, whichever
    comes first; the duration is clipped into its bounds and the stretch is spread over its points.
    """
    model = tr.model
    x = np.asarray(x0, float).ravel()
    signal = ConstantInput(np.asarray(inputs, float))
    trajs = []
    for p, ph in enumerate(tr.phases):
        lo, hi = ph.duration_bounds()
        run = simulate_hybrid(model, x, ph.mode, hi, inputs=signal,
                              options=SimOptions(output_dt=hi / 400))
        rows = run.phases == 0  # the stretch before the first event
        t_end = run.events[0].t if run.events else hi
        if run.stopped and not run.events:
            raise GuessError(f"the simulation of phase {p} ({ph.mode}) stopped: {run.stopped}")
        ts, xs = run.t[rows], run.x[rows]
        dur = min(max(t_end, lo), hi)
        frac = tr.fractions(ph)
        if len(ts) > 1 and ts[-1] > 0:
            X = np.array([np.interp(frac * ts[-1], ts, xs[:, i]) for i in range(model.nx)])
        else:
            X = np.tile(x[:, None], (1, len(frac)))
        U = np.tile(np.asarray(inputs, float)[:, None], (1, len(frac)))
        trajs.append(PhaseTrajectory(ph.index, ph.mode, dur * frac, X, U, dur, tr.scheme.stride))
        if p + 1 < len(tr.phases):
            x = np.asarray(model.jump_function(ph.mode, tr.phases[p + 1].mode)(X[:, -1]), float).ravel()
    return tr.pack(trajs)
