"""Benchmark: whole processes, `hybridopt solve` against a hand-written CasADi script, paired.

Each pair starts two fresh Python processes one after the other, in alternating order:

- ``hybridopt solve FILE --quiet --force --out DIR`` on configs/hopper.yaml with ``knots`` a
  phase: load, build, Ipopt, measurements, the verification (local check and replays), and the
  files (solution.csv, collocation.csv, summary.json; solution.png unless ``--no-plot``);
- ``python scripts/bench_process.py --hand K``: the hand-written CasADi script of the identical
  NLP (scripts/bench_hopper.py's ``handwritten_nlp``, same variables, rows, start point and
  Ipopt options), which also writes its solution as CSV, as a script a user keeps would.

The ratio reported is the median over pairs of hybridopt's wall time / the script's (paired, so
a load change on the shared machine hits both sides of a pair alike), with the medians of each
side and Ipopt's iterations on both sides.

    python scripts/bench_process.py [--knots 20,160] [--pairs 5] [--no-plot] [--no-verify]
                                    [--inline-plot] [--no-fork]

``--no-fork`` runs hybridopt with ``HYBRIDOPT_FORK=0``: the measurements and a coarse start's
coarse solve in the solving process instead of forked copies.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))


def hand_process(knots: int, out: Path) -> None:
    """The hand-written script: build, solve, write the solution (called in its own process)."""
    import numpy as np
    from bench_hopper import run_handwritten_solution

    res, w = run_handwritten_solution(knots)
    np.savetxt(out / "hand.csv", w, delimiter=",")
    (out / "hand.json").write_text(json.dumps(res))


def hopper_config(knots: int, plot: bool, directory: Path) -> Path:
    """configs/hopper.yaml with ``knots`` a phase, the same Ipopt options as the script."""
    from bench_hopper import IPOPT

    data = yaml.safe_load((ROOT / "configs" / "hopper.yaml").read_text())
    data["transcription"] = {**data.get("transcription", {}), "knots": knots}
    data["solver"] = dict(IPOPT)
    data["output"] = {"plot": plot}
    f = directory / f"hopper_{knots}.yaml"
    f.write_text(yaml.safe_dump(data, sort_keys=False))
    return f


def timed_process(cmd: list[str], extra_env: dict[str, str] | None = None) -> float:
    """Wall time of one process. PYTHONDONTWRITEBYTECODE is removed, not set to "0": Python
    reads any non-empty value as set, and a source newer than its stale .pyc would then be
    compiled again in every process, as it is not on a user's machine after the first run."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env.update(extra_env or {})
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    return time.perf_counter() - t0


def pairs(knots: int, n: int, plot: bool, verify: bool, tmp: Path, inline_plot: bool = False,
          fork: bool = True) -> dict:
    """Run ``n`` interleaved pairs; return the medians, the paired ratio and the iterations."""
    cfg = hopper_config(knots, plot, tmp)
    exe = str(Path(sys.executable).with_name("hybridopt"))
    ours = [exe, "solve", str(cfg), "--quiet", "--force", "--out", str(tmp / f"out{knots}")]
    if not verify:
        ours.append("--no-verify")
    theirs = [sys.executable, str(Path(__file__).resolve()), "--hand", str(knots), "--dir", str(tmp)]
    env = {**({"HYBRIDOPT_PLOT_WORKER": "0"} if inline_plot else {}),
           **({} if fork else {"HYBRIDOPT_FORK": "0"})}
    timed_process(ours, env)  # warm the file cache and bytecode once
    timed_process(theirs)
    a, b = [], []
    for i in range(n):
        if i % 2 == 0:
            a.append(timed_process(ours, env))
            b.append(timed_process(theirs))
        else:
            b.append(timed_process(theirs))
            a.append(timed_process(ours, env))
    summary = json.loads((tmp / f"out{knots}" / "summary.json").read_text())
    hand = json.loads((tmp / "hand.json").read_text())
    return {"knots": knots, "hybridopt": statistics.median(a), "hand": statistics.median(b),
            "ratio": statistics.median(x / y for x, y in zip(a, b)),
            "iterations": summary["iterations"], "hand_iterations": hand["iterations"],
            "objective": summary["objective"], "hand_objective": hand["objective"],
            "verification": (summary.get("verification") or {}).get("ok")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--knots", default="20,160", help="knots a phase, comma-separated")
    ap.add_argument("--pairs", type=int, default=5)
    ap.add_argument("--no-plot", action="store_true", help="hybridopt writes no solution.png")
    ap.add_argument("--no-verify", action="store_true", help="hybridopt skips the verification")
    ap.add_argument("--inline-plot", action="store_true",
                    help="hybridopt draws solution.png in its own process (HYBRIDOPT_PLOT_WORKER=0)")
    ap.add_argument("--no-fork", action="store_true",
                    help="hybridopt does all its work in one process (HYBRIDOPT_FORK=0)")
    ap.add_argument("--hand", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--dir", type=Path, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.hand is not None:
        hand_process(args.hand, args.dir)
        return
    load = os.getloadavg()[0]
    print(f"# load average {load:.1f}; {args.pairs} pairs; plot {'off' if args.no_plot else 'on'}; "
          f"verification {'off' if args.no_verify else 'on'}"
          + ("; solution.png drawn inline" if args.inline_plot and not args.no_plot else "")
          + ("; no forked copies" if args.no_fork else ""))
    print("knots  hybridopt [s]  hand script [s]  paired ratio  iterations (hybridopt / hand)  objective")
    with tempfile.TemporaryDirectory(prefix="bench_process_") as d:
        for k in (int(s) for s in args.knots.split(",")):
            r = pairs(k, args.pairs, not args.no_plot, not args.no_verify, Path(d), args.inline_plot,
                      not args.no_fork)
            print(f"{k:5d}  {r['hybridopt']:13.3f}  {r['hand']:15.3f}  {r['ratio']:12.3f}  "
                  f"{r['iterations']:>12d} / {r['hand_iterations']:<14d}  {r['objective']:.7f} / "
                  f"{r['hand_objective']:.7f}  verification ok: {r['verification']}")


if __name__ == "__main__":
    main()
