"""Benchmark: a 16-point sweep on 2 workers against 16 sequential ``hybridopt solve`` processes.

The points (``--problem``): ``hopper``, configs/hopper.yaml over forward distance d (body and
foot end points ``final.xb = final.xf = d``, d from 1.0 to 2.0 m), or ``block``, the min-effort
block move of tests/data/block_move.yaml over distance (``final.x``), each point written out as
usual (solution.csv, collocation.csv, summary.json, solution.png; no animation in either arm).
Arm 1 runs ``hybridopt solve FILE --set PATH=d ...`` once per point, one after another; arm 2 runs
one ``hybridopt sweep FILE --vary PATHS=1:2:16 --workers 2``. Both are timed as whole processes
(start-up and imports included), best of ``--repeat``, and the objectives must agree.

    python scripts/bench_sweep.py [--problem hopper|block] [--points 16] [--workers 2] [--repeat 1]
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
PROBLEMS = {  # name: (file, the fields set to each distance)
    "hopper": (ROOT / "configs" / "hopper.yaml", ["final.xb", "final.xf"]),
    "block": (ROOT / "tests" / "data" / "block_move.yaml", ["final.x"]),
}
COMMON = ["--set", "output.animate=false", "--quiet"]


def hybridopt(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "hybridopt.cli", *args], check=True, stdout=subprocess.DEVNULL)


def sequential(problem: str, values: np.ndarray, out: Path) -> tuple[float, list[float]]:
    file, paths = PROBLEMS[problem]
    t0 = time.perf_counter()
    for i, d in enumerate(values):
        sets = [a for p in paths for a in ("--set", f"{p}={float(d)!r}")]
        hybridopt("solve", str(file), *sets, "--out", str(out / f"solve{i}"), *COMMON)
    seconds = time.perf_counter() - t0
    return seconds, [json.loads((out / f"solve{i}" / "summary.json").read_text())["objective"]
                     for i in range(len(values))]


def sweep(problem: str, n: int, workers: int, out: Path) -> tuple[float, list[float]]:
    file, paths = PROBLEMS[problem]
    t0 = time.perf_counter()
    hybridopt("sweep", str(file), "--vary", f"{','.join(paths)}=1.0:2.0:{n}", "--workers", str(workers),
              "--out", str(out / "sweep"), *COMMON)
    seconds = time.perf_counter() - t0
    with open(out / "sweep" / "sweep.csv", newline="") as fh:
        return seconds, [float(r["objective"]) for r in csv.DictReader(fh)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problem", choices=sorted(PROBLEMS), default="hopper")
    ap.add_argument("--points", type=int, default=16)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    values = np.linspace(1.0, 2.0, args.points)
    seq_times, sweep_times = [], []
    for _ in range(args.repeat):
        with tempfile.TemporaryDirectory() as tmp:
            s_seq, j_seq = sequential(args.problem, values, Path(tmp))
            s_sw, j_sw = sweep(args.problem, args.points, args.workers, Path(tmp))
        assert np.allclose(j_seq, j_sw, rtol=1e-6), (j_seq, j_sw)
        seq_times.append(s_seq)
        sweep_times.append(s_sw)
        print(f"run: {args.points} sequential solves {s_seq:.2f} s, sweep on {args.workers} workers "
              f"{s_sw:.2f} s, ratio {s_sw / s_seq:.3f}", flush=True)
    best_seq, best_sw = min(seq_times), min(sweep_times)
    print(f"{args.problem} over distance, {args.points} points, best of {args.repeat}")
    print(f"  {args.points} sequential `hybridopt solve` processes   {best_seq:8.2f} s")
    print(f"  one `hybridopt sweep --workers {args.workers}`           {best_sw:8.2f} s")
    print(f"  ratio sweep / sequential                       {best_sw / best_seq:8.3f}  (target <= 0.6)")
    print(f"  objectives agree to 1e-6 relative: {min(j_sw):.6g} .. {max(j_sw):.6g}")


if __name__ == "__main__":
    main()
