"""The fast path's crossing stage (hybridopt/simulation/crossings.py), through simulate_hybrid:
a chunk that stops at a guard crossing locates it in the same call; bounce times and jump
states against the closed form, and the Python loop's own step where the stage hands back."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_simulation import H0, E, G, ball, ball_two_modes, impact_times

from hybridopt.simulation import buffered, events
from hybridopt.simulation.events import SimOptions, simulate_hybrid

pytestmark = pytest.mark.unit

OPTS = dict(rtol=1e-11, atol=1e-13, output_times=tuple(np.linspace(0.0, 2.5, 26)))


def _calls_by_name(monkeypatch) -> dict[str, int]:
    """Count the buffered CasADi evaluations by Function name."""
    counts: dict[str, int] = {}
    orig = buffered.Buffered.run

    def counted(self):
        counts[self.name] = counts.get(self.name, 0) + 1
        return orig(self)

    monkeypatch.setattr(buffered.Buffered, "run", counted)
    return counts


def _event_rows(tr) -> list[tuple[np.ndarray, np.ndarray]]:
    """(x⁻, x⁺) of every guard event: the two rows recorded at its time."""
    out = []
    for ev in [e for e in tr.events if e.kind == "guard"]:
        rows = np.flatnonzero(tr.t == ev.t)
        out.append((tr.x[rows[0]], tr.x[rows[-1]]))
    return out


def test_bounces_are_located_in_the_chunk_call(monkeypatch):
    """Impacts at t_k = t1 + Σ 2 eʲ v1/g, with vz⁻ = −e^(k−1) v1 and the jump vz⁺ = −e vz⁻,
    z⁺ = z⁻ exactly, every one found by the crossing stage and jumped inside the call (no root
    finder, step or jump map called from Python), and the same times as the Python loop alone
    to 1e-12."""
    calls = _calls_by_name(monkeypatch)
    tr = simulate_hybrid(ball().bind(), [H0, 0.0], "flight", 2.5, options=SimOptions(**OPTS))
    found = [ev.t for ev in tr.events if ev.kind == "guard"]
    assert len(found) == 4
    assert np.max(np.abs(np.array(found) - impact_times(4))) < 1e-10
    v1 = math.sqrt(2 * G * H0)
    for k, (xm, xp) in enumerate(_event_rows(tr)):
        assert abs(xm[0]) < 1e-9 and xm[1] == pytest.approx(-(E**k) * v1, rel=1e-9)
        assert xp[0] == xm[0] and xp[1] == -E * xm[1]  # the jump map, exact
    assert calls.get("rk45_jump_chunk", 0) >= 1  # the bounces inside the chunk's calls (step_jumps)
    assert "illinois_chunk" not in calls and "rk45_step_phi" not in calls and "g_flight_flight" not in calls
    monkeypatch.setattr(events, "FAST_PATH", False)
    slow = simulate_hybrid(ball().bind(), [H0, 0.0], "flight", 2.5, options=SimOptions(**OPTS))
    assert np.max(np.abs(np.array(found) - [ev.t for ev in slow.events if ev.kind == "guard"])) < 1e-12


def test_crossings_that_switch_modes(monkeypatch):
    """Rising/falling ball: apexes (guard vz, at z = H0 e^(2k)) and impacts, each switching
    mode, located by the crossing stage of each mode's chunk."""
    calls = _calls_by_name(monkeypatch)
    tr = simulate_hybrid(ball_two_modes().bind(), [H0, 0.0], "falling", 2.5, options=SimOptions(**OPTS))
    ground = [ev.t for ev in tr.events if ev.guard == "ground"]
    assert np.max(np.abs(np.array(ground[:4]) - impact_times(4))) < 1e-10
    apex = [xm for ev, (xm, _) in zip([e for e in tr.events if e.kind == "guard"], _event_rows(tr))
            if ev.guard == "apex"]
    assert len(apex) >= 3
    heights = [H0 * E ** (2 * k) for k in range(1, 4)]
    assert np.max(np.abs(np.array([a[0] for a in apex[:3]]) - heights)) < 1e-9
    assert tr.mode_sequence[:4] == ["falling", "rising", "falling", "rising"]
    assert "illinois_chunk" not in calls and "rk45_step_phi" not in calls


def test_a_root_the_stage_does_not_finish_is_the_python_loops(monkeypatch):
    """An event tolerance of 1e-300 can keep the Illinois iterations going to their cap of
    300, beyond the stage's 32 (the first impact here; the others end on φ = 0 exactly): the
    Python loop takes that step and runs the root finder itself (300 iterations, 19 calls),
    and the impacts are those of the closed form and of the Python loop alone."""
    opts = SimOptions(**{**OPTS, "event_tol": 1e-300})
    calls = _calls_by_name(monkeypatch)
    tr = simulate_hybrid(ball().bind(), [H0, 0.0], "flight", 2.5, options=opts)
    found = [ev.t for ev in tr.events if ev.kind == "guard"]
    assert np.max(np.abs(np.array(found) - impact_times(4))) < 1e-10
    assert calls.get("illinois_chunk", 0) >= 19 and calls.get("rk45_step_phi", 0) >= 2
    monkeypatch.setattr(events, "FAST_PATH", False)
    slow = simulate_hybrid(ball().bind(), [H0, 0.0], "flight", 2.5, options=opts)
    assert np.max(np.abs(np.array(found) - [ev.t for ev in slow.events if ev.kind == "guard"])) < 1e-12
