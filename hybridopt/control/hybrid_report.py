"""Outputs of tracking through switches: tracking.csv, tracking.png (per state group), the printed table."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hybridopt.control.hybrid_tracking import HybridRun, HybridTrackingResult
from hybridopt.control.metrics import largest
from hybridopt.output import files

RATE_PREFIXES = ("v", "w", "d", "omega")


def state_groups(result: HybridTrackingResult) -> list[tuple[str, list[int]]]:
    """Return (title, state indices) groups: each quaternion, positions, rates (names v*, w*, d*).

    Groups of more than 4 states are split so every axis stays readable.
    """
    layout = result.layout
    in_quat = {i for g in layout.quaternions for i in layout.quaternion_indices(g)}
    groups: list[tuple[str, list[int]]] = [(f"{g} (quaternion)", layout.quaternion_indices(g))
                                            for g in layout.quaternions]
    rest = [i for i in range(len(result.state_names)) if i not in in_quat]
    names = result.state_names
    rates = [i for i in rest if names[i].startswith(RATE_PREFIXES) and len(names[i]) > 1]
    coords = [i for i in rest if i not in rates]
    for title, idx in (("positions", coords), ("rates", rates)):
        for j in range(0, len(idx), 4):
            groups.append((title, idx[j:j + 4]))
    return groups


def planned_states(result: HybridTrackingResult, t: np.ndarray) -> np.ndarray:
    """Return the plan itself (no extension) at times t: the phase the plan is in at each time."""
    ctrl = result.controller
    out = np.zeros((len(t), len(result.state_names)))
    for k, tk in enumerate(t):
        p = ctrl.phase_of(0, "", tk, by="clock")
        out[k] = ctrl.reference(p, min(max(tk, ctrl.phases[p].t0), ctrl.phases[p].t1))
    return out


def write_csv(result: HybridTrackingResult, path: str | Path) -> Path:
    """Write ``tracking.csv``: closed loop (state, input, mode, phase followed, error, reference)
    and the open loop's mode and state."""
    run, ol = result.closed, result.open
    E = result.errors(run)
    header = (["t", "mode", "phase", *result.state_names, *result.input_names]
              + [f"error.{n}" for n in result.layout.reduced_names]
              + [f"ref.{n}" for n in result.state_names] + [f"ref.{n}" for n in result.input_names]
              + ["open_loop.mode"] + [f"open_loop.{n}" for n in result.state_names])
    rows = []
    for k, t in enumerate(run.t):
        rows.append([t, run.modes[k], int(run.phase[k]), *run.X[k], *run.U[k], *E[k], *run.Xref[k],
                     *run.Uref[k], ol.modes[k], *ol.X[k]])
    return files.write_csv(path, header, rows)


def _mark_switches(ax, result: HybridTrackingResult, run: HybridRun) -> None:
    for sw in result.controller.switches:
        ax.axvline(sw.t, color="0.5", lw=0.8, ls="--")
    for ts in run.switch_times:
        ax.axvline(ts, color="C3", lw=0.8, ls=":")


def write_plot(result: HybridTrackingResult, path: str | Path) -> Path:
    """Write ``tracking.png``: each state group (plan, closed loop, open loop), errors, inputs.

    Grey dashed lines: planned switch times; red dotted lines: the closed-loop plant's switches.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run, ol, other = result.closed, result.open, result.other
    t = run.t
    groups = state_groups(result)
    plan = planned_states(result, t)
    rows = len(groups) + 2
    fig, axes = plt.subplots(rows, 1, figsize=(9, 2.6 * rows), sharex=True)
    for ax, (title, idx) in zip(axes, groups):
        vals = [plan[:, idx], run.X[:, idx]]
        for j, i in enumerate(idx):
            c, name = f"C{j}", result.state_names[i]
            ax.plot(t, plan[:, i], "--", color=c, lw=1, label=f"{name} plan")
            ax.plot(t, run.X[:, i], "-", color=c, lw=1.6, label=f"{name} {result.jump_update}")
            ax.plot(t, ol.X[:, i], ":", color=c, lw=1.1, label=f"{name} open loop")
        span = np.concatenate([v.ravel() for v in vals])
        span = span[np.isfinite(span)]
        if span.size:
            pad = 0.3 * (span.max() - span.min()) + 0.05
            ax.set_ylim(span.min() - pad, span.max() + pad)
        ax.set_ylabel(title)
        ax.legend(fontsize=6, ncol=3, loc="best")
        _mark_switches(ax, result, run)
    floor = 1e-7
    ax = axes[-2]
    for r, label, style in ((run, result.jump_update, "-"), (other, result.other_update, "-."),
                            (ol, "open loop", ":")):
        err = np.linalg.norm(result.errors(r), axis=1)
        ax.semilogy(r.t, np.maximum(err, floor), style, label=label)
    ax.set_ylabel("|Δx̃| (mode-matched)")
    ax.legend(fontsize=7)
    _mark_switches(ax, result, run)
    ax = axes[-1]
    lo, hi = result.input_bounds
    for j, n in enumerate(result.input_names):
        ax.step(t, run.U[:, j], where="post", lw=1, color=f"C{j}", label=f"{n} ({result.jump_update})")
        ax.plot(t, run.Uref[:, j], "--", lw=0.8, color=f"C{j}", label=f"{n} plan")
    for b in (*lo, *hi):
        if np.isfinite(b):
            ax.axhline(b, color="0.6", lw=0.8, ls="--")
    _mark_switches(ax, result, run)
    ax.set_ylabel("inputs")
    ax.set_xlabel("t [s]  (grey dashed: planned switches; red dotted: the plant's)")
    ax.legend(fontsize=7, ncol=max(1, len(result.input_names)))
    fig.suptitle(f"hybrid TVLQR tracking ({result.jump_update} at the switches)")
    fig.tight_layout()
    return files.write_figure(path, fig, dpi=90)


def _fmt_time_errors(errs: list) -> str:
    vals = [e for e in errs if e is not None]
    return f"max {max(abs(e) for e in vals) * 1e3:.3g} ms" if vals else "none matched"


def describe(result: HybridTrackingResult) -> str:
    """Return the table ``hybridopt track`` prints for a multi-phase trajectory."""
    s = result.summary()
    other, ol = s[result.other_update], s["open_loop"]
    seq = "as planned" if s["mode_sequence_as_planned"] else "DIFFERENT: " + " ".join(s["mode_sequence"])
    rows = [
        ("controller", f"hybrid TVLQR, {s['jump_update']} at switches, dt {s['dt']:.4g} s, "
                       f"terminal cost {s['terminal_cost'].split(' ')[0]}"),
        ("plan", f"{len(s['planned_modes'])} phases, {s['reference_duration']:.4g} s"),
        ("start error", largest(s["initial_error"])),
        ("mode sequence", seq),
        ("switch times", _fmt_time_errors([m["time_error"] for m in s["switches"]])),
        ("final error", largest(s["final_error"])),
        ("peak error", largest(s["peak_error"])),
    ]
    if "final_position_error" in s:
        rows.append(("final position", f"{s['final_position_error']:.3e} m"))
    if "final_attitude_error_deg" in s:
        rows.append(("final attitude", f"{s['final_attitude_error_deg']:.3e} deg"))
    rows += [
        ("tracking cost", f"{s['tracking_cost']:.4g} (Σ dt (Δx̃ᵀQΔx̃ + δuᵀRδu))"),
        ("saturation time", f"{s['saturation_time']:.3g} s"),
        (f"{result.other_update} final", f"{largest(other['final_error'])}; cost {other['tracking_cost']:.4g}"
         + ("" if other["mode_sequence_as_planned"] else "; mode sequence differs")),
        ("open loop final", largest(ol["final_error"])
         + ("" if ol["mode_sequence_as_planned"] else "; mode sequence differs")),
    ]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"  {k:<{width}}  {v}" for k, v in rows)
