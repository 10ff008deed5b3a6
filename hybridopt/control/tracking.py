"""Closed-loop tracking: TVLQR (or hover LQR) on reduced Jacobians, simulated with small RK4 steps.

The reference x̄(t), ū(t) comes from a solved trajectory (cubic Hermite in the states through
every collocation point, with slopes f(x, u); linear in the inputs; quaternions renormalized)
or is a fixed hover point. It is sampled every control period dt; the controller

    u[n] = clip(ū[n] - K[n] Δx̃[n] + noise, u_lo, u_hi),   Δx̃ = [x - x̄ ; φ(L(q̄)ᵀ q) ; ...]

holds each u over its period, and the plant runs ``substeps`` RK4 steps per period. After the
reference ends, x̄ holds its last value with the input that keeps it at rest and the
infinite-horizon gain there. The same inputs ū(t) (and the same noise) replayed open loop
from the same perturbed start show what the feedback buys.

Multi-phase problems are tracked through their switches by :mod:`hybridopt.control.hybrid_tracking`
(saltation matrices, reference extensions, the event-based plant); :func:`track_problem`,
:func:`write_outputs` and :func:`describe` dispatch to it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from hybridopt.control import hybrid_report, metrics
from hybridopt.control.hybrid_tracking import HybridTrackingResult, run_hybrid_tracking
from hybridopt.control.lqr import (
    Linearization,
    LQRController,
    LQRError,
    StateLayout,
    TVLQRController,
    equilibrium_input,
    lqr_about,
    rk4_step,
    tvlqr_about,
)
from hybridopt.control.reference import (
    Reference,
    TrackingError,
    apply_values,
    hover_state,
    input_weights,
    position_indices,
)
from hybridopt.errors import InputError
from hybridopt.output import files
from hybridopt.spec.tracking import TrackingSpec

__all__ = ["Reference", "TrackingError", "hover_state", "run_tracking", "track_problem"]

HOLD_AFTER = 2.0  # default closed-loop time after the trajectory ends [s]
HOVER_DURATION = 5.0


@dataclass
class Run:
    """One simulated run: times, states, applied inputs, and which steps saturated."""

    t: np.ndarray  # (n+1,)
    X: np.ndarray  # (n+1, nx)
    U: np.ndarray  # (n+1, nu); the last row is the command at the final state (not applied)
    saturated: np.ndarray  # (n,) bool


@dataclass
class TrackingResult:
    """Closed-loop and open-loop runs against the sampled reference, with their error metrics."""

    spec: TrackingSpec
    layout: StateLayout
    state_names: list[str]
    input_names: list[str]
    Xref: np.ndarray  # (n+1, nx)
    Uref: np.ndarray  # (n+1, nu)
    closed: Run
    open: Run
    position: list[int]
    controller: str
    reference_duration: float
    input_bounds: tuple[np.ndarray, np.ndarray]

    def errors(self, run: Run) -> tuple[np.ndarray, np.ndarray]:
        """Return position error [m] and attitude error [deg] (largest over quaternions) in time;
        NaN where the model declares no position states or no quaternion."""
        pos = metrics.position_error(run.X, self.Xref, self.position)
        att = metrics.attitude_error_deg(self.layout, run.X, self.Xref)
        nan = np.full(len(run.t), np.nan)
        return (nan if pos is None else pos), (nan.copy() if att is None else att)

    def metrics(self, run: Run) -> dict[str, Any]:
        """Return final and peak errors (per state; position and attitude where declared), saturation."""
        geo = metrics.geometric(self.layout, run.X, self.Xref, self.position)
        per = metrics.per_state(self.layout, metrics.state_errors(self.layout, run.X, self.Xref))
        dt = float(run.t[1] - run.t[0]) if len(run.t) > 1 else 0.0
        out: dict[str, Any] = {k: v for k, v in geo.items() if not k.startswith("initial_")}
        out.update(final_error=per["final"], peak_error=per["peak"],
                   saturation_time=float(np.count_nonzero(run.saturated) * dt))
        return out

    def summary(self) -> dict[str, Any]:
        """Return the ``tracking`` block of summary.json."""
        closed, opened = self.metrics(self.closed), self.metrics(self.open)
        geo = metrics.geometric(self.layout, self.closed.X, self.Xref, self.position)
        E0 = metrics.state_errors(self.layout, self.closed.X[:1], self.Xref[:1])[0]
        out = {
            "reference": self.spec.reference,
            "controller": self.controller,
            "attitude_map": self.layout.attitude_map,
            "dt": float(self.closed.t[1] - self.closed.t[0]),
            "substeps": self.spec.substeps,
            "integrator": "rk4",
            "duration": float(self.closed.t[-1]),
            "reference_duration": self.reference_duration,
            **{k: v for k, v in geo.items() if k.startswith("initial_")},
            "initial_error": {n: float(abs(v)) for n, v in zip(self.layout.reduced_names, E0)},
            "input_noise_std": self.spec.noise_std,
            **closed,
            "open_loop": dict(opened),
        }
        if "final_position_error" in closed:
            ratio = opened["final_position_error"] / max(closed["final_position_error"], 1e-12)
            out["open_loop_over_closed_loop_final_position_error"] = float(ratio)
        return out


def reference_from_solution(solution: Any, f: ca.Function) -> Reference:
    """Return the reference of a one-phase solution, through all its collocation points."""
    if len(solution.phases) != 1:
        raise TrackingError(f"tracking follows a single-phase trajectory; this one has "
                            f"{len(solution.phases)} phases (jumps between phases are not tracked)")
    ph = solution.phases[0]
    if ph.points_t is not None and ph.points_X is not None:
        return Reference.from_points(f, ph.points_t, ph.points_X, ph.points_U)
    return Reference.from_points(f, ph.t, ph.state_matrix(solution.state_names),
                                 ph.input_matrix(solution.input_names))


def reference_from_csv(path: Path, model: Any, f: ca.Function) -> Reference:
    """Return the reference in a ``solution.csv`` written by ``hybridopt solve``."""
    table = files.read_csv(path)
    missing = [n for n in ["t", *model.state_names, *model.input_names] if n not in table.columns]
    if missing:
        raise TrackingError(f"{path}: solution CSV lacks column(s) {', '.join(missing)}")
    if len(table) < 2:
        raise TrackingError(f"{path}: solution CSV needs at least 2 rows")
    if "phase" in table.columns and len(set(table.columns["phase"].tolist())) > 1:
        raise TrackingError(f"{path}: tracking follows a single-phase trajectory; this CSV has several")
    X = np.array([table.columns[n] for n in model.state_names])
    U = np.array([table.columns[n] for n in model.input_names])
    return Reference.from_points(f, table.columns["t"], X, U)


def _simulate(step: ca.Function, policy, x0: np.ndarray, dt: float, n: int, lo: np.ndarray,
              hi: np.ndarray, noise: np.ndarray) -> Run:
    X = np.zeros((n + 1, len(x0)))
    U = np.zeros((n + 1, len(lo)))
    sat = np.zeros(n, bool)
    X[0] = x0
    for k in range(n + 1):
        cmd = policy(k, X[k]) + (noise[k] if k < n else 0.0)
        U[k] = np.clip(cmd, lo, hi)
        if k == n:
            break
        sat[k] = bool(np.any(np.abs(U[k] - cmd) > 1e-12))
        if not np.all(np.isfinite(X[k])):
            X[k + 1] = np.nan
            continue
        X[k + 1] = np.array(step(X[k], U[k])).ravel()
    return Run(dt * np.arange(n + 1), X, U, sat)


def run_tracking(problem: Any, spec: TrackingSpec, reference: Reference | None = None) -> TrackingResult:
    """Design the controller for ``spec`` and simulate closed and open loop from the perturbed start."""
    model = problem.model
    where = f"{problem.source}: " if getattr(problem, "source", None) else ""
    if len(model.modes) != 1 and reference is None and spec.reference == "trajectory":
        raise TrackingError("tracking a trajectory needs its reference")
    mode = problem.phases[0].mode if getattr(problem, "phases", None) else next(iter(model.modes))
    f = model.dynamics_function(mode)
    layout = StateLayout(tuple(model.state_names), dict(spec.quaternions), spec.attitude_map)
    lo = np.array([problem.input_bounds[n][0] for n in model.input_names])
    hi = np.array([problem.input_bounds[n][1] for n in model.input_names])
    u_guess = np.where(np.isfinite(lo) & np.isfinite(hi), (lo + hi) / 2, np.where(np.isfinite(lo), lo, 0))

    if spec.reference == "hover":
        xbar = hover_state(layout, spec.hover)
        ubar = equilibrium_input(f, xbar, u_guess)
        residual = float(np.abs(np.array(f(xbar, ubar))).max())
        if residual > 1e-6:
            raise TrackingError(f"{where}tracking.hover: the hover state is no equilibrium: the best "
                                f"input leaves |ẋ| = {residual:.3g} (a tilted or moving hover point "
                                "cannot be held)")
        dt = spec.dt
        lin = Linearization.of(f, layout, dt)
        R = input_weights(spec.R, list(model.input_names))
        try:
            ctrl: LQRController | TVLQRController = lqr_about(lin, xbar, ubar, spec.Q, R)
        except LQRError as exc:
            raise LQRError(f"{where}tracking: {exc}") from None
        duration = spec.duration or HOVER_DURATION
        ref_T = 0.0
        Xs = np.tile(xbar, (1, 1))
        Us = np.tile(ubar, (1, 1))
        controller = "lqr"
    else:
        if reference is None:
            raise TrackingError("tracking a trajectory needs its reference (a solution)")
        ref_T = reference.duration
        N = max(1, int(round(ref_T / spec.dt)))
        dt = ref_T / N
        lin = Linearization.of(f, layout, dt)
        Xs, Us = reference.sample(reference.t[0] + dt * np.arange(N + 1))
        for g in layout.quaternions:
            idx = layout.quaternion_indices(g)
            Xs[:, idx] /= np.linalg.norm(Xs[:, idx], axis=1, keepdims=True)
        uend = equilibrium_input(f, Xs[-1], Us[-1])
        if np.abs(np.array(f(Xs[-1], uend))).max() > 1e-6:
            uend = Us[-1]  # the trajectory does not end at rest: hold its last input
        Q, Qf = spec.Q, spec.Qf
        try:
            ctrl = tvlqr_about(lin, Xs, Us[:-1], Q, input_weights(spec.R, list(model.input_names)), Qf,
                               uend=uend)
        except LQRError as exc:
            raise LQRError(f"{where}tracking: {exc}") from None
        Us = np.vstack([Us[:-1], uend])
        duration = spec.duration or ref_T + HOLD_AFTER
        controller = "tvlqr"

    n = max(1, int(round(duration / dt)))
    idx = np.minimum(np.arange(n + 1), len(Xs) - 1)
    Xref, Uref = Xs[idx], Us[idx]
    x0 = apply_values(layout, Xref[0], spec.perturb, absolute=False)
    rng = np.random.default_rng(spec.noise_seed)
    noise = spec.noise_std * rng.standard_normal((n, len(lo)))
    plant = rk4_step(f, dt, spec.substeps)
    closed = _simulate(plant, lambda k, x: ctrl(k * dt, x), x0, dt, n, lo, hi, noise)
    opened = _simulate(plant, lambda k, x: Uref[k], x0, dt, n, lo, hi, noise)
    return TrackingResult(spec, layout, list(model.state_names), list(model.input_names), Xref, Uref,
                          closed, opened, position_indices(model), controller, ref_T, (lo, hi))


# -- outputs -----------------------------------------------------------------------------------


def write_csv(result: TrackingResult, path: str | Path) -> Path:
    """Write ``tracking.csv``: t, closed-loop states and inputs, errors, reference, open-loop errors."""
    pos, att = result.errors(result.closed)
    opos, oatt = result.errors(result.open)
    header = (["t", *result.state_names, *result.input_names, "position_error", "attitude_error_deg"]
              + [f"ref.{n}" for n in result.state_names] + [f"ref.{n}" for n in result.input_names]
              + ["open_loop.position_error", "open_loop.attitude_error_deg"])
    rows = []
    for k, t in enumerate(result.closed.t):
        rows.append([t, *result.closed.X[k], *result.closed.U[k], pos[k], att[k], *result.Xref[k],
                     *result.Uref[k], opos[k], oatt[k]])
    return files.write_csv(path, header, rows)


def write_plot(result: TrackingResult, path: str | Path) -> Path:
    """Write ``tracking.png``: positions (reference, closed, open loop), errors, inputs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = result.closed.t
    pos, att = result.errors(result.closed)
    opos, oatt = result.errors(result.open)
    shown = result.position
    if not shown:  # no position states: plot the model's plain states, and |Δx̃| as the error
        in_quat = {i for g in result.layout.quaternions for i in result.layout.quaternion_indices(g)}
        shown = [i for i in range(len(result.state_names)) if i not in in_quat][:6]
        pos = np.linalg.norm(metrics.state_errors(result.layout, result.closed.X, result.Xref), axis=1)
        opos = np.linalg.norm(metrics.state_errors(result.layout, result.open.X, result.Xref), axis=1)
    quats = bool(result.layout.quaternions)
    rows = 4 if quats else 3
    fig, axes = plt.subplots(rows, 1, figsize=(9, 11 if quats else 8.5), sharex=True)
    ax = axes[0]
    for j, i in enumerate(shown):
        c = f"C{j}"
        name = result.state_names[i]
        ax.plot(t, result.Xref[:, i], "--", color=c, lw=1, label=f"{name} reference")
        ax.plot(t, result.closed.X[:, i], "-", color=c, lw=1.6, label=f"{name} closed loop")
        ax.plot(t, result.open.X[:, i], ":", color=c, lw=1.2, label=f"{name} open loop")
    if shown:
        span = np.concatenate([result.Xref[:, shown].ravel(), result.closed.X[:, shown].ravel()])
        pad = 0.25 * (np.nanmax(span) - np.nanmin(span)) + 0.1
        ax.set_ylim(np.nanmin(span) - pad, np.nanmax(span) + pad)
        ax.legend(fontsize=7, ncol=3, loc="best")
    ax.set_ylabel("position [m]" if result.position else "states")
    floor = 1e-6
    axes[1].semilogy(t, np.maximum(pos, floor), label="closed loop")
    axes[1].semilogy(t, np.maximum(opos, floor), ":", label="open loop")
    axes[1].set_ylabel("position error [m]" if result.position else "|Δx̃|")
    axes[1].legend(fontsize=8)
    if quats:
        axes[2].semilogy(t, np.maximum(att, floor), label="closed loop")
        axes[2].semilogy(t, np.maximum(oatt, floor), ":", label="open loop")
        axes[2].set_ylabel("attitude error [deg]")
        axes[2].legend(fontsize=8)
    lo, hi = result.input_bounds
    ax = axes[-1]
    for j, n in enumerate(result.input_names):
        ax.step(t, result.closed.U[:, j], where="post", lw=1, label=n)
    for b in (*lo, *hi):
        if np.isfinite(b):
            ax.axhline(b, color="0.6", lw=0.8, ls="--")
    ax.set_ylabel("inputs (closed loop)")
    ax.set_xlabel("t [s]")
    ax.legend(fontsize=8, ncol=max(1, len(result.input_names)))
    if result.reference_duration > 0:
        for ax in axes:
            ax.axvline(result.reference_duration, color="0.4", lw=0.8)
    fig.suptitle(f"{result.controller.upper()} tracking ({result.spec.reference})")
    fig.tight_layout()
    return files.write_figure(path, fig, dpi=100)


# -- the `hybridopt track` pipeline ------------------------------------------------------------

OUTPUT_FILES = ("tracking.csv", "tracking.png", "summary.json")


def track_problem(problem: Any, solution_csv: str | Path | None = None, verbose: bool = False
                  ) -> tuple[Any, TrackingResult]:
    """Return (solution or None, result): solve or load the reference, then track it.

    Raises TrackingError (or LQRError) for requests that cannot be served; a solve that does
    not converge returns its solution and no result (``None``).
    """
    spec = problem.sections.get("tracking")
    where = f"{problem.source}: " if problem.source else ""
    if spec is None:
        raise TrackingError(f"{where}tracking: missing section; `hybridopt track` needs a `tracking:` "
                            "mapping (reference, perturb, Q, R, duration)")
    if problem.method != "hybrid":
        raise TrackingError(f"{where}tracking works on hybrid-method problems, not {problem.method!r}")
    if len(problem.phases) > 1 or spec.cycles > 1:  # a one-phase gait repeated switches too
        return _track_hybrid(problem, spec, solution_csv, verbose)
    f = problem.model.dynamics_function(problem.phases[0].mode)
    solution = None
    reference = None
    if spec.reference == "trajectory":
        if solution_csv is not None:
            reference = reference_from_csv(Path(solution_csv), problem.model, f)
        else:
            solution = problem.solve(verbose=verbose)
            if not solution.success:
                return solution, None
            reference = reference_from_solution(solution, f)
    return solution, run_tracking(problem, spec, reference)


def _track_hybrid(problem: Any, spec: TrackingSpec, solution_csv: str | Path | None, verbose: bool
                  ) -> tuple[Any, HybridTrackingResult | None]:
    """Solve (or read) a multi-phase trajectory and track it through its switches."""
    from hybridopt.simulation.plans import Plan, PlanError

    if solution_csv is not None:
        try:
            plan = Plan.from_files(Path(solution_csv), problem.model)
        except PlanError as exc:
            raise TrackingError(str(exc)) from None
        return None, run_hybrid_tracking(problem, spec, plan)
    solution = problem.solve(verbose=verbose)
    if not solution.success:
        return solution, None
    return solution, run_hybrid_tracking(problem, spec, Plan.from_solution(solution))


def write_outputs(result: TrackingResult | HybridTrackingResult, out_dir: str | Path,
                  summary: dict[str, Any] | None) -> list[Path]:
    """Write tracking.csv, tracking.png and summary.json (``summary`` plus its ``tracking`` block).

    Without a ``summary`` the one already in ``out_dir`` (from an earlier solve) is extended.
    """
    out = Path(out_dir)
    if summary is None:
        try:
            summary = files.read_summary(out / "summary.json")
        except InputError:
            summary = {}  # an unreadable earlier summary is replaced
    summary = dict(summary)
    summary["tracking"] = result.summary()
    if isinstance(result, HybridTrackingResult):
        written = [hybrid_report.write_csv(result, out / "tracking.csv"),
                   hybrid_report.write_plot(result, out / "tracking.png")]
    else:
        written = [write_csv(result, out / "tracking.csv"), write_plot(result, out / "tracking.png")]
    return written + [files.write_json(out / "summary.json", summary)]


def describe(result: TrackingResult | HybridTrackingResult) -> str:
    """Return the table ``hybridopt track`` prints."""
    if isinstance(result, HybridTrackingResult):
        return hybrid_report.describe(result)
    s = result.summary()
    o = s["open_loop"]

    def geo(d: dict[str, Any], which: str) -> str:
        fmt = ".4g" if which == "initial" else ".3e"
        parts = []
        if f"{which}_position_error" in d:
            parts.append(f"{d[f'{which}_position_error']:{fmt}} m")
        if f"{which}_attitude_error_deg" in d:
            parts.append(f"{d[f'{which}_attitude_error_deg']:{fmt}} deg")
        return ", ".join(parts)

    def line(d: dict[str, Any], which: str, per: dict[str, float]) -> str:
        return geo(d, which) or metrics.largest(per)

    rows = [
        ("controller", f"{s['controller']} on reduced Jacobians ({s['attitude_map']}), dt {s['dt']:.4g} s"),
        ("start error", line(s, "initial", s["initial_error"])),
        ("final error", line(s, "final", s["final_error"])),
        ("peak error", line(s, "peak", s["peak_error"])),
        ("saturation time", f"{s['saturation_time']:.3g} s"),
        ("open loop final", line(o, "final", o["final_error"])),
    ]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"  {k:<{width}}  {v}" for k, v in rows)
