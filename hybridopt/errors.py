"""One error base for hybridopt; each error knows the exit code the command line gives it.

Exit codes: 0 converged (and verified), 1 the solver failed, 2 a bad file or bad arguments,
3 the solve converged but the solution failed its independent verification.
Every error carries one or more self-contained messages in the words of the problem file
(file, field path, line, expected, found); the CLI prints them and exits with ``exit_code``.
"""

from __future__ import annotations

EXIT_OK = 0
EXIT_SOLVER = 1
EXIT_INPUT = 2
EXIT_VERIFY = 3


class HybridoptError(Exception):
    """Base of every error hybridopt raises on purpose."""

    exit_code = EXIT_SOLVER

    def __init__(self, message: str | list[str] = ""):
        messages = list(message) if isinstance(message, list) else [message]
        super().__init__("\n".join(messages))
        self.messages = messages


class InputError(HybridoptError, ValueError):
    """Bad input: a problem file, a model, an argument, a data file (exit 2)."""

    exit_code = EXIT_INPUT


class FileError(InputError):
    """One or more errors in a problem file, each a self-contained sentence."""


class ModelError(InputError):
    """A model definition that is inconsistent (unknown name, wrong dependency, ...)."""


class OutputError(InputError):
    """An output that cannot be written without destroying something a user wrote."""


class GuessError(InputError):
    """A guess file that cannot seed this problem (missing columns, no rows)."""


class ResultError(InputError):
    """A results directory that cannot be read (missing or malformed files)."""


class SolverFailure(HybridoptError):
    """The solver ran and did not converge, or could not run on a valid problem (exit 1)."""


class VerificationFailure(HybridoptError):
    """A replay or check of a solution could not be carried out (exit 1)."""


class UnverifiedSolution(HybridoptError):
    """The solver converged but the solution failed its verification (exit 3; files are written)."""

    exit_code = EXIT_VERIFY
