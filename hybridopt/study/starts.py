"""Multi-start: randomly perturbed initial guesses, written as guess CSVs the loader's path reads.

Start 0 is the problem's own guess. Start k > 0 perturbs it with smooth random functions of the
normalized time τ: every state gets ``a s Σ_j c_j sin(jπτ)`` (j = 1..3, c_j ~ N(0, 1/j²); zero at
both ends, so boundary values stay put), s its scale (the largest of its range, its magnitude and
1); every input gets a random offset plus such a function, scaled by half its bound span, and is
clipped into its bounds; every free duration is drawn uniformly from its bounds.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np

from hybridopt.output.files import write_csv
from hybridopt.solve.guess import initial_point

#: the perturbation's amplitude relative to each variable's scale
AMPLITUDE = 0.3
#: Ipopt's own cold-start defaults; a guess CSV otherwise selects the warm-start barrier
COLD_START_IPOPT = {"mu_init": 0.1, "bound_push": 0.01, "bound_frac": 0.01}


def start_rng(seed: int, point: int, start: int) -> np.random.Generator:
    """Return the random stream of one start: the same for a point whatever worker solves it."""
    return np.random.default_rng([seed, point, start])


def _smooth(rng: np.random.Generator, tau: np.ndarray) -> np.ndarray:
    c = rng.normal(size=3) / np.arange(1, 4)
    return sum(c[j] * np.sin((j + 1) * np.pi * tau) for j in range(3))


def _scale(values: np.ndarray) -> float:
    return float(max(np.ptp(values), np.max(np.abs(values)), 1.0)) if values.size else 1.0


def _perturb_states(rng, X: np.ndarray, tau: np.ndarray) -> np.ndarray:
    return np.array([x + AMPLITUDE * _scale(x) * _smooth(rng, tau) for x in X]).reshape(X.shape)


def _perturb_inputs(rng, U: np.ndarray, tau: np.ndarray, bounds: list[tuple[float, float]]) -> np.ndarray:
    out = np.array(U, float, copy=True)
    for i, (lo, hi) in enumerate(bounds):
        span = 0.5 * (hi - lo) if np.isfinite(hi - lo) else _scale(out[i])
        out[i] = np.clip(out[i] + AMPLITUDE * span * (rng.normal() + _smooth(rng, tau)), lo, hi)
    return out


def _free_duration(rng, bounds: tuple[float, float], nominal: float) -> float:
    lo, hi = bounds
    return float(rng.uniform(lo, hi)) if hi > lo else nominal


def perturbed_guess(problem, rng: np.random.Generator, path: Path) -> Path:
    """Write a perturbed version of ``problem``'s start point to ``path`` (a guess CSV)."""
    m = problem.model
    if problem.method == "contact-implicit":
        tr = problem.transcribe()
        traj = tr.unpack(initial_point(problem, tr))
        tau = np.arange(tr.N + 1) / tr.N
        X = _perturb_states(rng, traj.X, tau)
        U = _perturb_inputs(rng, traj.U, tau[:-1], [problem.input_bounds[n] for n in m.input_names])
        T = _free_duration(rng, tr.duration, traj.duration) if isinstance(tr.duration, tuple) \
            else traj.duration
        U = np.hstack([U, U[:, -1:]]) if U.size else np.zeros((0, tr.N + 1))
        rows = [[T * tau[k], *X[:, k], *U[:, k]] for k in range(tr.N + 1)]
        return write_csv(path, ["t", *m.state_names, *m.input_names], rows)
    tr = problem.transcribe()
    trajs = tr.unpack(initial_point(problem, tr))
    total = sum(t.duration for t in trajs) or 1.0
    header = ["phase", "t", *m.state_names, *m.input_names]
    rows = []
    t0 = 0.0
    ibounds = [problem.input_bounds[n] for n in m.input_names]
    # states and inputs: one smooth function each over the whole horizon, continuous at switches
    streams = [np.random.default_rng(int(rng.integers(2**62))) for _ in range(2)]
    for traj, ph in zip(trajs, problem.phases):
        tau = (traj.t - traj.t[0] + sum(t.duration for t in trajs[:traj.index])) / total
        X = _perturb_states(copy.deepcopy(streams[0]), traj.X, tau)
        U = _perturb_inputs(copy.deepcopy(streams[1]), traj.U, tau, ibounds)
        T = _free_duration(rng, ph.duration_bounds(), traj.duration)
        frac = (traj.t - traj.t[0]) / traj.duration if traj.duration > 0 else np.zeros(len(traj.t))
        rows += [[traj.index, t0 + T * frac[k], *X[:, k], *U[:, k]] for k in range(len(traj.t))]
        t0 += T
    return write_csv(path, header, rows)


def start_problem(problem, guess: Path):
    """Return a copy of ``problem`` that starts from ``guess`` with Ipopt's cold-start barrier."""
    p = copy.copy(problem)
    p.guess = guess
    p.solver = {**COLD_START_IPOPT, **problem.solver}
    return p
