"""A fine hybrid NLP started from its coarse-grid answer: solve on few knots, interpolate, solve.

Ipopt's iterations on a fine collocation grid from the linear guess are mostly spent finding
the shape of the motion, which a coarse grid shows as well at a fraction of the cost per
iteration. From the coarse answer, interpolated onto the fine grid (states and inputs linear in
each phase's normalized time, durations taken over), the fine solve is a short correction with
a low starting barrier. The course hopper at 160 knots a phase: 55 iterations cold; 25 on 20
knots plus 11 on 160 from the coarse answer, same optimum (docs/benchmarks.md).

The rule (``transcription.coarse``): a whole number c ≥ 2 puts c knots on the finest phase of
the coarse grid and scales the others alike (at least one each); ``false`` turns it off; not
given, c = 20 once the finest phase has 100 knots or more. Only a linear guess is replaced (a
CSV or simulated guess is the user's start), and only when c is below the finest phase's knots.
Should the coarse solve or the fine one from its answer fail, the fine NLP is solved from the
cold start after all, so the start can cost time but never a solution the cold start finds.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from hybridopt.solve.forked import ForkedCopy
from hybridopt.solve.strategies import Direct, Outcome

#: knots on the finest phase of the coarse grid, when the file does not say
DEFAULT_COARSE_KNOTS = 20
#: the finest phase's knots from which the coarse start is on by default
AUTO_FROM_KNOTS = 100


def coarse_knots(knots: list[int], coarse: int | bool | None) -> list[int] | None:
    """Return each phase's knots on the coarse grid, or None for no coarse start.

    ``coarse``: the file's ``transcription.coarse`` (None: not given, the default rule)."""
    finest = max(knots, default=0)
    if coarse is None:
        coarse = DEFAULT_COARSE_KNOTS if finest >= AUTO_FROM_KNOTS else False
    if coarse is False or coarse is True or int(coarse) >= finest:
        return None
    return [max(1, round(k * int(coarse) / finest)) for k in knots]


@dataclass(frozen=True)
class CoarseStart:
    """Solve the NLP on :attr:`knots` first, then the file's grid from that answer.

    ``fork``: the coarse solve runs in a forked copy of the process (:mod:`hybridopt.solve.forked`)
    while this one builds the fine solver, which does not need it; the same coarse answer, so
    the same fine solve."""

    knots: tuple[int, ...]
    fork: bool = False

    name = "direct"

    def describe(self) -> str:
        return f"one Ipopt solve, started from the answer on {'/'.join(map(str, self.knots))} knots"

    def run(self, tr, w0: np.ndarray, solver_options: dict[str, Any] | None,
            verbose: bool = False) -> Outcome:
        start = time.perf_counter()
        coarse = tr.with_knots(list(self.knots))
        if verbose:
            print(f"coarse start: {'/'.join(map(str, self.knots))} knots")

        def coarse_solve(_: Any = None) -> Outcome:
            return Direct().run(coarse, coarse.linear_guess(), solver_options, verbose)

        # the copy prints the coarse log (verbose) while this process builds in silence
        copy = ForkedCopy.start(coarse_solve, takes_input=False, output=verbose) if self.fork else None
        fine = Direct(warm=True)
        try:
            built = fine.build(tr, solver_options, verbose) if copy is not None else None
            first = copy.result() if copy is not None else None
        finally:
            if copy is not None:
                copy.close()
        if first is None:
            first = coarse_solve()
        record: dict[str, Any] = {"knots": list(self.knots), "iterations": first.iterations,
                                  "status": first.status, "objective": first.objective}
        runs = [first]
        out = None
        if first.success:
            if verbose:
                print("fine grid, from the coarse answer")
            out = fine.run(tr, tr.guess_from_trajectory(coarse.unpack(first.w)), solver_options, verbose,
                           built=built)
            runs.append(out)
            record["fine_start"] = "the coarse answer"
        if out is None or not out.success:
            why = (f"the coarse solve ended {first.status}" if out is None else
                   f"the fine solve from the coarse answer ended {out.status}")
            if verbose:
                print(f"{why}: the fine grid from the cold start")
            out = Direct().run(tr, w0, solver_options, verbose)
            runs.append(out)
            record["fine_start"] = f"the cold start ({why})"
        record["seconds"] = round(time.perf_counter() - start, 4)
        out.iterations = int(sum(r.iterations for r in runs))
        # the fine solver built beside the coarse solve, then not used (the coarse solve failed)
        unused = built.seconds if built is not None and not first.success else 0.0
        out.build_seconds = sum(r.build_seconds for r in runs) + unused
        out.solve_seconds = sum(r.solve_seconds for r in runs)
        out.coarse_start = record
        return out
