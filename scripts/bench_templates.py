"""Benchmark: the NLP's derivatives from phase templates against CasADi's own, same process.

For each problem (the course hopper at several knots a phase, and every shipped config whose
NLP has phases alike), the solver is built and run both ways, alternating, ``--repeat`` times:
transcription, ``nlpsol`` (which differentiates the NLP), Ipopt's solve, its iterations and the
objective. Printed: the medians, the build ratio (templates / CasADi's own, transcription and
nlpsol) and the solve ratio, and whether the two runs gave the same iterations and objective.

    python scripts/bench_templates.py [--knots 20,80,160] [--repeat 5] [--configs]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))


def one_run(path: Path, templates: bool) -> dict:
    import hybridopt
    from hybridopt.solve.guess import initial_point
    from hybridopt.solve.ipopt import build_solver, ipopt_options, solve_nlp

    os.environ["HYBRIDOPT_TEMPLATES"] = "1" if templates else "0"
    problem = hybridopt.load(path)
    t0 = time.perf_counter()
    tr = problem.transcribe()
    t1 = time.perf_counter()
    solver = build_solver(tr.nlp(), ipopt_options({**tr.solver_defaults, **problem.solver}, False))
    t2 = time.perf_counter()
    res = solve_nlp(solver, initial_point(problem, tr), tr.lbw, tr.ubw, tr.lbg, tr.ubg)
    shared = len({b.key for b in tr.phase_blocks}) if templates else None
    return {"transcribe": t1 - t0, "nlpsol": t2 - t1, "solve": res.solve_seconds,
            "iterations": res.iterations, "objective": res.objective, "templates": shared,
            "phases": len(tr.phase_blocks)}


def compare(path: Path, repeat: int) -> dict:
    runs = {True: [], False: []}
    for i in range(repeat):
        for templates in ((True, False) if i % 2 == 0 else (False, True)):
            runs[templates].append(one_run(path, templates))
    med = {k: {m: statistics.median(r[m] for r in v) for m in ("transcribe", "nlpsol", "solve")}
           for k, v in runs.items()}
    a, b = runs[True][0], runs[False][0]
    return {"ours": med[True], "own": med[False], "iterations": (a["iterations"], b["iterations"]),
            "same": a["iterations"] == b["iterations"] and a["objective"] == b["objective"],
            "templates": f"{a['templates']} of {a['phases']}"}


def hopper(knots: int, directory: Path) -> Path:
    from bench_hopper import IPOPT

    data = yaml.safe_load((ROOT / "configs" / "hopper.yaml").read_text())
    data["transcription"] = {**data.get("transcription", {}), "knots": knots, "coarse": False}
    data["solver"] = dict(IPOPT)
    f = directory / f"hopper_{knots}.yaml"
    f.write_text(yaml.safe_dump(data, sort_keys=False))
    return f


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--knots", default="20,80,160")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--configs", action="store_true", help="also every shipped config with phases alike")
    args = ap.parse_args()
    import hybridopt
    from hybridopt.transcription.phase_templates import solver_form

    with tempfile.TemporaryDirectory() as tmp:
        cases = [(f"hopper, {k} knots a phase (no coarse start)", hopper(int(k), Path(tmp)))
                 for k in args.knots.split(",")]
        if args.configs:
            for f in sorted((ROOT / "configs").glob("*.yaml")):
                tr = hybridopt.load(f).transcribe()
                if hasattr(tr, "phase_blocks") and solver_form(tr) is not None:
                    cases.append((f"configs/{f.name}", f))
        print(f"# load average {os.getloadavg()[0]:.1f}; {args.repeat} runs each way, alternating")
        print(f"{'problem':42s} {'templates':>9s} {'build [s] ours/own':>20s} {'ratio':>6s} "
              f"{'solve [s] ours/own':>19s} {'ratio':>6s}  iterations  same")
        for label, path in cases:
            r = compare(path, args.repeat)
            bo = r["ours"]["transcribe"] + r["ours"]["nlpsol"]
            bw = r["own"]["transcribe"] + r["own"]["nlpsol"]
            so, sw = r["ours"]["solve"], r["own"]["solve"]
            it = r["iterations"]
            print(f"{label:42s} {r['templates']:>9s} {bo:9.3f} / {bw:8.3f} {bo / bw:6.2f} "
                  f"{so:8.3f} / {sw:8.3f} {so / sw:6.2f}  {it[0]:4d} / {it[1]:<4d} {r['same']}")


if __name__ == "__main__":
    main()
