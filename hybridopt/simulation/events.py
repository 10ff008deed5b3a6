"""Event-based simulation of a bound :class:`~hybridopt.model.HybridModel`.

Within a mode the dynamics ``x' = f_m(x, u(t))`` are integrated by adaptive Dormand–Prince
RK45 or fixed-step RK4. After each step every *watched* guard of the mode is checked; a
crossing φ: + → − is located by root finding on the step length (the step from the last
accepted state is the method's continuous extension), to ``event_tol`` seconds, and the
transition's jump map ``x⁺ = g(x⁻)`` is applied before integration resumes in the target mode.
The mode sequence is found by the simulation, never prescribed.

RK45 runs on a *fast path* (:mod:`~hybridopt.simulation.fast_path`) when the inputs are a
plan's (or constant): the steps of up to 48 segments between stops in one CasADi call, the same
step control, handing back to the Python loop before any step that ends with a watched guard at
φ ≤ 0; a plain crossing (one guard from above zero to below) is located in the same call, any
other by the Python loop with the same Illinois iteration, run in CasADi; a mode's self-loop
jumps (a bounce) are taken inside the call too (:mod:`~hybridopt.simulation.step_jumps`). It
takes the steps the Python loop would take (``FAST_PATH = False`` runs that loop alone).

Which transitions can fire from mode ``a``:

- guarded ``a → b`` with guard ``g`` not in ``a``'s contact set: fires when φ_g crosses zero
  from positive to negative (from φ ≤ 0, i.e. sitting on the surface after a jump, it fires
  once φ < −``guard_tol``);
- unguarded ``a → b`` (e.g. lift-off, whose timing is a decision of the optimizer): the
  *release rule* — it fires at the time given by a ``schedule`` (:class:`ScheduledSwitch`,
  consumed in order; the first pending entry fires once the simulation is in its source mode
  and its time has come). With no schedule it never fires.

Chattering/Zeno: when the same guarded transition fires twice within ``zeno_interval``
seconds, the state is projected onto the guard at rest, ``{φ = 0, φ̇ = ∇φ·f = 0}``, the event
is reported as ``settle`` and the guard is *held* (the state is projected back onto that set
after every step) until the free dynamics would move the state off the surface (φ > 0).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Sequence

import casadi as ca
import numpy as np

from hybridopt.models import HybridModel
from hybridopt.simulation import fast_path
from hybridopt.simulation.buffered import Buffered
from hybridopt.simulation.records import (
    ConstantInput,
    Event,
    InputSignal,
    ScheduledSwitch,
    SimOptions,
    Trajectory,
    ZeroInput,
)
from hybridopt.simulation.step_chunks import ModeIntegrator as _ModeIntegrator

# the records are re-exported: callers that simulate import them with simulate_hybrid
__all__ = ["ConstantInput", "Event", "InputSignal", "ScheduledSwitch", "SimOptions", "Trajectory",
           "ZeroInput", "simulate_hybrid", "unique_sorted"]

#: take RK45 steps many a CasADi call (:mod:`~hybridopt.simulation.step_chunks`); False: one a call
FAST_PATH = True


def _hold_function(model: HybridModel, mode: str, guard: str) -> ca.Function:
    """Return c(x, u) = [φ; ∇φ·f] and its Jacobian in x: the guard at rest."""
    phi = model.guards[guard]
    dphi = ca.mtimes(ca.jacobian(phi, model.x), model.modes[mode].rhs)
    c = ca.vertcat(phi, dphi)
    return ca.Function(f"hold_{guard}", [model.x, model.u], [c, ca.jacobian(c, model.x)])


def _project(hold: ca.Function, x: np.ndarray, u: np.ndarray, iters: int = 4) -> np.ndarray:
    """Minimal-norm Gauss–Newton projection of x onto {c(x, u) = 0}."""
    for _ in range(iters):
        c, C = hold(x, u)
        c = np.array(c).ravel()
        if np.max(np.abs(c)) < 1e-14:
            break
        C = np.array(C)
        x = x - C.T @ np.linalg.lstsq(C @ C.T, c, rcond=None)[0]
    return x


def _find_root(fun: Callable[[float], float], a: float, b: float, fa: float, fb: float, tol: float) -> float:
    """Root of ``fun`` on [a, b] with fa > 0 > fb to within tol: Illinois steps, every third a bisection."""
    side = 0
    for i in range(300):
        if b - a <= tol:
            break
        c = (a * fb - b * fa) / (fb - fa)
        if i % 3 == 2 or not a < c < b:
            c, side = 0.5 * (a + b), 0
        fc = fun(c)
        if fc > 0:
            a, fa = c, fc
            if side == -1:
                fb *= 0.5
            side = -1
        elif fc < 0:
            b, fb = c, fc
            if side == 1:
                fa *= 0.5
            side = 1
        else:
            return c
    return 0.5 * (a + b)


_SURFACE_SAMPLES = 32


def _return_crossing(fun: Callable[[float], float], h: float, f_end: float, tol: float) -> float | None:
    """For a step starting on a guard surface: the first + → − crossing found by sampling, or None."""
    taus = h * np.arange(1, _SURFACE_SAMPLES + 1) / _SURFACE_SAMPLES
    vals = [fun(tau) for tau in taus[:-1]] + [f_end]
    for j in range(len(vals) - 1):
        if vals[j] > 0 and vals[j + 1] < 0:
            return _find_root(fun, taus[j], taus[j + 1], vals[j], vals[j + 1], tol)
    return None


def simulate_hybrid(
    model: HybridModel,
    x0: Sequence[float] | np.ndarray,
    mode: str,
    duration: float,
    inputs: InputSignal | None = None,
    schedule: Sequence[ScheduledSwitch] = (),
    options: SimOptions | None = None,
    t0: float = 0.0,
    cache: dict | None = None,
) -> Trajectory:
    """Simulate a bound model from ``(t0, x0)`` in ``mode`` for ``duration`` seconds.

    ``cache`` (a dict kept by the caller) reuses each mode's stepping Functions across calls,
    for callers that simulate many short stretches of the same model (sampled-data control).
    """
    if mode not in model.modes:
        raise ValueError(f"unknown mode {mode!r}; the model's modes are: {', '.join(model.modes)}")
    if duration <= 0:
        raise ValueError(f"duration must be positive, found {duration}")
    x = np.array(x0, dtype=float).ravel()  # a copy
    if x.size != model.nx:
        raise ValueError(f"initial state has {x.size} entries, the model has {model.nx} states")
    return _HybridRun(model, x, mode, t0, duration, inputs or ZeroInput(model.nu), schedule,
                      options or SimOptions(), _integrators(model) if cache is None else cache).run()


#: arrays up to this size are sorted by Python's list sort in :func:`unique_sorted`
SMALL_SORT = 256


def unique_sorted(a: np.ndarray) -> np.ndarray:
    """Return the distinct values of ``a`` ascending, as ``np.unique`` (of the same dtype).

    Without ``np.unique`` (its first call imports ``numpy.ma``, 15–20 ms in a fresh process);
    a small array (a phase's knots, a plan's times) by Python's list sort, as ``np.sort``
    costs 10–20 µs a call between the solver's work against a few µs; an array already
    ascending (a plan's times, phase after phase) is only rid of its repeats."""
    a = np.ravel(a)
    if a.size > 1 and (a[1:] >= a[:-1]).all():  # False wherever a NaN is
        return _first_of_repeats(a)
    if a.size <= SMALL_SORT:
        values = sorted(a.tolist())
        if not any(map(math.isnan, values)):  # no NaN (np.sort puts those last)
            return np.array(_without_repeats(values), dtype=a.dtype)
    s = np.sort(a)
    return s if s.size < 2 else _first_of_repeats(s)


def _first_of_repeats(s: np.ndarray) -> np.ndarray:
    """Return the ascending array ``s`` without its repeated values (a new array)."""
    keep = np.empty(s.size, dtype=bool)
    keep[0] = True
    np.not_equal(s[1:], s[:-1], out=keep[1:])
    return s[keep]


def _integrators(model: HybridModel) -> dict:
    """Return the bound model's own cache of mode integrators (built once per model, mode, method;
    a verification replays the plan and each phase, all in the same modes)."""
    return model._functions.setdefault(("simulation integrators",), {})


def distinct_ascending(values: list[float]) -> list[float]:
    """Return the distinct values of a list of floats ascending (:func:`unique_sorted` of a
    list, in Python: the simulator's stops are read one at a time)."""
    values = sorted(values)
    if any(map(math.isnan, values)):  # np.sort's order (NaN last)
        return unique_sorted(np.array(values, dtype=float)).tolist()
    return _without_repeats(values)


def _without_repeats(ascending: list[float]) -> list[float]:
    """Return an ascending list without its repeated values."""
    return [v for v, before in zip(ascending, [None, *ascending]) if v != before]


def _output_times(opt: SimOptions, t0: float, duration: float) -> list[float]:
    """Return the times a trajectory records (besides events), ending exactly at t0 + duration
    (ascending, a list)."""
    t_end = t0 + duration
    if opt.output_times is not None and len(opt.output_times) == 1:  # one (a phase replay's end)
        v = float(opt.output_times[0])
        out_times = [v] if t0 < v < t_end else []
    elif opt.output_times is not None:  # those inside (t0, t_end), distinct (no NaN: not inside)
        out_times = distinct_ascending([v for v in map(float, opt.output_times) if t0 < v < t_end])
    else:
        dt_out = opt.output_dt or duration / 200
        n_out = max(1, int(math.floor(duration / dt_out + 1e-9)))
        out_times = (t0 + dt_out * np.arange(1, n_out + 1)).tolist()
    if not out_times or out_times[-1] < t_end - 1e-12:
        out_times.append(t_end)
    out_times[-1] = min(out_times[-1], t_end)
    return out_times


def run_stops(opt: SimOptions, t0: float, duration: float,
              inputs: InputSignal) -> tuple[list[float], list[float], list[float], set[float]]:
    """Return a run's input breakpoints (as floats), its stops (the times no step crosses:
    the output times and the breakpoints inside the run) and its output times, each a list,
    the last two distinct and ascending (read one at a time by the loops), and the output
    times as a set."""
    out_times = _output_times(opt, t0, duration)
    out_set = set(out_times)
    bps = getattr(inputs, "breakpoints", None)
    t_end = t0 + duration
    breakpoints = [] if bps is None else np.asarray(bps, dtype=float).ravel().tolist()
    inside = [b for b in breakpoints if t0 < b < t_end and b not in out_set]
    # the output times alone are already distinct and ascending (a plan's replay records its
    # points, which are its knots too)
    stops = distinct_ascending(out_times + inside) if inside else list(out_times)
    return breakpoints, stops, out_times, out_set


def mode_integrator(integrators: dict, model: HybridModel, mode: str, method: str) -> _ModeIntegrator:
    """Return the stepping Functions of ``mode`` by ``method`` from the cache ``integrators``
    (built at their first use)."""
    key = (mode, method)
    it = integrators.get(key)
    if it is None:
        it = integrators[key] = _ModeIntegrator(model, mode, method)
    return it


#: the events that end a run with ``stop_at_event`` (a release does not)
_SWITCHES = ("guard", "scheduled", "settle")


class _HybridRun:
    """The state of one event-based simulation: integrate, detect guards, jump, record.

    Steps never cross an output time, an input breakpoint or a scheduled switch. A guard
    crossing inside a step is located by root finding on the step's own interpolant (the step
    from the same start with a shorter length); a transition that fires again within
    ``zeno_interval`` settles onto the guard surface (held by projection) until the free motion
    leaves it.
    """

    def __init__(self, model: HybridModel, x: np.ndarray, mode: str, t0: float, duration: float,
                 inputs: InputSignal, schedule: Sequence[ScheduledSwitch], opt: SimOptions,
                 integrators: dict[tuple[str, str], _ModeIntegrator]):
        self.model, self.opt, self.inputs = model, opt, inputs
        self.x, self.mode, self.t, self.phase = x, mode, t0, 0
        self.t_end = t0 + duration
        #: the inputs' breakpoints, the times no step crosses and the output times (lists)
        self.breakpoint_list, self.stops, out_times, self.out_set = run_stops(opt, t0, duration, inputs)
        self.out_times = out_times  # ascending, distinct: a list
        self.stop_table: fast_path.StopTable | None = None  # the fast path's, built at its first call
        self.pending = list(schedule)
        self.integrators = integrators  # by (mode, method); may outlive this run
        self.rows: tuple[list, ...] = ([], [], [], [], [])  # t, phase, mode, x (1 × nx rows or blocks), u
        self.events: list[Event] = []
        self.last_fire: dict[tuple[str, str, str], float] = {}
        self.held: dict[str, ca.Function] = {}
        self.surface: dict[str, float] = {}  # guards just fired, with the level (≤ 0) they fired at
        self.settled: float | None = None
        self.stopped: str | None = None
        #: (state, integrator, its watched guard values): the last step's end, reused as the next start
        self._phi_cache: tuple[np.ndarray, _ModeIntegrator, np.ndarray] | None = None
        #: the fast path (many RK45 steps a call) applies: RK45 and inputs it can represent
        self.fast = FAST_PATH and opt.method == "rk45" and (
            model.nu == 0 or isinstance(inputs, (ZeroInput, ConstantInput))
            or hasattr(inputs, "segment_data"))
        self._python_until = -math.inf  # the Python loop alone up to this time (after a freeze)
        self._column: tuple | None = None  # the fast path's input column of the last step start
        self._rows_u_later = model.nu > 0 and (hasattr(inputs, "at") or not opt.record_inputs)

    # -- pieces ------------------------------------------------------------------------------
    def integ(self, m: str) -> _ModeIntegrator:
        return mode_integrator(self.integrators, self.model, m, self.opt.method)

    def jump(self, source: str, target: str) -> Callable[[np.ndarray], np.ndarray]:
        """Return the jump map x⁺ = g(x⁻) of ``source → target`` (a buffered call)."""
        key = ("jump", source, target)
        fn = self.integrators.get(key)
        if fn is None:
            fn = self.integrators[key] = Buffered(self.model.jump_function(source, target)).first
        return fn

    def u_at(self, tt: float) -> np.ndarray:
        return np.asarray(self.inputs(tt, self.phase, self.mode), dtype=float).ravel()

    def recorded(self, tt: float) -> bool:
        """Return whether a step ending at ``tt`` is recorded: an output time, or the end."""
        return tt in self.out_set or abs(tt - self.t_end) < 1e-14

    def record(self, tt: float, xx: np.ndarray) -> None:
        # a plan's inputs (``at``) are evaluated for all rows at once when the run ends
        u = None if self._rows_u_later or not self.model.nu else self.u_at(tt)
        for col, v in zip(self.rows, (tt, self.phase, self.mode, xx[None, :].copy(), u)):
            col.append(v)

    def record_many(self, ts: list[float], X: np.ndarray) -> None:
        """Record rows at times ``ts`` with the states ``X`` (nx × len(ts)), as ``record`` each."""
        if self.model.nu and not self._rows_u_later:
            for tt, xx in zip(ts, X.T):
                self.record(tt, xx)
            return
        m = len(ts)
        rows_t, rows_p, rows_m, rows_x, rows_u = self.rows
        rows_t.extend(ts)
        rows_p.extend([self.phase] * m)
        rows_m.extend([self.mode] * m)
        rows_x.append(X.T.copy())  # a block of rows (stacked when the run ends)
        rows_u.extend([None] * m)

    def rows_u(self) -> np.ndarray:
        """Return the recorded rows' inputs (rows × nu)."""
        rows_t, rows_p, rows_m, _, rows_u = self.rows
        nu = self.model.nu
        if not nu:
            return np.zeros((len(rows_t), 0))
        if not self.opt.record_inputs:
            return np.full((len(rows_t), nu), np.nan)
        if not self._rows_u_later:
            return np.array(rows_u).reshape(len(rows_t), nu)
        U = np.zeros((len(rows_t), nu))
        start = 0
        for i in range(1, len(rows_t) + 1):  # runs of rows in one stretch
            if i == len(rows_t) or rows_p[i] != rows_p[start] or rows_m[i] != rows_m[start]:
                U[start:i] = self.inputs.at(np.array(rows_t[start:i]), rows_p[start], rows_m[start]).T
                start = i
        return U

    def stage_inputs(self, it: _ModeIntegrator, tt: float, h: float) -> np.ndarray:
        """Return the inputs at a step's stages (nu × stages)."""
        if self.model.nu == 0:
            return np.zeros((0, len(it.c)))
        many = getattr(self.inputs, "many", None)
        if many is not None:  # a plan's inputs: all stages in one vectorized evaluation
            return many(tt + np.asarray(it.c) * h, self.phase, self.mode)
        return np.column_stack([self.u_at(tt + ci * h) for ci in it.c])

    def do_step(self, it: _ModeIntegrator, tt: float, xx: np.ndarray,
                h: float) -> tuple[np.ndarray, np.ndarray]:
        """One step of the mode's integrator, inputs sampled at its stages."""
        xn, err = it.call_step(xx, self.stage_inputs(it, tt, h), h)
        return xn, err

    def do_step_phi(self, it: _ModeIntegrator, tt: float, xx: np.ndarray,
                    h: float) -> tuple[np.ndarray, ...]:
        """One step and the watched guards at its start and end: (x_new, err, φ(x), φ(x_new));
        on the fast path (where it is called), its stage inputs those of the fast path's trials."""
        out = fast_path.step_with_guards(self, it, tt, xx, h)
        nx, ng = self.model.nx, len(it.guard_names)
        return out[:nx], out[nx:2 * nx], out[2 * nx:2 * nx + ng], out[2 * nx + ng:]

    def switch(self, tt: float, x_minus: np.ndarray, target: str, guard: str | None, kind: str,
               x_plus: np.ndarray | None = None) -> np.ndarray:
        """Record x⁻, jump to ``target`` (x⁺ = g(x⁻), unless the caller computed it), record
        x⁺; return x⁺."""
        source = self.mode
        self.record(tt, x_minus)
        if x_plus is None:
            x_plus = self.jump(source, target)(x_minus)
        if target != source:
            self.held.clear()
        self.mode = target
        self.phase += 1
        self.events.append(Event(tt, guard, source, target, kind))
        self.record(tt, x_plus)
        return x_plus

    def scheduled_limit(self, it: _ModeIntegrator) -> float | None:
        """Return the next scheduled switch time from this mode (inf: none); None when one fired."""
        pending = self.pending
        if not (pending and pending[0].source == self.mode):
            return math.inf
        if pending[0].target not in it.unguarded:
            raise ValueError(f"scheduled switch {pending[0].source}->{pending[0].target} is not an "
                             "unguarded transition of the model")
        if pending[0].t <= self.t + 1e-14:
            sw = pending.pop(0)
            self.x = self.switch(self.t, self.x, sw.target, None, "scheduled")
            return None
        return pending[0].t

    def accept(self, h: float, h_try: float, t_limit: float, x_new: np.ndarray,
               err: np.ndarray) -> tuple[bool, float]:
        """RK45 step control: return (accepted, next trial step); sets ``stopped`` on failure."""
        opt = self.opt
        if opt.method != "rk45":
            if not np.all(np.isfinite(x_new)):
                self.stopped = f"non-finite state at t = {self.t + h:.6g}"
                return False, h_try
            return True, h_try
        scale = opt.atol + opt.rtol * np.maximum(np.abs(self.x), np.abs(x_new))
        e = float(np.max(np.abs(err) / scale)) if err.size else 0.0
        if not np.all(np.isfinite(x_new)):
            e = math.inf
        factor = 5.0 if e == 0 else min(5.0, max(0.2, 0.9 * e ** (-0.2)))
        if e > 1.0:
            h_try = h * min(factor, 0.5)
            if h_try < 1e-14:
                self.stopped = f"step size underflow at t = {self.t:.6g}"
            return False, h_try
        if h >= min(h_try, t_limit - self.t) * (1 - 1e-12):
            h_try = min(h * factor, opt.max_step)
        return True, h_try

    def hold_or_release(self, x_new: np.ndarray, t_new: float) -> np.ndarray:
        """Project held (settled) guards back, or release them when the free motion leaves."""
        for g in list(self.held):
            phi_free = float(self.model.guard_function(g)(x_new))
            if phi_free > self.opt.guard_tol:
                del self.held[g]
                self.events.append(Event(t_new, g, self.mode, self.mode, "release"))
            else:
                x_new = _project(self.held[g], x_new, self.u_at(t_new))
        return x_new

    def first_crossing(self, it: _ModeIntegrator, h: float, x_new: np.ndarray,
                       g_new: np.ndarray | None = None) -> tuple[float, str] | None:
        """Return (time into the step, guard) of the earliest guard crossing, or None
        (``g_new``: the watched guards at ``x_new``, when the step computed them)."""
        if not it.guard_names:
            return None
        opt, t, x = self.opt, self.t, self.x
        cached = self._phi_cache
        if cached is not None and cached[0] is x and cached[1] is it:
            g_old = cached[2]  # the guards at the current state, computed as last step's g_new
        else:
            g_old = it.call_phi.first(x)
        if g_new is None:
            g_new = it.call_phi.first(x_new)
        self._phi_cache = (x_new, it, g_new)
        best: tuple[float, str] | None = None
        for k, g in enumerate(it.guard_names):
            ref = self.surface.get(g, 0.0)
            if g_new[k] > 0:
                self.surface.pop(g, None)
            if g in self.held or g_new[k] >= 0 or g_old[k] < ref - opt.guard_tol:
                continue

            def fun(tau: float, k: int = k) -> float:
                return float(it.call_phi.first(self.do_step(it, t, x, tau)[0])[k])

            if g_old[k] > 0:
                tau = (self.fast_root(it, k, h, g_old[k], g_new[k], 0.0) if self.fast else
                       _find_root(fun, 0.0, h, g_old[k], g_new[k], opt.event_tol))
            else:
                # starting on the surface: a lift-off and return inside the step (found by
                # sampling), else penetration, which counts once it exceeds guard_tol
                found = _return_crossing(fun, h, g_new[k], opt.event_tol)
                level = ref - opt.guard_tol
                if found is not None:
                    tau = found
                elif g_new[k] < level:
                    tau = (self.fast_root(it, k, h, g_old[k] - level, g_new[k] - level, level)
                           if self.fast else
                           _find_root(lambda s, f=fun, c=level: f(s) - c, 0.0, h,
                                      g_old[k] - level, g_new[k] - level, opt.event_tol))
                else:
                    continue
            if best is None or tau < best[0]:
                best = (tau, g)
        return best

    def fire(self, it: _ModeIntegrator, tau: float, g: str,
             at: tuple[np.ndarray, np.ndarray] | None = None, x_plus: np.ndarray | None = None) -> None:
        """Take the transition on guard ``g`` crossed ``tau`` into the step (or settle onto it);
        ``at``: the state and watched guards at the crossing, ``x_plus`` the state after the
        jump (the model's jump map of that state), when the fast path computed them."""
        model = self.model
        if at is not None:
            x_e, phi_e = at[0], float(at[1][it.guard_names.index(g)])
        elif self.fast:  # the state at the crossing and its guards in one call
            x_e, _, _, g_e = self.do_step_phi(it, self.t, self.x, tau) if tau > 0 else \
                (self.x, None, None, it.call_phi.first(self.x))
            phi_e = float(g_e[it.guard_names.index(g)])
        else:
            x_e, _ = self.do_step(it, self.t, self.x, tau) if tau > 0 else (self.x, None)
            phi_e = float(model.guard_function(g)(x_e))
        t_e = self.t + tau
        self.surface[g] = min(0.0, phi_e)
        target = it.watched[g][0]
        key = (self.mode, target, g)
        if key in self.last_fire and t_e - self.last_fire[key] < self.opt.zeno_interval:
            hold = _hold_function(model, target, g)
            source = self.mode
            self.record(t_e, x_e)
            self.mode = target
            self.x = _project(hold, self.jump(source, target)(x_e), self.u_at(t_e))
            self.held[g] = hold
            self.events.append(Event(t_e, g, source, target, "settle"))
            if self.settled is None:
                self.settled = t_e
            self.record(t_e, self.x)
        else:
            self.last_fire[key] = t_e
            self.x = self.switch(t_e, x_e, target, g, "guard", x_plus)
        self.t = t_e
        self._python_until = -math.inf  # after the event the fast path may resume at once

    def fast_steps(self, it: _ModeIntegrator, i_stop: int, t_sched: float,
                   h_try: float) -> tuple[float, int, float]:
        """The next segments of RK45 steps in one call (:func:`fast_path.run_segments`)."""
        return fast_path.run_segments(self, it, i_stop, t_sched, h_try)

    def fast_root(self, it: _ModeIntegrator, k: int, h: float, fa: float, fb: float, level: float) -> float:
        """``_find_root`` in CasADi calls (:func:`fast_path.locate_crossing`)."""
        return fast_path.locate_crossing(self, it, k, h, fa, fb, level)

    # -- the loop ----------------------------------------------------------------------------
    def run(self) -> Trajectory:
        opt = self.opt
        self.record(self.t, self.x)
        h_try = opt.step
        i_stop = steps = 0
        while self.t < self.t_end - 1e-14:
            if opt.stop_at_event and any(e.kind in _SWITCHES for e in self.events):
                break
            if len(self.events) >= opt.max_events:
                self.stopped = f"more than {opt.max_events} events by t = {self.t:.6g}"
                break
            steps += 1
            if steps > opt.max_steps:  # a bound on the work, whatever the duration asked for
                self.stopped = f"more than {opt.max_steps} integrator steps by t = {self.t:.6g}"
                break
            it = self.integ(self.mode)
            t_sched = self.scheduled_limit(it)
            if t_sched is None:
                continue
            i_stop = bisect.bisect_right(self.stops, self.t + 1e-14, i_stop)  # past the stops reached
            t_next_stop = self.stops[i_stop] if i_stop < len(self.stops) else self.t_end
            t_limit = min(t_next_stop, t_sched, self.t_end)
            budget = fast_path.call_budget()  # a call's trial columns, at most
            if (self.fast and not self.held and self.t >= self._python_until
                    and steps + budget < opt.max_steps):
                h_try, trials, status = self.fast_steps(it, i_stop, t_sched, h_try)
                if trials:
                    steps += trials - 1
                    continue
            h = min(opt.step if opt.method == "rk4" else h_try, t_limit - self.t)
            g_new = None
            if self.fast and it.guard_names:  # the guards at both ends in the same call
                x_new, err, g_old, g_new = self.do_step_phi(it, self.t, self.x, h)
                self._phi_cache = (self.x, it, g_old)
            else:
                x_new, err = self.do_step(it, self.t, self.x, h)
            accepted, h_try = self.accept(h, h_try, t_limit, x_new, err)
            if self.stopped is not None:
                break
            if not accepted:
                continue
            x_held = self.hold_or_release(x_new, self.t + h)
            best = self.first_crossing(it, h, x_held, g_new if x_held is x_new else None)
            x_new = x_held
            if best is not None:
                self.fire(it, *best)
                continue
            self.t = self.t + h if self.t + h < t_limit - 1e-14 else t_limit
            self.x = x_new
            if self.recorded(self.t):
                self.record(self.t, self.x)
        rows_t, rows_p, rows_m, rows_x, _ = self.rows
        model = self.model
        return Trajectory(
            state_names=list(model.state_names),
            input_names=list(model.input_names),
            t=np.array(rows_t),
            modes=rows_m,
            phases=np.array(rows_p, dtype=int),
            x=np.concatenate(rows_x).reshape(len(rows_t), model.nx),  # rows (1 × nx) and blocks
            u=self.rows_u(),
            events=self.events,
            settled=self.settled,
            stopped=self.stopped,
        )
