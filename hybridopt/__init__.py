"""hybridopt: trajectory optimization of hybrid systems on CasADi + Ipopt, with checked answers."""

from __future__ import annotations

from pathlib import Path

from hybridopt.solve.problem import Problem
from hybridopt.solve.solution import Solution
from hybridopt.spec.problem_file import ConfigError, load_problem

__all__ = ["ConfigError", "Problem", "Solution", "load"]
__version__ = "0.1.0"


def load(path: str | Path, out: str | None = None) -> Problem:
    """Return the problem in the YAML file ``path`` (raises :class:`ConfigError` if malformed)."""
    return load_problem(path, out_override=out)
