"""Planned trajectories as the simulators' inputs.

Two simulators live beside this module: :mod:`~hybridopt.simulation.events` (event-based hybrid
simulation of a ``HybridModel``) and :mod:`~hybridopt.simulation.time_stepping` (time stepping
with a QP per step for a ``ContactModel``); their records (options, inputs, trajectories) are in
:mod:`~hybridopt.simulation.records`. This module adds what both need from a solve:

- :class:`Plan`: a solution's phases with every collocation point, from a :class:`Solution`
  or read back from a results directory (``collocation.csv`` when present, else
  ``solution.csv``; the scheme from ``summary.json``);
- :class:`PlanInput`: the plan's inputs interpolated as the scheme that produced them —
  piecewise-linear (trapezoidal), piecewise-quadratic through knot, midpoint and knot
  (Hermite–Simpson), the degree-(d−1) polynomial through the collocation points (Radau); from
  knots alone, piecewise-linear;
(:func:`~hybridopt.simulation.problem_run.simulate_problem`, what ``hybridopt simulate FILE``
runs, is beside it.)
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hybridopt.errors import InputError
from hybridopt.models import ContactModel, HybridModel
from hybridopt.output.files import read_csv, read_summary
from hybridopt.simulation.events import unique_sorted
from hybridopt.simulation.records import ScheduledSwitch
from hybridopt.transcription.schemes import scheme_of_points

__all__ = ["Plan", "PlanError", "PlanInput", "PlannedPhase"]


class PlanError(InputError):
    """A plan or simulation request that cannot be carried out (missing columns, unknown names).

    ``argument`` names the simulation argument at fault (``initial``, ``inputs``, ``method``,
    ``duration``), so a front end can say which of its own options it was.
    """

    def __init__(self, message: str, argument: str | None = None):
        super().__init__(message)
        self.argument = argument


@dataclass
class PlannedPhase:
    """One planned phase: every collocation point (knots every ``stride`` points)."""

    index: int
    mode: str
    points_t: np.ndarray  # (P,)
    points_X: np.ndarray  # (nx, P)
    points_U: np.ndarray  # (nu, P)
    stride: int = 1

    @property
    def t0(self) -> float:
        return float(self.points_t[0])

    @property
    def t1(self) -> float:
        return float(self.points_t[-1])

    @property
    def knot_t(self) -> np.ndarray:
        return self.points_t[:: self.stride]

    @functools.cached_property
    def knot_spacing(self) -> float:
        """The largest distance between adjacent knots of the phase (computed once: a planned
        phase's points are not changed after it is built)."""
        kt = self.knot_t.tolist()  # a few tens: in Python (np.max(np.diff(kt)), the same number)
        return max(b - a for a, b in zip(kt, kt[1:])) if len(kt) > 1 else self.t1 - self.t0


@dataclass
class Plan:
    """A solved trajectory as the simulator needs it: names, scheme and planned phases."""

    state_names: list[str]
    input_names: list[str]
    scheme: str
    phases: list[PlannedPhase]
    source: str = ""  # where it came from (for messages)
    summary: dict[str, Any] = field(default_factory=dict)

    @property
    def t0(self) -> float:
        return self.phases[0].t0

    @property
    def t1(self) -> float:
        return self.phases[-1].t1

    @property
    def x0(self) -> np.ndarray:
        return self.phases[0].points_X[:, 0].copy()

    @property
    def modes(self) -> list[str]:
        return [p.mode for p in self.phases]

    @classmethod
    def from_solution(cls, solution: Any) -> Plan:
        """Build from a core :class:`~hybridopt.solution.Solution` (all collocation points)."""
        phases = []
        for ph in solution.phases:
            if ph.points_t is not None and ph.points_X is not None:
                P, stride = len(ph.points_t), ph.stride
                U = ph.points_U if ph.points_U is not None and ph.points_U.size else \
                    np.zeros((len(solution.input_names), P))
                phases.append(PlannedPhase(ph.index, ph.mode, np.asarray(ph.points_t, float),
                                           np.asarray(ph.points_X, float), np.asarray(U, float), stride))
            else:
                phases.append(PlannedPhase(
                    ph.index, ph.mode, np.asarray(ph.t, float), ph.state_matrix(solution.state_names),
                    ph.input_matrix(solution.input_names), 1))
        return cls(list(solution.state_names), list(solution.input_names), solution.scheme, phases,
                   source=f"solution {solution.name}", summary=solution.summary)

    @classmethod
    def from_files(cls, path: str | Path, model: HybridModel | ContactModel) -> Plan:
        """Read a results directory, or a ``solution.csv`` and the files beside it, for ``model``."""
        path = Path(path)
        directory = path if path.is_dir() else path.parent
        csv_path = path if path.is_file() else directory / "solution.csv"
        summary = read_summary(directory / "summary.json")
        colloc = directory / "collocation.csv"
        use_points = colloc.is_file() and csv_path.name == "solution.csv"
        source = colloc if use_points else csv_path
        if not source.is_file():
            raise PlanError(f"{source}: no such file (expected a results directory or a solution CSV)")
        try:
            table = read_csv(source)
        except ValueError as exc:
            raise PlanError(str(exc)) from None
        header = table.header
        if len(table) < 2:
            raise PlanError(f"{source}: {len(table)} row(s); a plan needs at least two (a trajectory "
                            "over time)")
        for col in ("phase", "mode", "t"):
            if col not in header:
                raise PlanError(f"{source}: column {col!r} is missing (the header is {', '.join(header)})")
        states, inputs = list(model.state_names), list(model.input_names)
        missing = [n for n in states + inputs if n not in header]
        if missing:
            raise PlanError(f"{source}: no column for {', '.join(missing)} of model {model.name}")
        phase_col = np.asarray(table.columns["phase"], dtype=float).astype(int)
        phases = []
        for p in sorted(set(phase_col.tolist())):
            rows = np.flatnonzero(phase_col == p)
            t = table.columns["t"][rows]
            X = np.array([table.columns[n][rows] for n in states]).reshape(len(states), len(rows))
            U = np.array([table.columns[n][rows] for n in inputs]).reshape(len(inputs), len(rows))
            stride = 1
            if use_points:
                kinds = [table.columns["point"][i] for i in rows]
                knots = [i for i, k in enumerate(kinds) if k == "knot"]
                if len(knots) > 1:
                    stride = knots[1] - knots[0]
            phases.append(PlannedPhase(p, table.columns["mode"][rows[0]], t, X, U, stride))
        scheme = str(summary.get("scheme", "trapezoidal")) if use_points else "knots"
        return cls(states, inputs, scheme, phases, source=str(source), summary=summary)

    def schedule(self, model: HybridModel) -> list[ScheduledSwitch]:
        """The planned times of the unguarded switches (the release rule's schedule)."""
        out = []
        for a, b in zip(self.phases, self.phases[1:]):
            tr = model.transitions.get((a.mode, b.mode))
            if tr is None:
                raise PlanError(f"the plan switches {a.mode} -> {b.mode}, which the model does not declare")
            if tr.guard is None:
                out.append(ScheduledSwitch(a.t1, a.mode, b.mode))
        return out

    def inputs(self) -> PlanInput:
        return PlanInput(self)


class PlanInput:
    """A plan's inputs as the scheme interpolates them (see the module docstring).

    Per phase: its knots ``kt`` and, per interval k, the interpolated points' times ``tt[k]``,
    inputs ``UU[:, k]`` and barycentric weights ``w[k]``; the same polynomial in the interval's
    own time s = (t − t_k)/h_k as monomial coefficients (``segment_data``, the fast stepper's).
    """

    def __init__(self, plan: Plan, _phases: list | None = None, _breakpoints: np.ndarray | None = None):
        self.plan = plan
        self.nu = len(plan.input_names)
        self._given = _phases
        # the knots, where the interpolant changes polynomial; without inputs there is none
        if _breakpoints is None:
            knots_all = [ph.points_t[::ph.stride] for ph in plan.phases] if self.nu else []
            _breakpoints = unique_sorted(np.concatenate(knots_all)) if knots_all else np.zeros(0)
        self.breakpoints = _breakpoints

    @functools.cached_property
    def _phases(self) -> list[_PhasePieces]:
        """Each phase's interpolant (built at its first use: a plan without inputs needs only
        its knots)."""
        given = self._given
        return given if given is not None else _plan_pieces(self.plan.scheme, self.plan.phases)

    @functools.cached_property
    def _ends(self) -> np.ndarray:
        """Each phase's end time (made at its first use: a run in its own phase needs none)."""
        return np.array([ph.t1 for ph in self.plan.phases])

    @property
    def phase_count(self) -> int:
        """The plan's phases (a run's phase index beyond them finds its inputs by time)."""
        return len(self.plan.phases)

    @functools.cached_property
    def q(self) -> int:
        """The most coefficients of an interval's polynomial over the phases."""
        return max((p.coef.shape[2] for p in self._phases), default=1)

    def alone(self, p: int) -> PlanInput:
        """Return phase ``p``'s inputs alone (a phase replay's), sharing this one's pieces."""
        ph = self.plan.phases[p]
        alone = Plan(self.plan.state_names, self.plan.input_names, self.plan.scheme, [ph])
        if not self.nu:
            return PlanInput(alone, None, np.zeros(0))
        pieces = self._phases[p]
        # its knots, ascending; distinct unless an interval has zero length
        kt = pieces.kt
        return PlanInput(alone, [pieces], kt if kt.size < 2 or (kt[1:] > kt[:-1]).all() else None)

    def _phase_at(self, t: float) -> int:
        for i, ph in enumerate(self.plan.phases):
            if t < ph.t1:
                return i
        return len(self.plan.phases) - 1

    def _phase(self, t: float, phase: int | None, mode: str | None) -> int:
        n = len(self.plan.phases)
        if phase is None or not 0 <= phase < n or (mode is not None and self.plan.phases[phase].mode != mode):
            return self._phase_at(t)
        return phase

    def __call__(self, t: float, phase: int | None = None, mode: str | None = None) -> np.ndarray:
        if self.nu == 0:
            return np.zeros(0)
        pp = self._phases[self._phase(t, phase, mode)]
        kt = pp.kt
        t = min(max(t, kt[0]), kt[-1])
        k = min(max(int(np.searchsorted(kt, t, side="right")) - 1, 0), pp.n - 1)
        return _barycentric(pp, k, np.array([t]))[:, 0]

    def _phases_of(self, times: np.ndarray, phase: int | None, mode: str | None) -> np.ndarray:
        """Return ``_phase(t, phase, mode)`` for every time (an int array)."""
        n = len(self.plan.phases)
        if phase is not None and 0 <= phase < n and (mode is None or self.plan.phases[phase].mode == mode):
            return np.full(times.size, phase)
        ends = self._ends
        return np.minimum(np.searchsorted(ends, times, side="right"), n - 1)  # first t < t1

    def at(self, times: np.ndarray, phase: int | None = None, mode: str | None = None) -> np.ndarray:
        """Return ``self(t, phase, mode)`` at every time of ``times`` as columns (nu × n)."""
        times = np.asarray(times, float)
        out = np.zeros((self.nu, times.size))
        if self.nu == 0 or times.size == 0:
            return out
        which = self._phases_of(times, phase, mode)
        for p in unique_sorted(which).tolist():
            cols = slice(None) if which[0] == which[-1] == p else np.flatnonzero(which == p)
            pp = self._phases[p]
            t = np.minimum(np.maximum(times[cols], pp.kt[0]), pp.kt[-1])  # np.clip, without its overhead
            k = np.minimum(np.maximum(np.searchsorted(pp.kt, t, side="right") - 1, 0), pp.n - 1)
            tt, UU, w = pp.tt[k], pp.UU[k], pp.weights()[k]  # (n, q), (n, nu, q), (n, q)
            if tt.shape[1] == 1:
                out[:, cols] = UU[:, :, 0].T
                continue
            d = t[:, None] - tt
            hit = d == 0
            with np.errstate(divide="ignore", invalid="ignore"):
                c = w / d
            exact = hit.any(axis=1)
            c[exact] = hit[exact].astype(float)
            out[:, cols] = (np.einsum("niq,nq->ni", UU, c) / c.sum(axis=1)[:, None]).T
        return out

    def many(self, times: np.ndarray, phase: int | None = None, mode: str | None = None) -> np.ndarray:
        """Return the inputs at an integrator step's stage times (nu × n): the polynomial of the
        interval the step starts in (the first time), on the closed interval, held (clipped)
        beyond the phase's ends."""
        times = np.asarray(times, float)
        if self.nu == 0:
            return np.zeros((0, times.size))
        pp = self._phases[self._phase(float(times[0]), phase, mode)]
        kt = pp.kt
        t = np.minimum(np.maximum(times, kt[0]), kt[-1])
        k = min(max(int(np.searchsorted(kt, t[0], side="right")) - 1, 0), pp.n - 1)
        return _barycentric(pp, k, t)

    def segment_data(self, starts: np.ndarray, ends: np.ndarray, phase: int | None = None,
                     mode: str | None = None, out: np.ndarray | None = None) -> np.ndarray:
        """Return the fast stepper's data of the segments [starts_j, ends_j] (columns
        ``[t_b; t_k; 1/h_k; lo; hi; coefficients]``, see :mod:`~hybridopt.simulation.step_chunks`):
        each segment's polynomial is that of the interval its start lies in (written into
        ``out``, (5 + nu·q) × n, when given)."""
        n = len(starts)
        D = np.empty((5 + self.nu * self.q, n)) if out is None else out
        D[0] = ends
        if not n:
            return D
        phases = self.plan.phases
        if phase is not None and 0 <= phase < len(phases) and (mode is None or phases[phase].mode == mode):
            # all in the run's own phase: each start's interval, the index clipped to the
            # intervals (as t to the knots)
            pp = self._phases[phase]
            # the interior knots at or before t: the interval index, clipped to the intervals
            k = pp.kt[1:-1].searchsorted(starts, side="right")
            D.T[:, 1:] = pp.rows(self.nu, self.q)[k]  # D is column-major: its columns are rows of D.T
            return D
        starts = np.asarray(starts, float)
        which = self._phases_of(starts, phase, mode)
        for p in unique_sorted(which).tolist():
            cols = np.flatnonzero(which == p)
            pp = self._phases[p]
            k = np.searchsorted(pp.kt, starts[cols], side="right") - 1  # clipping t to the knots
            np.minimum(np.maximum(k, 0, out=k), pp.n - 1, out=k)  # and k to the intervals: the same k
            D[1:, cols] = pp.rows(self.nu, self.q)[k].T
        return D


@dataclass
class _PhasePieces:
    """One phase's input interpolant, interval by interval (see :class:`PlanInput`)."""

    kt: np.ndarray  # knots (N + 1,)
    tt: np.ndarray  # (n, q) the interpolated points' times
    UU: np.ndarray  # (n, nu, q) their inputs
    w: np.ndarray | None  # (n, q) barycentric weights (None: made at their first use, weights())
    tk: np.ndarray  # (n,) interval starts
    ih: np.ndarray  # (n,) 1 / interval lengths
    coef: np.ndarray  # (n, nu, q) monomial coefficients in s = (t - t_k) * ih
    _columns: dict = field(default_factory=dict)  # by q: rows()

    @property
    def n(self) -> int:
        return len(self.tk)

    def weights(self) -> np.ndarray:
        """Return the barycentric weights (n, q), made at their first use (the fast stepper
        needs only the monomial coefficients)."""
        if self.w is None:
            self.w = _barycentric_weights(self.tt)
        return self.w

    def rows(self, nu: int, q: int) -> np.ndarray:
        """Return entries 1.. of every interval's segment column, ``[t_k; 1/h_k; lo; hi; C]``
        with C column-major (nu, q), higher powers than the phase's own zero, one interval a
        row (n × (4 + nu·q))."""
        out = self._columns.get(q)
        if out is None:
            n, qp = self.n, self.coef.shape[2]
            out = np.zeros((n, 4 + nu * q))
            out[:, 0], out[:, 1], out[:, 2], out[:, 3] = self.tk, self.ih, self.kt[0], self.kt[-1]
            out[:, 4:4 + nu * qp] = self.coef.transpose(0, 2, 1).reshape(n, -1)
            self._columns[q] = out
        return out


def _plan_pieces(scheme_name: str, phases: list[PlannedPhase]) -> list[_PhasePieces]:
    """Return every phase's input interpolant (:class:`_PhasePieces`); the phases of one stride
    with inputs in one pass over their intervals together (the same numbers, interval by
    interval)."""
    out: list[_PhasePieces | None] = [None] * len(phases)
    groups: dict[int, list[int]] = {}
    for i, ph in enumerate(phases):
        kt, U = ph.points_t[::ph.stride], ph.points_U
        if len(kt) < 2:  # a phase of one point
            out[i] = _PhasePieces(kt, ph.points_t[None, :1], U[None, :, :1], np.ones((1, 1)), kt[:1],
                                  np.ones(1), U[None, :, :1].copy())
        else:
            groups.setdefault(ph.stride, []).append(i)
    for s, members in groups.items():
        offsets = _input_offsets(scheme_name, s)  # the same in every interval
        kts = [phases[i].points_t[::s] for i in members]
        # the members' points end to end, indexed at once: interval k of a member starts at its
        # point k·s (its knot k) and interpolates the points k·s + offsets
        starts, b = [], 0
        for i, kt in zip(members, kts):
            starts.extend(range(b, b + s * (len(kt) - 1), s))
            b += len(phases[i].points_t)
        first = np.array(starts, dtype=np.int64)
        all_t = np.concatenate([phases[i].points_t for i in members])
        idx = first[:, None] + offsets[None, :]
        tt = all_t[idx]  # (n, q)
        UU = np.ascontiguousarray(np.concatenate([phases[i].points_U for i in members], axis=1)[:, idx]
                                  .transpose(1, 0, 2))  # (n, nu, q)
        tk = all_t[first]
        h = all_t[first + s] - tk  # np.diff of the knots
        if UU.shape[1]:
            ih, coef = _interval_polynomials(tt, UU, tk, h)
        else:  # no inputs: only the intervals are used
            ih = 1.0 / np.where(h > 0, h, 1.0)
            coef = np.zeros((len(tt), 0, tt.shape[1]))
        lo = 0
        for i, kt in zip(members, kts):
            hi = lo + len(kt) - 1
            out[i] = _PhasePieces(kt, tt[lo:hi], UU[lo:hi], None, tk[lo:hi], ih[lo:hi], coef[lo:hi])
            lo = hi
    return out  # type: ignore[return-value]


@functools.lru_cache(maxsize=32)
def _input_offsets(scheme_name: str, stride: int) -> np.ndarray:
    """Return the point offsets in an interval that the scheme's input interpolant passes through."""
    offsets = scheme_of_points(scheme_name, stride).input_points(0)
    offsets.flags.writeable = False  # shared
    return offsets


def _interval_polynomials(tt: np.ndarray, UU: np.ndarray, tk: np.ndarray,
                          h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return the intervals' 1/h and monomial coefficients in their own time s = (t − t_k)/h_k,
    from the points' times ``tt`` (n, q) and inputs ``UU`` (n, nu, q)."""
    q = tt.shape[1]
    ih = 1.0 / np.where(h > 0, h, 1.0)
    sn = (tt - tk[:, None]) * ih[:, None]  # the points in the interval's own time
    powers = np.arange(q)
    # the scheme puts the points at the same fractions of every interval: one Vandermonde
    # matrix, inverted once (the intervals' own fractions differ by round-off, ~1e-14)
    if len(sn) and np.abs(sn - sn[0]).max() <= _SAME_FRACTIONS and (sn[0][1:] > sn[0][:-1]).all():
        return ih, UU @ _inverse_vandermonde(tuple(sn[0].tolist())).T
    V = sn[:, :, None] ** powers[None, None, :]  # (N, q, q)
    coef = np.linalg.solve(V, UU.transpose(0, 2, 1)).transpose(0, 2, 1)
    return ih, coef


#: the largest difference in an interval's point fractions read as the same fractions
_SAME_FRACTIONS = 1e-12


@functools.lru_cache(maxsize=64)
def _inverse_vandermonde(nodes: tuple[float, ...]) -> np.ndarray:
    """Return the inverse of the Vandermonde matrix V_jm = s_j^m of distinct ``nodes`` (the
    map from a polynomial's values there to its monomial coefficients); read-only, shared."""
    s = np.array(nodes)
    inv = np.linalg.inv(s[:, None] ** np.arange(len(s))[None, :])
    inv.flags.writeable = False
    return inv


def _barycentric_weights(tt: np.ndarray) -> np.ndarray:
    """Return the barycentric weights 1 / Π_{m≠j} (t_j − t_m) of each row's points ``tt`` (n, q)."""
    q = tt.shape[1]
    if q == 1:
        return np.ones((len(tt), 1))
    diff = tt[:, :, None] - tt[:, None, :]
    diff[:, np.arange(q), np.arange(q)] = 1.0
    return 1.0 / np.prod(diff, axis=2)


def _barycentric(pp: _PhasePieces, k: int, t: np.ndarray) -> np.ndarray:
    """Return interval k's interpolant at times ``t`` (nu × n), exact at its points."""
    tt, UU, w = pp.tt[k], pp.UU[k], pp.weights()[k]
    if len(tt) == 1:
        return np.repeat(UU[:, :1], t.size, axis=1)
    d = t[:, None] - tt[None, :]
    hit = d == 0
    with np.errstate(divide="ignore", invalid="ignore"):
        c = w[None, :] / d
    exact = hit.any(axis=1)
    c[exact] = hit[exact].astype(float)
    return (UU @ c.T) / c.sum(axis=1)
