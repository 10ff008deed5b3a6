"""Tracking a multi-phase trajectory through its switches: hybrid TVLQR with saltation matrices.

Design, phase by phase backward on the layout's reduced error Δx̃ (control period dt_p = T_p/N_p,
discrete model one RK4 step of the phase's mode):

    P_last[N] = Q_f;   K[n] = (R + BᵀP[n+1]B)⁻¹ BᵀP[n+1]A,   P[n] = Q + AᵀP[n+1](A − B K[n])
    at the switch p → p+1:   P_p[N_p] = Ξ̃ᵀ P_{p+1}[0] Ξ̃,   Ξ̃ = E⁺(x̄⁺) Ξ E(x̄⁻)

with Ξ the saltation matrix of the switch (or the naive jump Jacobian D_xg, ``saltation=False``).

Run: the plant is the event-based simulator (:func:`simulate_hybrid`); it switches when *its*
guard is crossed (unguarded switches at their planned times). Every dt the controller samples
the plant's state and holds the feedback δu = −K Δx̃ over the period; the input is
u(t) = clip(ū(t) + δu). The reference (x̄, ū, K) is the phase the plant is in (its mode, counted
by the plant's switches), *extended* past both ends of that phase by integrating the phase's
dynamics with its first / last input (gains held), so an early or late impact never feeds back
an error against the wrong mode (the reference extension of hybrid iLQR, Kong et al. 2023).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from hybridopt.control import metrics
from hybridopt.control.lqr import (
    Linearization,
    LQRError,
    StateLayout,
    _check_R,
    dare,
    equilibrium_input,
    gain,
    tvlqr,
)
from hybridopt.control.reference import (
    Reference,
    TrackingError,
    apply_values,
    input_weights,
    normalize_quaternions,
    position_indices,
)
from hybridopt.control.saltation import Switch, plan_switches
from hybridopt.models import HybridModel
from hybridopt.simulation.events import simulate_hybrid
from hybridopt.simulation.plans import Plan, PlanInput, PlannedPhase
from hybridopt.simulation.records import Event, ScheduledSwitch, SimOptions

EXTENSION_POINTS = 200  # integration steps of each reference extension
DISCOUNT = 0.99  # per control period, for the terminal cost of an end that is not stabilizable


@dataclass
class PhaseGains:
    """One phase's extended reference and TVLQR gains K[n] on [t0 + n dt, t0 + (n+1) dt)."""

    index: int
    mode: str
    t0: float
    t1: float
    dt: float
    reference: Reference  # extended past both ends
    K: list[np.ndarray]
    P0: np.ndarray  # cost-to-go at the phase start (reduced coordinates)
    u_after: np.ndarray | None = None  # input held after the end (final phase: the rest input)
    K_after: np.ndarray | None = None  # gain held after the end (final phase: the DARE gain)

    def gain(self, t: float) -> np.ndarray:
        n = int(math.floor((t - self.t0) / self.dt + 1e-9))
        if n >= len(self.K) and self.K_after is not None:
            return self.K_after
        return self.K[min(max(n, 0), len(self.K) - 1)]


@dataclass
class HybridTVLQR:
    """Gains for every phase of a plan, the switches' update matrices and the plan's inputs."""

    layout: StateLayout
    plan: Plan
    phases: list[PhaseGains]
    switches: list[Switch]
    saltation: bool
    terminal: str  # how the terminal cost was chosen
    plan_input: PlanInput = field(repr=False, default=None)  # type: ignore[assignment]

    def phase_of(self, stretch: int, mode: str, t: float, by: str = "plant") -> int:
        """Return the planned phase the controller follows for the plant's ``stretch`` in ``mode``.

        ``by="plant"``: the phase of the plant's own switch count and mode (nearest in time among
        the phases of that mode if the plant's sequence departs from the plan); ``by="clock"``:
        the phase the plan is in at time t, whatever the plant's mode (for comparison only).
        """
        n = len(self.phases)
        if by == "clock":
            return next((i for i, ph in enumerate(self.phases) if t < ph.t1), n - 1)
        if stretch < n and self.phases[stretch].mode == mode:
            return stretch
        same = [i for i, ph in enumerate(self.phases) if ph.mode == mode]
        if not same:
            raise TrackingError(f"the plant entered mode {mode!r}, which the plan never visits")
        return min(same, key=lambda i: max(self.phases[i].t0 - t, t - self.phases[i].t1, 0.0))

    def reference(self, p: int, t: float) -> np.ndarray:
        X, _ = self.phases[p].reference.sample(np.array([t]))
        return normalize_quaternions(self.layout, X)[0]

    def feedforward(self, p: int, t: float) -> np.ndarray:
        ph = self.phases[p]
        if ph.u_after is not None and t > ph.t1:
            return ph.u_after
        return self.plan_input(t, p, ph.mode)

    def feedback(self, p: int, t: float, x: np.ndarray) -> np.ndarray:
        return -self.phases[p].gain(t) @ self.layout.error(x, self.reference(p, t))


def _integrator(f: ca.Function) -> ca.Function:
    x, u, h = ca.SX.sym("x", f.size1_in(0)), ca.SX.sym("u", f.size1_in(1)), ca.SX.sym("h")
    k1 = f(x, u)
    k2 = f(x + h / 2 * k1, u)
    k3 = f(x + h / 2 * k2, u)
    k4 = f(x + h * k3, u)
    return ca.Function("rk4h", [x, u, h], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])


def _extend(f: ca.Function, t: np.ndarray, X: np.ndarray, U: np.ndarray, before: float, after: float,
            u_after: np.ndarray) -> Reference:
    """Return the reference through the points, extended by integrating f with the end inputs."""
    step = _integrator(f)
    pieces_t, pieces_X, pieces_U = [], [], []
    for span, sign in ((before, -1.0), (after, 1.0)):
        if span <= 0:
            pieces_t.append(np.zeros(0))
            pieces_X.append(np.zeros((X.shape[0], 0)))
            pieces_U.append(np.zeros((U.shape[0], 0)))
            continue
        h = sign * span / EXTENSION_POINTS
        x = X[:, 0] if sign < 0 else X[:, -1]
        u = U[:, 0] if sign < 0 else u_after
        xs = []
        for _ in range(EXTENSION_POINTS):
            x = np.array(step(x, u, h)).ravel()
            xs.append(x)
        ts = (t[0] if sign < 0 else t[-1]) + h * np.arange(1, EXTENSION_POINTS + 1)
        Xe = np.array(xs).T
        if sign < 0:
            ts, Xe = ts[::-1], Xe[:, ::-1]
        pieces_t.append(ts)
        pieces_X.append(Xe)
        pieces_U.append(np.tile(np.asarray(u, float)[:, None], (1, EXTENSION_POINTS)))
    tt = np.concatenate([pieces_t[0], t, pieces_t[1]])
    XX = np.hstack([pieces_X[0], X, pieces_X[1]])
    UU = np.hstack([pieces_U[0], U, pieces_U[1]])
    return Reference.from_points(f, tt, XX, UU)


def design(model: HybridModel, plan: Plan, layout: StateLayout, Q: Any, R: np.ndarray, Qf: Any = None,
           dt: float = 0.01, saltation: bool = True, extension: float | None = None,
           hold: float = 0.0) -> HybridTVLQR:
    """Return hybrid TVLQR along ``plan``: phase-by-phase Riccati, mapped through each switch."""
    Qm = layout.weights(Q)
    Rm = _check_R(R, model.nu)
    switches = plan_switches(model, plan.phases)
    durations = [ph.t1 - ph.t0 for ph in plan.phases]
    ext = max(durations) if extension is None else extension
    data = []
    for ph in plan.phases:
        f = model.dynamics_function(ph.mode)
        base = Reference.from_points(f, ph.points_t, ph.points_X, ph.points_U)
        N = max(1, int(round((ph.t1 - ph.t0) / dt)))
        h = (ph.t1 - ph.t0) / N
        ts = ph.t0 + h * np.arange(N + 1)
        Xs = normalize_quaternions(layout, base.sample(ts)[0])
        Um = base.sample(ts[:-1] + h / 2)[1]
        data.append((f, base, N, h, Xs, Um))

    # the final phase: its end held (with the input that keeps it at rest, if there is one) for
    # ``hold`` more seconds, with the Riccati recursion starting at the end of the hold
    f_end, base_end, N_end, h_end, X_end, U_mid_end = data[-1]
    u_last = base_end.U[:, -1]
    u_rest = equilibrium_input(f_end, X_end[-1], u_last) if model.nu else u_last
    at_rest = float(np.abs(np.array(f_end(X_end[-1], u_rest))).max()) <= 1e-6
    u_end = u_rest if at_rest else u_last
    N_hold = int(round(hold / h_end)) if hold > 0 else 0
    if N_hold:
        tail = _extend(f_end, base_end.t[-1:], X_end[-1:].T, u_end[:, None], 0.0, N_hold * h_end, u_end)
        ts_hold = base_end.t[-1] + h_end * np.arange(1, N_hold + 1)
        X_end = np.vstack([X_end, normalize_quaternions(layout, tail.sample(ts_hold)[0])])
        U_mid_end = np.vstack([U_mid_end, np.tile(u_end, (N_hold, 1))])
        data[-1] = (f_end, base_end, N_end + N_hold, h_end, X_end, U_mid_end)
    lin_end = Linearization.of(f_end, layout, h_end)
    A_end, B_end = lin_end.reduced(X_end[-1], u_end, xnext=X_end[-1] if at_rest else None)
    K_after = None
    if Qf is not None:
        P_next, terminal = layout.weights(Qf), "Qf"
    else:
        try:
            P_next = dare(A_end, B_end, Qm, Rm, layout.reduced_names)
            terminal = "dare"
            K_after = gain(A_end, B_end, P_next, Rm)
        except LQRError:
            # not stabilizable (e.g. a planted foot): the discounted DARE, whose uncontrollable
            # modes decay by √γ a step, gives the controllable part its infinite-horizon cost
            c = math.sqrt(DISCOUNT)
            P_next = dare(c * A_end, c * B_end, Qm, Rm, layout.reduced_names)
            K_after = gain(c * A_end, c * B_end, P_next, Rm)
            terminal = f"discounted dare (gamma {DISCOUNT}: the end state is not stabilizable)"

    phases: list[PhaseGains | None] = [None] * len(plan.phases)
    for p in range(len(plan.phases) - 1, -1, -1):
        ph = plan.phases[p]
        f, base, N, h, Xs, Um = data[p]
        lin = Linearization.of(f, layout, h)
        As, Bs = lin.along(Xs, Um[:N])
        K, P = tvlqr(As, Bs, Qm, Rm, P_next)
        last = p == len(plan.phases) - 1
        u_after = u_end if last else base.U[:, -1]
        after = ext + (N_hold * h + h if last else 0.0)
        reference = _extend(f, base.t, base.X, base.U, ext, after, u_after)
        phases[p] = PhaseGains(p, ph.mode, ph.t0, ph.t1, h, reference, K, P[0],
                               u_after=u_end if last else None, K_after=K_after if last else None)
        if p > 0:
            sw = switches[p - 1]
            x_minus = data[p - 1][4][-1]
            Xi = layout.E_left(Xs[0]) @ sw.matrix(saltation) @ layout.E(x_minus)
            P_next = Xi.T @ P[0] @ Xi
            P_next = (P_next + P_next.T) / 2
    ctrl = HybridTVLQR(layout, plan, [p for p in phases if p is not None], switches, saltation, terminal)
    ctrl.plan_input = PlanInput(plan)
    return ctrl


# -- closed-loop simulation --------------------------------------------------------------------


@dataclass
class HybridRun:
    """Samples every dt of one run: plant state, command, plant mode, reference followed, events."""

    t: np.ndarray  # (n+1,)
    X: np.ndarray  # (n+1, nx)
    U: np.ndarray  # (n+1, nu) command at each sample (the feedforward varies within the period)
    modes: list[str]
    phase: np.ndarray  # (n+1,) planned phase the controller followed
    Xref: np.ndarray  # (n+1, nx) the reference of that phase (extended) at t
    Uref: np.ndarray  # (n+1, nu) its feedforward input at t
    events: list[Event]
    saturated: np.ndarray  # (n,) bool
    stopped: str | None = None

    @property
    def mode_sequence(self) -> list[str]:
        seq = [self.modes[0]]
        seq += [e.target for e in self.events if e.kind in ("guard", "scheduled")]
        return seq

    @property
    def switch_times(self) -> list[float]:
        return [e.t for e in self.events if e.kind in ("guard", "scheduled")]


class _ChunkInput:
    """u(t) = clip(ū_p(t) + δu) over one control period; p follows the plant's mode."""

    def __init__(self, ctrl: HybridTVLQR, stretch: int, du: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                 by: str):
        self.ctrl, self.stretch, self.du, self.lo, self.hi, self.by = ctrl, stretch, du, lo, hi, by
        self.breakpoints = ctrl.plan_input.breakpoints

    def __call__(self, t: float, phase: int | None = None, mode: str | None = None) -> np.ndarray:
        p = self.ctrl.phase_of(self.stretch + (phase or 0), mode or "", t, self.by)
        return np.clip(self.ctrl.feedforward(p, t) + self.du, self.lo, self.hi)


def simulate(model: HybridModel, ctrl: HybridTVLQR, x0: np.ndarray, duration: float, dt: float,
             lo: np.ndarray, hi: np.ndarray, feedback: bool = True, noise: np.ndarray | None = None,
             reference_by: str = "plant", options: SimOptions | None = None) -> HybridRun:
    """Run the plant from ``x0`` in the plan's first mode, sampled-data feedback every ``dt``.

    ``feedback=False`` replays the plan's inputs (phase chosen by the plant's mode) open loop;
    ``reference_by="clock"`` follows the plan's phase by time instead of the plant's (comparison).
    """
    plan = ctrl.plan
    t0 = plan.t0
    n = max(1, int(round(duration / dt)))
    opt = options or SimOptions(rtol=1e-9, atol=1e-11)
    cache: dict = {}
    pending: list[ScheduledSwitch] = plan.schedule(model)
    mode, stretch = plan.phases[0].mode, 0
    x = np.asarray(x0, float).copy()
    T, X, U, M, Ph, R, UR = [], [], [], [], [], [], []
    sat = np.zeros(n, bool)
    events: list[Event] = []
    stopped = None
    for k in range(n + 1):
        tk = t0 + k * dt
        while pending and pending[0].source == mode and pending[0].t <= tk + 1e-9:
            sw = pending.pop(0)
            x = np.array(model.jump_function(mode, sw.target)(x)).ravel()
            events.append(Event(tk, None, mode, sw.target, "scheduled"))
            mode, stretch = sw.target, stretch + 1
        p = ctrl.phase_of(stretch, mode, tk, reference_by)
        xref = ctrl.reference(p, tk)
        du = ctrl.feedback(p, tk, x) if feedback and np.all(np.isfinite(x)) else np.zeros(model.nu)
        if noise is not None and k < n:
            du = du + noise[k]
        uff = ctrl.feedforward(p, tk)
        cmd = uff + du
        u = np.clip(cmd, lo, hi)
        T.append(tk)
        X.append(x.copy())
        U.append(u)
        M.append(mode)
        Ph.append(p)
        R.append(xref)
        UR.append(uff)
        if k == n:
            break
        sat[k] = bool(np.any(np.abs(u - cmd) > 1e-12))
        if stopped is not None or not np.all(np.isfinite(x)):
            x = np.full_like(x, np.nan)
            continue
        traj = simulate_hybrid(model, x, mode, dt, _ChunkInput(ctrl, stretch, du, lo, hi, reference_by),
                               schedule=pending, options=dataclasses.replace(opt, output_times=[tk + dt]),
                               t0=tk, cache=cache)
        for ev in traj.events:
            events.append(ev)
            if ev.kind == "scheduled":
                pending.pop(0)
            if ev.kind in ("guard", "scheduled"):
                stretch += 1
        x, mode = traj.x[-1].copy(), traj.modes[-1]
        if traj.stopped:
            stopped = traj.stopped
    return HybridRun(np.array(T), np.array(X), np.array(U).reshape(len(T), model.nu), M, np.array(Ph),
                     np.array(R), np.array(UR).reshape(len(T), model.nu), events, sat, stopped)


def input_steps_at_switches(run: HybridRun, planned: Sequence[Switch]) -> list[float]:
    """Return, for every plant switch, the largest |u[k] − u[k−1]| from the sample before the earlier
    of the plant's and the planned switch to the sample after the later one."""
    out = []
    if run.U.shape[1] == 0:
        return [0.0 for _ in run.switch_times]
    for match in match_switches(planned, run):
        ta = match["actual_t"]
        if ta is None:
            continue
        a, b = min(ta, match["planned_t"]), max(ta, match["planned_t"])
        k0 = max(1, int(np.searchsorted(run.t, a, side="right")))  # first sample after a
        k1 = int(np.searchsorted(run.t, b, side="right"))  # first sample after b
        ks = range(k0, min(k1, len(run.t) - 1) + 1)
        out.append(max(float(np.max(np.abs(run.U[k] - run.U[k - 1]))) for k in ks))
    return out


def match_switches(planned: Sequence[Switch], run: HybridRun) -> list[dict[str, Any]]:
    """Return planned against actual switch times, in order (None where the plant has none)."""
    actual = [e for e in run.events if e.kind in ("guard", "scheduled")]
    out = []
    for i, sw in enumerate(planned):
        ev = actual[i] if i < len(actual) else None
        same = ev is not None and (ev.source, ev.target) == (sw.source, sw.target)
        out.append({"index": i, "from": sw.source, "to": sw.target, "guard": sw.guard,
                    "planned_t": sw.t, "actual_t": ev.t if same else None,
                    "time_error": (ev.t - sw.t) if same else None})
    return out


# -- a tracking run of a problem file ----------------------------------------------------------

HOLD_AFTER = 2.0  # default closed-loop time after the trajectory ends [s]


@dataclass
class HybridTrackingResult:
    """Closed loop (the chosen jump update), the other jump update, and the open-loop replay."""

    spec: Any  # TrackingSpec
    layout: StateLayout
    state_names: list[str]
    input_names: list[str]
    plan: Plan
    controller: HybridTVLQR
    closed: HybridRun
    other: HybridRun  # closed loop with the other jump update (naive if saltation, and back)
    open: HybridRun
    position: list[int]
    input_bounds: tuple[np.ndarray, np.ndarray]
    Q: np.ndarray
    R: np.ndarray

    @property
    def jump_update(self) -> str:
        return "saltation" if self.controller.saltation else "naive"

    @property
    def other_update(self) -> str:
        return "naive" if self.controller.saltation else "saltation"

    @property
    def reference_duration(self) -> float:
        return self.plan.t1 - self.plan.t0

    def planned_input_step(self) -> float | None:
        """Return the largest |ū⁺ − ū⁻| of the plan itself at its switches."""
        ph = self.plan.phases
        steps = [float(np.max(np.abs(b.points_U[:, 0] - a.points_U[:, -1])))
                 for a, b in zip(ph, ph[1:]) if a.points_U.size]
        return max(steps) if steps else None

    def errors(self, run: HybridRun) -> np.ndarray:
        """Return Δx̃ (n+1, nr) against the reference the controller followed."""
        return metrics.state_errors(self.layout, run.X, run.Xref)

    def tracking_cost(self, run: HybridRun) -> float:
        """Return Σ dt (Δx̃ᵀ Q Δx̃ + δuᵀ R δu) over the run (δu = u − ū): what TVLQR minimizes."""
        E = self.errors(run)
        dU = run.U - run.Uref
        dt = float(run.t[1] - run.t[0])
        ok = np.all(np.isfinite(E), axis=1)
        if not ok.all():
            return float("inf")
        return float(dt * (np.einsum("ki,ij,kj->", E, self.Q, E) + np.einsum("ki,ij,kj->", dU, self.R, dU)))

    def metrics(self, run: HybridRun) -> dict[str, Any]:
        """Return the generic metrics of one run: per state, per phase, switch times, saturation."""
        E = self.errors(run)
        both = metrics.per_state(self.layout, E)
        phases = []
        for p in sorted(set(run.phase.tolist())):
            rows = np.flatnonzero(run.phase == p)
            per = metrics.per_state(self.layout, E[rows])
            phases.append({"index": int(p), "mode": self.plan.phases[p].mode, "samples": int(len(rows)),
                           "final_error": per["final"], "peak_error": per["peak"]})
        switches = match_switches(self.controller.switches, run)
        terr = [abs(s["time_error"]) for s in switches if s["time_error"] is not None]
        steps = input_steps_at_switches(run, self.controller.switches)
        dt = float(run.t[1] - run.t[0])
        out: dict[str, Any] = {
            "mode_sequence": run.mode_sequence,
            "mode_sequence_as_planned": run.mode_sequence[:len(self.plan.phases)] == self.plan.modes
            and len([e for e in run.events if e.kind in ("guard", "scheduled")]) == len(self.plan.phases) - 1,
            "final_error": both["final"],
            "peak_error": both["peak"],
            **metrics.geometric(self.layout, run.X, run.Xref, self.position),
            "tracking_cost": self.tracking_cost(run),
            "switches": switches,
            "max_switch_time_error": max(terr) if terr else None,
            "max_input_step_at_switch": max(steps) if steps else None,
            "saturation_time": float(np.count_nonzero(run.saturated) * dt),
            "phases": phases,
        }
        if run.stopped:
            out["stopped"] = run.stopped
        return out

    def summary(self) -> dict[str, Any]:
        """Return the ``tracking`` block of summary.json."""
        closed = self.metrics(self.closed)
        E0 = self.errors(self.closed)[0]
        return {
            "reference": "trajectory",
            "controller": "hybrid-tvlqr",
            "jump_update": self.jump_update,
            "attitude_map": self.layout.attitude_map,
            "dt": float(self.closed.t[1] - self.closed.t[0]),
            "integrator": "event-based rk45 (guard crossings located by root finding)",
            "duration": float(self.closed.t[-1] - self.closed.t[0]),
            "reference_duration": self.reference_duration,
            "terminal_cost": self.controller.terminal,
            "input_noise_std": self.spec.noise_std,
            "cycles": self.spec.cycles,
            "planned_modes": self.plan.modes,
            "planned_switch_times": [sw.t for sw in self.controller.switches],
            "planned_max_input_step_at_switch": self.planned_input_step(),
            "initial_error": {n: float(abs(v)) for n, v in zip(self.layout.reduced_names, E0)},
            **closed,
            self.other_update: _brief(self.metrics(self.other)),
            "open_loop": _brief(self.metrics(self.open)),
        }


def _brief(m: dict[str, Any]) -> dict[str, Any]:
    keys = ("mode_sequence", "mode_sequence_as_planned", "final_error", "peak_error", "final_position_error",
            "final_attitude_error_deg", "tracking_cost", "max_switch_time_error", "max_input_step_at_switch",
            "saturation_time", "stopped")
    out = {k: m[k] for k in keys if k in m}
    out["switch_time_errors"] = [s["time_error"] for s in m["switches"]]
    return out


def cycle_offsets(problem: Any, plan: Plan) -> dict[str, float]:
    """Return how far each periodic state advances over one cycle: the short form's numbers, or
    the long form's fixed offsets and the solved values of its free ones (``periodic_offsets``
    of the plan's summary)."""
    cycle = getattr(problem, "cycle", None)
    if cycle is None:
        return dict(getattr(problem, "periodic", {}) or {})
    solved = (plan.summary or {}).get("periodic_offsets") or {}
    out: dict[str, float] = {}
    for s in cycle.states:
        off = cycle.offsets[s]
        if not isinstance(off, tuple):
            out[s] = float(off)
        elif s in solved:
            out[s] = float(solved[s])
        else:
            raise TrackingError(f"tracking.cycles: the offset of {s!r} is free and {plan.source} does not "
                                f"give its solved value (periodic_offsets in summary.json)")
    return out


def repeat_plan(model: HybridModel, plan: Plan, cycles: int, offsets: dict[str, float],
                tol: float = 1e-5) -> Plan:
    """Return the periodic ``plan`` repeated ``cycles`` times: copy k shifted by k T in time and by
    k × offset in the ``periodic:`` states; refused unless the jump of its final state is its
    initial state plus the offsets (to ``tol``)."""
    if cycles == 1:
        return plan
    if not offsets:
        raise TrackingError("tracking.cycles repeats a periodic trajectory; this problem file has no "
                            "`periodic:` section (final tied to initial + offset)")
    names = list(model.state_names)
    shift = np.zeros(len(names))
    for n, off in offsets.items():
        shift[names.index(n)] = off
    first, last = plan.phases[0], plan.phases[-1]
    if (last.mode, first.mode) not in model.transitions:
        raise TrackingError(f"tracking.cycles: the plan ends in {last.mode!r} and starts in {first.mode!r}, "
                            f"and the model has no transition {last.mode} -> {first.mode} to join two cycles")
    x_join = np.array(model.jump_function(last.mode, first.mode)(last.points_X[:, -1])).ravel()
    gap = np.abs(x_join - (first.points_X[:, 0] + shift))
    if gap.max() > tol:
        bad = [f"{names[i]} by {gap[i]:.3g}" for i in np.argsort(-gap) if gap[i] > tol][:4]
        raise TrackingError(f"tracking.cycles: the plan does not repeat: the jump {last.mode} -> "
                            f"{first.mode} of its final state misses its initial state + the periodic "
                            f"offsets ({', '.join(bad)})")
    T = plan.t1 - plan.t0
    phases = []
    for k in range(cycles):
        for ph in plan.phases:
            phases.append(PlannedPhase(len(phases), ph.mode, ph.points_t + k * T,
                                       ph.points_X + k * shift[:, None], ph.points_U.copy(), ph.stride))
    return Plan(plan.state_names, plan.input_names, plan.scheme, phases,
                source=f"{plan.source} repeated {cycles} times", summary=plan.summary)


def run_hybrid_tracking(problem: Any, spec: Any, plan: Plan) -> HybridTrackingResult:
    """Design hybrid TVLQR for ``spec`` along ``plan``; run closed loop (both jump updates) and open loop."""
    model = problem.model
    if spec.reference != "trajectory":
        raise TrackingError("tracking a multi-phase problem follows its trajectory; `reference: hover` "
                            "needs a single-phase problem")
    layout = StateLayout(tuple(model.state_names), dict(spec.quaternions), spec.attitude_map)
    plan = repeat_plan(model, plan, spec.cycles, cycle_offsets(problem, plan))
    lo = np.array([problem.input_bounds[n][0] for n in model.input_names])
    hi = np.array([problem.input_bounds[n][1] for n in model.input_names])
    R = input_weights(spec.R, list(model.input_names))
    ref_T = plan.t1 - plan.t0
    duration = spec.duration or ref_T + HOLD_AFTER
    hold = max(0.0, duration - ref_T)
    dt = spec.dt
    ctrl = design(model, plan, layout, spec.Q, R, spec.Qf, dt, saltation=spec.saltation, hold=hold)
    other = design(model, plan, layout, spec.Q, R, spec.Qf, dt, saltation=not spec.saltation, hold=hold)
    x0 = apply_values(layout, plan.x0, spec.perturb, absolute=False)
    n = max(1, int(round(duration / dt)))
    rng = np.random.default_rng(spec.noise_seed)
    noise = spec.noise_std * rng.standard_normal((n, model.nu))
    closed = simulate(model, ctrl, x0, duration, dt, lo, hi, noise=noise)
    other_run = simulate(model, other, x0, duration, dt, lo, hi, noise=noise)
    opened = simulate(model, ctrl, x0, duration, dt, lo, hi, feedback=False, noise=noise)
    return HybridTrackingResult(spec, layout, list(model.state_names), list(model.input_names), plan, ctrl,
                                closed, other_run, opened, position_indices(model), (lo, hi),
                                layout.weights(spec.Q), R)
