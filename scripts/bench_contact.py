"""Benchmark the contact-implicit NLPs: each problem × complementarity strategy, wall time and iterations.

    python scripts/bench_contact.py [--repeat N] [--json PATH]

Wall time is build (NLP and Ipopt set-up) plus all homotopy stages, without the verification
replay, the best of ``--repeat`` runs. ``penalty`` is the pure penalty (``fallback: false``);
``file`` is the file's own ``complementarity`` (without one: penalty, and relaxation if the
penalty stalls). Targets (issue 4): brick slide under 0.2 s and 100 iterations with the default strategy.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import hybridopt  # noqa: E402
from hybridopt.solve.complementarity import Penalty, Relaxation  # noqa: E402

SLIDE = """name: brick_slide
model: brick
method: contact-implicit
horizon: {knots: 50, duration: 1.0}
initial: {x: 0, y: 0, vx: 2, vy: 0}
bounds: {inputs: {fx: [0, 0]}}
"""
STRATEGIES = {"penalty": Penalty(fallback=False), "relaxation": Relaxation(), "file": None}


def problems(tmp: Path) -> dict[str, Path]:
    slide = tmp / "brick_slide.yaml"
    slide.write_text(SLIDE)
    return {"brick_slide": slide, "brick_drop": ROOT / "configs" / "brick_drop.yaml",
            "brick_push": ROOT / "configs" / "brick_push.yaml",
            "hopper_contact_implicit": ROOT / "configs" / "hopper_contact_implicit.yaml"}


def run(path: Path, strategy: str, repeat: int) -> dict:
    best = None
    for _ in range(repeat):
        problem = hybridopt.load(path)
        if STRATEGIES[strategy] is not None:
            problem.complementarity = STRATEGIES[strategy]
        start = time.perf_counter()
        sol = problem.solve(verify=False)
        wall = time.perf_counter() - start
        s = sol.summary
        row = {"wall_seconds": wall, "iterations": s["iterations"], "success": s["success"],
               "stages": [st["iterations"] for st in s["complementarity"]["stages"]],
               "used": s["complementarity"]["strategy"],
               "residual": s["residuals"]["max_complementarity"], "objective": s["objective"]}
        if best is None or wall < best["wall_seconds"]:
            best = row
    return best


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--json", help="also write the table as JSON here")
    args = ap.parse_args()
    table = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, path in problems(Path(tmp)).items():
            for strategy in STRATEGIES:
                row = {"problem": name, "strategy": strategy, **run(path, strategy, args.repeat)}
                table.append(row)
                print(f"{name:<24} {strategy:<10} {row['wall_seconds']:7.3f} s  "
                      f"{row['iterations']:5d} it  {'ok ' if row['success'] else 'FAIL'}  "
                      f"residual {row['residual']:.1e}  stages {row['stages']} ({row['used']})", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(table, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
