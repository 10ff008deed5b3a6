"""Verify a results directory: read its files, load the problem file, replay the stored trajectory."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from hybridopt.models import ContactModel
from hybridopt.output import files
from hybridopt.output.files import read_csv
from hybridopt.simulation.plans import Plan, PlanError
from hybridopt.simulation.verify import VerifyOptions, verify_contact, verify_plan
from hybridopt.spec.problem_file import load_problem


def verify_directory(directory: str | Path, problem_file: str | Path | None = None,
                     options: VerifyOptions | None = None, write: bool = True) -> dict[str, Any]:
    """Verify the results in ``directory``; the model comes from ``problem_file`` or the summary's source."""
    directory = Path(directory)
    if not directory.is_dir():
        raise PlanError(f"{directory}: not a directory (expected the output directory of a solve)")
    summary_path = directory / "summary.json"
    summary = files.read_summary(summary_path)
    if problem_file is None:
        problem_file = summary.get("source")
        if not problem_file:
            raise PlanError(f"{directory}: summary.json does not name the problem file; "
                            "give it (hybridopt verify DIR --problem FILE)")
        if not Path(problem_file).is_file():
            raise PlanError(f"{directory}: the problem file {problem_file} named by summary.json is gone; "
                            "name the problem file (hybridopt verify DIR --problem FILE)")
    problem = load_problem(problem_file)
    if isinstance(problem.model, ContactModel):
        block = _verify_contact_directory(problem.model, directory, options)
    else:
        plan = Plan.from_files(directory, problem.model)
        block = verify_plan(problem.model, plan, options)
    if write and summary_path.is_file():
        summary["verification"] = block
        files.write_json(summary_path, summary)
    return block


def _verify_contact_directory(model: ContactModel, directory: Path,
                              options: VerifyOptions | None) -> dict[str, Any]:
    path = directory / "solution.csv"
    if not path.is_file():
        raise PlanError(f"{path}: no such file")
    try:
        table = read_csv(path)
    except ValueError as exc:
        raise PlanError(str(exc)) from None
    missing = [n for n in ["t", *model.state_names, *model.input_names] if n not in table.header]
    if missing:
        raise PlanError(f"{path}: no column for {', '.join(missing)}")
    X = np.array([table.columns[n] for n in model.state_names])
    U = np.array([table.columns[n] for n in model.input_names]).reshape(model.nu, X.shape[1])
    forces = {k: table.columns[k] for k in table.header if k.endswith(".normal")}
    labels = table.columns.get("mode")
    return verify_contact(model, table.columns["t"], X, U, labels, forces, options)
