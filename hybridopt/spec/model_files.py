"""Python model files: import one, call its ``build()``, and turn any failure into a file error.

``model: x.py`` runs that Python file (YAML never runs code). Whatever the file does wrong —
raises, calls ``sys.exit``, returns something that is not a model — becomes one message naming
the model file and the line in it where it happened; a caller may refuse model code altogether
(``verify`` does, for a problem file it found named inside a results directory).
"""

from __future__ import annotations

import contextlib
import importlib.util
import sys
import traceback
from collections.abc import Callable, Iterator
from contextvars import ContextVar
from pathlib import Path
from types import ModuleType
from typing import Any

from hybridopt.errors import plain_text

_REFUSED: ContextVar[str | None] = ContextVar("hybridopt_model_code_refused", default=None)


@contextlib.contextmanager
def model_code_refused(reason: str) -> Iterator[None]:
    """Within this block, a problem file naming a ``.py`` model is an error saying ``reason``."""
    token = _REFUSED.set(reason)
    try:
        yield
    finally:
        _REFUSED.reset(token)


def _line_in(file: Path | None, exc: BaseException) -> str:
    """Return ", line N" of the last traceback frame inside ``file`` (or of a syntax error)."""
    if isinstance(exc, SyntaxError) and exc.lineno:
        return f", line {exc.lineno}"
    line = None
    for frame in traceback.extract_tb(exc.__traceback__):
        if file is None or Path(frame.filename).resolve() == file:
            line = frame.lineno
    return f", line {line}" if line else ""


def _what(exc: BaseException) -> str:
    if isinstance(exc, SystemExit):
        return f"called sys.exit({exc.code!r}); a model file must return its model from build(), not exit"
    text = plain_text(str(exc))
    return f"raised {type(exc).__name__}" + (f": {text}" if text else "")


def _guarded(file: Path | None, label: str, fn: Callable[[], Any]) -> tuple[Any, str | None]:
    """Run ``fn``; return (its value, None) or (None, what went wrong, where)."""
    try:
        return fn(), None
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # noqa: BLE001 - a user's code may fail in any way, sys.exit included
        return None, f"{label}{_line_in(file, exc)}: {_what(exc)}"


def import_model_file(file: Path) -> tuple[ModuleType | None, str | None]:
    """Import the Python model file ``file``; return (module, None) or (None, why not)."""
    refused = _REFUSED.get()
    if refused:
        return None, f"{file} is Python code; {refused}"
    name = f"hybridopt_user_model_{abs(hash(str(file)))}"
    spec = importlib.util.spec_from_file_location(name, file)
    if spec is None or spec.loader is None:
        return None, f"{file}: not a Python module"
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    _, why = _guarded(file, f"importing {file}", lambda: spec.loader.exec_module(module))
    if why:
        sys.modules.pop(name, None)
        return None, why
    return module, None


def build_model(module: ModuleType, label: str, kinds: tuple[type, ...]) -> tuple[Any, str | None]:
    """Call ``module.build()``; return (model, None) or (None, why not) for a failure or wrong type."""
    build = getattr(module, "build", None)
    file = Path(module.__file__).resolve() if getattr(module, "__file__", None) else None
    if not callable(build):
        return None, f"model {label} has no build() function"
    model, why = _guarded(file, f"build() of model {label}", build)
    if why:
        return None, why
    if not isinstance(model, kinds):
        found = "None" if model is None else f"a {type(model).__name__} object"
        want = " or ".join(k.__name__ for k in kinds)
        return None, f"build() of model {label} returned {found}; expected a {want}"
    mass_problem = getattr(model, "mass_problem", None)  # a contact model's M(q): invertible
    why = mass_problem() if callable(mass_problem) else None
    if why:
        return None, f"model {label}: {why}"
    return model, None
