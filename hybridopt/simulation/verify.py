"""Independent check of a solution: the local check, the phase replays, the global replay.

The *local* check and the *phase replays* (:mod:`hybridopt.simulation.local_check`) decide the
verdict; the *global* replay below is reported beside them as drift: the time it leaves
tolerance and the largest Lyapunov-like growth rate of the deviation. When the local check and
the phase replays pass, the drift grows at a rate above 1/T and so does the linearization's
fastest mode (max Re eig ∂f/∂x along the plan), the drift is explained by instability and
marked ``informational`` (an unstable system's open-loop replay diverges from a correct plan);
otherwise a global failure fails the verdict too.

The global replay: from the plan's initial state and first mode, the plan's inputs
(interpolated as its scheme does, :class:`~hybridopt.simulation.plans.PlanInput`) drive
:func:`~hybridopt.simulation.events.simulate_hybrid`. Guarded switches must be *found* by the
simulator; unguarded ones (a decision, e.g. lift-off) are released at their planned times. The
global part of the ``verification`` block (its top-level keys) reports:

- ``found_sequence`` against ``planned_sequence`` (``sequence_matches``); an extra event within
  one knot spacing of the end of the horizon counts as ``terminal`` (a plan that ends on a
  guard), not as a mismatch;
- each planned switch's time against the event found (``switches``, ``max_switch_error``);
  a switch passes when the event found is the planned transition, within the knot spacing of
  the phase it ends;
- the state deviation at every collocation point of the plan, compared phase against phase
  (so that a switch found slightly earlier or later does not count as the jump itself):
  the largest along the way and at the end, per state, and the first time any state leaves
  its tolerance ``atol + rtol · max|x_plan|``.
"""

from __future__ import annotations

import bisect
import functools
import os
import traceback
import weakref
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hybridopt.models import ContactModel, HybridModel
from hybridopt.simulation.events import simulate_hybrid
from hybridopt.simulation.local_check import (
    PhaseLocalError,
    growth_rate,
    linear_growth_rate,
    local_check,
    local_errors,
    phase_replays,
)
from hybridopt.simulation.plans import Plan, PlanError, PlanInput
from hybridopt.simulation.records import SimOptions, Trajectory
from hybridopt.transcription.base import label_runs

if TYPE_CHECKING:
    from hybridopt.simulation.time_stepping import TimeStepper


@dataclass
class VerifyOptions:
    """Tolerances of the check and the simulator's options."""

    atol: float = 1e-2
    rtol: float = 5e-2  # of each state's largest magnitude along the plan
    sim: SimOptions = field(default_factory=lambda: SimOptions(rtol=1e-9, atol=1e-11))


def _stretch_states(traj: Trajectory, times: list[np.ndarray]) -> np.ndarray:
    """States of the simulation's p-th mode stretch at ``times[p]`` (held at its ends), for
    every p, stacked (Σ_p len(times[p]) × nx); a stretch the simulation never reached is
    compared by time."""
    t, X, phases = traj.t, traj.x, traj.phases
    # duplicate times (event rows) inside a stretch: keep the last row at each time (the rows
    # are in time order and the stretch index never decreases)
    keep = np.ones(len(t), dtype=bool)
    keep[:-1] = (t[1:] > t[:-1]) | (phases[1:] != phases[:-1])
    rows = np.flatnonzero(keep)
    tK, XK = t[rows], X[rows]
    bounds = np.searchsorted(phases[rows], np.arange(len(times) + 1)).tolist()
    # each query's row among the kept ones: those recorded at the times themselves (output
    # times), else interpolated below (np.interp, which gives those rows exactly too)
    ks, spans, r = [], [], 0
    for p, tq in enumerate(times):
        lo, hi = bounds[p], bounds[p + 1]
        if lo == hi:  # never reached: every row (by time)
            ks.append(np.zeros(len(tq), dtype=np.int64))
        else:
            k = np.searchsorted(tK[lo:hi], tq)
            np.minimum(k, hi - lo - 1, out=k)
            k += lo
            ks.append(k)
        spans.append((r, r + len(tq), lo, hi))
        r += len(tq)
    k_all = np.concatenate(ks) if ks else np.zeros(0, dtype=np.int64)
    out = XK[k_all]
    tq_all = np.concatenate(times) if times else np.zeros(0)
    miss = np.flatnonzero(tK[k_all] != tq_all) if len(tK) else np.arange(len(tq_all))
    if miss.size or any(lo == hi for _, _, lo, hi in spans):
        pos = miss.tolist()
        for (a, b, lo, hi), tq in zip(spans, times):
            if lo == hi:  # every row, duplicate times dropped
                last = np.r_[np.diff(t) > 0, True]
                out[a:b] = _at_times(t[last], X[last], tq)
                continue
            # a time before the stretch's first row or after its last is held there: its row
            # (k, clipped) is that row already, as np.interp would give it
            first, last_t = float(tK[lo]), float(tK[hi - 1])
            sel = [i - a for i in pos[bisect.bisect_left(pos, a):bisect.bisect_left(pos, b)]
                   if first < tq[i - a] < last_t]
            if sel:
                out[a:b][sel] = _interpolated(tq[sel], tK[lo:hi], XK[lo:hi])
    return out


def _at_times(tt: np.ndarray, X: np.ndarray, tq: np.ndarray) -> np.ndarray:
    """Return the rows of ``X`` (at ascending times ``tt``) at ``tq``: those recorded there,
    else interpolated (held at the ends)."""
    k = np.minimum(np.searchsorted(tt, tq), len(tt) - 1)
    rows = X[k]
    m = tt[k] != tq
    if m.any():
        rows[m] = _interpolated(tq[m], tt, X)
    return rows


def _interpolated(tq: np.ndarray, tt: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Return each column of ``X`` (at ascending times ``tt``) interpolated at ``tq``."""
    out = np.empty((len(tq), X.shape[1]))
    for j in range(X.shape[1]):
        out[:, j] = np.interp(tq, tt, X[:, j])
    return out


def verify_plan(model: HybridModel, plan: Plan, options: VerifyOptions | None = None,
                errors: list[PhaseLocalError] | None = None) -> dict[str, Any]:
    """Verify ``plan`` on the bound ``model``: the local check, the phase replays and the global
    replay, reported separately; return the block (its top-level keys are the global replay's).

    ``ok`` (the verdict) = the local check and every phase replay pass, and the global replay
    stays within tolerance or its drift is *informational*: explained by instability (the local
    check passes, the drift grows at a Lyapunov-like rate λ > 1/T and the linearization ∂f/∂x
    has an eigenvalue with real part > 1/T somewhere along the plan).

    ``errors`` are the plan's local errors when the caller has them (the solve's own estimate).
    """
    opt = options or VerifyOptions()
    inputs = plan.inputs()  # one interpolant for the global and the phase replays
    X_plan = np.concatenate([ph.points_X for ph in plan.phases], axis=1)  # (nx, Σ P)
    scale = np.abs(X_plan).max(axis=1)  # the states' largest magnitudes (both checks' scale)
    block, traj = _replay(model, plan, opt, inputs, X_plan, scale)
    local = local_check(model, plan, errors if errors is not None else local_errors(model, plan),
                        opt.atol, opt.rtol, scale)
    # the first phase's replay is the global one's first stretch (same start, inputs, dynamics)
    phases = phase_replays(model, plan, opt.sim, inputs, traj)
    horizon = max(plan.t1 - plan.t0, 1e-12)
    rate = block["growth_rate"]
    lin_rate = linear_growth_rate(model, plan)
    unstable = rate > 1.0 / horizon and lin_rate > 1.0 / horizon
    if block["ok"]:
        status = "ok"
    elif local["ok"] and phases["ok"] and unstable:
        status = "informational"
    else:
        status = "failed"
    fe = block["first_exceeded"]
    glob = {"status": status, "ok": block["ok"], "message": block["message"],
            "leaves_tolerance_at": None if fe is None else fe["t"],
            "max_drift": block["max_state_deviation"], "final_drift": block["max_final_deviation"],
            "growth_rate": rate, "linearization_growth_rate": lin_rate, "unstable": bool(unstable)}
    ok = bool(local["ok"] and phases["ok"] and status != "failed")
    if ok:
        where = "drifts" if fe is None else f"leaves tolerance at t = {fe['t']:.6g} ({fe['state']})"
        g = ("global replay within tolerance" if status == "ok" else
             f"global drift informational: the replay {where}, growth rate {rate:.3g} 1/s "
             "(unstable; the local check passes)")
        message = f"{local['message']}; {phases['message']}; {g}"
    else:
        parts = [x["message"] for x in (local, phases) if not x["ok"]]
        if status == "failed":
            parts.append("global replay: " + block["message"])
        message = "; ".join(parts)
    block.update({"ok": ok, "message": message, "local": local, "phase_replay": phases,
                  "global": glob})
    return block


def replay_plan(model: HybridModel, plan: Plan, options: VerifyOptions | None = None,
                inputs: PlanInput | None = None) -> dict[str, Any]:
    """Replay ``plan`` through the event-based simulator of the bound ``model``; return the block
    (``inputs``: the plan's :class:`PlanInput`, when the caller has built it)."""
    return _replay(model, plan, options or VerifyOptions(), inputs)[0]


def _replay(model: HybridModel, plan: Plan, opt: VerifyOptions, inputs: PlanInput | None,
            X_plan: np.ndarray | None = None, scale: np.ndarray | None = None
            ) -> tuple[dict[str, Any], Trajectory]:
    """Return the global replay's block and its trajectory (``X_plan``: the plan's points'
    states side by side, ``scale``: their largest magnitudes, when the caller has them)."""
    if list(plan.state_names) != list(model.state_names):
        raise PlanError("the plan's states do not match the model's: "
                        f"{', '.join(plan.state_names)} vs {', '.join(model.state_names)}")
    schedule = plan.schedule(model)
    all_t = np.concatenate([ph.points_t for ph in plan.phases])
    # every point's time (the run keeps those inside its horizon, distinct, ascending)
    sim_opt = SimOptions(**{**opt.sim.__dict__, "output_times": tuple(all_t.tolist()),
                            "record_inputs": False})
    traj = simulate_hybrid(model, plan.x0, plan.phases[0].mode, plan.t1 - plan.t0,
                           inputs=inputs or plan.inputs(), schedule=schedule, options=sim_opt, t0=plan.t0)

    # switches: planned p -> p+1 against the p-th event found
    found = [e for e in traj.events if e.kind in ("guard", "scheduled")]
    switches = []
    for p, (a, b) in enumerate(zip(plan.phases, plan.phases[1:])):
        tr = model.transitions[(a.mode, b.mode)]
        ev = found[p] if p < len(found) else None
        err = None if ev is None else float(ev.t - a.t1)
        switches.append({
            "after_phase": a.index, "from": a.mode, "to": b.mode, "guard": tr.guard,
            "kind": "scheduled" if tr.guard is None else "guard",
            "planned_t": a.t1, "found_t": None if ev is None else float(ev.t),
            "found_from": None if ev is None else ev.source, "found_to": None if ev is None else ev.target,
            "error": err, "tolerance": a.knot_spacing,
            "within_tolerance": ev is not None and abs(err) <= a.knot_spacing
            and (ev.source, ev.target) == (a.mode, b.mode),
        })
    planned_seq = plan.modes
    n_sw = len(plan.phases) - 1
    extra = found[n_sw:]
    terminal = [e for e in extra if plan.t1 - e.t <= plan.phases[-1].knot_spacing]
    found_seq = [traj.modes[0]] + [e.target for e in found]
    matches = found_seq[: len(planned_seq)] == planned_seq and len(extra) == len(terminal)

    # state deviation phase against phase, at every collocation point
    names = model.state_names
    if X_plan is None:
        X_plan = np.concatenate([ph.points_X for ph in plan.phases], axis=1)  # (nx, Σ P)
    if scale is None:
        scale = np.abs(X_plan).max(axis=1)
    tol = opt.atol + opt.rtol * scale
    all_dev = np.abs(_stretch_states(traj, [ph.points_t for ph in plan.phases]) - X_plan.T)  # (Σ P, nx)
    nx = all_dev.shape[1]
    per_state = dict(zip(names, all_dev.max(axis=0).tolist())) if all_dev.size else \
        dict.fromkeys(names, 0.0)
    worst, worst_t, worst_state = 0.0, plan.t0, names[0]
    if all_dev.size:  # the first largest, phase by phase (as np.argmax over each, then the phases)
        k, j = divmod(int(all_dev.argmax()), nx)
        if all_dev[k, j] > 0.0:
            worst, worst_t, worst_state = float(all_dev[k, j]), float(all_t[k]), names[j]
    bad = np.flatnonzero(all_dev > tol[None, :])
    first_exceeded: tuple[float, str, float] | None = None
    if bad.size:
        k, j = divmod(int(bad[0]), nx)
        first_exceeded = (float(all_t[k]), names[j], float(all_dev[k, j]))
    final_dev = dict(zip(names, all_dev[-1].tolist()))
    drift = (all_dev / tol[None, :]).max(axis=1)
    switches_ok = all(s["within_tolerance"] for s in switches)
    ok = bool(matches and switches_ok and first_exceeded is None and traj.stopped is None)
    if ok:
        message = (f"replay follows the plan: sequence {' -> '.join(planned_seq)} found, largest state "
                   f"deviation {worst:.2e} ({worst_state} at t = {worst_t:.6g})")
    else:
        parts = []
        if not matches:
            parts.append(f"mode sequence differs: planned {' -> '.join(planned_seq)}, "
                         f"found {' -> '.join(found_seq)}")
        if not switches_ok:
            bad_sw = [s for s in switches if not s["within_tolerance"]]
            s = bad_sw[0]
            parts.append(f"switch {s['from']} -> {s['to']} planned at t = {s['planned_t']:.6g} "
                         + ("not found" if s["found_t"] is None else f"found at t = {s['found_t']:.6g}")
                         + f" (tolerance {s['tolerance']:.3g} s)")
        if first_exceeded is not None:
            t_x, n_x, d_x = first_exceeded
            parts.append(f"the replay diverges: {n_x} leaves its tolerance at t = {t_x:.6g} "
                         f"(off by {d_x:.3g}); largest deviation {worst:.3g} in {worst_state} "
                         f"at t = {worst_t:.6g}")
        if traj.stopped:
            parts.append(f"the simulation stopped early: {traj.stopped}")
        message = "; ".join(parts)
    return {
        "ok": ok,
        "message": message,
        "simulator": {"method": sim_opt.method, "rtol": sim_opt.rtol, "atol": sim_opt.atol,
                      "event_tol": sim_opt.event_tol, "inputs": f"{plan.scheme} interpolation"},
        "planned_sequence": planned_seq,
        "found_sequence": found_seq,
        "sequence_matches": matches,
        "terminal_events": [e.to_dict() for e in terminal],
        "switches": switches,
        "max_switch_error": max((abs(s["error"]) for s in switches if s["error"] is not None), default=0.0),
        "max_state_deviation": worst,
        "max_state_deviation_at": {"t": worst_t, "state": worst_state},
        "state_deviation": per_state,
        "final_state_deviation": final_dev,
        "max_final_deviation": max(final_dev.values(), default=0.0),
        "tolerance": {"atol": opt.atol, "rtol": opt.rtol,
                      "per_state": dict(zip(model.state_names, map(float, tol)))},
        "first_exceeded": None if first_exceeded is None else
        {"t": first_exceeded[0], "state": first_exceeded[1], "deviation": first_exceeded[2]},
        "settled": traj.settled,
        "stopped": traj.stopped,
        "events": [e.to_dict() for e in traj.events],
        "growth_rate": growth_rate(all_t, drift),
    }, traj


def verify_solution(solution: Any, model: HybridModel | None = None,
                    options: VerifyOptions | None = None,
                    errors: list[PhaseLocalError] | None = None) -> dict[str, Any]:
    """Verify a core :class:`~hybridopt.solution.Solution` (its problem's bound model by default)."""
    if model is None:
        problem = getattr(solution, "problem", None)
        if problem is None:
            raise ValueError("the solution does not know its problem; pass the bound model")
        model = problem.model
    if isinstance(model, ContactModel):
        ph = solution.phases[0]
        return verify_contact(model, ph.t, ph.state_matrix(model.state_names),
                              ph.input_matrix(model.input_names), ph.modes, ph.extra, options)
    return verify_plan(model, Plan.from_solution(solution), options, errors)


def verify_contact(model: ContactModel, t: np.ndarray, X: np.ndarray, U: np.ndarray,
                   labels: list[str] | None = None, forces: dict[str, np.ndarray] | None = None,
                   options: VerifyOptions | None = None) -> dict[str, Any]:
    """Replay a contact-implicit solution step by step through the QP time stepper.

    Knot n's input drives the step from t_n to t_n+1 (h = the knot spacing; the step is the
    implicit variant, M, forces and Jacobians at the step's end as in the NLP, its fixed-point
    iterations started at the plan's knot n+1, converged to ``implicit_tol``); the states at the
    knots, the contact schedule (φ ≤ ``models.contact.CONTACT_GAP`` at a knot) and, where the
    plan has them, the normal forces ``<contact>.normal`` are compared with the plan's.
    """
    opt = options or VerifyOptions()
    t = np.asarray(t, dtype=float)
    N = len(t) - 1
    h = float(t[-1] - t[0]) / N
    if np.max(np.abs(np.diff(t) - h), initial=0.0) > 1e-9 * max(1.0, abs(t[-1])):
        raise PlanError("the contact-implicit plan's knots are not evenly spaced")
    nq = model.nq
    stepper, Xs, imp, steps, fallback = _contact_steps(model, h, X, U, N)
    dev = np.abs(Xs - X)  # (nx, N+1)
    scale = np.max(np.abs(X), axis=1)
    tol = opt.atol + opt.rtol * scale
    k, j = np.unravel_index(int(np.argmax(dev.T)), dev.T.shape)
    worst, worst_t, worst_state = float(dev[j, k]), float(t[k]), model.state_names[j]
    bad = np.argwhere(dev.T > tol[None, :])
    first = None if not bad.size else {"t": float(t[bad[0][0]]), "state": model.state_names[bad[0][1]],
                                       "deviation": float(dev[bad[0][1], bad[0][0]])}
    phi = stepper.phi_at(Xs[:nq, :])  # all knots, one call
    found_labels = model.contact_labels(phi)
    mismatched = [float(t[n]) for n in range(N + 1) if labels is not None and labels[n] != found_labels[n]]
    force_dev = {}
    for i, c in enumerate(stepper.contact_names):
        key = f"{c}.normal"
        if forces and key in forces:
            force_dev[key] = float(np.max(np.abs(np.asarray(forces[key])[:N] - imp[i] / h)))
    # local: every step from the plan's own knot (the NLP's step and the QP's are the same equations)
    local_err = np.empty((X.shape[0], N))
    for n, res in enumerate(steps):
        local_err[:, n] = X[:, n + 1] - np.concatenate([res.q, res.v])
    summed = np.sum(np.abs(local_err), axis=1)
    bad_local = np.flatnonzero(summed > tol)
    local = {"ok": not bad_local.size, "criterion": "per state, the sum of the steps' local errors "
             "<= atol + rtol * max|x|", "max_local_error": float(np.max(np.abs(local_err), initial=0.0)),
             "summed_local_error": dict(zip(model.state_names, map(float, summed)))}
    if bad_local.size:
        j = int(bad_local[np.argmax(summed[bad_local] / tol[bad_local])])
        k = int(np.argmax(np.abs(local_err[j])))
        local["message"] = (f"local error too large: {model.state_names[j]} off by "
                            f"{abs(local_err[j, k]):.3g} over step {k} (t = {t[k]:.6g}); summed "
                            f"{summed[j]:.3g} > tolerance {tol[j]:.3g}")
    else:
        local["message"] = f"local errors within tolerance: largest {local['max_local_error']:.2e}"
    ok = first is None and not mismatched and local["ok"]
    if ok:
        message = (f"time-stepping replay follows the plan: largest state deviation {worst:.2e} "
                   f"({worst_state} at t = {worst_t:.6g}), contact schedule matches; {local['message']}")
    else:
        parts = [] if local["ok"] else [local["message"]]
        if first is not None:
            parts.append(f"the replay diverges: {first['state']} leaves its tolerance at "
                         f"t = {first['t']:.6g} (off by {first['deviation']:.3g}); largest deviation "
                         f"{worst:.3g} in {worst_state} at t = {worst_t:.6g}")
        if mismatched:
            parts.append(f"contact schedule differs at {len(mismatched)} knot(s), "
                         f"first at t = {mismatched[0]:.6g}")
        message = "; ".join(parts)
    return {
        "ok": bool(ok),
        "message": message,
        "simulator": {"method": "time-stepping", "h": h, "qp": stepper.opt.solver,
                      "implicit": "M, forces and Jacobians at the step's end, as the NLP",
                      **({"qp_fallback": fallback} if fallback else {})},
        "planned_sequence": _runs(labels) if labels is not None else None,
        "found_sequence": _runs(found_labels),
        "sequence_matches": not mismatched,
        "schedule_mismatch_times": mismatched[:20],
        "switches": [],
        "max_state_deviation": worst,
        "max_state_deviation_at": {"t": worst_t, "state": worst_state},
        "state_deviation": {n: float(np.max(dev[i])) for i, n in enumerate(model.state_names)},
        "final_state_deviation": {n: float(dev[i, -1]) for i, n in enumerate(model.state_names)},
        "max_final_deviation": float(np.max(dev[:, -1])),
        "max_normal_force_deviation": force_dev,
        "local": local,
        "tolerance": {"atol": opt.atol, "rtol": opt.rtol,
                      "per_state": dict(zip(model.state_names, map(float, tol)))},
        "first_exceeded": first,
    }


#: the implicit QP steppers of bound contact models, by step length and QP solver (built once)
_STEPPERS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

#: the replay's QP solvers, in order: the time stepper's default, then qpOASES where it fails
REPLAY_QP = ("qrqp", "qpoases")


def _stepper(model: ContactModel, h: float, solver: str = REPLAY_QP[0]) -> TimeStepper:
    from hybridopt.simulation.time_stepping import QPOptions, TimeStepper  # contact models only

    store = _STEPPERS.setdefault(model, {})
    if (h, solver) not in store:
        store[h, solver] = TimeStepper(model, QPOptions(h=h, solver=solver, implicit=True))
    return store[h, solver]


def _contact_steps(model: ContactModel, h: float, X: np.ndarray, U: np.ndarray, N: int
                   ) -> tuple[TimeStepper, np.ndarray, np.ndarray, list, str | None]:
    """Return the stepper, the replay's states and impulses, the steps from the plan's own
    knots, and why the first QP solver was left (None when it was not): a QP that fails
    (``error_on_fail``) is retried with the next of ``REPLAY_QP``."""
    nq = model.nq
    U = U[:, :N] if U.size else np.zeros((0, N))
    fallback, solvers = None, list(REPLAY_QP)
    while True:
        solver = solvers.pop(0)
        stepper = _stepper(model, h, solver)
        try:
            # step after step; the replay's own state starts each step's iteration, not the
            # plan's next knot: where a step has several fixed points, an independent replay
            # must not be steered
            Xs, imp = stepper.run_steps(X[:nq, 0], X[nq:, 0], U)
            steps = stepper.step_many(X[:nq, :N], X[nq:, :N], U,
                                      guess=(X[:nq, 1:], X[nq:, 1:]))  # independent: all at once
        except RuntimeError as exc:
            if not solvers:
                raise
            fallback = f"{solver} failed ({str(exc).splitlines()[0][:200]}); replayed with {solvers[0]}"
            continue
        return stepper, Xs, imp, steps, fallback


def _runs(labels: list[str]) -> list[str]:
    """Collapse per-knot labels into the sequence of runs."""
    return [label for label, _, _ in label_runs(labels)]


def attach_verification(solution: Any, options: VerifyOptions | None = None,
                        errors: list[PhaseLocalError] | None = None) -> dict[str, Any]:
    """Put a ``verification`` block in ``solution.summary`` (and the problem file's ``source``);
    never raises (errors are reported).

    ``errors``: the solution's local errors, when already computed (they are not computed twice;
    by default those the solve left on ``solution.local_errors``).
    """
    record_source(solution)
    block = verification_block(solution, options, errors)
    solution.summary["verification"] = block
    return block


def record_source(solution: Any) -> None:
    """Put the solution's problem file in its summary (``source``) unless one is there."""
    problem = getattr(solution, "problem", None)
    if problem is not None and getattr(problem, "source", None) is not None and \
            "source" not in solution.summary:
        solution.summary["source"] = _resolved(str(problem.source), os.getcwd())


@functools.lru_cache(maxsize=64)
def _resolved(source: str, cwd: str) -> str:
    """Return the absolute, resolved path of ``source`` (relative to ``cwd``); a problem file is
    verified after every solve, the resolution (a few lstat calls) is done once a path."""
    return str((Path(cwd) / source).resolve())


def verification_block(solution: Any, options: VerifyOptions | None = None,
                       errors: list[PhaseLocalError] | None = None) -> dict[str, Any]:
    """Return the ``verification`` block of ``solution`` (its summary is left as it is); never
    raises: a check that fails to run is a block with ``ok: false`` and the error."""
    if errors is None:
        errors = getattr(solution, "local_errors", None)
    try:
        model = getattr(getattr(solution, "problem", None), "model", None)
        if not isinstance(model, (HybridModel, ContactModel)):
            return {"skipped": "the solution does not carry its model"}
        return verify_solution(solution, model, options, errors)
    except Exception as exc:  # noqa: BLE001 - a failing check must not lose the solve
        return {"ok": False, "error": f"{type(exc).__name__}: {exc}",
                "message": "the verification itself failed; the solution is unchecked",
                "traceback": traceback.format_exc(limit=4)}


def format_block(block: dict[str, Any]) -> str:
    """Return the few lines the CLI prints for a verification block: local, phases, global."""
    if "skipped" in block:
        return f"verification skipped: {block['skipped']}"
    if "error" in block:
        return f"verification FAILED to run: {block['error']}"
    lines = [f"verification {'ok' if block['ok'] else 'FAILED'}: {block['message']}"]
    local = block.get("local")
    if local is not None:
        lines.append(f"  local   {'ok' if local['ok'] else 'FAILED'}: {local['message']}")
        for f in local.get("failures", [])[1:4]:
            lines.append(f"          phase {f['phase']} ({f['mode']}) {f['state']}: summed local error "
                         f"{f['summed_error']:.3g} > {f['tolerance']:.3g} (worst interval {f['interval']}, "
                         f"{abs(f['interval_error']):.3g})")
    phases = block.get("phase_replay")
    if phases is not None:
        lines.append(f"  phases  {'ok' if phases['ok'] else 'FAILED'}: {phases['message']}")
    glob = block.get("global")
    if glob is not None:
        lines.append(f"  global  {glob['status']}: max drift {glob['max_drift']:.3e}, at the end "
                     f"{glob['final_drift']:.3e}, growth rate {glob['growth_rate']:.3g} 1/s"
                     + ("" if glob["leaves_tolerance_at"] is None else
                        f", leaves tolerance at t = {glob['leaves_tolerance_at']:.6g}"))
    lines += [f"  planned sequence  {' -> '.join(block['planned_sequence'] or ['?'])}",
              f"  found sequence    {' -> '.join(block['found_sequence'])}"]
    for s in block["switches"]:
        found = "not found" if s["found_t"] is None else f"{s['found_t']:.9g} (error {s['error']:+.2e})"
        lines.append(f"  switch {s['from']}->{s['to']} [{s['kind']}] planned {s['planned_t']:.9g}, "
                     f"found {found}")
    if glob is None:
        lines.append(f"  max state deviation {block['max_state_deviation']:.3e}, at the end "
                     f"{block['max_final_deviation']:.3e}")
    if block.get("settled") is not None:
        lines.append(f"  settled at t = {block['settled']:.9g}")
    return "\n".join(lines)


__all__ = ["VerifyOptions", "attach_verification", "format_block", "replay_plan", "verify_contact",
           "verify_plan", "verify_solution"]
