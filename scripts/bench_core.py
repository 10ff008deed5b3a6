"""Benchmark: hybridopt against a hand-written CasADi script of the identical NLP.

Problem: the bouncing ball of configs/ball.yaml stretched to 7 bounces (7 phases, 20 knots a
phase, Hermite–Simpson, free durations, linear guess). The hand-written script below builds the
same variables, bounds, constraints (same order), cost and start point directly with CasADi,
without any hybridopt code. Both are timed end to end (build + solve), best of --repeat runs.

    python scripts/bench_core.py [--repeat 5] [--phases 7] [--knots 20]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np
import yaml

ROOT = Path(__file__).resolve().parent.parent
IPOPT = {"print_level": 0, "sb": "yes", "print_user_options": "no", "max_iter": 3000}


def ball_file(phases: int, knots: int, aim: float) -> Path:
    data = yaml.safe_load((ROOT / "configs" / "ball.yaml").read_text())
    data["sequence"] = [{"repeat": phases, "phases": [{"mode": "flight", "knots": knots,
                                                        "duration": [0.05, 2.0]}]}]
    data["final"] = {"x": aim, "z": 0}
    data["solver"] = dict(IPOPT)
    data.pop("output", None)
    f = Path(tempfile.mkdtemp()) / "ball_bench.yaml"
    f.write_text(yaml.safe_dump(data, sort_keys=False))
    return f


def run_hybridopt(path: Path) -> dict:
    import hybridopt

    t0 = time.perf_counter()
    problem = hybridopt.load(path)
    sol = problem.solve(verify=False)  # the replay is extra work the hand-written script lacks
    total = time.perf_counter() - t0
    s = sol.summary
    t1 = time.perf_counter()
    from hybridopt.simulation.verify import attach_verification

    attach_verification(sol)
    return {"total": total, "build": s["build_seconds"] + 0.0,
            "build_solve": s["build_seconds"] + s["solve_seconds"], "iterations": s["iterations"],
            "objective": s["objective"], "status": s["status"], "verify": time.perf_counter() - t1}


def run_handwritten(phases: int, knots: int, aim: float) -> dict:
    """The same NLP written out by hand: HS separated form, guards, jumps, bounds, guess."""
    t0 = time.perf_counter()
    g_, e_ = 9.81, 0.8
    nx, N = 4, knots
    M = 2 * N + 1
    xs = ca.SX.sym("x", nx)
    f = ca.Function("f", [xs, ca.SX(0, 1)], [ca.vertcat(xs[2], xs[3], 0, -g_)])
    fmap = f.map(M)
    lo_x = np.array([-np.inf, 0.0, -20.0, -20.0])
    hi_x = np.array([np.inf, np.inf, 20.0, 20.0])
    n_per = nx * M + 1
    w = ca.SX.sym("w", phases * n_per)
    lbw, ubw = np.zeros(w.numel()), np.zeros(w.numel())
    g, lbg, ubg = [], [], []
    Xs, Ts = [], []
    for p in range(phases):
        o = p * n_per
        X = ca.reshape(w[o:o + nx * M], nx, M)
        T = w[o + nx * M]
        lbw[o:o + nx * M], ubw[o:o + nx * M] = np.tile(lo_x, M), np.tile(hi_x, M)
        lbw[o + nx * M], ubw[o + nx * M] = 0.05, 2.0
        h = T / N
        F = fmap(X, ca.SX(0, M))
        X0, Xc, X1 = X[:, 0:2 * N:2], X[:, 1:2 * N:2], X[:, 2::2]
        F0, Fc, F1 = F[:, 0:2 * N:2], F[:, 1:2 * N:2], F[:, 2::2]
        for d in (Xc - (X0 + X1) / 2 - h / 8 * (F0 - F1), X1 - X0 - h / 6 * (F0 + 4 * Fc + F1)):
            g.append(ca.vec(d))
            lbg.append(np.zeros(nx * N))
            ubg.append(np.zeros(nx * N))
        g.append(ca.vec(X[1, ::2]))  # guard z >= 0 at every knot
        lbg.append(np.zeros(N + 1))
        ubg.append(np.full(N + 1, np.inf))
        Xs.append(X)
        Ts.append(T)
    for p in range(phases - 1):
        xm = Xs[p][:, -1]
        g.append(xm[1])
        lbg.append([0.0])
        ubg.append([0.0])
        g.append(Xs[p + 1][:, 0] - ca.vertcat(xm[0], xm[1], xm[2], -e_ * xm[3]))
        lbg.append(np.zeros(nx))
        ubg.append(np.zeros(nx))
    lbw[0], ubw[0] = 0.0, 0.0  # x(0) = 0
    lbw[1], ubw[1] = 1.0, 1.0  # z(0) = 1
    last = (phases - 1) * n_per + nx * (M - 1)
    lbw[last], ubw[last] = aim, aim
    lbw[last + 1], ubw[last + 1] = 0.0, 0.0
    xf = Xs[-1][:, -1]
    J = 0.5 * (xf[2] ** 2 + xf[3] ** 2)
    solver = ca.nlpsol("s", "ipopt", {"x": w, "f": J, "g": ca.vertcat(*g)},
                       {"ipopt": IPOPT, "print_time": False})
    # the spec's linear guess: x 0 -> aim, z 1 -> 0 over the guessed total, v mid-bounds (0)
    dur = 0.5 * (0.05 + 2.0)
    total = phases * dur
    w0 = np.zeros(w.numel())
    frac = np.arange(M) / (M - 1)
    for p in range(phases):
        o = p * n_per
        s = (p * dur + dur * frac) / total
        X = np.vstack([aim * s, 1 - s, 0 * s, 0 * s])
        w0[o:o + nx * M] = X.ravel(order="F")
        w0[o + nx * M] = dur
    w0 = np.clip(w0, lbw, ubw)
    build = time.perf_counter() - t0
    sol = solver(x0=w0, lbx=lbw, ubx=ubw, lbg=np.concatenate(lbg), ubg=np.concatenate(ubg))
    total_t = time.perf_counter() - t0
    st = solver.stats()
    return {"total": total_t, "build": build, "build_solve": total_t, "iterations": st["iter_count"],
            "objective": float(sol["f"]), "status": st["return_status"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--phases", type=int, default=7)
    ap.add_argument("--knots", type=int, default=20)
    ap.add_argument("--aim", type=float, default=8.0)
    args = ap.parse_args()
    path = ball_file(args.phases, args.knots, args.aim)
    runs = {"hybridopt": [], "hand-written CasADi": []}
    for _ in range(args.repeat):  # interleaved, so drifts in machine load hit both alike
        runs["hybridopt"].append(run_hybridopt(path))
        runs["hand-written CasADi"].append(run_handwritten(args.phases, args.knots, args.aim))
    print(f"ball, {args.phases} phases x {args.knots} knots, Hermite-Simpson, best of {args.repeat}")
    print(f"{'':<22}{'build [s]':>10}{'total [s]':>11}{'median [s]':>11}{'iters':>7}"
          f"{'s/iter':>10}{'objective':>14}  status")
    best = {}
    for name, rs in runs.items():
        b = min(rs, key=lambda r: r["total"])
        best[name] = b
        med = statistics.median(r["total"] for r in rs)
        print(f"{name:<22}{b['build']:>10.4f}{b['total']:>11.4f}{med:>11.4f}{b['iterations']:>7}"
              f"{b['total'] / max(1, b['iterations']):>10.5f}{b['objective']:>14.8f}  {b['status']}")
    ratio = best["hybridopt"]["total"] / best["hand-written CasADi"]["total"]
    print(f"ratio hybridopt / hand-written (best total, load + build + solve + residuals): {ratio:.3f}")
    bs = min(r["build_solve"] for r in runs["hybridopt"]) / min(
        r["build_solve"] for r in runs["hand-written CasADi"])
    print(f"ratio of build + solve alone (transcription + nlpsol + Ipopt; no YAML, no residuals): {bs:.3f}")
    print(f"hybridopt's verification replay (not in the ratio): {best['hybridopt']['verify']:.4f} s")


if __name__ == "__main__":
    main()
