"""A start point from a solution table: its columns checked, its rows sampled per phase.

With as many phases in the table as in the problem, each phase is interpolated on its own
normalized time (so a change of knot count or scheme keeps the switches aligned) and its
duration is taken over (clipped into the phase's bounds); otherwise the whole table is
interpolated on time since the start, over phase durations scaled from their guesses to the
table's length.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hybridopt.errors import GuessError
from hybridopt.output.files import TableCSV


def check_columns(table: TableCSV, path: Path, names: Sequence[str], min_rows: int = 1) -> None:
    """Refuse a guess table without the columns ``names`` or with fewer than ``min_rows`` rows."""
    missing = [n for n in names if n not in table.columns]
    if missing:
        raise GuessError(f"{path}: guess CSV lacks column(s) {', '.join(missing)}")
    if len(table) < min_rows:
        raise GuessError(f"{path}: guess CSV has no rows" if min_rows == 1 else
                         f"{path}: guess CSV needs at least {'two' if min_rows == 2 else min_rows} rows")


def phase_samples(table: TableCSV, path: Path, phases: Sequence[Any], fractions: Callable[[Any], np.ndarray],
                  names: Sequence[str]) -> list[tuple[np.ndarray, float]]:
    """Return per phase (the columns ``names`` at its points, rows × points; its duration);
    ``fractions(phase)`` gives the phase's points as fractions of its duration."""
    check_columns(table, path, ["t", *names])
    t = table.columns["t"]
    if "phase" in table.columns:
        phase = table.columns["phase"].astype(int)
    else:
        # a `hybridopt simulate` CSV: a row before and one after every event share their time
        phase = np.concatenate([[0], np.cumsum(np.diff(t) == 0)]).astype(int)
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
        raise GuessError(f"{path}: guess CSV column t is not finite and non-decreasing")
    values = np.array([table.columns[n] for n in names])
    ids = list(dict.fromkeys(phase.tolist()))
    out = []
    if len(ids) == len(phases):
        for ph, pid in zip(phases, ids):
            rows = phase == pid
            tp = t[rows]
            dur = float(tp[-1] - tp[0]) if len(tp) > 1 else ph.duration_guess()
            lo, hi = ph.duration_bounds()
            dur = min(max(dur, lo), hi)
            frac_src = (tp - tp[0]) / (tp[-1] - tp[0]) if len(tp) > 1 else np.zeros(1)
            out.append((np.array([np.interp(fractions(ph), frac_src, v[rows]) for v in values]), dur))
        return out
    total_src = float(t[-1] - t[0])
    guesses = [ph.duration_guess() for ph in phases]
    scale = total_src / sum(guesses) if sum(guesses) > 0 else 1.0
    t0 = 0.0
    for ph, g in zip(phases, guesses):
        lo, hi = ph.duration_bounds()
        dur = min(max(g * scale, lo), hi)
        tp = t0 + dur * fractions(ph)
        out.append((np.array([np.interp(tp, t - t[0], v) for v in values]), dur))
        t0 += dur
    return out
