"""Benchmark: where a fresh `hybridopt solve` process spends its wall time, stage by stage.

Each of N fresh processes (after one that warms the caches) stamps the wall clock once Python
is up, after the imports, and after each stage (load, transcription, nlpsol, Ipopt, the
solution unpacked, diagnosis, the measurements: local errors and verification, answered by the
forked copy or made inline, files); the parent stamps the process's exit. Printed: the
median of each stage's increment and of its end since the launch. ``--quick`` ends the child
with ``os._exit`` after its last stamp, as the ``hybridopt`` program does after a solve, to see
what the interpreter's teardown costs (and, as the program does, keeps the CasADi objects to the
end and collects no garbage during the imports: ``hybridopt.solve.lifetime``).

    python scripts/bench_timeline.py FILE [--runs 5] [--quick]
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

CHILD = r'''
import contextlib, io, json, os, sys, time
T = {"start": float(os.environ["TL_T0"])}

def stamp(key):
    T[key] = time.time()

stamp("python up")
if os.environ.get("TL_QUICK"):  # as the program does for a command that ends with os._exit
    import hybridopt.solve.lifetime
    hybridopt.solve.lifetime.keeping()
import hybridopt.cli as cli
import hybridopt.solve.forked as FK
import hybridopt.solve.pipeline as P
import hybridopt.solve.problem as PR
import hybridopt.solve.solution as SO
import hybridopt.solve.strategies as S
stamp("imports")

def after(mod, name, label):
    f = getattr(mod, name)
    def g(*a, **k):
        r = f(*a, **k)
        stamp(label)
        return r
    setattr(mod, name, g)

for mod, name, label in [(cli, "_load", "load"), (PR.Problem, "transcribe", "transcribe"),
                         (S, "build_solver", "nlpsol"), (S, "solve_nlp", "ipopt"),
                         (P, "solution_of", "solution"), (P, "diagnose", "diagnosis"),
                         (FK.ForkedCopy, "result", "a copy answered"),
                         (P, "measure", "measurements"), (SO.Solution, "write", "files")]:
    after(mod, name, label)
with contextlib.redirect_stdout(io.StringIO()):
    cli.main(["solve", sys.argv[1], "--quiet", "--force", "--out", os.environ["TL_OUT"]])
stamp("end")
sys.stderr.write("TL" + json.dumps(T) + "\n")
sys.stderr.flush()
if os.environ.get("TL_QUICK"):
    os._exit(0)
'''


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="the child ends with os._exit")
    args = ap.parse_args()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["TL_OUT"] = tempfile.mkdtemp(prefix="bench_timeline_")
    if args.quick:
        env["TL_QUICK"] = "1"
    runs = []
    for i in range(args.runs + 1):
        env["TL_T0"] = repr(time.time())
        done = subprocess.run([sys.executable, "-c", CHILD, args.file], capture_output=True,
                              text=True, env=env, check=True)
        stamps = json.loads(next(ln for ln in done.stderr.splitlines() if ln.startswith("TL"))[2:])
        stamps["exit"] = time.time()
        if i:
            runs.append(stamps)
    print(f"# load average {os.getloadavg()[0]:.1f}; {args.runs} runs; {args.file}")
    # the stages in the order first seen; a stage some runs lack (the measurements made inline
    # in some, answered by the copy in others) is the median over the runs that have it, its
    # increment from the run's stamp before it
    keys = list(dict.fromkeys(k for r in runs for k in r))
    for key in keys[1:]:
        have = [r for r in runs if key in r]
        steps = []
        for r in have:
            order = list(r)
            steps.append(r[key] - r[order[order.index(key) - 1]])
        end = statistics.median(r[key] - r["start"] for r in have)
        share = "" if len(have) == len(runs) else f"  ({len(have)} of {len(runs)} runs)"
        print(f"{key:15s} +{statistics.median(steps):.3f}  at {end:.3f}{share}")


if __name__ == "__main__":
    main()
