"""Benchmark: mechanical models against explicit dynamics written by hand.

1. Building the five-link biped's NLP (problems/biped5_mech.py: 7 coordinates, 14 states,
   Hermite–Simpson, 40 knots): loading the model (deriving every mode's KKT dynamics, impact
   map and contact forces) and transcribing, in a fresh model each run. Target: under 2 s.
2. Solving configs/hopper.yaml's problem with the hopper written by hand as explicit dynamics
   (problems/hopper.py) and as a mechanical model (configs/hopper_mech.yaml, the same file with
   ``model: hopper_mech``): load + transcribe + Ipopt + unpack, interleaved, --repeat times.
   Target: mechanical ≤ 1.1 × hand-written wall time. A third column solves the hand-written
   model with the mechanical model's constraint structure (the stance foot held by its
   dynamics from the first point on, not pinned at every knot), which isolates what deriving
   costs from what the different NLP structure costs Ipopt's linear algebra.

    python scripts/bench_mechanical.py [--repeat 5] [--write docs/benchmarks.md]
"""

from __future__ import annotations

import argparse
import datetime
import platform
import statistics
import tempfile
import time
from pathlib import Path

import yaml

import hybridopt

ROOT = Path(__file__).resolve().parent.parent
BIPED = ROOT / "configs" / "biped5_mech.yaml"
HAND, MECH = ROOT / "configs" / "hopper.yaml", ROOT / "configs" / "hopper_mech.yaml"
MARK = "## Mechanical models: derivation and solve against hand-written dynamics"
SAME_STRUCTURE = """
from hybridopt.problems import hopper


def build():
    m = hopper.build()
    m.modes["stance"].contact = ()        # held by its dynamics, as the mechanical model does
    m.modes["stance"].domain = ()
    m.modes["flight"].domain = ("foot",)
    return m
"""


def biped_file(tmp: Path, knots: int = 40) -> Path:
    """Return the shipped biped step with every phase at ``knots`` knots, Hermite–Simpson."""
    data = yaml.safe_load(BIPED.read_text())
    data["transcription"] = {"scheme": "hermite-simpson", "knots": knots}
    for ph in data["sequence"]:
        ph.pop("knots", None)
    path = tmp / "biped5_40.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def time_build(path: Path) -> tuple[float, float, int, int]:
    """Return (load seconds, transcribe seconds, variables, constraints) of one fresh build."""
    t0 = time.perf_counter()
    problem = hybridopt.load(path)
    t1 = time.perf_counter()
    tr = problem.transcribe()
    t2 = time.perf_counter()
    return t1 - t0, t2 - t1, tr.n_variables, tr.n_constraints


def time_solve(path: Path) -> tuple[float, float, dict]:
    """Return (wall seconds, CPU seconds of this process, summary) of load + solve."""
    t0, c0 = time.perf_counter(), time.process_time()
    s = hybridopt.load(path).solve(verify=False).summary
    return time.perf_counter() - t0, time.process_time() - c0, s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--write", type=Path, help="append/replace the section in this markdown file")
    args = ap.parse_args()
    time_solve(HAND)  # warm-up: Ipopt's plugin, imports
    with tempfile.TemporaryDirectory() as tmp:
        path = biped_file(Path(tmp))
        builds = [time_build(path) for _ in range(args.repeat)]
        totals = [a + b for a, b, _, _ in builds]
        nv, nc = builds[0][2], builds[0][3]
        same_py = Path(tmp) / "hopper_same.py"
        same_py.write_text(SAME_STRUCTURE)
        same = Path(tmp) / "hopper_same.yaml"
        same.write_text(HAND.read_text().replace("model: hopper\n", "model: hopper_same.py\n"))
        hand, mech, hand_cpu, mech_cpu, same_w, same_cpu = [], [], [], [], [], []
        for _ in range(args.repeat):
            t, c, sh = time_solve(HAND)
            hand.append(t)
            hand_cpu.append(c)
            t, c, sm = time_solve(MECH)
            mech.append(t)
            mech_cpu.append(c)
            t, c, ss = time_solve(same)
            same_w.append(t)
            same_cpu.append(c)
    ratio_best = min(mech) / min(hand)
    ratio_med = statistics.median(mech) / statistics.median(hand)
    cpu_best = min(mech_cpu) / min(hand_cpu)
    cpu_med = statistics.median(mech_cpu) / statistics.median(hand_cpu)
    lines = [
        MARK, "",
        f"Measured by `python scripts/bench_mechanical.py --repeat {args.repeat}` on "
        f"{datetime.date.today()} ({platform.machine()}, 2 cores shared with other jobs; wall clock).",
        "",
        f"Five-link biped (configs/biped5_mech.yaml at Hermite–Simpson, 40 knots: {nv} variables, "
        f"{nc} constraints), a fresh load (derivation of M, Christoffel symbols, KKT dynamics, "
        "impact map) and transcription each run:", "",
        "| | best [s] | median [s] | target |", "|---|---:|---:|---|",
        f"| load (derive) | {min(b[0] for b in builds):.3f} | "
        f"{statistics.median(b[0] for b in builds):.3f} | |",
        f"| transcribe | {min(b[1] for b in builds):.3f} | "
        f"{statistics.median(b[1] for b in builds):.3f} | |",
        f"| build = load + transcribe | {min(totals):.3f} | {statistics.median(totals):.3f} | < 2 s |",
        "",
        "configs/hopper.yaml's problem, hand-written explicit dynamics (problems/hopper.py) "
        "against the mechanical model (problems/hopper_mech.py), load + transcribe + solve + "
        "unpack, interleaved:", "",
        "| model | wall best [s] | wall median [s] | CPU best [s] | CPU median [s] | Ipopt iterations "
        "| objective |",
        "|---|---:|---:|---:|---:|---:|---:|",
        f"| hopper (hand-written) | {min(hand):.3f} | {statistics.median(hand):.3f} | "
        f"{min(hand_cpu):.3f} | {statistics.median(hand_cpu):.3f} | {sh['iterations']} | "
        f"{sh['objective']:.10g} |",
        f"| hopper_mech (mechanical) | {min(mech):.3f} | {statistics.median(mech):.3f} | "
        f"{min(mech_cpu):.3f} | {statistics.median(mech_cpu):.3f} | {sm['iterations']} | "
        f"{sm['objective']:.10g} |",
        f"| hopper (hand-written), the mechanical model's structure | {min(same_w):.3f} | "
        f"{statistics.median(same_w):.3f} | {min(same_cpu):.3f} | {statistics.median(same_cpu):.3f} | "
        f"{ss['iterations']} | {ss['objective']:.10g} |",
        "",
        f"Ratio mechanical / hand-written: wall **{ratio_best:.2f}** best against best, "
        f"{ratio_med:.2f} median against median; CPU {cpu_best:.2f} best, {cpu_med:.2f} median "
        "(target ≤ 1.1). Relative objective difference "
        f"{abs(sm['objective'] - sh['objective']) / abs(sh['objective']):.2e}. Against the "
        f"hand-written model with the same constraint structure: CPU "
        f"{min(mech_cpu) / min(same_cpu):.2f} best, "
        f"{statistics.median(mech_cpu) / statistics.median(same_cpu):.2f} median.", ""]
    text = "\n".join(lines)
    print(text)
    if args.write:
        old = args.write.read_text() if args.write.exists() else ""
        if MARK in old:
            head, _, rest = old.partition(MARK)
            nxt = rest.find("\n## ")
            old = head + (rest[nxt + 1:] if nxt >= 0 else "")
        args.write.write_text(old.rstrip() + "\n\n" + text)


if __name__ == "__main__":
    main()
