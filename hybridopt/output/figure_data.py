"""What the solution figure shows, as plain data: panels of named series, mode shades, switches,
the x–z paths and contacts — everything but matplotlib.

:func:`solution_figure` reads a :class:`~hybridopt.solve.solution.Solution` (and its model) into a
:class:`SolutionFigure`, which :func:`hybridopt.output.plots.draw_solution` draws; the record is
picklable, so the drawing can happen in another process (:mod:`hybridopt.output.plot_worker`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from hybridopt.output.groups import panels
from hybridopt.transcription.base import label_runs


@dataclass
class SeriesPanel:
    """One panel: a title and its series (name, times, values; NaN breaks a line between phases)."""

    title: str
    series: list[tuple[str, np.ndarray, np.ndarray]]


@dataclass
class SolutionFigure:
    """Everything solution.png draws, without matplotlib."""

    title: str
    colors: dict[str, str]  # mode -> its shade
    spans: list[tuple[float, float, str]]  # shaded time spans (start, end, colour)
    switches: list[float]
    panels: list[SeriesPanel]
    paths: list[tuple[str, np.ndarray, np.ndarray, str]] | None = None  # body, x, z, colour
    contacts: list[tuple[str, list[float], list[float]]] = field(default_factory=list)
    ground: float | None = None


def solution_figure(solution, names: Sequence[str] | None = None) -> SolutionFigure:
    """Return what solution.png shows: one panel per group of states (positions, velocities,
    angles, ...), contact forces and inputs; phases shaded by mode, switches; the x–z paths
    for a model with a drawing (when all names are shown); ``names`` keeps only those."""
    drawing = drawing_of(solution) if names is None else None
    colors = _mode_colors(solution)
    groups = _panels(solution, names)
    status = "converged" if solution.success else f"NOT converged ({solution.summary.get('status')})"
    fig = SolutionFigure(
        title=f"{solution.name}: {status}; modes: " + ", ".join(f"{m}" for m in colors),
        colors=colors, spans=_spans(solution, colors), switches=switch_times(solution),
        panels=[SeriesPanel(p.title, [(n, *_values(solution, n)) for n in p.names]) for p in groups])
    if drawing is not None:
        paths = body_paths(solution, drawing)
        fig.paths = [(b.name, *paths[b.name], b.color or f"C{i}") for i, b in enumerate(drawing.bodies)]
        fig.contacts = [(n, xs, zs) for n, (xs, zs) in contact_points(solution, drawing).items()]
        fig.ground = drawing.ground
    return fig


def _spans(solution, colors: dict[str, str]) -> list[tuple[float, float, str]]:
    """Return the shaded spans: each phase in its mode's colour, or (one label per knot, as
    contact-implicit gives) each run of equal labels."""
    out = []
    for ph in solution.phases:
        if ph.modes:
            out += [(float(ph.t[a]), float(ph.t[min(b + 1, len(ph.t) - 1)]), colors[label])
                    for label, a, b in label_runs(ph.modes)]
        else:
            out.append((float(ph.t[0]), float(ph.t[-1]), colors[ph.mode]))
    return out


_MODE_COLORS = ["#dbe9f6", "#fde3c8", "#dcefd9", "#efd9ef", "#f6f3c8", "#e0e0e0"]


def _mode_colors(solution) -> dict[str, str]:
    modes = []
    for ph in solution.phases:
        for m in (ph.modes or [ph.mode]):
            if m not in modes:
                modes.append(m)
    return {m: _MODE_COLORS[i % len(_MODE_COLORS)] for i, m in enumerate(modes)}


def drawing_of(solution):
    """Return the model's drawing (bodies, links, ground), or None."""
    problem = solution.problem
    return getattr(getattr(problem, "model", None), "drawing", None)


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
