"""Pictures of a solution: grouped time series with phases shaded by mode, the x–z path, an animation."""

from __future__ import annotations

import io as _io
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hybridopt.output import files  # noqa: E402
from hybridopt.output.figure import draw_solution  # noqa: E402
from hybridopt.output.figure_data import (  # noqa: E402
    body_paths,
    contact_points,
    drawing_of,
    sample_frames,
    solution_figure,
)


def plot_solution(solution, path: str | Path, names: Sequence[str] | None = None) -> Path:
    """Write ``solution.png`` atomically: the figure :func:`solution_figure` describes."""
    return files.write_bytes(path, draw_solution(solution_figure(solution, names)))


def animate_solution(solution, path: str | Path, fps: float = 25.0) -> Path | None:
    """Write ``animation.gif`` of the motion at real-time speed; None without a drawing.

    Each frame draws the ground, the links (legs) and the bodies, over the faint full paths,
    with the time and the current mode written in the corner.
    """
    from PIL import Image

    drawing = drawing_of(solution)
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
