"""Python model files: whatever one does wrong is an exit-2 error naming the file and the line."""

from __future__ import annotations

import pytest
from conftest import no_internal_failure, run_cli

pytestmark = pytest.mark.solve

SEQUENCE = "sequence: [{mode: a, knots: 3, duration: 1.0}]\n"

MODELS = {
    "raises": ("def build():\n    x = 1\n    return x / 0\n", 3, "ZeroDivisionError"),
    "exit3": ("import sys\n\ndef build():\n    sys.exit(3)\n", 4, "sys.exit(3)"),
    "exit0_on_import": ("raise SystemExit(0)\n", 1, "sys.exit(0)"),
    "import_error": ("import no_such_module_here\n", 1, "no_such_module_here"),
    "syntax": ("def build(:\n    pass\n", 1, "SyntaxError"),
}


@pytest.mark.parametrize("case", sorted(MODELS))
def test_a_failing_model_file_is_exit_2_naming_file_and_line(tmp_path, capsys, case):
    code, line, words = MODELS[case]
    (tmp_path / "m.py").write_text(code)
    (tmp_path / "p.yaml").write_text("model: m.py\n" + SEQUENCE)
    rc, _, err = run_cli(capsys, "check", tmp_path / "p.yaml")
    assert rc == 2, err
    assert str(tmp_path / "m.py") in err and f"line {line}" in err and words in err
    assert no_internal_failure(err)


def test_sys_exit_in_a_model_does_not_exit_hybridopt(tmp_path, capsys):
    (tmp_path / "m.py").write_text("import sys\n\ndef build():\n    sys.exit(0)\n")
    (tmp_path / "p.yaml").write_text("model: m.py\n" + SEQUENCE)
    rc, _, err = run_cli(capsys, "solve", tmp_path / "p.yaml", "--out", tmp_path / "o")
    assert rc == 2 and "sys.exit(0)" in err


@pytest.mark.parametrize("ret, words", [("None", "returned None"), ("[1, 2]", "returned a list object")])
def test_a_wrong_return_type_is_named_in_plain_words(tmp_path, capsys, ret, words):
    (tmp_path / "m.py").write_text(f"def build():\n    return {ret}\n")
    (tmp_path / "p.yaml").write_text("model: m.py\n" + SEQUENCE)
    rc, _, err = run_cli(capsys, "check", tmp_path / "p.yaml")
    assert rc == 2 and words in err and "HybridModel" in err
    assert "NoneType" not in err


def test_a_casadi_error_in_a_model_names_no_casadi_source_file(tmp_path, capsys):
    (tmp_path / "m.py").write_text("import casadi as ca\n\ndef build():\n"
                                   "    return ca.SX.sym('x', 2) + ca.SX.sym('y', 3)\n")
    (tmp_path / "p.yaml").write_text("model: m.py\n" + SEQUENCE)
    rc, _, err = run_cli(capsys, "check", tmp_path / "p.yaml")
    assert rc == 2 and "line 4" in err and ".cpp" not in err


def test_a_python_contact_model_with_a_singular_mass_matrix_is_refused(tmp_path, capsys):
    (tmp_path / "m.py").write_text(
        "from hybridopt.models import ContactModel\n\ndef build():\n"
        "    m = ContactModel('s')\n    x, y = m.coordinate('x'), m.coordinate('y')\n"
        "    m.velocity('vx'), m.velocity('vy')\n    m.set_mass([[1, 0], [0, 0]])\n"
        "    m.set_forces({'vy': -9.81})\n    m.add_contact('ground', y, x, 0.5)\n    return m\n")
    (tmp_path / "p.yaml").write_text("model: m.py\nmethod: contact-implicit\n"
                                     "horizon: {knots: 5, duration: 1.0}\n"
                                     "initial: {x: 0, y: 0.5, vx: 0, vy: 0}\n")
    rc, _, err = run_cli(capsys, "check", tmp_path / "p.yaml")
    assert rc == 2 and "positive definite" in err, err
