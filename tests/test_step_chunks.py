"""Known-answer tests of the event simulator's fast path (many RK45 steps a CasADi call,
event root finding in CasADi) and of the plan interpolant it evaluates."""

from __future__ import annotations

import bisect
import math

import numpy as np
import pytest
from test_simulation import H0, E, G, ball, brick  # the ball and the friction brick of the simulators' tests

from hybridopt.models import HybridModel
from hybridopt.simulation import events, fast_path, step_chunks, time_stepping
from hybridopt.simulation.events import SimOptions, simulate_hybrid
from hybridopt.simulation.local_check import growth_rate, linear_growth_rate, phase_replays
from hybridopt.simulation.plans import Plan, PlanInput, PlannedPhase
from hybridopt.simulation.time_stepping import QPOptions, TimeStepper
from hybridopt.simulation.verify import VerifyOptions, _replay

pytestmark = pytest.mark.unit



def oscillator() -> HybridModel:
    """x' = v, v' = −x + u: one mode, no guard."""
    m = HybridModel("osc")
    x, v = m.state("x"), m.state("v")
    u = m.input("u")
    m.add_mode("free", {"x": v, "v": -x + u})
    return m


def _plan(scheme: str, stride: int, t: np.ndarray, u: np.ndarray) -> Plan:
    return Plan(["x", "v"], ["u"], scheme,
                [PlannedPhase(0, "free", t, np.zeros((2, t.size)), u[None, :], stride)])


def _counted(monkeypatch) -> list[int]:
    """Count the fast path's calls (a test that it ran at all)."""
    calls = [0]
    orig = events._HybridRun.fast_steps

    def counted(self, *args):
        calls[0] += 1
        return orig(self, *args)

    monkeypatch.setattr(events._HybridRun, "fast_steps", counted)
    return calls


def test_fast_path_follows_the_closed_form_with_a_linear_input(monkeypatch):
    """u = a + b t (exact for a trapezoidal plan): x = a + b t + (x0 − a) cos t + (v0 − b) sin t."""
    a, b, x0, v0 = 0.3, -0.7, 1.0, 0.5
    t = np.linspace(0.0, 6.0, 41)
    inputs = PlanInput(_plan("trapezoidal", 1, t, a + b * t))
    calls = _counted(monkeypatch)
    tr = simulate_hybrid(oscillator().bind(), [x0, v0], "free", 6.0, inputs=inputs,
                         options=SimOptions(rtol=1e-11, atol=1e-13, output_times=tuple(t)))
    assert calls[0] >= 1
    exact = a + b * tr.t + (x0 - a) * np.cos(tr.t) + (v0 - b) * np.sin(tr.t)
    assert np.max(np.abs(tr.state("x") - exact)) < 1e-9
    assert np.allclose(tr.t, t)
    assert np.max(np.abs(tr.u[:, 0] - (a + b * t))) < 1e-12


@pytest.mark.parametrize("scheme,stride", [("hermite-simpson", 2), ("radau", 3)])
def test_fast_path_takes_the_python_loops_steps(monkeypatch, scheme, stride):
    """The same run with the fast path and with one CasADi call a step agrees to ~rtol."""
    n = 12
    tau = np.linspace(0, 1, stride + 1) if scheme != "radau" else \
        np.array([0.0, 0.155051025721682, 0.644948974278318, 1.0])
    t = np.concatenate([k / n * 3 + tau[:-1] * 3 / n for k in range(n)] + [[3.0]])
    u = np.sin(3 * t) + 0.2 * t**2  # not a polynomial: every interval's own interpolant
    plan = _plan(scheme, stride, t, u)
    out = {}
    for fast in (True, False):
        monkeypatch.setattr(events, "FAST_PATH", fast)
        out[fast] = simulate_hybrid(oscillator().bind(), [0.2, -0.1], "free", 3.0, inputs=PlanInput(plan),
                                    options=SimOptions(rtol=1e-10, atol=1e-12, output_times=tuple(t)))
    assert np.array_equal(out[True].t, out[False].t)
    assert np.max(np.abs(out[True].x - out[False].x)) < 1e-9
    assert np.max(np.abs(out[True].u - out[False].u)) < 1e-13


def test_fast_event_times_of_a_bouncing_ball(monkeypatch):
    """Impacts at t1 + Σ 2 eʲ v1 / g, to the event tolerance, found by the CasADi root finder."""
    t1, v1 = math.sqrt(2 * H0 / G), math.sqrt(2 * G * H0)
    exact = [t1 + sum(2 * E**j * v1 / G for j in range(1, k)) for k in range(1, 6)]
    calls = _counted(monkeypatch)
    opts = SimOptions(rtol=1e-11, atol=1e-13)
    tr = simulate_hybrid(ball().bind(), [H0, 0.0], "flight", 3.0, options=opts)
    found = [ev.t for ev in tr.events if ev.kind == "guard"][:5]
    assert 1 <= calls[0] < 5  # the bounces taken inside the calls (step_jumps)
    assert np.max(np.abs(np.array(found) - exact)) < 1e-10
    monkeypatch.setattr(events, "FAST_PATH", False)
    slow = simulate_hybrid(ball().bind(), [H0, 0.0], "flight", 3.0, options=opts)
    assert np.max(np.abs(np.array(found) - [ev.t for ev in slow.events if ev.kind == "guard"][:5])) < 1e-12


@pytest.mark.parametrize("scheme,stride", [("trapezoidal", 1), ("hermite-simpson", 2), ("radau", 3)])
def test_segment_polynomials_are_the_interpolant(scheme, stride):
    """The fast path's monomial coefficients (in the interval's own time) give ``PlanInput.many``."""
    n = 5
    tau = np.linspace(0, 1, stride + 1) if scheme != "radau" else \
        np.array([0.0, 0.155051025721682, 0.644948974278318, 1.0])
    t = np.concatenate([k * 0.2 + tau[:-1] * 0.2 for k in range(n)] + [[1.0]])
    inputs = PlanInput(_plan(scheme, stride, t, np.cos(4 * t)))
    starts = np.array([0.0, 0.21, 0.55, 0.8])
    D = inputs.segment_data(starts, starts + 0.01)
    for j, s0 in enumerate(starts):
        times = s0 + np.array([0.0, 0.003, 0.01])
        tk, ih, lo, hi = D[1:5, j]
        s = (np.clip(times, lo, hi) - tk) * ih
        coef = D[5:, j]  # nu = 1: by power
        horner = sum(c * s**m for m, c in enumerate(coef))
        assert np.max(np.abs(horner - inputs.many(times)[0])) < 1e-12
        assert tk <= s0 < tk + 1 / ih


def test_contact_step_from_a_guess_reaches_the_same_fixed_point():
    """The implicit QP step started at another iterate (a plan's next knot) converges to the
    same step as from its start (the brick landing with friction)."""
    stepper = TimeStepper(brick().bind(), QPOptions(h=0.01, implicit=True))
    q, v, u = np.array([0.0, 0.004]), np.array([1.0, -0.5]), np.array([0.3])
    plain = stepper.step(q, v, u)
    warm = stepper.step(q, v, u, guess=(q + 0.01 * np.array([0.9, -0.4]), np.array([0.9, -0.4])))
    assert plain.impulse_normal[0] > 1e-3  # it lands: the contact is active
    assert np.max(np.abs(warm.v - plain.v)) < 1e-10
    assert np.max(np.abs(warm.impulse_normal - plain.impulse_normal)) < 1e-10


def test_a_one_phase_plan_shares_its_replay_with_the_global_one():
    """For one phase the phase replay is the global replay: same verdict, reason and events as
    a separate run (here a flight plan of 1 s whose ball hits the ground at √(2 H0 / g))."""
    model = ball().bind()
    t = np.linspace(0.0, 1.0, 21)
    X = np.vstack([H0 - 0.5 * G * t**2, -G * t])
    plan = Plan(["z", "vz"], [], "trapezoidal", [PlannedPhase(0, "flight", t, X, np.zeros((0, t.size)), 1)])
    opt = VerifyOptions()
    block, traj = _replay(model, plan, opt, None)
    alone = phase_replays(model, plan, opt.sim)
    shared = phase_replays(model, plan, opt.sim, None, traj)
    assert not alone["ok"] and not shared["ok"]
    a, s = alone["phases"][0], shared["phases"][0]
    assert a["reason"] == s["reason"]
    assert a["events"][0]["t"] == pytest.approx(math.sqrt(2 * H0 / G), abs=1e-10)
    assert [e["t"] for e in a["events"]] == pytest.approx([e["t"] for e in s["events"]], abs=1e-9)


def test_contact_steps_at_once_are_the_steps_one_by_one():
    """``step_many`` (each stage of all steps in one mapped call) iterates every column as
    ``step`` does: the same states, impulses and friction rounds (landing, sliding, flying)."""
    stepper = TimeStepper(brick().bind(), QPOptions(h=0.01, implicit=True))
    Q = np.array([[0.0, 0.1, 0.2, 0.3], [0.004, 0.0, 0.5, 0.0]])
    V = np.array([[1.0, 2.0, 0.0, 0.01], [-0.5, 0.0, 1.0, 0.0]])
    U = np.array([[0.3, -1.0, 0.0, 20.0]])
    many = stepper.step_many(Q, V, U, guess=(Q + 0.01 * V, V))
    for n, res in enumerate(many):
        one = stepper.step(Q[:, n], V[:, n], U[:, n], guess=(Q[:, n] + 0.01 * V[:, n], V[:, n]))
        assert np.max(np.abs(res.v - one.v)) < 1e-13
        assert np.max(np.abs(res.impulse_normal - one.impulse_normal)) < 1e-13
        assert np.max(np.abs(res.impulse_tangent - one.impulse_tangent)) < 1e-13
        assert res.iterations == one.iterations
    assert many[1].impulse_normal[0] > 0 and many[2].impulse_normal[0] == 0  # in contact; flying


def _brick_stepper(implicit: bool) -> TimeStepper:
    return TimeStepper(brick().bind(), QPOptions(h=0.01, implicit=implicit))


@pytest.mark.parametrize("rounds", [1, 3])
@pytest.mark.parametrize("implicit", [False, True])
def test_fused_step_is_the_numpy_step(monkeypatch, rounds, implicit):
    """The fused Functions (terms, normal QP and the first friction rounds in one call; later
    rounds one a call) give the step of the numpy formulation (``terms`` + ``_solve``)."""
    monkeypatch.setattr(time_stepping, "FUSED_ROUNDS", rounds)
    stepper = _brick_stepper(implicit)
    h = stepper.opt.h
    iterations = []
    for q, v, u in [([0.0, 0.004], [1.0, -0.5], [0.3]), ([0.1, 0.0], [2.0, 0.0], [-1.0]),
                    ([0.0, 0.0], [0.01, 0.0], [20.0])]:
        q, v, u = np.array(q), np.array(v), np.array(u)
        q_lin, v_lin = q, v
        for _ in range(stepper.opt.implicit_iters if implicit else 1):  # the reference loop
            M, F, phi_lin, Jn, Jt = stepper.terms(q_lin, v_lin, u)
            phi = phi_lin + Jn @ (q - q_lin)
            v_ref, lam_ref, beta_ref, it_ref = stepper._solve(M, M @ v + h * F, phi, Jn, Jt)
            change = np.max(np.abs(v_ref - v_lin))
            q_lin, v_lin = q + h * v_ref, v_ref
            if change <= stepper.opt.implicit_tol * max(1.0, np.max(np.abs(v_ref))):
                break
        res = stepper.step(q, v, u)
        assert np.max(np.abs(res.v - v_ref)) < 1e-12
        assert np.max(np.abs(res.impulse_normal - lam_ref)) < 1e-12
        assert np.max(np.abs(res.impulse_tangent - beta_ref)) < 1e-12
        assert res.iterations == it_ref
        iterations.append(it_ref)
    assert max(iterations) > 1  # with one fused round, the later rounds ran one a call


def test_a_small_trial_budget_takes_the_same_steps(monkeypatch):
    """Calls of 3 trials through at most 2 segments (every call ends unfinished or after two
    segments; no jumps inside the calls) find the bounces of the default budget, at
    t1 + Σ 2eʲv1/g to 1e-10."""
    from hybridopt.simulation import step_chunks, step_jumps

    opts = SimOptions(rtol=1e-11, atol=1e-13, output_times=tuple(np.linspace(0.0, 3.0, 31)))
    wide = simulate_hybrid(ball().bind(), [H0, 0.0], "flight", 3.0, options=opts)
    monkeypatch.setattr(step_jumps, "JUMPS_PER_CALL", 0)
    monkeypatch.setattr(step_chunks, "TRIALS_PER_CALL", 3)
    monkeypatch.setattr(step_chunks, "SEGMENTS_PER_CALL", 2)
    calls = _counted(monkeypatch)
    small = simulate_hybrid(ball().bind(), [H0, 0.0], "flight", 3.0, options=opts)
    t1, v1 = math.sqrt(2 * H0 / G), math.sqrt(2 * G * H0)
    exact = [t1 + sum(2 * E**j * v1 / G for j in range(1, k)) for k in range(1, 6)]
    found = [ev.t for ev in small.events if ev.kind == "guard"][:5]
    assert calls[0] >= 15  # at most two of the 30 output segments a call
    assert np.max(np.abs(np.array(found) - exact)) < 1e-10
    assert np.array_equal(small.t, wide.t)
    assert np.max(np.abs(small.x - wide.x)) < 1e-12


def _oscillator_with_guard() -> HybridModel:
    """x' = v, v' = −x + u in mode free; x crossing 0 switches to mode after (same dynamics)."""
    m = HybridModel("osc_guard")
    x, v = m.state("x"), m.state("v")
    u = m.input("u")
    m.add_guard("cross", x)
    m.add_mode("free", {"x": v, "v": -x + u})
    m.add_mode("after", {"x": v, "v": -x + u})
    m.add_transition("free", "after", guard="cross")
    return m


def test_a_crossing_under_a_plan_input_is_the_closed_form_root(monkeypatch):
    """u = a + b t (a trapezoidal plan, exact): the first zero of x = a + b t + (x0 − a) cos t
    + (v0 − b) sin t, found by the fast path's frozen step, column inputs and root finder."""
    a, b, x0, v0 = 0.3, -0.7, 1.0, 0.5
    t = np.linspace(0.0, 3.0, 31)
    plan = Plan(["x", "v"], ["u"], "trapezoidal",
                [PlannedPhase(0, "free", t, np.zeros((2, t.size)), (a + b * t)[None, :], 1)])
    calls = _counted(monkeypatch)
    tr = simulate_hybrid(_oscillator_with_guard().bind(), [x0, v0], "free", 3.0, inputs=PlanInput(plan),
                         options=SimOptions(rtol=1e-11, atol=1e-13, output_times=tuple(t)))

    def x_of(s: float) -> float:
        return a + b * s + (x0 - a) * math.cos(s) + (v0 - b) * math.sin(s)

    lo, hi = 0.0, 3.0  # x(0) > 0 > x(3): bisect to the root
    assert x_of(lo) > 0 > x_of(hi)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if x_of(mid) > 0 else (lo, mid)
    assert calls[0] >= 1 and [e.kind for e in tr.events] == ["guard"]
    assert abs(tr.events[0].t - lo) < 1e-9
    monkeypatch.setattr(events, "FAST_PATH", False)  # the Python loop alone, barycentric inputs
    slow = simulate_hybrid(_oscillator_with_guard().bind(), [x0, v0], "free", 3.0, inputs=PlanInput(plan),
                           options=SimOptions(rtol=1e-11, atol=1e-13, output_times=tuple(t)))
    assert abs(slow.events[0].t - tr.events[0].t) < 1e-12


def test_rows_without_inputs_have_the_same_states():
    """``record_inputs=False`` (the verification's replays) leaves the states as they were and
    the inputs unevaluated (NaN)."""
    t = np.linspace(0.0, 2.0, 11)
    plan = _plan("hermite-simpson", 2, np.linspace(0.0, 2.0, 21), np.cos(np.linspace(0.0, 2.0, 21)))
    runs = [simulate_hybrid(oscillator().bind(), [0.2, -0.1], "free", 2.0, inputs=PlanInput(plan),
                            options=SimOptions(output_times=tuple(t), record_inputs=flag))
            for flag in (True, False)]
    assert np.array_equal(runs[0].t, runs[1].t) and np.array_equal(runs[0].x, runs[1].x)
    assert np.all(np.isfinite(runs[0].u)) and np.all(np.isnan(runs[1].u))


def test_linear_growth_rate_is_the_largest_eigenvalue_over_the_knots():
    """x' = v, v' = k x (saddle, eig ±√k at every knot: one distinct Jacobian) in one mode and
    x' = v, v' = x² (eig ±√(2x)) in another: the rate is √(2 max x) over the second's knots."""
    m = HybridModel("saddles")
    x, v = m.state("x"), m.state("v")
    m.add_mode("linear", {"x": v, "v": 3.0 * x})
    m.add_mode("square", {"x": v, "v": x**2})
    m.add_transition("linear", "square")
    m.add_transition("square", "linear")
    t = np.linspace(0.0, 1.0, 6)
    phases = [PlannedPhase(0, "linear", t, np.vstack([t, t]), np.zeros((0, 6))),
              PlannedPhase(1, "square", 1 + t, np.vstack([0.5 + t, t]), np.zeros((0, 6))),
              PlannedPhase(2, "linear", 2 + t, np.vstack([-t, t]), np.zeros((0, 6)))]
    plan = Plan(["x", "v"], [], "trapezoidal", phases)
    assert linear_growth_rate(m.bind(), plan) == pytest.approx(math.sqrt(2 * 1.5), rel=1e-12)
    only_linear = Plan(["x", "v"], [], "trapezoidal", [phases[0], phases[2]])
    assert linear_growth_rate(m.bind(), only_linear) == pytest.approx(math.sqrt(3.0), rel=1e-12)


@pytest.mark.parametrize("block", [8, 1])
def test_steps_in_sequence_are_the_steps_one_by_one(monkeypatch, block):
    """``run_steps`` (implicit steps 25 a call; with a block of one re-linearization, steps
    that need more fall back to ``step``) takes the steps of ``step`` one after the other, and a
    brick sliding on the ground (fx = 0) stops after the closed-form distance h Σ (v0 − k μ g h)."""
    monkeypatch.setattr(time_stepping, "IMPLICIT_BLOCK", block)
    stepper = TimeStepper(brick().bind(), QPOptions(h=0.01, implicit=True))
    n, v0 = 60, 1.0
    U = np.zeros((1, n))
    fallbacks = [0]
    one_step = stepper.step

    def counted(*args, **kwargs):
        fallbacks[0] += 1
        return one_step(*args, **kwargs)

    monkeypatch.setattr(stepper, "step", counted)
    X, imp = stepper.run_steps(np.array([0.0, 0.0]), np.array([v0, 0.0]), U)
    assert (fallbacks[0] == 0) if block == 8 else (fallbacks[0] > 0)
    monkeypatch.setattr(stepper, "step", one_step)
    q, v = np.array([0.0, 0.0]), np.array([v0, 0.0])
    for k in range(n):  # the reference: step after step
        res = stepper.step(q, v, U[:, k])
        q, v = res.q, res.v
        assert np.max(np.abs(X[:, k + 1] - np.concatenate([q, v]))) < 1e-13
        assert abs(imp[0, k] - res.impulse_normal[0]) < 1e-13
    a = 0.5 * G * 0.01
    steps = math.floor(v0 / a)
    assert X[0, -1] == pytest.approx(0.01 * (steps * v0 - a * steps * (steps + 1) / 2), abs=1e-9)
    assert imp[0, 0] == pytest.approx(2.0 * G * 0.01, abs=1e-9)  # m g h: the weight's impulse


# -- the replay's bookkeeping in Python lists: the same numbers as the array versions -----------


def _unique_reference(a: np.ndarray) -> np.ndarray:
    s = np.sort(np.ravel(a))
    keep = np.ones(s.size, dtype=bool)
    keep[1:] = s[1:] != s[:-1]
    return s[keep]


@pytest.mark.parametrize("size", [0, 1, 7, 60, events.SMALL_SORT + 50])
def test_unique_sorted_is_sort_and_dedupe(size):
    """``unique_sorted`` (Python's sort up to SMALL_SORT, NaN or larger by np.sort, an array
    already ascending only rid of its repeats) and ``distinct_ascending`` give the sorted
    distinct values, dtype kept, NaN last."""
    rng = np.random.default_rng(size)
    a = np.round(rng.uniform(-2.0, 2.0, size), 1)  # many duplicates
    s = np.sort(a)
    for arr in (a, a.astype(np.int64), np.r_[a, np.nan, np.nan], s, s.astype(np.int64), np.r_[s, np.nan]):
        got, ref = events.unique_sorted(arr), _unique_reference(arr)
        assert got.dtype == arr.dtype and np.array_equal(got, ref, equal_nan=True)
    assert events.distinct_ascending(a.tolist()) == _unique_reference(a).tolist()
    nan = events.distinct_ascending([1.0, math.nan, 0.5, 1.0])
    assert nan[:2] == [0.5, 1.0] and math.isnan(nan[2])


class _Run:
    """The attributes of an event simulator's run that ``fast_path.segment_ends`` reads."""

    recorded = events._HybridRun.recorded  # whether a segment's end is recorded: the run's own rule

    def __init__(self, stops, out_times, t, t_end):
        self.stops, self.out_times, self.out_set = stops, out_times, set(out_times)
        self.t, self.t_end, self.inputs, self.stop_table, self.breakpoint_list = t, t_end, None, None, []


def _ends_reference(run, i_stop, last):
    """The Python loop's segment ends, stop by stop (step_chunks' own slow path)."""
    out, cur, j, stops = [], run.t, i_stop, run.stops
    C = step_chunks.SEGMENTS_PER_CALL
    while len(out) < C and cur < run.t_end - 1e-14 and (not out or last > cur + 1e-14):
        while j < len(stops) and stops[j] <= cur + 1e-14:
            j += 1
        cur = min(stops[j] if j < len(stops) else run.t_end, last)
        out.append(cur)
        if cur >= last:
            break
    return out, [tk in run.out_set or abs(tk - run.t_end) < 1e-14 for tk in out]


def test_segment_ends_by_bisection_are_the_loops():
    """The fast window of stops (bisection in the stop table) gives the loop's segment ends and
    recorded flags: from any start, with ``last`` between, on or within 1e-14 of a stop, with
    stops closer than 1e-14 (read stop by stop) or none, and more stops than a call takes."""
    knots = np.linspace(0.0, 2.0, 81)[1:-1].tolist()
    out_times = np.linspace(0.0, 2.0, 31)[1:].tolist()
    apart = knots + [2.0]  # no two stops within 1e-14 (the output times among them)
    # the knots and output times of two grids (some a rounding apart), one pair within 1e-14
    close = events.distinct_ascending(knots + out_times + [0.5 + 5e-15])
    for stops, outs in ((apart, apart[2::3]), (close, out_times)):
        for t in (0.0, 0.26, 0.5, 1.0, 1.97):
            for last in (2.0, 0.7, 0.75, 0.75 + 5e-15, 1.98, 0.5 + 5e-15):
                run = _Run(stops, outs, t, 2.0)
                i_stop = bisect.bisect_right(stops, t + 1e-14)
                ends, rec = fast_path.segment_ends(run, i_stop, last)
                assert (ends, rec) == _ends_reference(run, i_stop, last), (t, last)
        assert (run.stop_table.close is None) == (stops is apart)


def test_segment_data_of_a_phase_by_bisection_is_the_general_one():
    """Within the run's own phase (bisected, into a given buffer) the segment columns are those
    found by phase lookup, starts past the last knot (a phase replay's overrun) included."""
    t = np.linspace(0.0, 1.0, 11)
    plan = Plan(["x", "v"], ["u"], "trapezoidal",
                [PlannedPhase(0, "free", t, np.zeros((2, 11)), np.sin(3 * t)[None, :]),
                 PlannedPhase(1, "free", 1 + t, np.zeros((2, 11)), np.cos(3 * t)[None, :])])
    inputs = PlanInput(plan)
    starts = [1.0, 1.05, 1.3, 1.999, 2.0, 2.04]
    out = np.full((5 + inputs.q, len(starts)), np.nan)
    D = inputs.segment_data(starts, [s + 0.01 for s in starts], 1, "free", out=out)
    assert D is out
    assert np.array_equal(D, inputs.segment_data(np.array(starts), np.array(starts) + 0.01, 1, None))


def _growth_reference(t, dev, floor=1e-6):
    """growth_rate window by window, as first written."""
    T = t[-1] - t[0]
    best = -np.inf
    for start in t[0] + T * np.linspace(0.5, 0.75, 5):
        win = (t >= start - 1e-12 * T) & (t <= start + 0.25 * T + 1e-12 * T) & (dev > floor)
        if np.count_nonzero(win) >= 3 and np.ptp(t[win]) > 0:
            tw, yw = t[win], np.log(dev[win])
            tw = tw - tw.mean()
            best = max(best, float(np.dot(tw, yw - yw.mean()) / np.dot(tw, tw)))
    return best if np.isfinite(best) else 0.0


def test_growth_rate_is_the_window_by_window_slope():
    """The five windows fitted at once give the slope of each window fitted alone (to
    round-off: the sums run in another order), with values under the floor (and zeros) left
    out, a window of equal times skipped and an infinite deviation left out."""
    rng = np.random.default_rng(3)
    for n in (5, 40, 97):
        t = np.sort(rng.uniform(0.0, 3.0, n))
        dev = np.exp(rng.normal(0.0, 2.0, n) + 1.3 * t)
        dev[rng.integers(0, n, n // 4)] = 0.0
        ref = _growth_reference(t, dev)
        assert (ref != 0.0) == (n > 5)  # five points: no window holds three
        assert growth_rate(t, dev) == pytest.approx(ref, rel=1e-12, abs=1e-12)
    t = np.linspace(0.0, 4.0, 41)
    dev = 1e-3 * np.exp(2.0 * t)
    dev[-1] = np.inf  # left out: the other points give the rate
    assert growth_rate(t, dev) == pytest.approx(2.0, rel=1e-9)
    assert growth_rate(np.r_[np.zeros(5), 1.0], np.ones(6)) == 0.0  # the windows' times all equal


def test_eigenvalue_maxima_are_cached_per_matrix():
    """Distinct Jacobians are eigen-decomposed once a model (the cache emptied at its bound);
    the maximum is that of np.linalg.eigvals over the stack."""
    from hybridopt.simulation import local_check

    model = oscillator().bind()
    A = np.array([[[0.0, 1.0], [-1.0, 0.0]], [[0.0, 1.0], [2.0, 0.0]], [[0.0, 1.0], [-1.0, 0.0]]])
    ref = float(np.max(np.linalg.eigvals(A).real))
    assert local_check._max_real_eig(model, A) == ref == pytest.approx(math.sqrt(2.0), rel=1e-12)
    store = local_check._CACHE[model][("max Re eig",)]
    assert len(store) == 2
    assert local_check._max_real_eig(model, A[:1]) == 0.0  # a centre: eig ±i
    assert len(store) == 2
