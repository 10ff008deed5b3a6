"""``report.html``: one self-contained page of a result — summary, verification, phases, plots.

The page carries plotly.js inline (no network access is needed to open it) and one Plotly
figure per view: the time series by state group with the phases shaded by mode and the
switches marked, the contact forces, the x–z view with a time slider and a play button (models
with a drawing), and for a sweep directory the objective over the varied values of ``sweep.csv``.
Tables are plain HTML: the summary (status, objective, iterations, residuals, the verification
verdict), the verification's details, periodic offsets, the phases and any further records.

Plotly rather than Bokeh: Plotly's figures carry their own animation frames, slider and play
button as data, so the x–z view needs no hand-written JavaScript (Bokeh animates through
CustomJS callbacks or a server), and one inline copy of plotly.js serves every figure.
"""

from __future__ import annotations

import html
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from hybridopt.errors import ResultError
from hybridopt.output import files
from hybridopt.output.figure_data import body_paths, contact_points, sample_frames, switch_times
from hybridopt.output.groups import Panel, panels

_BAND = ["rgba(31,119,180,0.13)", "rgba(255,127,14,0.15)", "rgba(44,160,44,0.15)",
         "rgba(148,103,189,0.15)", "rgba(188,189,34,0.15)", "rgba(127,127,127,0.15)"]
_MAX_FRAMES = 150
_CONFIG = {"displaylogo": False, "responsive": True}

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:0;color:#222}
header{background:#20344f;color:#fff;padding:14px 24px}
header h1{margin:0;font-size:22px} header p{margin:4px 0 0;opacity:.85}
nav{padding:8px 24px;background:#eef2f7;position:sticky;top:0;z-index:10}
nav a{margin-right:16px;color:#20344f;text-decoration:none;font-weight:600}
main{padding:8px 24px 40px} section{margin-top:22px}
h2{font-size:18px;border-bottom:1px solid #ccd;padding-bottom:4px}
table{border-collapse:collapse;font-size:13px;margin:6px 0}
td,th{border:1px solid #d5d9e0;padding:3px 8px;text-align:left;vertical-align:top}
th{background:#f3f5f8} td.num{text-align:right;font-family:ui-monospace,Menlo,monospace}
.ok{color:#17702d;font-weight:700} .bad{color:#b3261e;font-weight:700}
.figure{width:100%;min-height:320px}
"""


def _fmt(v: Any) -> str:
    if isinstance(v, bool) or v is None:
        return {True: "yes", False: "no", None: "—"}[v]
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if not math.isfinite(v):
            return str(v)
        return f"{v:.3e}" if v != 0 and (abs(v) < 1e-3 or abs(v) >= 1e5) else f"{v:.6g}"
    return str(v)


def _cell(v: Any) -> str:
    cls = ' class="num"' if isinstance(v, (int, float, np.number)) and not isinstance(v, bool) else ""
    return f"<td{cls}>{html.escape(_fmt(v))}</td>"


def _value_html(v: Any) -> str:
    """Return any JSON value as HTML: dicts as key/value tables, lists of dicts as tables."""
    if isinstance(v, dict):
        if not v:
            return "—"
        return "<table>" + "".join(f"<tr><th>{html.escape(str(k))}</th><td>{_value_html(x)}</td></tr>"
                                   for k, x in v.items()) + "</table>"
    if isinstance(v, list):
        if v and all(isinstance(x, dict) for x in v):
            return _table(v)
        return html.escape(", ".join(_fmt(x) for x in v)) if v else "—"
    return html.escape(_fmt(v))


def _table(rows: list[dict[str, Any]]) -> str:
    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k not in cols]
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = "".join("<tr>" + "".join(_cell(r.get(c)) if not isinstance(r.get(c), (dict, list))
                                    else f"<td>{_value_html(r.get(c))}</td>" for c in cols) + "</tr>"
                   for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _rows_table(rows: list[tuple[str, Any]], raw: set[str] = frozenset()) -> str:
    return "<table>" + "".join(
        f"<tr><th>{html.escape(k)}</th>" + (f"<td>{v}</td>" if k in raw else _cell(v)) + "</tr>"
        for k, v in rows) + "</table>"


def _verdict(summary: dict[str, Any]) -> str:
    v = summary.get("verification")
    if not isinstance(v, dict) or "ok" not in v:
        return "not verified"
    return (f'<span class="{"ok" if v["ok"] else "bad"}">{"passed" if v["ok"] else "FAILED"}</span>: '
            + html.escape(str(v.get("message", ""))))


def summary_rows(summary: dict[str, Any]) -> list[tuple[str, Any]]:
    """Return the summary table's rows: status, objective, iterations, timings, residuals, verdict."""
    rows: list[tuple[str, Any]] = [
        ("status", summary.get("status")), ("converged", summary.get("success")),
        ("method", summary.get("method")), ("scheme", summary.get("scheme")),
        ("objective", summary.get("objective")), ("iterations", summary.get("iterations")),
        ("build seconds", summary.get("build_seconds")), ("solve seconds", summary.get("solve_seconds")),
        ("variables", summary.get("variables")), ("constraints", summary.get("constraints")),
        ("total duration [s]", summary.get("total_duration")),
    ]
    rows = [(k, v) for k, v in rows if v is not None]
    rows += [(k.replace("_", " "), v) for k, v in (summary.get("residuals") or {}).items()]
    rows.append(("verification", _verdict(summary)))
    return rows


# -- figures ---------------------------------------------------------------------------------
def _mode_runs(solution) -> list[tuple[float, float, str]]:
    """Return (t0, t1, mode) for each run of one mode, phase by phase (knot labels if any)."""
    runs = []
    for ph in solution.phases:
        if ph.modes:
            start = 0
            for k in range(1, len(ph.t) + 1):
                if k == len(ph.t) or ph.modes[k] != ph.modes[start]:
                    runs.append((float(ph.t[start]), float(ph.t[min(k, len(ph.t) - 1)]), ph.modes[start]))
                    start = k
        else:
            runs.append((float(ph.t[0]), float(ph.t[-1]), ph.mode))
    return runs


def _bands(fig, solution, rows: int) -> None:
    runs = _mode_runs(solution)
    colors: dict[str, str] = {}
    for t0, t1, mode in runs:
        color = colors.setdefault(mode, _BAND[len(colors) % len(_BAND)])
        for r in range(1, rows + 1):
            fig.add_vrect(x0=t0, x1=t1, fillcolor=color, line_width=0, layer="below", row=r, col=1)
        fig.add_annotation(x=(t0 + t1) / 2, y=1.0, yref="y domain", yanchor="top", row=1, col=1,
                           text=html.escape(mode), showarrow=False, font={"size": 10, "color": "#555"})
    for ts in switch_times(solution):
        for r in range(1, rows + 1):
            fig.add_vline(x=ts, line={"color": "#666", "width": 1, "dash": "dash"}, row=r, col=1)


def _series(solution, name: str) -> tuple[list[float | None], list[float | None]]:
    """Return a name's knot values over all phases, a gap (None) between phases."""
    t: list[float | None] = []
    y: list[float | None] = []
    for p in solution.phases:
        src = p.states if name in p.states else p.inputs if name in p.inputs else p.extra
        if name not in src:
            continue
        t += [float(v) for v in p.t] + [None]
        y += [float(v) if math.isfinite(v) else None for v in src[name]] + [None]
    return t, y


def time_series_figure(solution, groups: list[Panel], title: str):
    """Return one Plotly figure: a row per panel sharing t, phases shaded, switches dashed."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    fig = make_subplots(rows=len(groups), cols=1, shared_xaxes=True, vertical_spacing=0.06,
                        subplot_titles=[p.title for p in groups])
    palette = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
               "#7f7f7f", "#bcbd22", "#17becf"]
    held = solution.summary.get("method") == "contact-implicit"  # inputs and forces act over a step
    for r, panel in enumerate(groups, start=1):
        shape = "hv" if held and panel.kind != "states" else "linear"
        for j, n in enumerate(panel.names):
            t, y = _series(solution, n)
            fig.add_trace(go.Scatter(x=t, y=y, mode="lines", name=n, legendgroup=panel.title,
                                     legendgrouptitle_text=panel.title if j == 0 else None,
                                     line={"color": palette[j % len(palette)], "width": 1.6, "shape": shape}),
                          row=r, col=1)
    _bands(fig, solution, len(groups))
    fig.update_xaxes(title_text="t [s]", row=len(groups), col=1)
    fig.update_layout(title=title, height=230 * len(groups) + 120, margin={"t": 80, "l": 60, "r": 20},
                      legend={"groupclick": "toggleitem"}, template="plotly_white")
    return fig


def xz_figure(solution, drawing):
    """Return the x–z view: faint paths, ground, bodies and links moved by a slider / play button."""
    import plotly.graph_objects as go

    t_end = solution.t_final - solution.phases[0].t0
    fps = min(25.0, _MAX_FRAMES / max(t_end, 1e-9))
    times, states, modes = sample_frames(solution, fps)
    paths = body_paths(solution, drawing)  # drawing points may be expressions of the states
    fig = go.Figure()
    xs = np.concatenate([paths[b.name][0] for b in drawing.bodies])
    zs = np.concatenate([paths[b.name][1] for b in drawing.bodies])
    pad = 0.2 + max(b.radius for b in drawing.bodies)
    if drawing.ground is not None:
        fig.add_trace(go.Scatter(x=[xs.min() - pad, xs.max() + pad], y=[drawing.ground] * 2, mode="lines",
                                 name="ground", line={"color": "#444", "width": 3}))
    for b in drawing.bodies:
        fig.add_trace(go.Scatter(x=paths[b.name][0].tolist(), y=paths[b.name][1].tolist(),
                                 mode="lines", name=f"{b.name} path", opacity=0.45, line={"width": 1.2}))
    for name, (cx, cz) in contact_points(solution, drawing).items():
        fig.add_trace(go.Scatter(x=cx, y=cz, mode="markers", name=f"{name} contact",
                                 marker={"symbol": "triangle-down", "color": "black", "size": 8}))
    moving = len(fig.data)

    def frame_traces(s: np.ndarray, t: float, mode: str) -> list:
        out = []
        pos = {n: (float(x[0]), float(z[0]))
               for n, (x, z) in drawing.positions(solution.state_names, s[:, None]).items()}
        for a, b in drawing.links:
            out.append(go.Scatter(x=[pos[a][0], pos[b][0]], y=[pos[a][1], pos[b][1]], mode="lines",
                                  line={"color": "#333", "width": 4}, name=f"{a}–{b}", showlegend=False))
        bodies = drawing.bodies
        out.append(go.Scatter(x=[pos[b.name][0] for b in bodies], y=[pos[b.name][1] for b in bodies],
                              mode="markers+text", text=[b.name for b in bodies], textposition="top center",
                              marker={"size": [10 + 100 * b.radius for b in bodies], "color": "#d62728"},
                              name="bodies", showlegend=False))
        out.append(go.Scatter(x=[xs.min() - pad * 0.5], y=[zs.max() + pad], mode="text",
                              text=[f"t = {t:.2f} s  mode: {mode}"], textposition="middle right",
                              showlegend=False, name="clock"))
        return out

    for tr in frame_traces(states[0], times[0], modes[0]):
        fig.add_trace(tr)
    ids = list(range(moving, len(fig.data)))
    frames = [go.Frame(data=frame_traces(s, t, m), traces=ids, name=f"{t:.3f}")
              for s, t, m in zip(states, times, modes)]
    fig.frames = frames
    delay = int(round(1000.0 / fps))
    label_every = max(1, len(times) // 10)
    fig.update_layout(
        title="x–z view", template="plotly_white", height=520,
        xaxis={"title": "x [m]", "range": [xs.min() - pad, xs.max() + pad]},
        yaxis={"title": "z [m]", "scaleanchor": "x", "scaleratio": 1,
               "range": [min(zs.min(), drawing.ground if drawing.ground is not None else zs.min()) - pad,
                         zs.max() + 1.8 * pad]},
        updatemenus=[{"type": "buttons", "direction": "left", "x": 0.0, "y": -0.12, "xanchor": "left",
                      "buttons": [
                          {"label": "▶ play", "method": "animate",
                           "args": [None, {"frame": {"duration": delay, "redraw": False},
                                           "transition": {"duration": 0}, "fromcurrent": True}]},
                          {"label": "❚❚ pause", "method": "animate",
                           "args": [[None], {"frame": {"duration": 0, "redraw": False},
                                             "mode": "immediate"}]}]}],
        sliders=[{"x": 0.18, "len": 0.82, "y": -0.08, "currentvalue": {"prefix": "t = ", "suffix": " s"},
                  "steps": [{"label": f"{t:.2f}" if k % label_every == 0 else "", "method": "animate",
                             "args": [[f"{t:.3f}"], {"mode": "immediate",
                                                      "frame": {"duration": 0, "redraw": False},
                                                      "transition": {"duration": 0}}]}
                            for k, t in enumerate(times)]}])
    return fig


# -- sweeps ----------------------------------------------------------------------------------
_SWEEP_RESULTS = {"status", "success", "objective", "iterations", "seconds", "verification", "dir",
                  "out", "output", "output_dir", "point", "index", "message", "error"}


def read_sweep(path: Path) -> tuple[list[str], list[dict[str, Any]]]:
    """Return sweep.csv's header and rows (numbers where a cell parses as one)."""
    import csv

    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        header = list(reader.fieldnames or [])
        rows = []
        for r in reader:
            row: dict[str, Any] = {}
            for k, v in r.items():
                try:
                    row[k] = float(v) if v not in ("", None) and v.lower() not in ("true", "false") else v
                except ValueError:
                    row[k] = v
            rows.append(row)
    if not header:
        raise ResultError(f"{path}: empty CSV file")
    return header, rows


def varied_columns(header: list[str]) -> list[str]:
    """Return the sweep's varied columns: those before ``status`` (else all that are not results)."""
    if "status" in header:
        return header[:header.index("status")]
    return [h for h in header if h not in _SWEEP_RESULTS and not h.startswith("max_")]


def sweep_figure(header: list[str], rows: list[dict[str, Any]]):
    """Return the objective over the varied values: a line for one, coloured points for two or more."""
    import plotly.graph_objects as go

    varied = [c for c in varied_columns(header) if all(isinstance(r.get(c), float) for r in rows)]
    ok = [str(r.get("success", "")).lower() in ("true", "1", "1.0", "yes") for r in rows]
    obj = [r.get("objective") if isinstance(r.get("objective"), float) else None for r in rows]
    text = [f"{r.get('status', '')}" for r in rows]
    fig = go.Figure()
    if len(varied) == 1:
        c = varied[0]
        order = sorted(range(len(rows)), key=lambda i: rows[i][c])
        fig.add_trace(go.Scatter(x=[rows[i][c] for i in order], y=[obj[i] for i in order],
                                 mode="lines+markers", name="objective", text=[text[i] for i in order],
                                 marker={"color": ["#2ca02c" if ok[i] else "#d62728" for i in order],
                                         "size": 9}))
        fig.update_layout(xaxis_title=c, yaxis_title="objective")
    elif len(varied) >= 2:
        a, b = varied[:2]
        fig.add_trace(go.Scatter(x=[r[a] for r in rows], y=[r[b] for r in rows], mode="markers", text=text,
                                 name="points", marker={"color": obj, "colorscale": "Viridis", "size": 14,
                                                        "showscale": True, "colorbar": {"title": "objective"},
                                                        "symbol": ["circle" if k else "x" for k in ok]}))
        fig.update_layout(xaxis_title=a, yaxis_title=b)
    else:
        fig.add_trace(go.Scatter(x=list(range(len(rows))), y=obj, mode="lines+markers", name="objective"))
        fig.update_layout(xaxis_title="point", yaxis_title="objective")
    fig.update_layout(title="sweep: objective over the varied values (green/circle converged)",
                      template="plotly_white", height=460)
    return fig


def _sweep_table(directory: Path, header: list[str], rows: list[dict[str, Any]]) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in header) + "<th>report</th>"
    body = []
    for r in rows:
        link = "—"
        for key in ("dir", "output_dir", "out", "output"):  # the point's output directory
            value = r.get(key)
            if isinstance(value, str) and value:
                hit = next((c for c in (Path(value) / "report.html", directory / value / "report.html")
                            if c.is_file()), None)
                if hit is not None:
                    href = os.path.relpath(hit.resolve(), directory.resolve())
                    link = f'<a href="{html.escape(href)}">open</a>'
                break
        body.append("<tr>" + "".join(_cell(r.get(c)) for c in header) + f"<td>{link}</td></tr>")
    return f"<table><tr>{head}</tr>{''.join(body)}</table>"


# -- the page ----------------------------------------------------------------------------------
def _figure_div(fig, div_id: str) -> str:
    import plotly.io as pio

    return pio.to_html(fig, full_html=False, include_plotlyjs=False, div_id=div_id, config=_CONFIG,
                       auto_play=False, default_width="100%")


def _phase_rows(solution) -> list[dict[str, Any]]:
    schedule = solution.summary.get("contact_schedule")
    if solution.summary.get("method") == "contact-implicit" and isinstance(schedule, list) and schedule:
        return [dict(r) for r in schedule if isinstance(r, dict)]
    phases = solution.summary.get("phases")
    if isinstance(phases, list) and phases and all(isinstance(p, dict) for p in phases):
        out = []
        for p in phases:
            t0, d = p.get("t0"), p.get("duration")
            t1 = t0 + d if isinstance(t0, (int, float)) and isinstance(d, (int, float)) else None
            row = {"phase": p.get("phase"), "mode": p.get("mode"), "t0": t0, "t1": t1, "duration": d,
                   "knots (intervals)": p.get("knots")}
            out.append({**row, **{k: v for k, v in p.items() if k not in row and k != "knots"}})
        return out
    return [{"phase": p.index, "mode": p.mode, "t0": p.t0, "t1": float(p.t[-1]), "duration": p.duration,
             "knots (intervals)": len(p.t) - 1} for p in solution.phases]


_SHOWN = {"problem", "method", "scheme", "status", "success", "objective", "iterations", "build_seconds",
          "solve_seconds", "variables", "constraints", "phases", "total_duration", "residuals", "source",
          "verification", "periodic_offsets"}


def render(solution=None, sweep: tuple[Path, list[str], list[dict[str, Any]]] | None = None,
           title: str = "") -> str:
    """Return the report page's HTML for a solution, a sweep, or both."""
    from plotly.offline import get_plotlyjs

    sections: list[tuple[str, str, str]] = []  # (anchor, heading, body)
    subtitle = ""
    if solution is not None:
        s = solution.summary
        subtitle = (f"{'converged' if solution.success else 'NOT converged'} · "
                    f"{html.escape(str(s.get('source', '')))}")
        sections.append(("summary", "Summary", _rows_table(summary_rows(s), raw={"verification"})))
        v = s.get("verification")
        if isinstance(v, dict):
            sections.append(("verification", "Verification (replay in the simulator)",
                             f"<p>{_verdict(s)}</p><details><summary>every figure of the replay</summary>"
                             f"{_value_html(v)}</details>"))
        if s.get("periodic_offsets"):
            sections.append(("periodic", "Periodic offsets", _value_html(s["periodic_offsets"])))
        sections.append(("phases", "Phases", _table(_phase_rows(solution))))
        model = getattr(solution.problem, "model", None)
        groups = panels(solution.state_names, solution.input_names, solution.extra_names(), model)
        series = [p for p in groups if p.kind != "forces"]
        forces = [p for p in groups if p.kind == "forces"]
        if series:
            sections.append(("series", "Time series",
                             _figure_div(time_series_figure(solution, series, "states and inputs"),
                                         "fig-series")))
        if forces:
            sections.append(("forces", "Contact forces",
                             _figure_div(time_series_figure(solution, forces, "contact forces"),
                                         "fig-forces")))
        drawing = getattr(model, "drawing", None)
        if drawing is not None and drawing.bodies:
            sections.append(("xz", "x–z view", _figure_div(xz_figure(solution, drawing), "fig-xz")))
        others = {k: v for k, v in s.items() if k not in _SHOWN}
        if others:
            sections.append(("records", "Further records", _value_html(others)))
    if sweep is not None:
        directory, header, rows = sweep
        sections.append(("sweep", f"Sweep ({len(rows)} points, sweep.csv)",
                         _figure_div(sweep_figure(header, rows), "fig-sweep")
                         + _sweep_table(directory, header, rows)))
    nav = "".join(f'<a href="#{a}">{html.escape(h.split(" (")[0])}</a>' for a, h, _ in sections)
    body = "".join(f'<section id="{a}"><h2>{html.escape(h)}</h2>{b}</section>' for a, h, b in sections)
    return ("<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{html.escape(title)} — hybridopt report</title><style>{_CSS}</style>"
            f"<script type=\"text/javascript\">{get_plotlyjs()}</script></head><body>"
            f"<header><h1>{html.escape(title)}</h1><p>{subtitle}</p></header><nav>{nav}</nav>"
            f"<main>{body}</main></body></html>")


def write_report(directory: str | Path, solution=None, out: str | Path | None = None) -> Path:
    """Write ``report.html`` for ``solution`` (and ``directory``'s sweep.csv, if it has one).

    Reading a results directory back is ``hybridopt.output.results.report_directory``.
    """
    directory = Path(directory)
    sweep = None
    if (directory / "sweep.csv").is_file():
        header, rows = read_sweep(directory / "sweep.csv")
        sweep = (directory, header, rows)
    title = solution.name if solution is not None else directory.name
    path = Path(out) if out is not None else directory / "report.html"
    return files.write_text(path, render(solution, sweep, title))
