"""Warm starts: an earlier solution's CSV interpolated onto a new problem's points."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hybridopt.output.files import read_csv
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
    needed = ["phase", "t", *model.state_names, *model.input_names]
    missing = [n for n in needed if n not in table.columns]
    if missing:
        raise GuessError(f"{path}: guess CSV lacks column(s) {', '.join(missing)}")
    if len(table) == 0:
        raise GuessError(f"{path}: guess CSV has no rows")
    phase = table.columns["phase"].astype(int)
    t = table.columns["t"]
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
