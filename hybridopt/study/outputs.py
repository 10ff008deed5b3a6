"""A sweep's tables and picture: one row per point (``sweep.csv``, ``sweep.json``) and ``sweep.png``.

A row holds the varied values, status, success, objective, iterations, build/solve seconds, the
largest residuals, the verification verdict, total and free phase durations, the multi-start
record, any ``--plot`` field, and the point's directory. ``--plot FIELD`` names a row column or
a path into the point's ``summary.json`` (``phases[2].duration``, ``verification.max_deviation``).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from hybridopt.output.files import write_csv, write_figure, write_json
from hybridopt.study.grid import Axis, Point
from hybridopt.study.overrides import FieldPath

RESIDUALS = ("max_defect", "max_guard_violation", "max_path_violation", "max_jump_violation",
             "max_boundary_violation", "max_complementarity")
MULTISTART = ("starts", "converged_starts", "objective_min", "objective_max", "objective_spread",
              "iterations_total")


def lookup(summary: dict[str, Any], path: FieldPath) -> Any:
    """Return the value at ``path`` in a summary, or None."""
    node: Any = summary
    for key in path:
        if isinstance(key, int) and isinstance(node, list) and key < len(node):
            node = node[key]
        elif isinstance(key, str) and isinstance(node, dict) and key in node:
            node = node[key]
        else:
            return None
    return node


def _verdict(summary: dict[str, Any]) -> str:
    v = summary.get("verification")
    if isinstance(v, dict) and "ok" in v:
        return "ok" if v["ok"] else "failed"
    return ""


def row_of(point: Point, axes: list[Axis], summary: dict[str, Any], directory: str,
           free_phases: list[int], fields: list[tuple[str, FieldPath]]) -> dict[str, Any]:
    """Return the sweep row of one solved (or failed) point."""
    row: dict[str, Any] = {"index": point.index, **point.label(axes)}
    row["status"] = summary.get("status", "")
    row["success"] = bool(summary.get("success"))
    for key in ("objective", "iterations", "build_seconds", "solve_seconds"):
        row[key] = summary.get(key)
    residuals = summary.get("residuals") or {}
    for key in RESIDUALS:
        if key in residuals or key != "max_complementarity":
            row[key] = residuals.get(key)
    row["verification"] = _verdict(summary)
    row["total_duration"] = summary.get("total_duration")
    for k in free_phases:
        row[f"phases[{k}].duration"] = lookup(summary, ("phases", k, "duration"))
    ms = summary.get("multistart")
    if isinstance(ms, dict):
        for key in MULTISTART:
            row[key] = ms.get("converged" if key == "converged_starts" else key)
    for name, path in fields:
        if name not in row:
            row[name] = lookup(summary, path)
    row["dir"] = directory
    return row


def columns(rows: list[dict[str, Any]]) -> list[str]:
    """Return the union of the rows' keys, in first-seen order, ``dir`` last."""
    out: dict[str, None] = {}
    for r in rows:
        out.update(dict.fromkeys(r))
    names = [n for n in out if n != "dir"]
    return names + ["dir"] if "dir" in out else names


def _cell(v: Any) -> Any:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    return v


def write_tables(out: Path, rows: list[dict[str, Any]], meta: dict[str, Any]) -> list[Path]:
    """Write ``sweep.csv`` (rows by point index) and ``sweep.json`` atomically."""
    rows = sorted(rows, key=lambda r: r["index"])
    header = columns(rows) if rows else ["index", *meta.get("axes", []), "status", "success", "dir"]
    csv_path = write_csv(out / "sweep.csv", header, [[_cell(r.get(h)) for h in header] for r in rows])
    json_path = write_json(out / "sweep.json", {**meta, "rows": rows})
    return [csv_path, json_path]


def _numeric(values: tuple[Any, ...]) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def _number(v: Any) -> float:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan


def plot_sweep(path: Path, rows: list[dict[str, Any]], axes: list[Axis], fields: list[str]) -> Path:
    """Draw each field against the varied value (one axis), as a heat map (two) or by point."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    by_index = {r["index"]: r for r in rows}
    dims = [len(a.values) for a in axes]
    n = len(fields)
    fig, panels = plt.subplots(1, n, figsize=(5.2 * n, 4.0), squeeze=False)
    for ax, name in zip(panels[0], fields):
        if len(axes) == 2:
            grid = np.full(dims, np.nan)
            for i in range(dims[0]):
                for j in range(dims[1]):
                    r = by_index.get(i * dims[1] + j)
                    if r is not None and r.get("success"):
                        grid[i, j] = _number(r.get(name))
            img = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
            fig.colorbar(img, ax=ax, label=name)
            ax.set_yticks(range(dims[0]), [f"{v:g}" if _numeric((v,)) else str(v) for v in axes[0].values])
            ax.set_xticks(range(dims[1]), [f"{v:g}" if _numeric((v,)) else str(v) for v in axes[1].values])
            ax.set_ylabel(axes[0].name)
            ax.set_xlabel(axes[1].name)
            for i in range(dims[0]):
                for j in range(dims[1]):
                    r = by_index.get(i * dims[1] + j)
                    if r is not None and not r.get("success"):
                        ax.plot(j, i, "rx", ms=10)
        else:
            one = len(axes) == 1 and _numeric(axes[0].values)
            ordered = sorted(rows, key=lambda r: r["index"])
            xs = [r[axes[0].name] if one else r["index"] for r in ordered]
            ok = [(x, _number(r.get(name))) for x, r in zip(xs, ordered) if r.get("success")]
            bad = [(x, _number(r.get(name))) for x, r in zip(xs, ordered) if not r.get("success")]
            if ok:
                ax.plot(*zip(*ok), "o-", label="converged")
            if bad:
                ax.plot(*zip(*bad), "rx", ms=9, label="failed")
            ax.set_xlabel(axes[0].name if one else "point")
            if len(axes) == 1 and not one:
                ax.set_xticks(range(dims[0]), [str(v) for v in axes[0].values])
            ax.set_ylabel(name)
            ax.grid(alpha=0.3)
            if bad:
                ax.legend()
        ax.set_title(name)
    fig.tight_layout()
    return write_figure(path, fig, dpi=110)
