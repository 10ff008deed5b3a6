"""Atomic writes, CSV round trips, and the output-directory guard."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hybridopt.output.files import OutputDir, OutputError, read_csv, write_csv, write_json

pytestmark = pytest.mark.unit


def test_csv_round_trip_keeps_full_precision(tmp_path):
    v = [1 / 3, np.pi, 1e-17]
    write_csv(tmp_path / "a.csv", ["phase", "mode", "t"], [[0, "m", x] for x in v])
    t = read_csv(tmp_path / "a.csv")
    assert t.columns["mode"] == ["m"] * 3
    assert np.array_equal(t.columns["t"], np.array(v))


def test_no_temporary_files_left(tmp_path):
    write_json(tmp_path / "s.json", {"x": np.float64(1.5), "bad": float("inf")})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.json"]
    assert '"bad": "inf"' in (tmp_path / "s.json").read_text()


def test_foreign_files_are_not_overwritten(tmp_path):
    (tmp_path / "solution.csv").write_text("mine")
    guard = OutputDir(tmp_path)
    with pytest.raises(OutputError, match="would overwrite solution.csv, which hybridopt did not write"):
        guard.check(["solution.csv"])
    assert OutputDir(tmp_path, force=True).check(["solution.csv"]) is None  # --force: allowed
    assert (tmp_path / "solution.csv").read_text() == "mine"  # checking never touches the file


def test_own_files_may_be_rewritten(tmp_path):
    guard = OutputDir(tmp_path)
    path = write_csv(tmp_path / "solution.csv", ["t"], [[0.0]])
    guard.record([path])
    manifest = json.loads((tmp_path / ".hybridopt.json").read_text())
    assert manifest["files"] == ["solution.csv"]
    assert guard.check(["solution.csv"]) is None  # recorded: may be rewritten
    (tmp_path / "notes.txt").write_text("mine")  # ... while a file beside it that it did not write
    with pytest.raises(OutputError, match="would overwrite notes.txt"):
        guard.check(["solution.csv", "notes.txt"])
