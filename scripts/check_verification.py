"""Check: the verification blocks of every shipped config, bit for bit, against a record.

Solves each configs/*.yaml once without verification, attaches the verification (as the CLI
does) and writes ``json.dumps(block, sort_keys=False)`` per config; ``--record FILE`` stores
them, ``--compare FILE`` reports every config whose block differs (exit 1 if any).

    python scripts/check_verification.py --record base.json [--only ball,hopper]
    python scripts/check_verification.py --compare base.json
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import hybridopt
from hybridopt.simulation.verify import attach_verification
from hybridopt.solve.pipeline import solve, verify_options

ROOT = Path(__file__).resolve().parent.parent


def blocks(names: list[str]) -> dict[str, str]:
    """The verification block of each named config, as JSON text (keys in their order)."""
    out = {}
    for name in names:
        problem = hybridopt.load(ROOT / "configs" / f"{name}.yaml", out=tempfile.mkdtemp())
        solution = solve(problem, verbose=False, verify=False)
        out[name] = json.dumps(attach_verification(solution, verify_options(problem)), sort_keys=False)
        print(f"{name}: {len(out[name])} chars", file=sys.stderr, flush=True)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--record", type=Path)
    g.add_argument("--compare", type=Path)
    ap.add_argument("--only", default="", help="comma-separated config names")
    args = ap.parse_args()
    names = sorted(p.stem for p in (ROOT / "configs").glob("*.yaml"))
    if args.only:
        names = [n for n in names if n in args.only.split(",")]
    if args.record:
        args.record.write_text(json.dumps(blocks(names), indent=0))
        return 0
    base = json.loads(args.compare.read_text())
    now = blocks([n for n in names if n in base])
    bad = [n for n in now if now[n] != base[n]]
    for n in bad:
        a, b = base[n], now[n]
        i = next((k for k in range(min(len(a), len(b))) if a[k] != b[k]), min(len(a), len(b)))
        print(f"DIFFERS {n} at char {i}: record ...{a[max(0, i - 80):i + 80]}...\n"
              f"{' ' * (len(n) + 18)}now    ...{b[max(0, i - 80):i + 80]}...")
    print(f"{len(now) - len(bad)}/{len(now)} identical")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
