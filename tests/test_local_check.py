"""The local check: each interval re-integrated from its own knot, against closed forms."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from conftest import DATA, write_variant

import hybridopt
from hybridopt.simulation.local_check import growth_rate, local_errors
from hybridopt.simulation.plans import Plan
from hybridopt.simulation.verify import verify_solution

pytestmark = pytest.mark.solve

ORDERS = {"trapezoidal": 2, "hermite-simpson": 4, "radau": 5}
RADAU3 = np.array([(4 - math.sqrt(6)) / 10, (4 + math.sqrt(6)) / 10, 1.0])
#: where each scheme's input interpolant passes, as (point offsets in the interval, τ): linear
#: through the knots, quadratic through knot-midpoint-knot, and for Radau through the three
#: collocation points (not the interval's start, whose input no defect uses)
INPUT_POINTS = {"trapezoidal": ([0, 1], np.array([0.0, 1.0])),
                "hermite-simpson": ([0, 1, 2], np.array([0.0, 0.5, 1.0])),
                "radau": ([1, 2, 3], RADAU3)}


def _exact_interval(x0: float, h: float, nodes: np.ndarray, u: np.ndarray) -> float:
    """x(h) of x' = -x + p(t) from x(0) = x0, p the polynomial through (nodes·h, u), in closed form.

    A polynomial particular solution q = p - p' + p'' - ... solves q' + q = p, so
    x(t) = q(t) + (x0 - q(0)) e^{-t}.
    """
    p = np.polynomial.Polynomial.fit(nodes * h, u, len(nodes) - 1, domain=[0, h], window=[0, h])
    q, d = p.copy(), p.deriv()
    sign = -1.0
    while d.degree() > 0 or abs(d.coef[0]) > 0:
        q = q + sign * d
        if d.degree() == 0:
            break
        d, sign = d.deriv(), -sign
    return float(q(h) + (x0 - q(0.0)) * math.exp(-h))


def _solve(tmp_path, scheme: str, knots: int):
    path = write_variant(DATA / "hypersensitive.yaml", tmp_path, scheme, knots)
    problem = hybridopt.load(path)
    sol = problem.solve(verify=False)
    assert sol.success
    return problem, sol


@pytest.mark.parametrize("scheme", sorted(ORDERS))
def test_local_error_matches_the_closed_form_and_falls_at_the_order(tmp_path, scheme):
    # x' = -x + u: on each interval the replay with the scheme's input polynomial has a closed form
    summed = []
    for knots in (20, 40, 80):
        problem, sol = _solve(tmp_path, scheme, knots)
        plan = Plan.from_solution(sol)
        (pe,) = local_errors(problem.model, plan)
        ph = plan.phases[0]
        s = ph.stride
        offsets, nodes = INPUT_POINTS[scheme]
        kt = ph.points_t[::s]
        true = np.empty(knots)
        for k in range(knots):
            h = kt[k + 1] - kt[k]
            u = ph.points_U[0, [k * s + j for j in offsets]]
            true[k] = ph.points_X[0, (k + 1) * s] - _exact_interval(ph.points_X[0, k * s], h, nodes, u)
        est = pe.errors[0]
        big = np.abs(true) > 1e-11  # above the NLP's own tolerance
        assert big.sum() >= knots // 2
        ratio = est[big] / true[big]
        assert np.all((ratio > 1 / 3) & (ratio < 3)), ratio
        assert np.max(np.abs(est - true)) < 1e-2 * np.max(np.abs(true)) + 5e-11  # CVODES floor
        summed.append(float(np.sum(np.abs(est))))
        block = sol.summary["discretization_error"]
        assert block["phases"][0]["max_local_error"] == pytest.approx(np.max(np.abs(est)), rel=1e-9)
        assert "local re-integration" in block["estimator"]
    observed = [math.log2(a / b) for a, b in zip(summed, summed[1:])]
    print(scheme, "summed local error", summed, "observed orders", observed)
    assert abs(observed[-1] - ORDERS[scheme]) < 0.4, observed


def test_growth_rate_tells_exponential_from_linear_drift():
    t = np.linspace(0, 4, 200)
    assert growth_rate(t, 1e-4 * np.exp(3.0 * t)) == pytest.approx(3.0, rel=1e-6)
    assert growth_rate(t, 1e-3 * t) < 1.7 / 4  # ln 1.5 / (T/4) for a linear drift
    # an instability that sets in at the end: the largest window sees its rate
    late = 1e-4 * np.exp(np.maximum(0.0, 5.0 * (t - 3.0)))
    assert growth_rate(t, late) == pytest.approx(5.0, rel=1e-6)
    assert growth_rate(t, np.full_like(t, 1e-9)) == 0.0  # below the noise floor


@pytest.fixture(scope="module")
def acrobot():
    sol = hybridopt.load(DATA / "acrobot.yaml").solve()
    assert sol.success, sol.summary["status"]
    return sol


def test_acrobot_passes_with_the_global_drift_informational(acrobot):
    block = acrobot.summary["verification"]
    assert block["ok"], block["message"]
    assert block["local"]["ok"] and block["phase_replay"]["ok"]
    glob = block["global"]
    # the open-loop replay leaves tolerance (the upright is unstable) and that is explained
    assert glob["status"] == "informational" and not glob["ok"]
    assert glob["leaves_tolerance_at"] is not None and glob["growth_rate"] > 1.0
    assert glob["linearization_growth_rate"] > 1.0
    assert "informational" in block["message"]


def test_acrobot_with_inputs_perturbed_5_percent_fails_the_local_check(acrobot):
    bad = copy.copy(acrobot)
    bad.summary = dict(acrobot.summary)
    bad.phases = [copy.copy(p) for p in acrobot.phases]
    for p in bad.phases:
        p.points_U = p.points_U * 1.05
    block = verify_solution(bad)
    assert not block["ok"] and not block["local"]["ok"]
    f = block["local"]["failures"][0]
    assert f["summed_error"] > 2 * f["tolerance"]
    assert "local error too large in phase 0 (swing)" in block["message"]
    assert f"interval {f['interval']}" in block["message"]


@pytest.fixture(scope="module")
def ball():
    sol = hybridopt.load(DATA.parent.parent / "configs" / "ball.yaml").solve()
    assert sol.success and sol.summary["verification"]["phase_replay"]["ok"]
    return sol


def _scaled_start(sol, phase: int, state: str, factor: float):
    bad = copy.copy(sol)
    bad.summary = dict(sol.summary)
    bad.phases = [copy.copy(p) for p in sol.phases]
    j = sol.state_names.index(state)
    bad.phases[phase].points_X = sol.phases[phase].points_X.copy()
    bad.phases[phase].points_X[j, 0] *= factor
    return verify_solution(bad)


def test_a_phase_replay_that_lands_late_fails(ball):
    # the second arc started 50 % faster upwards lands far later than its planned impact
    block = _scaled_start(ball, 1, "vz", 1.5)
    rep = block["phase_replay"]
    assert not rep["ok"] and not block["ok"]
    (bad,) = [p for p in rep["phases"] if not p["ok"]]
    assert bad["phase"] == 1 and bad["kind"] == "guard"
    assert bad["reason"].startswith("guard ground crossed at t = ") or "not crossed" in bad["reason"]
    assert "phase 1 (flight) replayed from its first knot" in block["message"]


def test_a_guard_crossed_before_the_end_fails_the_last_phase(ball):
    # the last arc started at half its speed hits the ground well before the planned end
    block = _scaled_start(ball, 2, "vz", 0.5)
    (bad,) = [p for p in block["phase_replay"]["phases"] if not p["ok"]]
    assert bad["phase"] == 2 and bad["kind"] == "end"
    assert "before the phase's planned end" in bad["reason"]


@pytest.mark.parametrize("scheme", sorted(ORDERS))
def test_integrator_chains_have_no_local_error_with_the_schemes_interpolant(tmp_path, scheme):
    # x' = u (lq_decay): every scheme integrates its own input polynomial exactly (trapezoid on a
    # line, Simpson on a parabola, Radau quadrature on degree d-1), so the local error is the
    # NLP tolerance only — and it is not, if the inputs are interpolated otherwise (knots only)
    from hybridopt.simulation.plans import PlannedPhase

    path = write_variant(DATA / "lq_decay.yaml", tmp_path, scheme, 10)
    problem = hybridopt.load(path)
    sol = problem.solve(verify=False)
    plan = Plan.from_solution(sol)
    (pe,) = local_errors(problem.model, plan)
    exact = np.max(np.abs(pe.errors))
    assert exact < 1e-9
    if scheme != "trapezoidal":
        s = plan.phases[0].stride
        knots_only = Plan(plan.state_names, plan.input_names, "knots", [
            PlannedPhase(p.index, p.mode, p.points_t[::s], p.points_X[:, ::s], p.points_U[:, ::s], 1)
            for p in plan.phases])
        (linear,) = local_errors(problem.model, knots_only)
        assert np.max(np.abs(linear.errors)) > max(1e-7, 100 * exact)


def _one_mode_model(tmp_path, name: str, declarations: str, dynamics: str, initial: str, cost: str):
    """Return the bound model of a problem file with one mode ``run`` (10 knots over 1 s)."""
    path = tmp_path / f"{name}.yaml"
    path.write_text(f"name: {name}\nmodel:\n{declarations}  modes:\n    run:\n      dynamics: {dynamics}\n"
                    f"sequence:\n  - {{mode: run, knots: 10, duration: 1.0}}\ninitial: {initial}\n"
                    f"cost: {{running: {cost}}}\n")
    return hybridopt.load(path).model


def test_stiff_phase_falls_back_to_bdf_with_the_same_local_errors(tmp_path, monkeypatch):
    """x' = -k (x - u), k = 1e6: Adams' functional iteration cannot take the 0.1 s intervals
    (it needs steps ~1/k, beyond CVODES's step budget), the phase is re-integrated by BDF; a
    plan on the exact solution x = u + (x0 - u) e^{-kt} with one knot off by 1e-3 has that
    local error there and none elsewhere (to the integrator's tolerance)."""
    from hybridopt.simulation import local_check
    from hybridopt.simulation.plans import PlannedPhase

    model = _one_mode_model(tmp_path, "stiff", "  states: [x]\n  inputs: [u]\n  params: {k: 1.0e6}\n",
                            '{x: "-k*(x - u)"}', "{x: 1}", '"u^2"')
    t = np.linspace(0.0, 1.0, 11)
    X = (0.5 + 0.5 * np.exp(-1e6 * t))[None, :]
    X[0, 4] += 1e-3
    plan = Plan(["x"], ["u"], "trapezoidal", [PlannedPhase(0, "run", t, X, np.full((1, 11), 0.5), 1)])
    tried = []
    stacked, per_interval = local_check._stacked_integrator, local_check._interval_integrator

    def spy_stacked(*args):
        tried.append("adams")
        return stacked(*args)

    def spy_bdf(*args):
        tried.append("bdf")
        return per_interval(*args)

    monkeypatch.setattr(local_check, "_stacked_integrator", spy_stacked)
    monkeypatch.setattr(local_check, "_interval_integrator", spy_bdf)
    (pe,) = local_errors(model, plan)
    assert tried == ["adams", "bdf"]  # Adams failed, BDF did it
    local_errors(model, plan)
    assert tried == ["adams", "bdf", "bdf"]  # and the mode's next phases go to BDF at once
    expected = np.zeros(10)
    expected[3] = 1e-3  # the interval into the perturbed knot
    # the interval out of it starts 1e-3 off and decays back within 0.1 s: no error there
    assert np.max(np.abs(pe.errors[0] - expected)) < 1e-9


@pytest.mark.parametrize("stack", [4, 32])
def test_stacked_intervals_end_where_each_alone_does(tmp_path, monkeypatch, stack):
    """Intervals integrated together (stacks of 4: three stacks, the last padded; or one stack)
    end each at its own exact end state: x'' = -x from its own start over its own length (the
    rotation by h_k), to the local check's tolerance."""
    from hybridopt.simulation import local_check
    from hybridopt.simulation.plans import PlannedPhase

    model = _one_mode_model(tmp_path, "spring", "  states: [x, v]\n", '{x: v, v: "-x"}', "{x: 1, v: 0}",
                            '"x^2"')
    monkeypatch.setattr(local_check, "STACK", stack)
    local_check._CACHE.pop(model, None)
    rng = np.random.default_rng(7)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.05, 0.3, 10)])
    X = rng.normal(size=(2, 11))  # every knot its own start: an interval read from the wrong column fails
    plan = Plan(["x", "v"], [], "trapezoidal", [PlannedPhase(0, "run", t, X, np.zeros((0, 11)), 1)])
    (pe,) = local_errors(model, plan)
    h = np.diff(t)
    exact = np.vstack([X[0, :-1] * np.cos(h) + X[1, :-1] * np.sin(h),
                       -X[0, :-1] * np.sin(h) + X[1, :-1] * np.cos(h)])
    assert np.max(np.abs(pe.errors - (X[:, 1:] - exact))) < 1e-11
