"""Benchmark: `hybridopt solve` with its forked copies against without (HYBRIDOPT_FORK=0), paired.

The copies (hybridopt/solve/forked.py): the measurements' copy, which builds the replay's and the
error estimate's Functions while Ipopt runs (only when the load average leaves a core idle), and
a coarse-grid start's copy, which solves the coarse NLP while the fine solver is built. Each pair
runs the same problem file (configs/hopper.yaml with K knots a phase, verification on, no plot)
once each way in fresh processes, in alternating order; printed: the medians and the median of
the per-pair ratios (with copies / without), and the load average before and after.

    python scripts/bench_fork.py [--knots 20,100,160] [--pairs 7]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_process import hopper_config, timed_process  # noqa: E402


def pairs(cfg: Path, n: int, out: Path) -> tuple[float, float, float]:
    exe = str(Path(sys.executable).with_name("hybridopt"))
    cmd = [exe, "solve", str(cfg), "--quiet", "--force", "--out", str(out)]
    timed_process(cmd)  # warm the file cache and bytecode once
    on, off = [], []
    for i in range(n):
        for fork in ((True, False) if i % 2 == 0 else (False, True)):
            (on if fork else off).append(timed_process(cmd, {"HYBRIDOPT_FORK": "1" if fork else "0"}))
    return statistics.median(on), statistics.median(off), statistics.median(a / b for a, b in zip(on, off))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--knots", default="20,100,160", help="knots a phase, comma-separated")
    ap.add_argument("--pairs", type=int, default=7)
    args = ap.parse_args()
    print("knots  with copies [s]  without [s]  paired ratio  load before / after")
    with tempfile.TemporaryDirectory(prefix="bench_fork_") as d:
        for k in (int(s) for s in args.knots.split(",")):
            before = os.getloadavg()[0]
            on, off, ratio = pairs(hopper_config(k, False, Path(d)), args.pairs, Path(d) / f"out{k}")
            print(f"{k:5d}  {on:15.3f}  {off:11.3f}  {ratio:12.3f}  {before:.1f} / {os.getloadavg()[0]:.1f}",
                  flush=True)


if __name__ == "__main__":
    main()
