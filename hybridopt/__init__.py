"""hybridopt: trajectory optimization of hybrid systems on CasADi + Ipopt, with checked answers.

``hybridopt.load(path)`` returns the :class:`Problem` in a problem file; ``problem.solve()``
its :class:`Solution`. The names load on first use, so ``hybridopt --version`` and the CLI's
start do not pay for CasADi, numpy and matplotlib until a command needs them.
"""

from __future__ import annotations

from importlib import import_module
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from hybridopt.solve.problem import Problem
    from hybridopt.solve.solution import Solution
    from hybridopt.spec.diagnostics import ConfigError

__all__ = ["ConfigError", "Problem", "Solution", "load"]
__version__ = "0.1.0"

_LAZY = {"ConfigError": "hybridopt.spec.diagnostics", "Problem": "hybridopt.solve.problem",
         "Solution": "hybridopt.solve.solution"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'hybridopt' has no attribute {name!r}")


def load(path: str | Path, out: str | None = None) -> Problem:
    """Return the problem in the YAML file ``path`` (raises :class:`ConfigError` if malformed)."""
    return import_module("hybridopt.spec.problem_file").load_problem(path, out_override=out)
