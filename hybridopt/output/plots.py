"""Pictures of a solution: grouped time series with phases shaded by mode, the x–z path, an animation."""

from __future__ import annotations

import io as _io
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from hybridopt.output import files  # noqa: E402
from hybridopt.output.groups import panels  # noqa: E402
from hybridopt.transcription.base import label_runs  # noqa: E402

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
            for label, a, b in label_runs(ph.modes):
                ax.axvspan(ph.t[a], ph.t[min(b + 1, len(ph.t) - 1)], color=colors[label], lw=0)
        else:
            ax.axvspan(ph.t[0], ph.t[-1], color=colors[ph.mode], lw=0)


def _drawing(solution):
    problem = solution.problem
    return getattr(getattr(problem, "model", None), "drawing", None)


def _save(fig, path: Path) -> Path:
    return files.write_figure(path, fig, dpi=110)


def switch_times(solution) -> list[float]:
    """Return the times where the mode changes: phase boundaries, or knot-label changes."""
    out: list[float] = []
    for i, ph in enumerate(solution.phases):
        if ph.modes:
            out += [float(ph.t[k]) for k in range(1, len(ph.t)) if ph.modes[k] != ph.modes[k - 1]]
        if i + 1 < len(solution.phases):
            out.append(float(ph.t[-1]))
    return out


def _panels(solution, names: Sequence[str] | None):
    model = getattr(solution.problem, "model", None)
    return panels(solution.state_names, solution.input_names, solution.extra_names(), model, only=names)


def _values(solution, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Return one name's knot values over all phases; a NaN between phases breaks the line."""
    t, values = [], []
    for p in solution.phases:
        src = p.states if name in p.states else p.inputs if name in p.inputs else p.extra
        t += [p.t, [np.nan]]
        values += [src.get(name, np.full(len(p.t), np.nan)), [np.nan]]
    return np.concatenate(t), np.concatenate(values)


def plot_solution(solution, path: str | Path, names: Sequence[str] | None = None) -> Path:
    """Write ``solution.png``: one panel per group of states (positions, velocities, angles, ...),
    contact forces and inputs against time, phases shaded by mode, switches marked.

    ``names`` keeps only those states/inputs/forces; the x–z paths are drawn beside the panels
    for models with a drawing (when all names are shown).
    """
    path = Path(path)
    drawing = _drawing(solution) if names is None else None
    groups = _panels(solution, names)
    ncols = 2 if drawing is not None else 1
    fig = plt.figure(figsize=(13 if drawing else 10, 2.4 * len(groups) + 0.8))
    colors = _mode_colors(solution)
    switches = switch_times(solution)
    first = None
    for r, panel in enumerate(groups):
        ax = fig.add_subplot(len(groups), ncols, r * ncols + 1, sharex=first)
        first = first or ax
        _shade(ax, solution, colors)
        for ts in switches:
            ax.axvline(ts, color="0.35", lw=0.8, ls="--", zorder=1)
        for j, n in enumerate(panel.names):
            t, v = _values(solution, n)
            ax.plot(t, v, label=n, color=f"C{j % 10}", lw=1.4, zorder=2)
        ax.set_title(panel.title, fontsize=9, loc="left")
        ax.grid(alpha=0.3)
        if r == len(groups) - 1:
            ax.set_xlabel("t [s]")
        handles, _ = ax.get_legend_handles_labels()
        if r == 0:  # which shade is which mode, and what the dashed lines are
            handles += [Patch(color=c, label=f"mode {m}") for m, c in colors.items()]
            if switches:
                handles.append(Line2D([], [], color="0.35", lw=0.8, ls="--", label="switch"))
        ax.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.005, 1.0),
                  borderaxespad=0.0, frameon=False)
    if drawing is not None:
        ax = fig.add_subplot(1, 2, 2)
        _draw_paths(ax, solution, drawing)
    status = "converged" if solution.success else f"NOT converged ({solution.summary.get('status')})"
    fig.suptitle(f"{solution.name}: {status}; modes: " +
                 ", ".join(f"{m}" for m in colors), fontsize=10)
    labels = [n for panel in groups for n in panel.names] + [f"mode {m}" for m in colors]
    # the legend's width: its line handle, then about 0.055 in a character at 7 points
    _fixed_margins(fig, len(groups), ncols, legend=min(4.0, 0.5 + 0.055 * max(map(len, labels), default=8)))
    return _save(fig, path)


def _fixed_margins(fig, rows: int, cols: int, legend: float = 1.5, left: float = 0.75,
                   bottom: float = 0.55, top: float = 0.45, gap: float = 0.45) -> None:
    """Place ``rows`` × ``cols`` panels with margins in inches; the legends right of the first
    column's panels need ``legend``. (tight_layout measured every label's extent first and
    cost about a third of the figure's time.)"""
    w, h = fig.get_size_inches()
    right = legend if cols == 1 else 0.3
    between = legend + 0.7  # the first column's legends, then the second's axis labels
    height = (h - top - bottom - (rows - 1) * gap) / rows
    width = (w - left - right - (cols - 1) * between) / cols
    fig.subplots_adjust(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h,
                        hspace=gap / height, wspace=between / width)


def _points(ph, names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Return a phase's times and state matrix at every collocation point (knots if none)."""
    if ph.points_t is not None and ph.points_X is not None and len(ph.points_t):
        return np.asarray(ph.points_t), np.asarray(ph.points_X)
    return np.asarray(ph.t), ph.state_matrix(names)


def body_paths(solution, drawing) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Return each drawn body's x and z over all collocation points of all phases, in time order."""
    parts = [drawing.positions(solution.state_names, _points(p, solution.state_names)[1])
             for p in solution.phases]
    return {b.name: (np.concatenate([q[b.name][0] for q in parts]),
                     np.concatenate([q[b.name][1] for q in parts])) for b in drawing.bodies}


def contact_points(solution, drawing) -> dict[str, tuple[list[float], list[float]]]:
    """Return, per drawn body, where it touches the ground: knots of modes with a contact set
    and the states at guarded switches (impacts), kept where the body is at ground height."""
    model = getattr(solution.problem, "model", None)
    modes = getattr(model, "modes", {}) or {}
    transitions = getattr(model, "transitions", {}) or {}
    contact_modes = {m for m, mode in modes.items() if mode.contact}
    ground = drawing.ground or 0.0
    out: dict[str, tuple[list[float], list[float]]] = {}
    at_knots = [drawing.positions(solution.state_names, p.state_matrix(solution.state_names))
                for p in solution.phases]
    for b in drawing.bodies:
        xs, zs = [], []
        for i, p in enumerate(solution.phases):
            labels = p.modes or [p.mode] * len(p.t)
            if p.modes:  # per-knot contact labels (contact-implicit): anything but the free label
                picks = [k for k, lab in enumerate(labels) if lab not in ("free", "flight")]
            else:
                picks = [k for k, lab in enumerate(labels) if lab in contact_modes]
            if i + 1 < len(solution.phases):
                tr = transitions.get((p.mode, solution.phases[i + 1].mode))
                if tr is not None and tr.guard is not None:
                    picks.append(len(p.t) - 1)
            for k in picks:
                x, z = float(at_knots[i][b.name][0][k]), float(at_knots[i][b.name][1][k])
                if abs(z - ground) < max(0.05, b.radius):
                    xs.append(x)
                    zs.append(z)
        if xs:
            out[b.name] = (xs, zs)
    return out


def _draw_paths(ax, solution, drawing) -> None:
    paths = body_paths(solution, drawing)
    for i, b in enumerate(drawing.bodies):
        ax.plot(*paths[b.name], color=b.color or f"C{i}", lw=1.2, label=f"{b.name} path")
    for name, (xs, zs) in contact_points(solution, drawing).items():
        ax.plot(xs, zs, "v", color="k", ms=5, label=f"{name} contact")
    if drawing.ground is not None:
        ax.axhline(drawing.ground, color="0.3", lw=2)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_title("x–z paths", fontsize=10)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)


def sample_frames(solution, fps: float) -> tuple[np.ndarray, list[np.ndarray], list[str]]:
    """Return frame times, per-frame state vectors and mode labels (at real-time speed).

    States are interpolated linearly through every collocation point of the phase holding t.
    """
    t0, t1 = solution.phases[0].t[0], solution.phases[-1].t[-1]
    n = int(np.floor((t1 - t0) * fps + 1e-9)) + 1
    times = t0 + np.arange(n) / fps
    if times[-1] < t1 - 1e-9:  # always show the final state
        times = np.append(times, t1)
    states, modes = [], []
    for t in times:
        ph = next((p for p in solution.phases if p.t[0] <= t <= p.t[-1]), solution.phases[-1])
        pt, PX = _points(ph, solution.state_names)
        states.append(np.array([np.interp(t, pt, row) for row in PX]))
        if ph.modes:
            k = int(np.clip(np.searchsorted(ph.t, t), 0, len(ph.t) - 1))
            modes.append(ph.modes[k])
        else:
            modes.append(ph.mode)
    return times, states, modes


def animate_solution(solution, path: str | Path, fps: float = 25.0) -> Path | None:
    """Write ``animation.gif`` of the motion at real-time speed; None without a drawing.

    Each frame draws the ground, the links (legs) and the bodies, over the faint full paths,
    with the time and the current mode written in the corner.
    """
    from PIL import Image

    drawing = _drawing(solution)
    if drawing is None or not drawing.bodies:
        return None
    path = Path(path)
    times, states, modes = sample_frames(solution, fps)
    paths = body_paths(solution, drawing)
    xs = np.concatenate([paths[b.name][0] for b in drawing.bodies])
    zs = np.concatenate([paths[b.name][1] for b in drawing.bodies])
    pad = 0.2 + max(b.radius for b in drawing.bodies)
    ground = drawing.ground if drawing.ground is not None else zs.min()
    xlim = (xs.min() - pad, xs.max() + pad)
    zlim = (min(zs.min(), ground) - pad, zs.max() + 1.6 * pad)  # room for the label
    aspect = (zlim[1] - zlim[0]) / (xlim[1] - xlim[0])
    width = float(np.clip(6.0 / aspect, 4.0, 8.0))  # at most 8 × 6 inches, no empty margins
    height = float(np.clip(width * aspect, 2.2, 6.0))
    fig, ax = plt.subplots(figsize=(width, height), dpi=80)
    ax.set_xlim(*xlim)
    ax.set_ylim(*zlim)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    if drawing.ground is not None:
        ax.axhspan(zlim[0] - 1.0, drawing.ground, color="0.85", lw=0)
        ax.axhline(drawing.ground, color="0.3", lw=2)
    for b in drawing.bodies:
        ax.plot(*paths[b.name], color=b.color, lw=0.8, alpha=0.3)
    for _, (cx, cz) in contact_points(solution, drawing).items():
        ax.plot(cx, cz, "v", color="k", ms=4, alpha=0.5)
    links = [ax.plot([], [], color="0.2", lw=3, solid_capstyle="round")[0] for _ in drawing.links]
    discs = [ax.plot([], [], "o", ms=6 + 60 * b.radius, color=b.color, zorder=5)[0]
             for b in drawing.bodies]
    label = ax.text(0.02, 0.95, "", transform=ax.transAxes, va="top", family="monospace")
    fig.tight_layout()

    # the static picture is drawn once; each frame restores it and draws the moving artists
    # (blitting), then the frames go to Pillow with one shared palette
    for a in (*links, *discs, label):
        a.set_animated(True)
    fig.canvas.draw()
    background = fig.canvas.copy_from_bbox(fig.bbox)
    frames = []
    palette = None
    for k, s in enumerate(states):
        fig.canvas.restore_region(background)
        pos = {n: (float(x[0]), float(z[0]))
               for n, (x, z) in drawing.positions(solution.state_names, s[:, None]).items()}
        for d, b in zip(discs, drawing.bodies):
            d.set_data([pos[b.name][0]], [pos[b.name][1]])
        for line, (a, b) in zip(links, drawing.links):
            line.set_data([pos[a][0], pos[b][0]], [pos[a][1], pos[b][1]])
        label.set_text(f"t = {times[k]:5.2f} s   mode: {modes[k]}")
        for a in (*links, *discs, label):
            ax.draw_artist(a)
        rgb = Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
        if palette is None:
            palette = rgb.quantize(colors=128, method=Image.Quantize.MEDIANCUT)
        frames.append(rgb.quantize(palette=palette, dither=Image.Dither.NONE))
    plt.close(fig)
    buf = _io.BytesIO()
    frames[0].save(buf, format="GIF", save_all=True, append_images=frames[1:],
                   duration=int(round(1000.0 / fps)), loop=0)
    return files.write_bytes(path, buf.getvalue())
