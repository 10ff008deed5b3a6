"""Benchmark: the share of a CLI solve spent verifying it, on every shipped config.

For each configs/*.yaml: the solve without verification (build + Ipopt + measurements +
discretization-error estimate), then the verification alone (``attach_verification``: for a
hybrid plan the global replay, the local check on the local errors the solve computed, as in
the CLI, and the phase replays; for a contact-implicit one the QP-step replay), each the
median of ``--repeat`` runs in one process (the first run builds the CasADi Functions);
the share is verify / (solve + verify). A cProfile of the verification of one config
(``--profile NAME``: a warm one, after a first that builds the Functions; ``--cold``: that
first; ``BENCH_SORT=tottime``: sorted by own time) shows where it goes.

    python scripts/bench_replay.py [--repeat 3] [--only hopper,ball] [--profile hopper [--cold]]
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import statistics
import tempfile
import time
from pathlib import Path

import hybridopt
from hybridopt.simulation.verify import attach_verification
from hybridopt.solve.pipeline import solve, verify_options

ROOT = Path(__file__).resolve().parent.parent


def measure(path: Path, repeat: int) -> dict:
    out = tempfile.mkdtemp(prefix="bench_replay_")
    problem = hybridopt.load(path, out=out)
    solves, verifies, ok = [], [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        solution = solve(problem, verbose=False, verify=False)
        t1 = time.perf_counter()
        block = attach_verification(solution, verify_options(problem))
        t2 = time.perf_counter()
        solves.append(t1 - t0)
        verifies.append(t2 - t1)
        ok = block.get("ok")
    s, v = statistics.median(solves), statistics.median(verifies)
    return {"name": path.stem, "solve": s, "verify": v, "share": v / (s + v), "ok": ok}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--only", default="", help="comma-separated config names")
    ap.add_argument("--profile", default="", help="profile the verification of this config")
    ap.add_argument("--cold", action="store_true", help="profile the first verification (builds)")
    args = ap.parse_args()
    configs = sorted((ROOT / "configs").glob("*.yaml"))
    if args.only:
        configs = [p for p in configs if p.stem in args.only.split(",")]
    if args.profile:
        path = ROOT / "configs" / f"{args.profile}.yaml"
        problem = hybridopt.load(path, out=tempfile.mkdtemp())
        solution = solve(problem, verbose=False, verify=False)
        if not args.cold:
            attach_verification(solution, verify_options(problem))  # builds the Functions
        prof = cProfile.Profile()
        prof.enable()
        attach_verification(solution, verify_options(problem))
        prof.disable()
        pstats.Stats(prof).sort_stats(os.environ.get("BENCH_SORT", "cumulative")).print_stats(25)
        return
    print(f"# load average {os.getloadavg()[0]:.1f}, median of {args.repeat}")
    print(f"{'config':26s} {'solve s':>8s} {'verify ms':>9s} {'share':>6s}  ok")
    for p in configs:
        r = measure(p, args.repeat)
        ms = 1e3 * r["verify"]
        print(f"{r['name']:26s} {r['solve']:8.3f} {ms:9.2f} {100 * r['share']:5.1f}%  {r['ok']}", flush=True)


if __name__ == "__main__":
    main()
