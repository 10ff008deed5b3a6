"""Derivatives assembled from phase templates equal CasADi's own on the whole NLP."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import yaml

import hybridopt
from hybridopt.transcription.phase_templates import solver_form

ROOT = Path(__file__).resolve().parent.parent


def _own_derivatives(tr) -> ca.Function:
    """CasADi's derivatives of the transcription's SX NLP, as nlpsol would build them."""
    w, f, g = tr.w, tr.f, tr.g
    sigma, lam = ca.SX.sym("sigma"), ca.SX.sym("lam", g.numel())
    hess = ca.triu(ca.hessian(sigma * f + ca.dot(lam, g), w)[0])
    return ca.Function("own", [w, sigma, lam], [f, g, ca.gradient(f, w), ca.jacobian(g, w), hess])


def _form_derivatives(form) -> ca.Function:
    sigma, lam = ca.MX.sym("sigma"), ca.MX.sym("lam", form.g.numel())
    p = ca.MX(0, 1)
    fns = form.functions
    f, grad = fns["grad_f"](form.x, p)
    g, jac = fns["jac_g"](form.x, p)
    hess = fns["hess_lag"](form.x, p, sigma, lam)
    value = ca.Function("value", [form.x], [form.f, form.g])
    fv, gv = value(form.x)
    return ca.Function("form", [form.x, sigma, lam], [fv, gv, grad, jac, hess, f, g])


@pytest.mark.unit
@pytest.mark.parametrize("name,templates", [("hopper", 3), ("slip_mech", 2), ("ball", 1),
                                            ("hopper_track_lqr", 3), ("hopper_track", 3),
                                            ("compass_gait_mech", 1)])
def test_derivatives_equal_casadis_own(name, templates):
    tr = hybridopt.load(ROOT / "configs" / f"{name}.yaml").transcribe()
    form = solver_form(tr)
    assert form is not None
    assert len({b.key for b in tr.phase_blocks}) == templates
    own, ours = _own_derivatives(tr), _form_derivatives(form)
    rng = np.random.default_rng(3)
    w = rng.uniform(-1, 1, tr.n_variables)
    both = np.isfinite(tr.lbw) & np.isfinite(tr.ubw)
    w[both] = tr.lbw[both] + rng.uniform(0.1, 0.9, both.sum()) * (tr.ubw - tr.lbw)[both]
    lam = rng.normal(size=tr.n_constraints)
    a, b = own(w, 0.7, lam), ours(w, 0.7, lam)
    for k, what in enumerate(["f", "g", "∇f", "∂g/∂w", "∇²L"]):
        assert a[k].sparsity() == b[k].sparsity(), what
        x, y = np.asarray(a[k].nonzeros()), np.asarray(b[k].nonzeros())
        assert np.allclose(x, y, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(x).max(initial=0))), what
    # the value in the gradient's and the Jacobian's Functions is the NLP's own
    assert float(b[5]) == float(a[0])
    assert np.array_equal(np.asarray(b[6]).ravel(), np.asarray(a[1]).ravel())


@pytest.mark.unit
def test_phase_rows_and_variables_tile_the_nlp():
    tr = hybridopt.load(ROOT / "configs" / "hopper.yaml").transcribe()
    blocks = tr.phase_blocks
    assert blocks[0].start == 0 and all(a.stop == b.start for a, b in zip(blocks, blocks[1:]))
    assert [b.key[0] for b in blocks] == ["stance", "flight"] * 3 + ["stance"]
    # the first and middle stances are alike; the last leaves out the rows its final values give
    keys = [b.key for b in blocks]
    assert keys[0] == keys[2] == keys[4] != keys[6] and keys[1] == keys[3] == keys[5]


@pytest.mark.unit
def test_nothing_shared_keeps_casadis_own():
    tr = hybridopt.load(ROOT / "configs" / "cartpole.yaml").transcribe()  # one phase
    assert solver_form(tr) is None


@pytest.mark.unit
def test_a_time_dependent_phase_reaches_the_durations_before_it():
    # hopper_track's cost tracks a reference in time: its phases' templates take t0
    from hybridopt.transcription.phase_templates import _template

    tr = hybridopt.load(ROOT / "configs" / "hopper_track.yaml").transcribe()
    assert _template(tr, 0).timed and _template(tr, 4).timed


@pytest.mark.unit
def test_fixed_durations_enter_the_key(tmp_path):
    # the three flights fixed at 0.3, 0.3 and 0.4 s: the first two share a template, the third not
    data = yaml.safe_load((ROOT / "configs" / "hopper.yaml").read_text())
    data["sequence"] = [{"mode": "stance", "duration": [0.2, 0.5]}]
    for T in (0.3, 0.3, 0.4):
        data["sequence"] += [{"mode": "flight", "duration": T}, {"mode": "stance", "duration": [0.2, 0.5]}]
    path = tmp_path / "hopper_fixed.yaml"
    path.write_text(yaml.safe_dump(data))
    tr = hybridopt.load(path).transcribe()
    flights = [b.key for b in tr.phase_blocks[1::2]]
    assert flights[0] == flights[1] != flights[2]
    assert flights[0][3] == 0.3 and flights[2][3] == 0.4
    _assert_equal_derivatives(tr)


@pytest.mark.unit
def test_a_time_dependent_cost_after_fixed_and_free_durations(tmp_path):
    # t in the running cost: every phase's template takes t0, which sums fixed and free durations
    data = yaml.safe_load((ROOT / "configs" / "hopper.yaml").read_text())
    data["sequence"] = [{"mode": "stance", "duration": [0.2, 0.5]}]
    for T in (0.3, [0.25, 0.5], 0.3):
        data["sequence"] += [{"mode": "flight", "duration": T}, {"mode": "stance", "duration": [0.2, 0.5]}]
    data["cost"] = {"running": "F^2 + tau^2 + 10 * t * zb^2"}
    path = tmp_path / "hopper_timed.yaml"
    path.write_text(yaml.safe_dump(data))
    tr = hybridopt.load(path).transcribe()
    from hybridopt.transcription.phase_templates import _template

    assert _template(tr, 1).timed
    _assert_equal_derivatives(tr)


def _assert_equal_derivatives(tr) -> None:
    form = solver_form(tr)
    assert form is not None
    own, ours = _own_derivatives(tr), _form_derivatives(form)
    w = np.clip(np.linspace(-0.5, 0.5, tr.n_variables), np.maximum(tr.lbw, -1), np.minimum(tr.ubw, 1))
    lam = np.linspace(-1, 1, tr.n_constraints)
    a, b = own(w, 1.0, lam), ours(w, 1.0, lam)
    for k in range(5):
        assert a[k].sparsity() == b[k].sparsity()
        assert np.allclose(np.asarray(a[k].nonzeros()), np.asarray(b[k].nonzeros()), rtol=1e-12, atol=1e-9)


@pytest.mark.solve
def test_solve_with_templates_equals_solve_without():
    from hybridopt.solve.guess import initial_point
    from hybridopt.solve.ipopt import build_solver, ipopt_options, solve_nlp

    problem = hybridopt.load(ROOT / "configs" / "hopper.yaml")
    results = []
    for templates in (True, False):
        tr = problem.transcribe()
        nlp = tr.nlp()
        if not templates:
            nlp.solver_form = None
        solver = build_solver(nlp, ipopt_options({**tr.solver_defaults, **problem.solver}, False))
        results.append(solve_nlp(solver, initial_point(problem, tr), tr.lbw, tr.ubw, tr.lbg, tr.ubg))
    a, b = results
    assert a.success and b.success
    assert a.objective == b.objective and a.iterations == b.iterations
    assert np.array_equal(a.w, b.w)


@pytest.mark.unit
def test_check_names_the_kinds_of_phase():
    tr = hybridopt.load(ROOT / "configs" / "hopper.yaml").transcribe()
    assert tr.size_lines()[1].split() == ["7", "phases", "of", "3", "kinds:", "derivatives", "built",
                                          "once", "a", "kind"]
    tr = hybridopt.load(ROOT / "configs" / "cartpole.yaml").transcribe()
    assert len(tr.size_lines()) == 1


@pytest.mark.unit
def test_expensive_dynamics_are_differentiated_at_the_points():
    """compass_gait_mech (one phase, a mass-matrix solve of 406 instructions in f and in its
    contact-force constraints): its template goes through the points' own derivatives."""
    from hybridopt.transcription import point_derivatives
    from hybridopt.transcription.phase_templates import _template

    tr = hybridopt.load(ROOT / "configs" / "compass_gait_mech.yaml").transcribe()
    assert point_derivatives.heavy(tr, 0)
    t = _template(tr, 0)
    assert t.hessian.name() == "phase_h" and t.hessian.class_name() == "MXFunction"
    tr = hybridopt.load(ROOT / "configs" / "hopper.yaml").transcribe()
    assert not point_derivatives.heavy(tr, 0) and _template(tr, 0).hessian.class_name() == "SXFunction"
