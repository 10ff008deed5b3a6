"""Known-answer tests of the fast path through a mode's self-loop jumps
(:mod:`hybridopt.simulation.step_jumps`): the bouncing ball's closed-form impact times, and the
very run the simulator makes without the jumps in its calls (``JUMPS_PER_CALL = 0``), bit for
bit: rows, phases, events, the settling and the stop."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_phase_switches import pushed_ball  # the ball a hand pushes, of the phase replays' tests
from test_simulation import H0, E, G, ball  # the bouncing ball of the simulators' tests

from hybridopt.simulation import events, fast_path, step_jumps
from hybridopt.simulation.events import SimOptions, simulate_hybrid
from hybridopt.simulation.plans import Plan, PlanInput, PlannedPhase

pytestmark = pytest.mark.unit


def _runs(monkeypatch, make, jumps: int):
    """Return the run ``make()`` makes with at most ``jumps`` jumps a call, and its fast calls."""
    monkeypatch.setattr(step_jumps, "JUMPS_PER_CALL", jumps)
    calls = [0]
    orig = fast_path.run_segments

    def counted(*args):
        calls[0] += 1
        return orig(*args)

    monkeypatch.setattr(fast_path, "run_segments", counted)
    return make(), calls[0]


def _same_run(a, b) -> bool:
    return (np.array_equal(a.t, b.t) and np.array_equal(a.x, b.x) and a.modes == b.modes
            and np.array_equal(a.phases, b.phases) and a.events == b.events
            and a.settled == b.settled and a.stopped == b.stopped)


def _bounces(opts: SimOptions, T: float):
    return lambda: simulate_hybrid(ball().bind(), [H0, 0.0], "flight", T, options=opts)


@pytest.mark.parametrize("T,options", [
    (3.0, {}),                                              # six bounces
    (3.0, {"output_times": tuple(np.linspace(0, 3, 31))}),  # recorded rows between them
    (12.0, {}),                                             # to rest: the repeats settle
    (3.0, {"max_events": 3}),                               # stopped at the third event
])
def test_jumps_in_the_call_are_the_simulators_own_run(monkeypatch, T, options):
    """With the jumps inside the calls the run is the one without them, bit for bit, in fewer
    calls; its impacts at t1 + Σ 2 eʲ v1 / g to the event tolerance."""
    opts = SimOptions(rtol=1e-11, atol=1e-13, **options)
    fast, n_fast = _runs(monkeypatch, _bounces(opts, T), step_jumps.JUMPS_PER_CALL)
    plain, n_plain = _runs(monkeypatch, _bounces(opts, T), 0)
    assert _same_run(fast, plain)
    assert n_fast < n_plain
    t1, v1 = math.sqrt(2 * H0 / G), math.sqrt(2 * G * H0)
    exact = [t1 + sum(2 * E**j * v1 / G for j in range(1, k)) for k in range(1, 4)]
    found = [e.t for e in fast.events if e.kind == "guard"][:3]
    assert np.max(np.abs(np.array(found) - exact)) < 1e-10
    if T == 12.0:
        assert fast.settled is not None and fast.events[-1].kind == "settle"
    if "max_events" in options:
        assert fast.stopped is not None and len(fast.events) == 3


def test_small_jump_calls_follow_each_other_as_the_simulators(monkeypatch):
    """Jump calls of 5 trial steps and 3 segments (every call ends unfinished, done or at a
    jump): the same run as the plain calls."""
    monkeypatch.setattr(step_jumps, "JUMP_TRIALS_PER_CALL", 5)
    monkeypatch.setattr(step_jumps, "JUMP_SEGMENTS_PER_CALL", 3)
    opts = SimOptions(rtol=1e-11, atol=1e-13, output_times=tuple(np.linspace(0, 3, 31)))
    fast, n_fast = _runs(monkeypatch, _bounces(opts, 3.0), 2)
    plain, _ = _runs(monkeypatch, _bounces(opts, 3.0), 0)
    assert _same_run(fast, plain) and n_fast > 10


def _dribble_plan(durations: list[float], knots: int = 21) -> Plan:
    """Phases of one mode end to end, each with its own push (linear in time)."""
    phases, t0 = [], 0.0
    for p, d in enumerate(durations):
        t = np.linspace(t0, t0 + d, knots)
        u = (1.0 + 0.5 * p) * np.sin(3 * (t - t0))[None, :]
        phases.append(PlannedPhase(p, "flight", t, np.zeros((2, knots)), u))
        t0 += d
    return Plan(["z", "vz"], ["u"], "trapezoidal", phases)


def test_a_plans_phase_inputs_after_each_jump_are_the_simulators(monkeypatch):
    """Under a plan's inputs (each phase its own polynomials, the knots stops) the legs after
    the jumps read the next phases' columns: the same run as the plain calls, bounce by bounce
    in the plan's phases, and beyond the plan's last phase (the inputs then found by time)."""
    model = pushed_ball().bind()
    plan = _dribble_plan([0.5, 0.45, 0.4])
    inputs = PlanInput(plan)
    opts = SimOptions(rtol=1e-10, atol=1e-12, output_times=tuple(np.concatenate(
        [ph.points_t for ph in plan.phases]).tolist()))

    def make():
        return simulate_hybrid(model, [1.0, 0.0], "flight", 2.5, inputs=inputs, options=opts)

    fast, n_fast = _runs(monkeypatch, make, step_jumps.JUMPS_PER_CALL)
    plain, n_plain = _runs(monkeypatch, make, 0)
    assert _same_run(fast, plain)
    assert len(fast.events) >= 4 and n_fast < n_plain  # bounces past the plan's three phases too


def test_jumps_allowed_stop_at_the_event_budget_and_the_plans_phases():
    """No jumps for a run that stops at its first event; never so many that the run would reach
    max_events inside the call, nor leave the plan's phases."""
    it = events.mode_integrator({}, pushed_ball().bind(), "flight", "rk45")

    class Run:
        def __init__(self, **opts):
            self.opt, self.events, self.phase = SimOptions(**opts), [], 0
            self.inputs = PlanInput(_dribble_plan([0.5, 0.45, 0.4]))

    assert it.self_loop
    assert fast_path.jumps_allowed(Run(stop_at_event=True), it) == 0
    assert fast_path.jumps_allowed(Run(max_events=3), it) == 2
    run = Run()
    assert fast_path.jumps_allowed(run, it) == 2  # phases 0 -> 1 -> 2
    run.phase = 2
    assert fast_path.jumps_allowed(run, it) == 0
