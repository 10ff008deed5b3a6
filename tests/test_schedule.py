"""``hybridopt schedule``: a contact schedule as a hybrid sequence, from checked input only."""

from __future__ import annotations

import json

import pytest
import yaml
from conftest import no_internal_failure, run_cli

pytestmark = pytest.mark.solve

SCHEDULE = [{"mode": "free", "t0": 0.0, "t1": 0.3, "knots": [0, 3]},
            {"mode": "contact: yes", "t0": 0.3, "t1": 1.0, "knots": [3, 10]},
            {"mode": "on", "t0": 1.0, "t1": 1.2, "knots": [10, 12]}]


def _summary(tmp_path, schedule) -> str:
    path = tmp_path / "summary.json"
    path.write_text(json.dumps({"contact_schedule": schedule}))
    return str(path)


@pytest.mark.parametrize("slack", ["nan", "inf", "-0.5", "1.5"])
def test_a_slack_outside_0_1_is_refused(tmp_path, capsys, slack):
    rc, out, err = run_cli(capsys, "schedule", _summary(tmp_path, SCHEDULE), "--slack", slack)
    assert rc == 2 and "--slack" in err
    assert "nan" not in out


def test_mode_names_are_quoted_so_the_snippet_reads_back(tmp_path, capsys):
    rc, out, err = run_cli(capsys, "schedule", _summary(tmp_path, SCHEDULE))
    assert rc == 0, err
    seq = yaml.safe_load(out)["sequence"]
    assert [p["mode"] for p in seq] == ["free", "contact: yes", "on"]  # not True, not a mapping


@pytest.mark.parametrize("schedule", [
    {"mode": "free"},
    [1, 2],
    [{"mode": "free", "t0": 0.0, "t1": 0.3}],
    [{"mode": ["free"], "t0": 0.0, "t1": 0.3, "knots": [0, 3]}],
    [{"mode": "free", "t0": "zero", "t1": 0.3, "knots": [0, 3]}],
    [{"mode": "free", "t0": 0.0, "t1": 0.3, "knots": [0]}],
])
def test_a_malformed_contact_schedule_is_exit_2(tmp_path, capsys, schedule):
    rc, _, err = run_cli(capsys, "schedule", _summary(tmp_path, schedule))
    assert rc == 2 and "contact_schedule" in err and no_internal_failure(err)
