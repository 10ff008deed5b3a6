"""Pictures of a solution: time series with phases shaded by mode, the x–z path, an animation."""

from __future__ import annotations

import io as _io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import io  # noqa: E402

_MODE_COLORS = ["#dbe9f6", "#fde3c8", "#dcefd9", "#efd9ef", "#f6f3c8", "#e0e0e0"]


def _mode_colors(solution) -> dict[str, str]:
    modes = []
    for ph in solution.phases:
        for m in (ph.modes or [ph.mode]):
            if m not in modes:
                modes.append(m)
    return {m: _MODE_COLORS[i % len(_MODE_COLORS)] for i, m in enumerate(modes)}


def _shade(ax, solution, colors) -> None:
    for ph in solution.phases:
        if ph.modes:  # one label per knot (contact-implicit): shade runs of equal labels
            start = 0
            for k in range(1, len(ph.t) + 1):
                if k == len(ph.t) or ph.modes[k] != ph.modes[start]:
                    ax.axvspan(ph.t[start], ph.t[min(k, len(ph.t) - 1)], color=colors[ph.modes[start]],
                               lw=0)
                    start = k
        else:
            ax.axvspan(ph.t[0], ph.t[-1], color=colors[ph.mode], lw=0)


def _drawing(solution):
    problem = solution.problem
    return getattr(getattr(problem, "model", None), "drawing", None)


def _save(fig, path: Path) -> Path:
    buf = _io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return io.write_bytes(path, buf.getvalue())


def plot_solution(solution, path: str | Path) -> Path:
    """Write ``solution.png``: states and inputs against time, phases shaded by mode."""
    path = Path(path)
    drawing = _drawing(solution)
    groups = [("states", solution.state_names)]
    if solution.input_names:
        groups.append(("inputs", solution.input_names))
    extra = solution.extra_names()
    if extra:
        groups.append(("contact forces", extra))
    ncols = 2 if drawing is not None else 1
    fig = plt.figure(figsize=(12 if drawing else 9, 3.2 * len(groups) + 0.5))
    colors = _mode_colors(solution)
    for r, (title, names) in enumerate(groups):
        ax = fig.add_subplot(len(groups), ncols, r * ncols + 1)
        _shade(ax, solution, colors)
        for j, n in enumerate(names):
            t = np.concatenate([p.t for p in solution.phases] + [[np.nan]] * 0)
            values = []
            for p in solution.phases:
                src = p.states if n in p.states else p.inputs if n in p.inputs else p.extra
                values.append(src.get(n, np.full(len(p.t), np.nan)))
            ax.plot(t, np.concatenate(values), label=n, color=f"C{j % 10}", lw=1.4)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=min(4, len(names)), loc="best")
    if drawing is not None:
        ax = fig.add_subplot(1, 2, 2)
        _draw_paths(ax, solution, drawing)
    status = "converged" if solution.success else f"NOT converged ({solution.summary.get('status')})"
    fig.suptitle(f"{solution.name}: {status}; modes: " +
                 ", ".join(f"{m}" for m in colors), fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def _series(solution, name: str) -> np.ndarray:
    return np.concatenate([p.states[name] for p in solution.phases])


def _draw_paths(ax, solution, drawing) -> None:
    for i, b in enumerate(drawing.bodies):
        ax.plot(_series(solution, b.x), _series(solution, b.z), color=b.color or f"C{i}", lw=1.2,
                label=f"{b.name} path")
    # contact points: the drawn bodies' positions at knots of modes with a non-empty contact set
    model = solution.problem.model
    contact_modes = {m for m, mode in getattr(model, "modes", {}).items() if mode.contact}
    for b in drawing.bodies:
        xs, zs = [], []
        for p in solution.phases:
            labels = p.modes or [p.mode] * len(p.t)
            for k, lab in enumerate(labels):
                if lab in contact_modes or lab == "contact":
                    xs.append(p.states[b.x][k])
                    zs.append(p.states[b.z][k])
        if xs and abs(np.mean(zs) - (drawing.ground or 0.0)) < 0.05:
            ax.plot(xs, zs, "v", color="k", ms=5, label=f"{b.name} contact")
    if drawing.ground is not None:
        ax.axhline(drawing.ground, color="0.3", lw=2)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_title("x–z paths", fontsize=10)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)


def _sample(solution, fps: float) -> tuple[np.ndarray, list[np.ndarray], list[str]]:
    """Return frame times, per-frame state vectors and mode labels (at real-time speed)."""
    t0, t1 = solution.phases[0].t[0], solution.phases[-1].t[-1]
    times = np.arange(t0, t1 + 1e-12, 1.0 / fps)
    states, modes = [], []
    for t in times:
        ph = next((p for p in solution.phases if p.t[0] <= t <= p.t[-1]), solution.phases[-1])
        states.append(np.array([np.interp(t, ph.t, ph.states[n]) for n in solution.state_names]))
        if ph.modes:
            k = int(np.clip(np.searchsorted(ph.t, t), 0, len(ph.t) - 1))
            modes.append(ph.modes[k])
        else:
            modes.append(ph.mode)
    return times, states, modes


def animate_solution(solution, path: str | Path, fps: float = 25.0) -> Path | None:
    """Write ``animation.gif`` of the motion at real-time speed; None without a drawing."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    drawing = _drawing(solution)
    if drawing is None or not drawing.bodies:
        return None
    path = Path(path)
    times, states, modes = _sample(solution, fps)
    idx = {n: i for i, n in enumerate(solution.state_names)}
    xs = np.concatenate([_series(solution, b.x) for b in drawing.bodies])
    zs = np.concatenate([_series(solution, b.z) for b in drawing.bodies])
    pad = 0.3
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.set_xlim(xs.min() - pad, xs.max() + pad)
    ax.set_ylim(min(zs.min(), drawing.ground or 0.0) - pad, zs.max() + pad)
    ax.set_aspect("equal")
    if drawing.ground is not None:
        ax.axhline(drawing.ground, color="0.3", lw=2)
    links = [ax.plot([], [], color="0.2", lw=2)[0] for _ in drawing.links]
    discs = [ax.plot([], [], "o", ms=6 + 60 * b.radius, color=b.color)[0] for b in drawing.bodies]
    label = ax.text(0.02, 0.95, "", transform=ax.transAxes, va="top")
    names = {b.name: b for b in drawing.bodies}

    def frame(k):
        s = states[k]
        for d, b in zip(discs, drawing.bodies):
            d.set_data([s[idx[b.x]]], [s[idx[b.z]]])
        for line, (a, b) in zip(links, drawing.links):
            A, B = names[a], names[b]
            line.set_data([s[idx[A.x]], s[idx[B.x]]], [s[idx[A.z]], s[idx[B.z]]])
        label.set_text(f"t = {times[k]:.2f} s   mode: {modes[k]}")
        return [*discs, *links, label]

    anim = FuncAnimation(fig, frame, frames=len(times), blit=True)
    tmp = path.with_name(f".{path.name}.tmp.gif")
    path.parent.mkdir(parents=True, exist_ok=True)
    anim.save(tmp, writer=PillowWriter(fps=fps))
    plt.close(fig)
    tmp.replace(path)
    return path
