"""The ``hybridopt`` command's arguments: each subcommand, its options, its help and example.

:func:`build_parser` returns the parser; the parsed namespace's ``command`` names the
subcommand, which :mod:`hybridopt.cli` runs.
"""

from __future__ import annotations

import argparse
from pathlib import Path

DESCRIPTION = """\
hybridopt plans motions of systems that make and break contact — legged robots, bouncing
balls, sliding bricks — and vehicles such as quadrotors. You describe the problem in a YAML
file (the model, the sequence of modes, what it costs, what must hold); hybridopt solves it
as one optimization, replays the answer in a simulator to check it, and writes the
trajectory (CSV), a summary (JSON), plots and an HTML report."""

EPILOG = """\
start here:
  hybridopt models                          the built-in models
  hybridopt new legged mywalker.yaml        a commented problem file to start from
  hybridopt solve mywalker.yaml             solve it: results/mywalker/
  hybridopt report results/mywalker         look at it: results/mywalker/report.html

exit codes: 0 done, 1 the solver or a check failed, 2 bad file or bad arguments.
`hybridopt COMMAND --help` explains each command with an example."""


def _sub(sub, name: str, help: str, example: str) -> argparse.ArgumentParser:
    return sub.add_parser(name, help=help, description=help[0].upper() + help[1:] + ".",
                          epilog="example:\n" + example,
                          formatter_class=argparse.RawDescriptionHelpFormatter)


def _add_set(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--set", action="append", metavar="PATH=VALUE",
                        help="override a field of the file (value read as YAML), e.g. params.k=16000, "
                        "sequence[0].knots=40; repeatable")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="hybridopt", description=DESCRIPTION, epilog=EPILOG,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    from hybridopt import __version__

    p.add_argument("--version", action="version", version=f"hybridopt {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    _add_solving(sub)
    _add_simulating(sub)
    _add_looking(sub)
    return p


def _add_solving(sub) -> None:
    """solve, check, sweep."""
    s = _sub(sub, "solve", "solve a problem file and write CSV, JSON and plots",
             "  hybridopt solve configs/hopper.yaml --animate --report\n"
             "  (writes results/hopper/: solution.csv, summary.json, solution.png, animation.gif,\n"
             "  report.html)")
    s.add_argument("file", type=Path, help="problem file (YAML)")
    s.add_argument("--out", help="output directory (overrides output.dir)")
    s.add_argument("--animate", action="store_true", help="also write animation.gif")
    s.add_argument("--report", action="store_true", help="also write report.html (as output.report: true)")
    s.add_argument("--force", action="store_true", help="overwrite files hybridopt did not write")
    s.add_argument("--quiet", action="store_true", help="no Ipopt progress")
    s.add_argument("--no-verify", action="store_true", help="skip the verification (local check and replays)")
    s.add_argument("--atol", type=float, help="verification: absolute state tolerance (default: the "
                   "file's verify.atol, else 1e-2)")
    s.add_argument("--rtol", type=float, help="verification: tolerance relative to each state's largest "
                   "magnitude (default: the file's verify.rtol, else 5e-2)")
    _add_set(s)

    c = _sub(sub, "check", "validate a problem file and print what it would build",
             "  hybridopt check configs/ball.yaml      (phases, modes, transitions, NLP size; no solve)\n"
             "  hybridopt check configs/hopper.yaml --set params.m1=6 --set transcription.scheme=radau")
    c.add_argument("file", type=Path, help="problem file (YAML)")
    _add_set(c)

    w = _sub(sub, "sweep", "solve a grid of variants of a problem file (in parallel, on a Dask "
             "cluster, or as a continuation) and tabulate them",
             "  hybridopt sweep tests/data/block_move.yaml --vary final.x=0.5:2:4 --vary "
             "sequence[0].duration=1,2 --out study")
    w.add_argument("file", type=Path, help="problem file (YAML)")
    w.add_argument("--vary", action="append", metavar="PATH=LO:HI:N",
                   help="a grid axis: N values from LO to HI, or PATH=v1,v2,...; P1,P2=... sets "
                   "several fields to each value; repeatable (the grid is their product)")
    _add_set(w)
    w.add_argument("--out", type=Path, help="sweep directory (default: <output.dir>_sweep)")
    w.add_argument("--workers", type=int, help="local worker processes (default: the CPU count)")
    w.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the points on the Dask cluster at ADDRESS (e.g. tcp://127.0.0.1:8786)")
    w.add_argument("--continuation", action="store_true",
                   help="solve the points in order, each warm-started from the last converged one")
    w.add_argument("--multistart", type=int, default=1, metavar="N",
                   help="per point, N solves (the file's guess and N-1 perturbed ones); keep the best")
    w.add_argument("--seed", type=int, default=0, help="random seed of the multi-start guesses")
    w.add_argument("--plot", action="append", metavar="FIELD",
                   help="also plot this sweep.csv column or summary.json field (e.g. "
                   "total_duration, phases[1].duration); repeatable")
    w.add_argument("--force", action="store_true", help="overwrite files hybridopt did not write")
    w.add_argument("--quiet", action="store_true", help="no progress bar")


def _add_simulating(sub) -> None:
    """schedule, track, simulate, verify."""
    k = _sub(sub, "schedule", "write a contact-implicit solve's contact schedule as a "
             "hybrid 'sequence:' (from its summary.json, or solving the file)",
             "  hybridopt schedule results/brick_push/summary.json --out sequence.yaml")
    k.add_argument("file", type=Path, help="summary.json of a contact-implicit solve, or its YAML file")
    k.add_argument("--out", help="write the snippet here instead of printing it")
    k.add_argument("--force", action="store_true", help="overwrite a file hybridopt did not write")
    k.add_argument("--slack", type=float, default=0.5,
                   help="each phase's duration is free in [(1-slack) d, (1+slack) d] (default 0.5)")

    k = _sub(sub, "track", "solve (or load) a trajectory and track it with TVLQR in closed loop",
             "  hybridopt track configs/quadrotor.yaml\n"
             "  hybridopt track configs/quadrotor.yaml --solution results/quadrotor/solution.csv")
    k.add_argument("file", type=Path, help="problem file (YAML) with a `tracking:` section")
    k.add_argument("--out", help="output directory (overrides output.dir)")
    k.add_argument("--solution", help="track this solution.csv instead of solving")
    k.add_argument("--force", action="store_true", help="overwrite files hybridopt did not write")
    k.add_argument("--quiet", action="store_true", help="no Ipopt progress")

    m = _sub(sub, "simulate", "simulate a problem file's model (events, or QP time stepping)",
             "  hybridopt simulate configs/ball.yaml --duration 6\n"
             "  hybridopt simulate configs/hopper.yaml --inputs results/hopper/solution.csv")
    m.add_argument("file", type=Path, help="problem file (YAML): model, initial state, sequence")
    m.add_argument("--inputs", help="a solution.csv (or results directory) whose inputs drive the model")
    m.add_argument("--duration", type=float, help="seconds (default: the solution's, or the sum of "
                   "the fixed durations or upper bounds)")
    m.add_argument("--method", choices=["events", "time-stepping"],
                   help="events (hybrid models, default) or time-stepping (contact models, default)")
    m.add_argument("--integrator", choices=["rk45", "rk4"], default="rk45", help="event-based integrator")
    m.add_argument("--step", type=float, help="RK4 step, RK45 first step, or the time-stepping h")
    m.add_argument("--initial", action="append", metavar="NAME=VALUE", help="set an initial state")
    m.add_argument("--input", action="append", metavar="NAME=VALUE",
                   help="hold an input constant (the others at zero)")
    m.add_argument("--out", help="output directory (default: <output.dir>/simulation)")
    m.add_argument("--force", action="store_true", help="overwrite files hybridopt did not write")

    v = _sub(sub, "verify", "replay a results directory's inputs through the simulator",
             "  hybridopt verify results/hopper --atol 1e-3")
    v.add_argument("dir", type=Path, help="output directory of a solve (solution.csv, summary.json)")
    v.add_argument("--problem", type=Path, help="problem file (default: the one summary.json names, "
                   "whose Python model code, if any, is not run)")
    v.add_argument("--atol", type=float, help="absolute state tolerance (default 1e-2)")
    v.add_argument("--rtol", type=float, help="tolerance relative to each state's largest magnitude "
                   "(default 5e-2)")


def _add_looking(sub) -> None:
    """models, new, plot, report."""
    o = _sub(sub, "models", "list the built-in models, or describe one (names, bounds, modes, ...)",
             "  hybridopt models            one line per model\n"
             "  hybridopt models hopper     states, inputs, params, modes, transitions, drawing")
    o.add_argument("name", nargs="?", metavar="NAME", help="a built-in model (as in `model: NAME`)")

    n = _sub(sub, "new", "write a commented, working problem file from a template",
             "  hybridopt new --list\n"
             "  hybridopt new legged mywalker.yaml && hybridopt solve mywalker.yaml")
    n.add_argument("template", nargs="?", metavar="TEMPLATE", help="template name (see --list)")
    n.add_argument("file", nargs="?", metavar="FILE", help="the problem file to write (never overwritten)")
    n.add_argument("--list", action="store_true", help="list the templates")

    g = _sub(sub, "plot", "redraw solution.png of a results directory (all states, or some)",
             "  hybridopt plot results/hopper\n"
             "  hybridopt plot results/hopper --states xb,zb,F --out hop.png")
    g.add_argument("dir", type=Path, metavar="DIR", help="output directory of a solve")
    g.add_argument("--states", metavar="A,B,C", help="only these states/inputs/contact forces")
    g.add_argument("--out", help="write here instead of DIR/solution.png (a .png file)")
    g.add_argument("--force", action="store_true", help="overwrite a file hybridopt did not write")

    r = _sub(sub, "report", "write report.html: summary, verification, phases and interactive plots",
             "  hybridopt report results/hopper     (then open results/hopper/report.html)")
    r.add_argument("dir", type=Path, metavar="DIR", help="output directory of a solve (or of a sweep)")
    r.add_argument("--out", help="write here instead of DIR/report.html (an .html file)")
    r.add_argument("--force", action="store_true", help="overwrite a file hybridopt did not write")
