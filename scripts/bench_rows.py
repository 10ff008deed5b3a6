"""Benchmark: the ``transcription.invariants`` rules on the shipped hybrid configs and the hopper.

For every shipped config of method ``hybrid`` (configs/*.yaml) and configs/hopper.yaml at
``--knots`` knots a phase, each rule (``--rules``, default knots, once, algebraic) is transcribed
and solved from the file's own start point through the pipeline's strategy (the transcription's
``solver_defaults`` under the file's ``solver:``), ``--repeat`` times interleaved (median solve
time: build of the Ipopt solver and the solve). Printed: Ipopt iterations, median seconds,
objective, equality rows; with ``--rank``, the number of linearly dependent equality rows at the
solution (SVD of the Jacobian in the free variables, relative tolerance 1e-9; files above 20
knots a phase at 10).

    python scripts/bench_rows.py [--rules knots,algebraic] [--knots 10,20,40,80,160] [--repeat 3] [--rank]
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np
import yaml

import hybridopt
from hybridopt.solve.guess import initial_point

ROOT = Path(__file__).resolve().parent.parent
TMP = Path(tempfile.mkdtemp(prefix="bench_rows_"))


def hybrid_configs() -> list[Path]:
    return [p for p in sorted((ROOT / "configs").glob("*.yaml"))
            if (yaml.safe_load(p.read_text()).get("method") or "hybrid") == "hybrid"]


def with_knots(path: Path, knots: int) -> Path:
    """Return a copy of ``path`` with every phase at ``knots`` intervals."""
    data = yaml.safe_load(path.read_text())
    data["transcription"] = {**(data.get("transcription") or {}), "knots": knots}

    def strip(entries):
        out = []
        for e in entries:
            e = {k: v for k, v in e.items() if k != "knots"}
            if "phases" in e:
                e["phases"] = strip(e["phases"])
            out.append(e)
        return out
    data["sequence"] = strip(data["sequence"])
    data.pop("output", None)
    dst = TMP / f"{path.stem}_k{knots}.yaml"
    dst.write_text(yaml.safe_dump(data))
    return dst


def dependent_rows(tr, w: np.ndarray) -> int:
    eq = np.flatnonzero(tr.lbg == tr.ubg)
    free = np.flatnonzero(tr.lbw < tr.ubw)
    J = ca.Function("J", [tr.w], [ca.jacobian(tr.g, tr.w)])(w).full()[np.ix_(eq, free)]
    s = np.linalg.svd(J, compute_uv=False)
    return len(eq) - (int(np.sum(s > 1e-9 * s[0])) if s.size else 0)


def run(path: Path, rule: str, rank: bool) -> dict:
    problem = hybridopt.load(path, out=str(TMP / "out"))
    problem.invariants = rule
    tr = problem.transcribe()
    w0 = initial_point(problem, tr)
    t0 = time.perf_counter()
    o = problem.strategy().run(tr, w0, problem.solver, verbose=False)
    out = {"iterations": o.iterations, "seconds": time.perf_counter() - t0, "objective": o.objective,
           "success": bool(o.success), "rows": int(np.sum(tr.lbg == tr.ubg))}
    if rank:
        q = path
        if max(int(k) for k in re.findall(r"knots:\s*(\d+)", path.read_text()) or [0]) > 20:
            q = with_knots(path, 10)
        p2 = hybridopt.load(q, out=str(TMP / "out"))
        p2.invariants = rule
        tr2 = p2.transcribe()
        o2 = p2.strategy().run(tr2, initial_point(p2, tr2), p2.solver, verbose=False)
        out["dependent"] = dependent_rows(tr2, o2.w)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rules", default="knots,once,algebraic")
    ap.add_argument("--knots", default="10,20,40,80,160", help="knots a phase for configs/hopper.yaml")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--rank", action="store_true")
    ap.add_argument("--only", default="", help="config stems (and hopper_kN) to run")
    args = ap.parse_args()
    rules = args.rules.split(",")
    cases = [(p.stem, p) for p in hybrid_configs()]
    cases += [(f"hopper_k{k}", with_knots(ROOT / "configs" / "hopper.yaml", int(k)))
              for k in args.knots.split(",") if k]
    if args.only:
        cases = [c for c in cases if c[0] in args.only.split(",")]
    print(f"# load average {os.getloadavg()[0]:.1f}; rules {', '.join(rules)}; repeat {args.repeat}")
    totals = dict.fromkeys(rules, 0)
    for name, path in cases:
        runs = {r: [] for r in rules}
        for _ in range(args.repeat):  # interleaved, so a change in machine load hits every rule alike
            for r in rules:
                runs[r].append(run(path, r, args.rank and not runs[r]))
        cells = []
        for r in rules:
            first = runs[r][0]
            t = statistics.median(x["seconds"] for x in runs[r])
            dep = f" dep {first['dependent']}" if "dependent" in first else ""
            ok = "" if first["success"] else "!"
            cells.append(f"{r}: {first['iterations']:4d}{ok} {t:6.2f}s rows {first['rows']:5d}{dep} "
                         f"obj {first['objective']:.10g}")
            if not name.startswith("hopper_k"):
                totals[r] += first["iterations"]
        print(f"{name:26s} " + " | ".join(cells), flush=True)
    print("# iterations summed over the shipped configs: "
          + ", ".join(f"{r} {n}" for r, n in totals.items()))


if __name__ == "__main__":
    main()
