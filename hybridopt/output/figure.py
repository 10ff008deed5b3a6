"""solution.png from its data: the one module the plot worker needs (matplotlib, no CasADi).

:func:`draw_solution` draws a :class:`~hybridopt.output.figure_data.SolutionFigure` and returns
the PNG's bytes; :mod:`hybridopt.output.plots` writes it, or :mod:`hybridopt.output.plot_worker`
draws it in a second process.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

# the figure and its Agg canvas directly: pyplot (its figure manager, the backend machinery)
# is not needed for a PNG, and not loading it shortens the worker's start
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from hybridopt.output import files

if TYPE_CHECKING:
    from hybridopt.output.figure_data import SolutionFigure


def draw_solution(fig_data: SolutionFigure) -> bytes:
    """Return solution.png's bytes: one panel a row, phases shaded, switches dashed, legends
    right of the panels; the x–z paths in a second column when the figure has them."""
    rows, ncols = len(fig_data.panels), 2 if fig_data.paths is not None else 1
    fig = Figure(figsize=(13 if ncols == 2 else 10, 2.4 * rows + 0.8))
    FigureCanvasAgg(fig)
    first = None
    for r, panel in enumerate(fig_data.panels):
        ax = fig.add_subplot(rows, ncols, r * ncols + 1, sharex=first)
        first = first or ax
        for t0, t1, color in fig_data.spans:
            ax.axvspan(t0, t1, color=color, lw=0)
        for ts in fig_data.switches:
            ax.axvline(ts, color="0.35", lw=0.8, ls="--", zorder=1)
        for j, (n, t, v) in enumerate(panel.series):
            ax.plot(t, v, label=n, color=f"C{j % 10}", lw=1.4, zorder=2)
        # placed by matplotlib above the axis' decorations (measuring them costs an eighth of
        # the drawing, but a fixed place collides with a scale label such as 1e-32)
        ax.set_title(panel.title, fontsize=9, loc="left")
        ax.grid(alpha=0.3)
        if r == rows - 1:
            ax.set_xlabel("t [s]")
        else:  # the panels share t: its labels once, under the last
            ax.tick_params(labelbottom=False)
        handles, _ = ax.get_legend_handles_labels()
        if r == 0:  # which shade is which mode, and what the dashed lines are
            handles += [Patch(color=c, label=f"mode {m}") for m, c in fig_data.colors.items()]
            if fig_data.switches:
                handles.append(Line2D([], [], color="0.35", lw=0.8, ls="--", label="switch"))
        ax.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.005, 1.0),
                  borderaxespad=0.0, frameon=False)
    if fig_data.paths is not None:
        _draw_paths(fig.add_subplot(1, 2, 2), fig_data)
    fig.suptitle(fig_data.title, fontsize=10)
    labels = [n for panel in fig_data.panels for n, _, _ in panel.series]
    labels += [f"mode {m}" for m in fig_data.colors]
    # the legend's width: its line handle, then about 0.055 in a character at 7 points
    _fixed_margins(fig, rows, ncols, legend=min(4.0, 0.5 + 0.055 * max(map(len, labels), default=8)))
    return _png(fig)


def _png(fig) -> bytes:
    return files.figure_png(fig, dpi=110)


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


def _draw_paths(ax, fig_data: SolutionFigure) -> None:
    for name, x, z, color in fig_data.paths or []:
        ax.plot(x, z, color=color, lw=1.2, label=f"{name} path")
    for name, xs, zs in fig_data.contacts:
        ax.plot(xs, zs, "v", color="k", ms=5, label=f"{name} contact")
    if fig_data.ground is not None:
        ax.axhline(fig_data.ground, color="0.3", lw=2)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_title("x–z paths", fontsize=10)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
