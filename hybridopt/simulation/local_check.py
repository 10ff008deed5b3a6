"""The local half of verification: each interval re-integrated from its own knot, each phase
replayed from its own first knot.

**Local errors.** Interval k of a phase runs from knot k (time t_k, state X_k) to knot k+1 over
h_k. With the inputs interpolated exactly as the scheme did (the polynomial through the inputs
at ``Scheme.input_points``, the same interpolant as :class:`~hybridopt.simulation.plans.PlanInput`),
``x' = f_m(x, u(t))`` is integrated from X_k by CVODES in the interval's own time
τ = (t − t_k)/h_k ∈ [0, 1], to rtol 1e-12 and atol 1e-14 in every state. Up to ``STACK``
intervals of a phase are one ODE system (their states side by side, each in its own time,
integrated together by the Adams–Moulton method with functional iteration); CVODES bounds the
RMS over the m components of such a system, so its tolerances are those divided by √m, which
bounds each component as a run of its own would. A mode where the functional iteration fails
(stiff dynamics) is integrated interval by interval by BDF with Newton iteration. The local
error is

    ε_k = X_{k+1} − x(t_{k+1}; t_k, X_k),

the scheme's discretization error over one interval; it does not grow with the instability of
the dynamics, because every interval starts again from the plan.

**The local check.** Per phase and state, the local errors summed over the phase's intervals
``Σ_k |ε_kj|`` — what the replay would drift by if the dynamics neither amplified nor damped
errors — must stay within ``atol + rtol · max|x_j|`` (the global check's tolerance).

**Phase replays.** Each phase is replayed alone by the event-based simulator from its own first
knot in its own mode. A phase that ends at a guarded switch must find that guard crossing (the
planned transition) within the phase's knot spacing of the planned time, and no other event
before; an unguarded switch (a decision) is released at its planned time and a last phase may
end on a guard within one knot spacing of the end (``terminal``), but no guard may fire earlier.
Only the first switch is checked, so a phase's replay ends there (``SimOptions.stop_at_event``).
The first phase's replay is the global replay up to its first switch (the same start, mode,
inputs and dynamics; only its output times differ) whenever no scheduled switch of a later
phase can fire inside the first phase's window.
"""

from __future__ import annotations

import math
import os
import weakref
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from hybridopt.models import HybridModel
from hybridopt.simulation.buffered import Buffered
from hybridopt.simulation.events import simulate_hybrid
from hybridopt.simulation.phase_switches import PhaseRun, first_switches
from hybridopt.simulation.plans import Plan, PlanInput, PlannedPhase
from hybridopt.simulation.records import Event, ScheduledSwitch, SimOptions, Trajectory
from hybridopt.transcription.schemes import Scheme, scheme_of_points

#: the integrator of the local re-integration and its tolerances
LOCAL_INTEGRATOR = {"solver": "cvodes", "reltol": 1e-12, "abstol": 1e-14}
#: CVODES's methods, in order: Adams–Moulton (orders to 12) without a Jacobian on stacks of
#: intervals, a few times faster than BDF (orders to 5) interval by interval on the smooth short
#: intervals of a plan and closer to a tighter reference (docs/benchmarks.md); BDF with Newton
#: iteration, interval by interval, where the functional iteration fails (stiff dynamics)
LOCAL_METHODS = ({"linear_multistep_method": "adams", "nonlinear_solver_iteration": "functional"},
                 {"linear_multistep_method": "bdf", "nonlinear_solver_iteration": "newton"})
#: intervals integrated together as one ODE system (the stacked method), and the most states
#: such a system holds (its tolerances are divided by the square root of that: at least 1/23)
STACK = 32
STACK_STATES = 512
#: threads the stacks (or, by BDF, the intervals) of a phase are integrated on (CasADi's thread map)
LOCAL_THREADS = min(2, os.cpu_count() or 1)
ESTIMATOR = ("local re-integration: each interval integrated from its own knot by CVODES "
             "(rtol 1e-12, atol 1e-14 in every state) with the scheme's input interpolation, "
             "compared with the next knot")


@dataclass
class PhaseLocalError:
    """The local errors of one phase: ``errors[j, k]`` = ε of state j over interval k."""

    index: int
    mode: str
    knot_t: np.ndarray  # (N + 1,)
    errors: np.ndarray  # (nx, N), signed: plan minus re-integration

    @property
    def intervals(self) -> int:
        return self.errors.shape[1]

    def interval_norms(self, scale: np.ndarray) -> np.ndarray:
        """Return max_j |ε_jk| / max(1, scale_j) per interval: the refinement's measure."""
        if self.errors.size == 0:
            return np.zeros(self.intervals)
        return np.max(np.abs(self.errors) / np.maximum(1.0, scale)[:, None], axis=0)


def _lagrange(tau: Any, nodes: np.ndarray) -> list[Any]:
    """Return the Lagrange basis polynomials through ``nodes`` evaluated at ``tau`` (SX or MX)."""
    if len(nodes) == 1:
        return [1.0]
    out = []
    for j, tj in enumerate(nodes):
        term = 1.0
        for m, tm in enumerate(nodes):
            if m != j:
                term = term * (tau - tm) / (tj - tm)
        out.append(term)
    return out


#: built CasADi functions per model (the integrators, the Jacobians), dropped with the model
_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _cached(model: HybridModel, key: tuple, build) -> Any:
    store = _CACHE.setdefault(model, {})
    if key not in store:
        store[key] = build()
    return store[key]


def _interval_integrator(model: HybridModel, mode: str, nodes: np.ndarray, n: int) -> ca.Function:
    """Return the map over ``n`` intervals of (x0, p = [h; U_1 … U_q]) ↦ x(τ = 1), each
    integrated alone by BDF (``LOCAL_METHODS[1]``)."""
    return _cached(model, ("local", mode, tuple(np.round(nodes, 15)), n),
                   lambda: _build_integrator(model, mode, nodes, n))


def _build_integrator(model: HybridModel, mode: str, nodes: np.ndarray, n: int) -> ca.Function:
    x, tau, p = ca.SX.sym("x", model.nx), ca.SX.sym("tau"), ca.SX.sym("p", 1 + model.nu * len(nodes))
    F = ca.integrator(f"local_{mode}", LOCAL_INTEGRATOR["solver"],
                      {"x": x, "t": tau, "p": p, "ode": _scaled_dynamics(model, mode, nodes, x, tau, p)},
                      0.0, 1.0, _cvodes_options(1, LOCAL_METHODS[1]))
    # the intervals are independent: on two threads where there are two cores (the same
    # numbers, interval by interval)
    return F.map(n, "thread", LOCAL_THREADS) if LOCAL_THREADS > 1 and n > 1 else F.map(n)


def _scaled_dynamics(model: HybridModel, mode: str, nodes: np.ndarray, x: ca.SX, tau: ca.SX,
                     p: ca.SX) -> ca.SX:
    """Return dx/dτ = h f(x, u(τ)) of one interval, u the polynomial through the inputs in
    ``p = [h; U_1 … U_q]`` at ``nodes``."""
    nu = model.nu
    u = ca.SX.zeros(nu, 1)
    for j, ell in enumerate(_lagrange(tau, nodes) if nu else []):
        u = u + ell * p[1 + nu * j: 1 + nu * (j + 1)]
    return p[0] * model.dynamics_function(mode)(x, u)


def _cvodes_options(components: int, method: dict[str, str]) -> dict[str, Any]:
    """Return CVODES's options for a system of ``components`` states: the local check's
    tolerances divided by √components (CVODES bounds their RMS: each one is then bounded as
    in a system of its own)."""
    scale = 1.0 / math.sqrt(components)
    return {"reltol": LOCAL_INTEGRATOR["reltol"] * scale, "abstol": LOCAL_INTEGRATOR["abstol"] * scale,
            "max_num_steps": 100_000, **method}


def _stacked_integrator(model: HybridModel, mode: str, nodes: np.ndarray, n: int) -> tuple[ca.Function, int]:
    """Return (F, m): F maps (X0, P) of ⌈n/m⌉·m intervals (columns, padded) to their end states,
    m = min(n, ``STACK``, ``STACK_STATES`` / nx) intervals a system integrated together by Adams
    (``LOCAL_METHODS[0]``)."""
    m = max(1, min(n, STACK, STACK_STATES // max(1, model.nx)))
    stacks = -(-n // m)

    def build() -> ca.Function:
        nx, nu, npar = model.nx, model.nu, 1 + model.nu * len(nodes)
        # in MX around the dynamics mapped over the stack (not m inlined copies of them: a
        # mass-matrix model's would take a long time to build)
        X, tau, P = ca.MX.sym("x", nx, m), ca.MX.sym("tau"), ca.MX.sym("p", npar, m)
        U = ca.MX.zeros(nu, m)
        for j, ell in enumerate(_lagrange(tau, nodes) if nu else []):
            U = U + ell * P[1 + nu * j: 1 + nu * (j + 1), :]
        f = model.dynamics_function(mode).map(m)
        ode = ca.repmat(P[0, :], nx, 1) * f(X, U)
        F = ca.integrator(f"local_{mode}_stack", LOCAL_INTEGRATOR["solver"],
                          {"x": ca.vec(X), "t": tau, "p": ca.vec(P), "ode": ca.vec(ode)}, 0.0, 1.0,
                          _cvodes_options(nx * m, LOCAL_METHODS[0]))
        return F.map(stacks, "thread", LOCAL_THREADS) if LOCAL_THREADS > 1 and stacks > 1 else F.map(stacks)

    return _cached(model, ("local stack", mode, tuple(np.round(nodes, 15)), n), build), m


def input_nodes(scheme: Scheme) -> np.ndarray:
    """Return the positions τ ∈ [0, 1] of the inputs the scheme's interpolant passes through."""
    return scheme.tau[scheme.input_points(0)]


def phase_local_errors(model: HybridModel, scheme_name: str, ph: PlannedPhase) -> PhaseLocalError:
    """Return the local errors of one planned phase (all intervals in one mapped call)."""
    s = ph.stride
    scheme = scheme_of_points(scheme_name, s)
    knot_t = ph.points_t[::s]
    N = len(knot_t) - 1
    if N < 1:
        return PhaseLocalError(ph.index, ph.mode, knot_t, np.zeros((model.nx, 0)))
    nodes = input_nodes(scheme)
    h = np.diff(knot_t)
    U = ph.points_U if ph.points_U.size else np.zeros((model.nu, len(ph.points_t)))
    rows = [h[None, :]]
    for k_node in scheme.input_points(0):  # the same point offsets in every interval
        rows.append(U[:, k_node: k_node + s * N: s] if k_node < s else U[:, s::s])
    P = np.vstack(rows)
    X0 = ph.points_X[:, :-1:s] if s > 1 else ph.points_X[:, :-1]
    X1 = ph.points_X[:, s::s]
    # a mode where the stacked Adams integration failed once goes to BDF at once
    stiff = _cached(model, ("local stiff", ph.mode), lambda: [False])
    xf = None
    if not stiff[0]:
        try:
            xf = _stacked_end_states(model, ph.mode, nodes, X0, P)
        except RuntimeError:  # the functional iteration did not converge (stiff)
            stiff[0] = True
    if xf is None:
        F = _interval_integrator(model, ph.mode, nodes, N)
        xf = np.asarray(F(x0=X0, p=P)["xf"], float).reshape(model.nx, N)
    return PhaseLocalError(ph.index, ph.mode, knot_t, X1 - xf)


def _stacked_end_states(model: HybridModel, mode: str, nodes: np.ndarray, X0: np.ndarray,
                        P: np.ndarray) -> np.ndarray:
    """Return the end states (nx × N) of the intervals starting at the columns of ``X0`` with
    the parameters ``P``, integrated in stacks (:func:`_stacked_integrator`)."""
    nx, N = X0.shape
    F, m = _stacked_integrator(model, mode, nodes, N)
    pad = -N % m  # the last stack filled with copies of the last interval, its result dropped
    if pad:
        X0 = np.hstack([X0, np.repeat(X0[:, -1:], pad, axis=1)])
        P = np.hstack([P, np.repeat(P[:, -1:], pad, axis=1)])
    stacks = (N + pad) // m
    # column s of the map's inputs: stack s, its intervals' states (parameters) end to end,
    # which is the column-major reading of the intervals' columns
    x0 = X0.reshape(nx * m, stacks, order="F")
    p0 = P.reshape(P.shape[0] * m, stacks, order="F")
    xf = np.asarray(F(x0=x0, p=p0)["xf"], float)  # (nx·m, stacks)
    return xf.reshape(nx, stacks * m, order="F")[:, :N]


def local_errors(model: HybridModel, plan: Plan) -> list[PhaseLocalError]:
    """Return the local errors of every phase of ``plan``."""
    return [phase_local_errors(model, plan.scheme, ph) for ph in plan.phases]


def state_scale(plan: Plan) -> np.ndarray:
    """Return each state's largest magnitude along the plan (the relative tolerance's scale)."""
    return np.abs(np.hstack([ph.points_X for ph in plan.phases])).max(axis=1)


def estimate_block(model: HybridModel, errors: list[PhaseLocalError]) -> dict[str, Any]:
    """Return summary.json's per-phase discretization error estimate from the local errors."""
    return _estimate(model, errors, [_magnitudes(pe) for pe in errors])


def _magnitudes(pe: PhaseLocalError) -> tuple[np.ndarray, np.ndarray] | None:
    """Return a phase's |ε| (nx × intervals) and its sums over the intervals, or None for a
    phase without intervals."""
    if pe.intervals == 0:
        return None
    a = np.abs(pe.errors)
    return a, np.add.reduce(a, axis=1)


def _estimate(model: HybridModel, errors: list[PhaseLocalError],
              magnitudes: list[tuple[np.ndarray, np.ndarray] | None]) -> dict[str, Any]:
    """:func:`estimate_block` from the errors' magnitudes and sums (:func:`_magnitudes`)."""
    phases = []
    for pe, m in zip(errors, magnitudes):
        if m is None:
            phases.append({"phase": pe.index, "mode": pe.mode, "intervals": 0, "max_local_error": 0.0})
            continue
        a, summed = m
        j, k = divmod(int(a.argmax()), a.shape[1])
        phases.append({"phase": pe.index, "mode": pe.mode, "intervals": pe.intervals,
                       "max_local_error": float(a[j, k]), "state": model.state_names[j],
                       "interval": k, "t": [float(pe.knot_t[k]), float(pe.knot_t[k + 1])],
                       "summed_local_error": float(summed.max())})
    return {"estimator": ESTIMATOR, "phases": phases,
            "max_local_error": max((p["max_local_error"] for p in phases), default=0.0)}


def local_check(model: HybridModel, plan: Plan, errors: list[PhaseLocalError], atol: float,
                rtol: float, scale: np.ndarray | None = None) -> dict[str, Any]:
    """Return the local check's block: per phase and state Σ_k |ε_kj| ≤ atol + rtol·max|x_j|
    (``scale``: the states' largest magnitudes, :func:`state_scale`, when the caller has them)."""
    names = model.state_names
    tol = atol + rtol * (state_scale(plan) if scale is None else scale)
    failures = []
    magnitudes = [_magnitudes(pe) for pe in errors]
    for pe, m in zip(errors, magnitudes):
        if m is None:
            continue
        a, summed = m
        over = summed > tol
        if not over.any():
            continue
        for j in np.flatnonzero(over):
            k = int(np.argmax(a[j]))
            failures.append({
                "phase": pe.index, "mode": pe.mode, "state": names[j], "summed_error": float(summed[j]),
                "tolerance": float(tol[j]), "interval": k,
                "t": [float(pe.knot_t[k]), float(pe.knot_t[k + 1])],
                "interval_error": float(pe.errors[j, k]),
                "ratio": float(summed[j] / tol[j])})
    failures.sort(key=lambda f: -f["ratio"])
    est = _estimate(model, errors, magnitudes)
    ok = not failures
    if ok:
        worst = max(est["phases"], key=lambda p: p["max_local_error"], default=None)
        message = "local errors within tolerance" + (
            "" if worst is None or not worst.get("intervals") else
            f": largest {worst['max_local_error']:.2e} ({worst['state']}, phase {worst['phase']} "
            f"({worst['mode']}) interval {worst['interval']})")
    else:
        f = failures[0]
        message = (f"local error too large in phase {f['phase']} ({f['mode']}): {f['state']} off by "
                   f"{abs(f['interval_error']):.3g} over interval {f['interval']} "
                   f"(t = {f['t'][0]:.6g} .. {f['t'][1]:.6g}); summed over the phase "
                   f"{f['summed_error']:.3g} > tolerance {f['tolerance']:.3g}")
    return {"ok": ok, "message": message, "criterion": "per phase and state, the sum of the "
            "intervals' local errors <= atol + rtol * max|x|", "atol": atol, "rtol": rtol,
            "failures": failures[:10], **est}


def phase_replays(model: HybridModel, plan: Plan, sim: SimOptions,
                  inputs: PlanInput | None = None, replay: Trajectory | None = None) -> dict[str, Any]:
    """Replay every phase from its own first knot; check its switch (see the module docstring).

    ``inputs``: the plan's own :class:`PlanInput` when the caller has built it (shared);
    ``replay``: the global replay of the plan (made with ``sim``), which is the first phase's
    replay up to its first switch (see :func:`_first_stretch`)."""
    inputs = inputs or plan.inputs()
    found_by = _phase_events(model, plan, inputs, sim, replay)
    results = []
    for p, ph in enumerate(plan.phases):
        duration = ph.t1 - ph.t0
        nxt, tr, guarded = _switch_after(model, plan, p)
        spacing = ph.knot_spacing
        entry: dict[str, Any] = {"phase": ph.index, "mode": ph.mode, "planned_end": ph.t1,
                                 "switch": None if nxt is None else f"{ph.mode} -> {nxt.mode}",
                                 "kind": "end" if nxt is None else ("guard" if guarded else "scheduled"),
                                 "tolerance": spacing}
        if duration <= 1e-12:
            results.append({**entry, "ok": True, "note": "zero duration, not replayed"})
            continue
        found, stopped = found_by[p]
        events = [e for e in found if e.kind in _SWITCHES]
        ok, reason, found_t = True, "", None
        if guarded:
            first = events[0] if events else None
            if first is None:
                ok, reason = False, (f"guard {tr.guard} not crossed within {spacing:.3g} s of the "
                                     f"planned switch at t = {ph.t1:.6g}")
            elif (first.source, first.target) != (ph.mode, nxt.mode):
                ok, reason = False, (f"{first.source} -> {first.target} (guard {first.guard}) at "
                                     f"t = {first.t:.6g} before the planned {ph.mode} -> {nxt.mode} "
                                     f"at t = {ph.t1:.6g}")
            else:
                found_t = float(first.t)
                if abs(found_t - ph.t1) > spacing:
                    ok, reason = False, (f"guard {tr.guard} crossed at t = {found_t:.6g}, planned "
                                         f"t = {ph.t1:.6g} (off by {found_t - ph.t1:+.3g} s, "
                                         f"tolerance {spacing:.3g} s)")
        else:
            early = [e for e in events if e.kind != "scheduled" and e.t < ph.t1 - spacing]
            if early:
                e = early[0]
                ok, reason = False, (f"{e.source} -> {e.target} (guard {e.guard}) at t = {e.t:.6g}, "
                                     f"before the phase's planned end at t = {ph.t1:.6g}")
            elif nxt is not None:
                found_t = ph.t1
        if stopped and ok:
            ok, reason = False, f"the simulation stopped early: {stopped}"
        entry.update({"ok": ok, "found_t": found_t,
                      "error": None if found_t is None else found_t - ph.t1,
                      "events": [e.to_dict() for e in events[:5]]})
        if reason:
            entry["reason"] = reason
        results.append(entry)
    bad = [r for r in results if not r["ok"]]
    message = ("each phase replayed from its first knot reaches its planned switch" if not bad else
               f"phase {bad[0]['phase']} ({bad[0]['mode']}) replayed from its first knot: {bad[0]['reason']}")
    return {"ok": not bad, "message": message, "phases": results}


#: the events that end a phase's replay (a release does not)
_SWITCHES = ("guard", "scheduled", "settle")


def _switch_after(model: HybridModel, plan: Plan, p: int) -> tuple[PlannedPhase | None, Any, bool]:
    """Return phase p's next phase, the transition to it and whether it is guarded (None,
    None, False after the last)."""
    nxt = plan.phases[p + 1] if p + 1 < len(plan.phases) else None
    tr = model.transitions.get((plan.phases[p].mode, nxt.mode)) if nxt is not None else None
    return nxt, tr, tr is not None and tr.guard is not None


def _phase_events(model: HybridModel, plan: Plan, inputs: PlanInput, sim: SimOptions,
                  replay: Trajectory | None) -> dict[int, tuple[list[Event], str | None]]:
    """Return each phase replay's events and why it stopped (None: it did not), by phase (the
    phases of zero duration left out): the first phase's read off the global ``replay`` where
    they are the same run, those its fast-path calls decide read off them
    (:mod:`~hybridopt.simulation.phase_switches`), the others simulated."""
    base = {**sim.__dict__, "record_inputs": False}  # each phase's options: these, its own end
    schedule_all = plan.schedule(model) if replay is not None else []
    out: dict[int, tuple[list[Event], str | None]] = {}
    runs: dict[int, PhaseRun] = {}
    for p, ph in enumerate(plan.phases):
        if ph.t1 - ph.t0 <= 1e-12:
            continue
        nxt, _, guarded = _switch_after(model, plan, p)
        schedule = [ScheduledSwitch(ph.t1, ph.mode, nxt.mode)] if nxt is not None and not guarded else []
        span = (ph.t1 - ph.t0) + (ph.knot_spacing if guarded else 0.0)
        if p == 0 and replay is not None:
            shared = _first_stretch(replay, ph, ph.t0 + span, schedule, schedule_all)
            if shared is not None:
                out[p] = shared
                continue
        # only the first switch is checked: the replay ends there
        opts = SimOptions(**{**base, "output_times": (ph.t0 + span,), "stop_at_event": True})
        runs[p] = PhaseRun(ph.points_X[:, 0], ph.mode, ph.t0, span, inputs.alone(p), schedule, opts)
    decided = first_switches(model, list(runs.values())) if FIRST_CALLS else [None] * len(runs)
    for (p, run), result in zip(runs.items(), decided):
        if result is None:
            traj = simulate_hybrid(model, run.x0, run.mode, run.duration, inputs=run.inputs,
                                   schedule=run.schedule, options=run.options, t0=run.t0)
            result = traj.events, traj.stopped
        out[p] = result
    return out


#: read the phase replays' first switches off their fast-path calls where those decide them
#: (:mod:`~hybridopt.simulation.phase_switches`); False: simulate every phase replay
FIRST_CALLS = True


def _first_stretch(replay: Trajectory, first: PlannedPhase, t_end: float,
                   own: list[ScheduledSwitch], schedule: list[ScheduledSwitch]
                   ) -> tuple[list[Event], str | None] | None:
    """Return the first phase's replay read off the global ``replay``: its events up to the
    first switch (inclusive) no later than ``t_end`` (the phase replay's end), and why the run
    stopped if it stopped before either; or None when the two runs could differ.

    The global replay starts at the plan's first knot in the first phase's mode, with the
    plan's inputs (the first phase's polynomials up to its first switch), as the phase replay
    does; they differ in their output times (the steps end at other times: the event times
    agree to the event tolerance) and in the schedule: the global one holds every unguarded
    switch, so it is the same run only when its first entry is the first phase's own or cannot
    fire inside the window (another mode's, or later than ``t_end``).
    """
    if replay.t.size == 0 or replay.t[0] != first.t0 or replay.modes[0] != first.mode \
            or not np.array_equal(replay.x[0], first.points_X[:, 0]):
        return None
    if schedule and not (own and schedule[0] == own[0]) and \
            schedule[0].source == first.mode and schedule[0].t <= t_end:
        return None
    events = []
    for e in replay.events:
        if e.t > t_end:
            break
        events.append(e)
        if e.kind in _SWITCHES:
            return events, None
    stopped = replay.stopped if replay.stopped and replay.t[-1] <= t_end else None
    return events, stopped


def _jacobian(model: HybridModel, mode: str, n: int) -> Buffered:
    """Return ∂f/∂x of ``mode`` at n points in one buffered call: (X, U) ↦ [A_1 … A_n] (dense)."""
    f = model.dynamics_function(mode)
    x, u = ca.SX.sym("x", model.nx), ca.SX.sym("u", model.nu)
    return Buffered(ca.Function("A", [x, u], [ca.densify(ca.jacobian(f(x, u), x))]).map(n))


#: entries of a model's cache of eigenvalue maxima before it is emptied (a bound on its memory)
EIG_CACHE_SIZE = 4096


def _max_real_eig(model: HybridModel, A: np.ndarray) -> float:
    """Return max over the stack ``A`` (n, nx, nx) of the largest real part of each matrix's
    eigenvalues (NaN when one is); each distinct matrix's eigenvalues computed once a model
    (a free flight's Jacobian is the same at every knot of every plan)."""
    store = _cached(model, ("max Re eig",), dict)
    keys = [a.tobytes() for a in A]
    new = {k: a for k, a in zip(keys, A) if k not in store}
    if new:
        if len(store) + len(new) > EIG_CACHE_SIZE:
            store.clear()
        ev = np.linalg.eigvals(np.array(list(new.values()))).real  # one batched eig
        store.update(zip(new, np.max(ev, axis=1).tolist()))
    rates = [store[k] for k in dict.fromkeys(keys)]
    return math.nan if any(r != r for r in rates) else max(rates)


def _constant_jacobian(model: HybridModel, mode: str) -> np.ndarray | None:
    """Return ∂f/∂x of ``mode`` when it depends on neither x nor u (affine dynamics, a free
    flight), else None (decided once a model)."""
    def build() -> np.ndarray | None:
        J = ca.jacobian(model.dynamics_function(mode)(model.x, model.u), model.x)
        if ca.depends_on(J, ca.vertcat(model.x, model.u)):
            return None
        return np.array(ca.Function("A", [model.x, model.u], [ca.densify(J)])(
            np.zeros(model.nx), np.zeros(model.nu)), dtype=float).reshape(model.nx, model.nx)
    return _cached(model, ("constant A", mode), build)


def linear_growth_rate(model: HybridModel, plan: Plan) -> float:
    """Return max over the knots of the largest real part of eig(∂f/∂x): the linearization's
    fastest local growth rate (positive where the dynamics are unstable, 0 for a free flight)."""
    best, nx = -np.inf, model.nx
    knots: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for ph in plan.phases:
        s = ph.stride
        U = ph.points_U if ph.points_U.size else np.zeros((model.nu, len(ph.points_t)))
        knots.setdefault(ph.mode, []).append((ph.points_X[:, ::s], U[:, ::s]))
    for mode, parts in knots.items():
        n = sum(p[0].shape[1] for p in parts)
        if n == 0 or nx == 0:
            continue
        A0 = _constant_jacobian(model, mode)
        if A0 is not None:  # the same matrix at every knot
            best = max(best, _max_real_eig(model, A0[None]))
            continue
        X, U = np.hstack([p[0] for p in parts]), np.hstack([p[1] for p in parts])
        fn = _cached(model, ("A", mode, n), lambda m=mode, n=n: _jacobian(model, m, n))
        # one call for every knot of the mode (mapped over the columns), one batched eig of
        # the distinct matrices not seen before
        A = fn.first(X, U).reshape(nx, n, nx).transpose(1, 0, 2)
        best = max(best, _max_real_eig(model, A))
    return best if np.isfinite(best) else 0.0


#: where the growth rate's windows start, in fractions of the horizon (exact binary fractions)
_WINDOW_STARTS = np.array([0.5, 0.5625, 0.625, 0.6875, 0.75])


def growth_rate(t: np.ndarray, dev: np.ndarray, floor: float = 1e-6) -> float:
    """Return the largest least-squares slope λ of ln dev(t) over windows of a quarter of the
    horizon within its second half.

    ``dev`` is a deviation's size (in units of its tolerance) at increasing times ``t``; values
    below ``floor`` (integration and solver noise) and infinite ones are left out. A
    Lyapunov-like exponent of the replay's drift: about λ when errors grow like e^{λt}, at most
    ~1.6/T for a drift growing linearly in t (a free flight started off), ≤ 0 when the drift
    stays or decays. The five windows w (those with at least three values and times not all
    equal) are fitted at once: λ_w = Σ_w (t − t̄_w)(y − ȳ_w) / Σ_w (t − t̄_w)², y = ln dev.
    """
    t, dev = np.asarray(t, float), np.asarray(dev, float)
    if len(t) < 3 or t[-1] <= t[0]:
        return 0.0
    T = t[-1] - t[0]
    starts = t[0] + T * _WINDOW_STARTS
    lo, hi = starts - 1e-12 * T, starts + 0.25 * T + 1e-12 * T
    i0 = int(t.searchsorted(lo[0]))  # the windows lie in the second half
    t, dev = t[i0:], dev[i0:]
    wins = (t >= lo[:, None]) & (t <= hi[:, None]) & ((dev > floor) & (dev < np.inf))
    count = wins.sum(axis=1)
    fitted = count >= 3
    if not fitted.any():
        return 0.0
    W = wins[fitted].astype(float)
    n = count[fitted]
    y = np.log(np.clip(dev, floor, _LARGEST))  # finite everywhere (0 weight outside the windows)
    dt = (t - (W @ t / n)[:, None]) * W
    dy = (y - (W @ y / n)[:, None]) * W
    den = (dt * dt).sum(axis=1)
    num = (dt * dy).sum(axis=1)
    some = den > 0
    if not some.any():
        return 0.0
    best = float((num[some] / den[some]).max())
    return best if np.isfinite(best) else 0.0


#: the largest deviation the growth rate's logarithm takes (larger ones are not in a window)
_LARGEST = 1e300


__all__ = ["ESTIMATOR", "PhaseLocalError", "estimate_block", "growth_rate", "input_nodes",
           "linear_growth_rate", "local_check", "local_errors", "phase_local_errors", "phase_replays",
           "state_scale"]
