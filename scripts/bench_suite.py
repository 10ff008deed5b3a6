"""Benchmark: Ipopt settings on a catalogue of problems, as a Dolan–Moré performance profile.

The catalogue: every shipped config (configs/*.yaml), the known-answer problem files of the
tests (tests/data/*.yaml: brachistochrone, Bryson–Denham, hyper-sensitive, LQ decay, block
move, bounces, acrobot) and configs/hopper.yaml at 10, 40 and 80 knots a phase. Each problem is
transcribed once and solved from its own start point under each candidate setting (the
problem file's own ``solver:`` entries applied on top, as hybridopt does); a solve that does
not converge, or converges to an objective more than 1e-6 (relative) above the best found,
counts as a failure. For a metric t (iterations, wall time of the Ipopt solve) the profile of
setting s is ρ_s(τ) = |{p : t_ps ≤ τ min_s' t_ps'}| / |P|; the winner has the largest area
under ρ_s over log2 τ ∈ [0, 4] on iterations (wall time is drawn alongside; under load it is noisy)
among the *eligible* settings: those that give every problem of tests/data/recorded_optima.json
its recorded objective within 1e-6 relative (a default may not move a shipped optimum).

    python scripts/bench_suite.py [--plot docs/perf_profile.png] [--only NAME,...]
                                  [--settings NAME,...] [--repeat N]

``--settings`` runs only those candidates; ``--repeat N`` solves each problem N times under each
setting, the settings interleaved, and takes the least wall time (iterations are the first
solve's; a solve is deterministic). The time profile's area is printed beside the iterations'.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

import hybridopt
from hybridopt.solve.guess import initial_point

ROOT = Path(__file__).resolve().parent.parent
RECORDED = json.loads((ROOT / "tests" / "data" / "recorded_optima.json").read_text())

#: the candidates: name -> Ipopt options on top of hybridopt's DEFAULT_IPOPT
SETTINGS: dict[str, dict] = {
    "default": {},
    "adaptive": {"mu_strategy": "adaptive"},
    "mu_init=1e-2": {"mu_init": 1e-2},
    "scaling=none": {"nlp_scaling_method": "none"},
    "bound_push=1e-4": {"bound_push": 1e-4, "bound_frac": 1e-4},
    "adaptive+mu_init=1e-2": {"mu_strategy": "adaptive", "mu_init": 1e-2},
    "amd": {"mumps_pivot_order": 0},  # MUMPS' ordering: fewer fill-ins on banded KKT systems
}


def catalogue(tmp: Path) -> list[Path]:
    files = sorted((ROOT / "configs").glob("*.yaml")) + sorted((ROOT / "tests" / "data").glob("*.yaml"))
    data = yaml.safe_load((ROOT / "configs" / "hopper.yaml").read_text())
    data.pop("output", None)
    for k in (10, 40, 80):
        data["transcription"]["knots"] = k
        path = tmp / f"hopper_k{k}.yaml"
        path.write_text(yaml.safe_dump(data))
        files.append(path)
    return files


def run(path: Path, out: str, names: list[str], repeat: int = 1) -> dict[str, dict]:
    problem = hybridopt.load(path, out=out)
    tr = problem.transcribe()
    w0 = initial_point(problem, tr)
    base = dict(problem.solver or {})
    res: dict[str, dict] = {}
    for _ in range(repeat):
        for name in names:
            t0 = time.perf_counter()
            o = problem.strategy().run(tr, w0, {**SETTINGS[name], **base}, verbose=False)
            seconds = time.perf_counter() - t0
            if name in res:
                res[name]["time"] = min(res[name]["time"], seconds)
            else:
                res[name] = {"iterations": o.iterations, "time": seconds,
                             "objective": o.objective, "success": bool(o.success)}
    best = min((r["objective"] for r in res.values() if r["success"]), default=math.inf)
    for r in res.values():
        r["ok"] = r["success"] and r["objective"] <= best + 1e-6 * max(1.0, abs(best))
    return res


def profile(table: dict[str, dict[str, dict]], metric: str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    names = list(next(iter(table.values())))
    T = np.array([[r[n][metric] if r[n]["ok"] else np.inf for n in names] for r in table.values()], float)
    T = np.maximum(T, 1e-9 if metric == "time" else 1.0)  # 0 iterations (start optimal) count as 1
    ratio = T / T.min(axis=1, keepdims=True)
    taus = 2.0 ** np.linspace(0, 4, 161)
    return taus, {n: np.array([(ratio[:, j] <= t).mean() for t in taus]) for j, n in enumerate(names)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plot", default=str(ROOT / "docs" / "perf_profile.png"))
    ap.add_argument("--only", default="")
    ap.add_argument("--settings", default="", help="only these candidates, comma-separated")
    ap.add_argument("--repeat", type=int, default=1, help="solves a setting and problem (least time kept)")
    args = ap.parse_args()
    names = [n for n in args.settings.split(",") if n] or list(SETTINGS)
    unknown = [n for n in names if n not in SETTINGS]
    if unknown:
        ap.error(f"unknown setting(s) {', '.join(unknown)}; the candidates are: {', '.join(SETTINGS)}")
    tmp = Path(tempfile.mkdtemp(prefix="bench_suite_"))
    files = catalogue(tmp)
    if args.only:
        files = [f for f in files if f.stem in args.only.split(",")]
    print(f"# load average {os.getloadavg()[0]:.1f}; {len(files)} problems x {len(names)} settings"
          + (f", least time of {args.repeat}" if args.repeat > 1 else ""))
    print(f"{'problem (! = failed or worse optimum)':28s} " + " ".join(f"{n[:14]:>14s}" for n in names))
    table = {}
    eligible = dict.fromkeys(names, True)
    for f in files:
        key = str(f.relative_to(ROOT)) if f.is_relative_to(ROOT) else f.stem
        table[key] = run(f, str(tmp / "out"), names, args.repeat)
        print(f"{key[-28:]:28s} " + " ".join(
            f"{r['iterations']:5d}{'' if r['ok'] else '!'}{r['time']:7.2f}s" .rjust(14)
            for r in table[key].values()), flush=True)
        if key in RECORDED:
            want = RECORDED[key]["objective"]
            for n, r in table[key].items():
                if not (r["success"] and abs(r["objective"] - want) <= 1e-6 * max(1.0, abs(want))):
                    eligible[n] = False
    areas: dict[str, float] = {}
    time_areas: dict[str, float] = {}
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, metric in zip(axes, ("iterations", "time")):
        taus, rho = profile(table, metric)
        for n, r in rho.items():
            ax.step(np.log2(taus), r, where="post", label=n)
            (areas if metric == "iterations" else time_areas)[n] = float(np.trapezoid(r, np.log2(taus)) / 4.0)
        ax.set_xlabel("log2 τ (within a factor τ of the best)")
        ax.set_ylabel("fraction of problems")
        ax.set_title(f"{metric} ({len(table)} problems)")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(args.plot, dpi=110)
    print("# profile area on iterations (1 = best on every problem), and on time:")
    for n, a in sorted(areas.items(), key=lambda kv: -kv[1]):
        solved = sum(r[n]["ok"] for r in table.values())
        note = "" if eligible[n] else "  (not eligible: moves a recorded optimum)"
        print(f"#   {n:24s} {a:.3f}  time {time_areas[n]:.3f}  solved {solved}/{len(table)}{note}")
    winner = max((n for n in areas if eligible[n]), key=lambda n: areas[n], default=None)
    print(f"# winner among eligible settings: {winner} {SETTINGS.get(winner)}")
    fastest = max((n for n in time_areas if eligible[n]), key=lambda n: time_areas[n], default=None)
    print(f"# fastest among eligible settings (time area): {fastest} {SETTINGS.get(fastest)}")
    print(f"# wrote {args.plot}")


if __name__ == "__main__":
    main()
