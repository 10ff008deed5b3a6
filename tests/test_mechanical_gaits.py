"""Shipped mechanical gaits: the five-link biped's periodic step and the compass gaits.

The checks are recomputed here from the returned arrays: the cycle through the impact and
relabelling, the swing foot's height (from the biped's kinematics written out again below),
the ground reaction in the friction cone, and a numpy RK4 replay of the optimal torques through
the derived dynamics, interval by interval, under the scheme's input interpolation.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import hybridopt

pytestmark = pytest.mark.solve

ROOT = Path(__file__).resolve().parents[1]
LF = LT = 0.4  # RABBIT femur and tibia lengths (problems/biped5_mech.py)


@pytest.fixture(scope="module")
def biped():
    problem = hybridopt.load(ROOT / "configs" / "biped5_mech.yaml")
    sol = problem.solve(verify=False)
    assert sol.success, sol.summary["status"]
    return problem, sol


def quadratic_input(U: np.ndarray, s: float) -> np.ndarray:
    """u at fraction s of a Hermite–Simpson interval: the quadratic through knot, midpoint, knot."""
    return U[:, 0] * 2 * (s - 0.5) * (s - 1) - U[:, 1] * 4 * s * (s - 1) + U[:, 2] * 2 * s * (s - 0.5)


def replay_error(model, ph, steps: int = 40) -> float:
    """Largest |x(knot k+1) − RK4 from knot k| over the phase's intervals (HS: stride 2)."""
    f = model.dynamics_function(ph.mode)
    rhs = lambda x, u: np.asarray(f(x, u), float).ravel()  # noqa: E731
    worst = 0.0
    X, U, t = ph.points_X, ph.points_U, ph.points_t
    for k in range(0, X.shape[1] - 1, 2):
        h = t[k + 2] - t[k]
        x = X[:, k].copy()
        dt = h / steps
        for i in range(steps):
            s0 = i / steps
            u0, um, u1 = (quadratic_input(U[:, k:k + 3], s) for s in (s0, s0 + 0.5 / steps, s0 + 1 / steps))
            k1 = rhs(x, u0)
            k2 = rhs(x + 0.5 * dt * k1, um)
            k3 = rhs(x + 0.5 * dt * k2, um)
            k4 = rhs(x + dt * k3, u1)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        worst = max(worst, float(np.max(np.abs(x - X[:, k + 2]))))
    return worst


def foot2_height(ph) -> np.ndarray:
    """z of the swing foot from the knot states: hip z − lf cos af2 − lt cos at2."""
    return ph.states["z"] - LF * np.cos(ph.states["af2"]) - LT * np.cos(ph.states["at2"])


def test_biped_step_is_periodic_through_the_impact_and_relabelling(biped):
    problem, sol = biped
    ph = sol.phases[0]
    model = problem.model
    g = model.jump_function("single", "single")
    xT = ph.points_X[:, -1]
    x0 = ph.points_X[:, 0]
    post = np.asarray(g(xT), float).ravel()
    offset = np.zeros_like(post)
    offset[model.state_names.index("x")] = 0.4
    assert np.max(np.abs(post - x0 - offset)) < 1e-6
    # the relabelling swapped the legs: the new stance femur is the old swing femur
    i, j = model.state_names.index("af1"), model.state_names.index("af2")
    assert post[i] == xT[j] and post[j] == xT[i]
    assert sol.summary["impacts"][0]["impulse foot2.normal"] > 0


def test_biped_swing_foot_clears_the_ground_in_single_support(biped):
    _, sol = biped
    z2 = foot2_height(sol.phases[0])
    assert np.min(z2) >= -1e-7
    assert np.max(z2) > 0.01  # it really lifts
    assert abs(z2[-1]) < 1e-6 and abs(z2[0]) < 1e-6  # lifts off and strikes at the ground


def test_biped_contact_forces_in_the_cone_and_the_stance_foot_held(biped):
    problem, sol = biped
    ph = sol.phases[0]
    mu = problem.model.mechanics.contacts["foot1"].friction
    ln, lt = ph.extra["foot1.normal"], ph.extra["foot1.tangent"]
    assert np.min(ln) > 0
    assert np.max(np.abs(lt) - mu * ln) <= 1e-7
    assert sol.summary["residuals"]["max_contact_drift"] < 1e-6


def test_biped_numpy_replay_stays_within_the_scheme_error(biped):
    problem, sol = biped
    ph = sol.phases[0]
    err = replay_error(problem.model, ph)
    h = ph.duration / ((len(ph.points_t) - 1) // 2)
    assert err < 2e-3, err  # Hermite–Simpson's local error, O(h^4) per interval
    assert h < 0.05


def test_passive_mechanical_compass_gait_matches_the_hand_written_one():
    """Two writings of Goswami's walker: derived floating-base dynamics and impact against the
    hand-derived angle-coordinate model (configs/compass_gait_passive.yaml)."""
    mech = hybridopt.load(ROOT / "configs" / "compass_gait_mech_passive.yaml").solve(verify=False)
    hand = hybridopt.load(ROOT / "configs" / "compass_gait_passive.yaml").solve(verify=False)
    assert mech.success and hand.success
    Tm, Th = mech.phases[0].duration, hand.phases[0].duration
    assert Tm == pytest.approx(Th, rel=1e-6)
    # their th1 is the stance leg from the upward vertical at the foot, ours the stance leg from
    # the slope normal at the hip (foot ahead positive): th1 = γ − th1'; their th2 from the
    # downward vertical, ours from the downward normal: th2 = th2' + γ
    gam = 3 * math.pi / 180
    a, b = mech.phases[0].states, hand.phases[0].states
    assert a["th1"][0] == pytest.approx(gam - b["th1"][0], abs=1e-5)
    assert a["th2"][0] == pytest.approx(b["th2"][0] + gam, abs=1e-5)
    assert a["w1"][0] == pytest.approx(-b["w1"][0], abs=1e-4)
    assert mech.summary["residuals"]["max_contact_drift"] < 1e-6
    assert math.isfinite(mech.summary["impacts"][0]["impulse foot2.normal"])
