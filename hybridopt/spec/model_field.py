"""The problem file's ``model:`` field: which model, built how, bound to the file's ``params``."""

from __future__ import annotations

import importlib
import pkgutil
from pathlib import Path

import hybridopt.problems as pkg
from hybridopt.models import ContactModel, HybridModel, ModelError
from hybridopt.models.mechanical import MechanicalModel
from hybridopt.spec import inline, mechanics
from hybridopt.spec.diagnostics import Report, check_mapping
from hybridopt.spec.model_files import build_model, import_model_file
from hybridopt.spec.values import constant


def _builtin_names() -> list[str]:
    return sorted(m.name for m in pkgutil.iter_modules(pkg.__path__) if not m.name.startswith("_"))


def _model_from_module(report: Report, value: str, base: Path) -> HybridModel | ContactModel | None:
    """Return the model a built-in name or a .py file (relative to ``base``) builds."""
    path, label = ("model",), repr(value)
    if value.endswith(".py"):
        file = (base / value).resolve()
        label = str(file)
        if not file.is_file():
            report.error(path, f"expected a Python model file, found no file at {file}")
            return None
        module, why = import_model_file(file)  # runs the file: spec/model_files.py
        if why:
            report.error(path, why)
            return None
    else:
        if not value.isidentifier():
            report.expected(path, "a built-in model name, a .py file or an inline mapping", value)
            return None
        try:
            module = importlib.import_module(f"hybridopt.problems.{value}")
        except ModuleNotFoundError as exc:
            if exc.name != f"hybridopt.problems.{value}":
                raise
            report.error(path, f"unknown built-in model {value!r}; built-in models are: "
                         f"{', '.join(_builtin_names()) or '(none)'}")
            return None
    model, why = build_model(module, label, (HybridModel, ContactModel, MechanicalModel))
    if why:
        report.error(path, why)
        return None
    return model


def resolve_model(report: Report, data: dict, base: Path, name: str, method: str):
    """Return the file's model bound to its ``params`` (None, with the errors in ``report``):
    a built-in name, a .py file, an inline mapping or a ``mechanics:`` description, of the kind
    ``method`` needs."""
    if "model" not in data:
        report.error((), "missing required key 'model'")
        return None
    value = data["model"]
    if isinstance(value, str):
        model = _model_from_module(report, value, base)
    elif isinstance(value, dict) and "mechanics" in value:
        model = mechanics.build_mechanical(report, ("model",), value, name, method)
    elif isinstance(value, dict):
        builder = inline.build_contact if method == "contact-implicit" else inline.build_hybrid
        model = builder(report, ("model",), value, name)
    else:
        report.expected(("model",), "a built-in model name, a .py path or an inline mapping", value)
        return None
    if isinstance(model, MechanicalModel):  # one description serves both methods
        model = mechanics.for_method(report, model, method)
    if model is None:
        return None
    want = ContactModel if method == "contact-implicit" else HybridModel
    if not isinstance(model, want):
        kind = "a contact model (coordinates, contacts)" if want is ContactModel else \
            "a hybrid model (states, modes)"
        report.error(("model",), f"method {method!r} needs {kind}, found a {model.kind} model")
        return None
    params = data.get("params", {}) or {}
    if check_mapping(report, ("params",), params) is None:
        return None
    overrides = {}
    for k, v in params.items():
        if k not in model.param_defaults:
            report.error(("params", k), f"unknown parameter {k!r}; the model's parameters are: "
                         f"{', '.join(model.param_names) or '(none)'}")
        else:
            c = constant(report, ("params", k), v, {})
            if c is not None:
                overrides[k] = c
    if not report.ok:
        return None
    try:
        return model.bind(overrides)
    except ModelError as exc:
        report.error(("params",), str(exc))
        return None
