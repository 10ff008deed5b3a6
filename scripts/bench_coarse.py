"""Benchmark: the coarse-grid start (``transcription.coarse``) against the cold start, per problem.

Each problem of the catalogue is solved at a fine grid (every phase given ``K`` knots) twice
in this process, with ``coarse: false`` (the linear guess, one Ipopt solve) and with the default
rule (20 knots on the finest phase first, then the fine grid from that answer): wall time of
build + solves (no verification), Ipopt iterations in all, objective, success.

    python scripts/bench_coarse.py [--only hopper,acrobot]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from pathlib import Path

import hybridopt

ROOT = Path(__file__).resolve().parent.parent
CATALOGUE = [("tests/data/bryson_denham.yaml", 200), ("tests/data/brachistochrone.yaml", 200),
             ("tests/data/hypersensitive.yaml", 200), ("tests/data/drop_bounce.yaml", 150),
             ("configs/hopper.yaml", 100), ("configs/hopper.yaml", 160),
             ("configs/cartpole.yaml", 120), ("configs/compass_gait.yaml", 120),
             ("configs/acrobot.yaml", 100), ("configs/quadrotor.yaml", 120),
             ("configs/hopper_mech.yaml", 100), ("configs/slip_mech.yaml", 100),
             ("configs/compass_gait_mech.yaml", 100), ("configs/biped5_mech.yaml", 100),
             ("configs/slip_run.yaml", 100), ("configs/hopper_track.yaml", 100)]


def solve(path: Path, knots: int, coarse: bool | None) -> tuple[float, dict]:
    problem = hybridopt.load(path)
    problem.phases = [dataclasses.replace(ph, knots=knots, mesh=None) for ph in problem.phases]
    problem.coarse = coarse
    t0 = time.perf_counter()
    summary = problem.solve(verify=False).summary
    return time.perf_counter() - t0, summary


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default=None, help="comma-separated file stems")
    args = ap.parse_args()
    only = set(args.only.split(",")) if args.only else None
    print(f"# load average {os.getloadavg()[0]:.1f}")
    print(f"{'problem':16s} {'K':>4s}  {'cold it':>7s} {'s':>6s} {'objective':>12s} ok  "
          f"{'coarse it':>9s} {'s':>6s} {'objective':>12s} ok  time ratio")
    for rel, knots in CATALOGUE:
        path = ROOT / rel
        if only and path.stem not in only:
            continue
        tc, c = solve(path, knots, False)
        tw, w = solve(path, knots, None)
        print(f"{path.stem:16s} {knots:4d}  {c['iterations']:7d} {tc:6.2f} {c['objective']:12.8g} "
              f"{'y' if c['success'] else 'n':2s}  {w['iterations']:9d} {tw:6.2f} {w['objective']:12.8g} "
              f"{'y' if w['success'] else 'n':2s}  {tw / tc:5.2f}", flush=True)


if __name__ == "__main__":
    main()
