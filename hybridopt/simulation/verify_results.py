"""Verify a results directory: read its files, load the problem file, replay the stored trajectory."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from hybridopt.errors import VerificationFailure
from hybridopt.models import ContactModel
from hybridopt.output import files
from hybridopt.output.files import MANIFEST, OutputDir
from hybridopt.simulation.plans import Plan, PlanError
from hybridopt.simulation.result_files import consistency_problems, read_table
from hybridopt.simulation.verify import VerifyOptions, verify_contact, verify_plan
from hybridopt.spec.model_files import model_code_refused
from hybridopt.spec.problem_file import load_problem


def verify_directory(directory: str | Path, problem_file: str | Path | None = None,
                     options: VerifyOptions | None = None, write: bool = True) -> dict[str, Any]:
    """Verify the results in ``directory``; the model comes from ``problem_file`` or the summary's source."""
    directory = Path(directory)
    if not directory.is_dir():
        raise PlanError(f"{directory}: not a directory (expected the output directory of a solve)")
    if OutputDir(directory).state() == "writing":
        raise PlanError(f"{directory}: the run that wrote these files was interrupted (its manifest "
                        f"{MANIFEST} marks the write unfinished); run the solve again")
    summary_path = directory / "summary.json"
    summary = files.read_summary(summary_path)
    if problem_file is None:
        problem_file = summary.get("source")
        if not isinstance(problem_file, str) or not problem_file:
            raise PlanError(f"{directory}: summary.json does not name the problem file; pass --problem FILE")
        if not Path(problem_file).is_file():
            raise PlanError(f"{directory}: the problem file {problem_file} named by summary.json is gone; "
                            "pass --problem FILE")
        # a path read from the results: its YAML is read, but no model code it names is run
        with model_code_refused(f"verify runs a model's Python code only from a problem file given "
                                f"on the command line; pass --problem {problem_file}"):
            problem = load_problem(problem_file)
    else:
        problem = load_problem(problem_file)
    names = [*problem.model.state_names, *problem.model.input_names]
    problems = consistency_problems(directory, names, summary)
    if problems:
        raise VerificationFailure([f"{directory}: the result files disagree: {p}" for p in problems])
    if isinstance(problem.model, ContactModel):
        block = _verify_contact_directory(problem.model, directory, options)
    else:
        plan = Plan.from_files(directory, problem.model)
        block = verify_plan(problem.model, plan, options)
    if write and summary_path.is_file():  # under the directory's lock, journaled like a solve's files
        guard = OutputDir(directory)
        guard.begin(["summary.json"], replace=False)
        summary["verification"] = block
        guard.commit([files.write_json(summary_path, summary)])
    return block


def _verify_contact_directory(model: ContactModel, directory: Path,
                              options: VerifyOptions | None) -> dict[str, Any]:
    path = directory / "solution.csv"
    if not path.is_file():
        raise PlanError(f"{path}: no such file")
    table = read_table(path, ["t", *model.state_names, *model.input_names])
    if len(table) < 2:
        raise PlanError(f"{path}: one row; a replay needs a trajectory over time")
    X = np.array([table.columns[n] for n in model.state_names])
    U = np.array([table.columns[n] for n in model.input_names]).reshape(model.nu, X.shape[1])
    forces = {k: table.columns[k] for k in table.header if k.endswith(".normal")}
    labels = table.columns.get("mode")
    return verify_contact(model, table.columns["t"], X, U, labels, forces, options)
