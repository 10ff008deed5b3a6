"""Known-answer tests of the phase replays' first switches read off the fast-path calls
(:mod:`hybridopt.simulation.phase_switches`): the closed-form impact time, and the events the
event simulator itself finds, bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybridopt.models import HybridModel
from hybridopt.simulation import local_check, step_chunks
from hybridopt.simulation.events import ScheduledSwitch, SimOptions, simulate_hybrid
from hybridopt.simulation.phase_switches import PhaseRun, first_switches
from hybridopt.simulation.plans import Plan, PlannedPhase

pytestmark = pytest.mark.unit

G, C = 9.81, 2.0  # gravity; the hand's constant push up


def pushed_ball() -> HybridModel:
    """z' = vz, vz' = u − g; guard z; a bounce (vz → −0.8 vz) and a release to ``held``."""
    m = HybridModel("pushed")
    z, vz = m.state("z"), m.state("vz")
    u = m.input("u")
    m.add_guard("ground", z)
    m.add_mode("flight", {"z": vz, "vz": u - G})
    m.add_mode("held", {"z": vz, "vz": 0 * vz})
    m.add_transition("flight", "flight", guard="ground", jump={"vz": -0.8 * vz})
    m.add_transition("flight", "held")
    return m


def _phase_plan(t0: float, t1: float, knots: int) -> Plan:
    t = np.linspace(t0, t1, knots)
    return Plan(["z", "vz"], ["u"], "trapezoidal",
                [PlannedPhase(0, "flight", t, np.zeros((2, knots)), np.full((1, knots), C))])


def _run(x0, t0, span, knots, schedule=()) -> PhaseRun:
    opts = SimOptions(rtol=1e-9, atol=1e-11, output_times=(t0 + span,), stop_at_event=True,
                      record_inputs=False)
    inputs = _phase_plan(t0, t0 + span, knots).inputs()
    return PhaseRun(np.array(x0, dtype=float), "flight", t0, span, inputs, list(schedule), opts)


def _simulated(model, run: PhaseRun):
    traj = simulate_hybrid(model, run.x0, run.mode, run.duration, inputs=run.inputs,
                           schedule=run.schedule, options=run.options, t0=run.t0)
    return traj.events, traj.stopped


@pytest.mark.parametrize("knots", [21, 150])  # one call; more segments than a call takes
def test_first_switch_is_the_closed_form_impact_and_the_simulators(knots):
    """From rest at z0 under the constant push: the impact at t0 + √(2 z0 / (g − C)), to the
    event tolerance; the same event (time bit for bit) as the simulator's own run."""
    model = pushed_ball().bind()
    z0, t0 = 1.0, 0.3
    t_hit = t0 + math.sqrt(2 * z0 / (G - C))
    run = _run([z0, 0.0], t0, 0.6, knots)
    [decided] = first_switches(model, [run])
    assert decided is not None
    events, stopped = decided
    assert stopped is None and len(events) == 1
    e = events[0]
    assert (e.guard, e.source, e.target, e.kind) == ("ground", "flight", "flight", "guard")
    assert abs(e.t - t_hit) < 1e-9
    assert decided == _simulated(model, run)


def test_runs_without_a_crossing_and_a_release_are_the_simulators():
    """A phase that ends before the impact finds no event; one with a scheduled release before
    the impact and its end finds the release at its time (released at the end, it would not
    be: the run ends first); both as the simulator's own runs."""
    model = pushed_ball().bind()
    short = _run([1.0, 0.0], 0.0, 0.3, 21)
    release = _run([1.0, 0.0], 0.0, 0.4, 21, [ScheduledSwitch(0.25, "flight", "held")])
    got = first_switches(model, [short, release])
    assert got[0] == ([], None) == _simulated(model, short)
    assert got[1] is not None and got[1] == _simulated(model, release)
    [e] = got[1][0]
    assert (e.t, e.guard, e.target, e.kind) == (0.25, None, "held", "scheduled")


def test_small_calls_follow_each_other_as_the_simulators(monkeypatch):
    """Calls of 3 trial steps and 2 segments: the run continues call after call to the same
    impact as the simulator's run under the same limits."""
    monkeypatch.setattr(step_chunks, "TRIALS_PER_CALL", 3)
    monkeypatch.setattr(step_chunks, "SEGMENTS_PER_CALL", 2)
    model = pushed_ball().bind()
    run = _run([1.0, 0.0], 0.0, 0.6, 21)
    [decided] = first_switches(model, [run])
    assert decided is not None and decided == _simulated(model, run)
    assert abs(decided[0][0].t - math.sqrt(2 / (G - C))) < 1e-9


def test_a_run_that_starts_below_its_guard_is_left_to_the_simulator():
    """Below the ground and falling: the first step freezes (the Python loop's, which counts
    the penetration), so no event is read off the call; phase_replays then simulates the phase
    and reports what the simulator finds."""
    model = pushed_ball().bind()
    run = _run([-0.01, -1.0], 0.0, 0.2, 21)
    assert first_switches(model, [run]) == [None]
    plan = _phase_plan(0.0, 0.2, 21)
    plan.phases[0].points_X[:] = np.array([[-0.01], [-1.0]])
    sim = SimOptions(rtol=1e-9, atol=1e-11)
    monkey = local_check.FIRST_CALLS
    try:
        with_calls = local_check.phase_replays(model, plan, sim)
        local_check.FIRST_CALLS = False
        without = local_check.phase_replays(model, plan, sim)
    finally:
        local_check.FIRST_CALLS = monkey
    assert with_calls == without
