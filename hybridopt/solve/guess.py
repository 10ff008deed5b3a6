"""Start points: the spec's linear guess, an earlier solution's (or a simulation's) CSV
interpolated onto the NLP, or a run of the event-based simulator through the file's sequence."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hybridopt.errors import GuessError
from hybridopt.output.files import read_csv
from hybridopt.simulation.events import simulate_hybrid
from hybridopt.simulation.records import ConstantInput, SimOptions
from hybridopt.transcription.base import Transcription
from hybridopt.transcription.hybrid import HybridTranscription
from hybridopt.transcription.phases import PhaseTrajectory

if TYPE_CHECKING:  # the Problem imports this module; a type only
    from hybridopt.solve.problem import Problem


#: the longest phase a simulated guess integrates (its duration's upper bound)
MAX_GUESS_SECONDS = 1e4


def initial_point(problem: Problem, tr: Transcription) -> np.ndarray:
    """Return the NLP start point of the problem's ``guess``: "linear", "simulate" or a CSV path."""
    guess = problem.guess
    if guess == "linear":
        return tr.linear_guess()
    if guess == "simulate":
        x0, u = simulation_start(problem)
        try:
            return guess_from_simulation(tr, x0, u)
        except (GuessError, ValueError) as exc:
            raise GuessError(f"{problem.source}: guess.simulate: cannot seed this problem: {exc}") from None
    path = Path(guess)
    try:
        table = read_csv(path)
        model = getattr(tr, "model", None)
        used = ["t", *getattr(model, "state_names", []), *getattr(model, "input_names", [])]
        bad = [c for c in used if c in table.columns and not np.all(np.isfinite(table.columns[c]))]
        if bad:  # a blank, truncated or NaN cell: say which, before Ipopt sees an invalid number
            raise GuessError(f"{path}: column(s) {', '.join(bad)} hold empty or non-finite values "
                             "(a truncated or edited file?)")
        w0 = tr.guess_from_table(table, path)
    except (GuessError, ValueError) as exc:
        raise GuessError(f"{problem.source}: guess.csv: cannot seed this problem: {exc}") from None
    if not np.all(np.isfinite(w0)):
        raise GuessError(f"{problem.source}: guess.csv: {path} gives a start point with non-finite values")
    return w0


def simulation_start(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """Return the start state and constant inputs of ``guess: {simulate: ..}``: its values,
    else the file's fixed ``initial`` values, else mid-bounds (0 when unbounded)."""
    spec = problem.guess_spec or {}
    given = spec.get("initial", {}) or {}
    x0 = []
    for n in problem.model.state_names:
        if n in given:
            x0.append(float(given[n]))
            continue
        bounds = problem.state_bounds[n]
        lo, hi = problem.initial.get(n, bounds)
        lo, hi = max(lo, bounds[0]), min(hi, bounds[1])
        x0.append(lo if lo == hi else (0.5 * (lo + hi) if math.isfinite(lo + hi) else
                                       min(max(0.0, lo), hi)))
    inputs = spec.get("inputs", {}) or {}
    u = [float(inputs.get(n, 0.0)) for n in problem.model.input_names]
    return np.array(x0), np.array(u)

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
        if not hi <= MAX_GUESS_SECONDS:
            raise GuessError(f"phase {p} ({ph.mode}): its duration may reach {hi:g} s; a simulated "
                             f"guess runs each phase up to its upper bound, at most {MAX_GUESS_SECONDS:g} s")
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
