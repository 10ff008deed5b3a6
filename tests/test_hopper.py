"""configs/hopper.yaml end to end: the returned gait is physically valid, checked independently.

Every check is computed here from the solution's arrays with numpy, against the physics written
out again below (not the model's CasADi functions): the foot planted through stance, above the
ground and really lifted in flight, stopped by each impact, positions continuous, leg length in
bounds, the ground's push inside the friction cone, and each knot interval consistent with a fine
RK4 integration of the mode's dynamics under the scheme's input interpolation.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import converged

import hybridopt

CONFIG = Path(__file__).parent.parent / "configs" / "hopper.yaml"
M1, M2, G, LMIN, LMAX, MU = 5.0, 1.0, 9.81, 0.5, 1.5, 1.0
FEAS = 1e-6  # Ipopt meets constraints to ~1e-8; this leaves room without hiding a real violation


def rhs(mode: str, x: np.ndarray, u: np.ndarray, g: float = G) -> np.ndarray:
    """x' of the hopper, written from the physics (arrays: x (8, n), u (2, n))."""
    dx, dz = x[0] - x[2], x[1] - x[3]
    length = np.hypot(dx, dz)
    lx, lz = dx / length, dz / length
    fx = u[0] * lx + u[1] * lz  # F ℓ + τ ℓ⊥ with ℓ⊥ = (ℓz, −ℓx)
    fz = u[0] * lz - u[1] * lx
    out = np.empty_like(x)
    out[0:4] = x[4:8]
    out[4], out[5] = fx / M1, fz / M1 - g
    if mode == "flight":
        out[6], out[7] = -fx / M2, -fz / M2 - g
    else:  # stance: the foot is planted
        out[6], out[7] = 0.0, 0.0
    return out


def input_path(scheme: str, t0: float, h: float, U: np.ndarray):
    """u(t) inside one interval as the scheme interpolates it: linear (trapezoidal) or the
    quadratic through knot, midpoint and knot (Hermite–Simpson). ``U`` holds the interval's points."""
    if scheme == "trapezoidal":
        return lambda t: U[:, 0] + (U[:, 1] - U[:, 0]) * (t - t0) / h
    if scheme == "hermite-simpson":
        def quad(t):
            s = (t - t0) / h
            return (U[:, 0] * 2 * (s - 0.5) * (s - 1) - U[:, 1] * 4 * s * (s - 1)
                    + U[:, 2] * 2 * s * (s - 0.5))
        return quad
    raise ValueError(scheme)


def integrate(mode: str, x0: np.ndarray, u_of_t, t0: float, h: float, steps: int = 64, g: float = G):
    """Fine classical RK4 over one interval; return the end state and f'' along the way."""
    dt = h / steps
    x = x0.copy()
    fs = []
    for i in range(steps):
        t = t0 + i * dt
        k1 = rhs(mode, x[:, None], u_of_t(t)[:, None], g)[:, 0]
        k2 = rhs(mode, (x + dt / 2 * k1)[:, None], u_of_t(t + dt / 2)[:, None], g)[:, 0]
        k3 = rhs(mode, (x + dt / 2 * k2)[:, None], u_of_t(t + dt / 2)[:, None], g)[:, 0]
        k4 = rhs(mode, (x + dt * k3)[:, None], u_of_t(t + dt)[:, None], g)[:, 0]
        fs.append(k1)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    fs.append(rhs(mode, x[:, None], u_of_t(t0 + h)[:, None], g)[:, 0])
    f2 = np.gradient(np.gradient(np.array(fs), dt, axis=0), dt, axis=0)  # d²f/dt²
    return x, np.max(np.abs(f2), axis=0)


def interval_errors(solution, scheme: str, g: float = G):
    """Yield (phase, knot, |x_{k+1} − x_RK4|, tolerance) for every knot interval.

    The tolerance is the scheme's promised local error: trapezoidal integrates ∫f dt with error
    h³/12 |f''|; (the factor 2 allows for f'' being measured on a grid and the O(h) feedback of
    the state error into f), plus the solver's constraint tolerance.
    """
    assert scheme == "trapezoidal", "tolerance below is derived for the trapezoidal rule"
    for ph in solution.phases:
        stride = (len(ph.points_t) - 1) // (len(ph.t) - 1)
        for k in range(len(ph.t) - 1):
            j = k * stride
            t0, t1 = ph.points_t[j], ph.points_t[j + stride]
            h = t1 - t0
            u = input_path(scheme, t0, h, ph.points_U[:, j: j + stride + 1])
            x_end, f2 = integrate(ph.mode, ph.points_X[:, j], u, t0, h, g=g)
            err = np.abs(ph.points_X[:, j + stride] - x_end)
            tol = 2.0 * h**3 / 12.0 * f2 + 1e-7
            yield ph, k, err, tol


@pytest.fixture(scope="module")
def solution():
    return converged(hybridopt.load(CONFIG).solve())


@pytest.fixture(scope="module")
def track():
    return converged(hybridopt.load(CONFIG.parent / "hopper_track.yaml").solve())


@pytest.fixture(params=["hopper", "hopper_track"])
def any_solution(request, solution, track):
    return solution if request.param == "hopper" else track


@pytest.mark.solve
def test_converges_from_the_default_guess_to_three_hops_forward(solution):
    modes = [p.mode for p in solution.phases]
    assert modes.count("flight") >= 3
    xb = solution.phases[-1].states["xb"][-1] - solution.phases[0].states["xb"][0]
    assert xb >= 1.5 - FEAS
    for ph, k in ((solution.phases[0], 0), (solution.phases[-1], -1)):  # at rest at both ends
        for v in ("vxb", "vzb", "vxf", "vzf"):
            assert abs(ph.states[v][k]) < FEAS
    assert solution.summary["iterations"] < 145  # the hand-written script's count on this NLP


@pytest.mark.solve
def test_foot_planted_through_stance(any_solution):
    solution = any_solution
    stances = [p for p in solution.phases if p.mode == "stance"]
    assert len(stances) >= 4
    for ph in stances:
        for name in ("zf", "vxf", "vzf"):
            assert np.max(np.abs(ph.states[name])) < FEAS, (ph.index, name)
        assert np.ptp(ph.states["xf"]) < FEAS  # and it does not slide


@pytest.mark.solve
def test_foot_above_ground_in_flight_and_really_lifts(any_solution):
    solution = any_solution
    for ph in (p for p in solution.phases if p.mode == "flight"):
        assert np.min(ph.states["zf"]) > -FEAS
        assert np.max(ph.states["zf"]) > 0.05, f"phase {ph.index}: the foot barely leaves the ground"
        assert ph.duration > 0.1


@pytest.mark.solve
def test_impact_stops_the_foot_and_positions_are_continuous(any_solution):
    solution = any_solution
    phases = solution.phases
    impacts = 0
    for a, b in zip(phases[:-1], phases[1:]):
        for name in ("xb", "zb", "xf", "zf"):
            assert abs(a.states[name][-1] - b.states[name][0]) < FEAS
        assert abs(b.t[0] - a.t[-1]) < 1e-12
        if (a.mode, b.mode) == ("flight", "stance"):
            impacts += 1
            assert abs(a.states["zf"][-1]) < FEAS  # lands on the ground...
            assert a.states["vzf"][-1] < -0.1  # ...moving down, and the impact stops it
            assert abs(b.states["vxf"][0]) < FEAS and abs(b.states["vzf"][0]) < FEAS
    assert impacts == sum(1 for p in phases[1:] if p.mode == "stance") >= 3  # every landing


@pytest.mark.solve
def test_leg_length_within_bounds(any_solution):
    solution = any_solution
    for ph in solution.phases:
        length = np.hypot(ph.states["xb"] - ph.states["xf"], ph.states["zb"] - ph.states["zf"])
        assert np.all(length >= LMIN - FEAS) and np.all(length <= LMAX + FEAS)


@pytest.mark.solve
def test_ground_reaction_inside_the_friction_cone(any_solution):
    solution = any_solution
    for ph in (p for p in solution.phases if p.mode == "stance"):
        s, u = ph.states, ph.inputs
        x = np.array([s[n] for n in ("xb", "zb", "xf", "zf", "vxb", "vzb", "vxf", "vzf")])
        dx, dz = x[0] - x[2], x[1] - x[3]
        length = np.hypot(dx, dz)
        lx, lz = dx / length, dz / length
        rx = u["F"] * lx + u["tau"] * lz  # R = m2 g ẑ + F ℓ + τ ℓ⊥ holds the foot still
        rz = M2 * G + u["F"] * lz - u["tau"] * lx
        assert np.all(rz >= -FEAS)
        assert np.all(np.abs(rx) <= MU * rz + FEAS)
        assert np.max(rz) > 10.0  # the ground really carries the hopper in stance


@pytest.mark.solve
def test_every_interval_matches_an_independent_integration(solution):
    assert solution.scheme == "trapezoidal"
    worst = 0.0
    for ph, k, err, tol in interval_errors(solution, solution.scheme):
        assert np.all(err <= tol), f"phase {ph.index} ({ph.mode}) interval {k}: {err} > {tol}"
        worst = max(worst, float(np.max(err / tol)))
    assert worst > 1e-3  # the bound is of the right size, not vacuous


@pytest.mark.solve
def test_integration_check_catches_wrong_physics(solution):
    """The same check with gravity 9.0 instead of 9.81 must fail (the test can fail)."""
    bad = sum(int(np.any(err > tol)) for _, _, err, tol in
              interval_errors(solution, solution.scheme, g=9.0))
    assert bad > 10


@pytest.mark.solve
def test_outputs_show_the_gait(solution, tmp_path):
    """solution.png and a real-time animation.gif (25 frames a second over the whole motion)."""
    from PIL import Image

    from hybridopt.output.figure_data import contact_points

    files = solution.write(tmp_path, csv=False, plot=True, animate=True)
    assert tmp_path / "solution.png" in files and tmp_path / "animation.gif" in files
    gif = Image.open(tmp_path / "animation.gif")
    T = solution.t_final
    assert gif.n_frames in (int(np.floor(T * 25 + 1e-9)) + 1, int(np.floor(T * 25 + 1e-9)) + 2)
    assert gif.info["duration"] == 40
    # the foot's contact points are its four footholds (initial stance and three landings)
    xs, zs = contact_points(solution, solution.problem.model.drawing)["foot"]
    assert len(np.unique(np.round(xs, 6))) == 4 and np.max(np.abs(zs)) < FEAS
    assert "body" not in contact_points(solution, solution.problem.model.drawing)


@pytest.mark.solve
def test_ball_animates_with_its_impacts_marked(tmp_path):
    from PIL import Image

    from hybridopt.output.figure_data import contact_points

    ball = converged(hybridopt.load(CONFIG.parent / "ball.yaml").solve(verify=False))
    ball.write(tmp_path, csv=False, plot=False, animate=True)
    assert Image.open(tmp_path / "animation.gif").n_frames >= int(ball.t_final * 25)
    xs, _ = contact_points(ball, ball.problem.model.drawing)["ball"]
    impacts = [p.states["x"][-1] for p in ball.phases[:-1]]
    assert np.allclose(xs, impacts)  # one mark per bounce, where the ball meets the ground


@pytest.mark.solve
def test_track_follows_the_fixed_schedule_and_the_reference(track):
    """hopper_track.yaml: switches every 0.5 s over 4.4 s, the body near its reference path, and
    an open-loop replay of the inputs through the event-based simulator stays on the plan."""
    starts = [p.t[0] for p in track.phases]
    assert np.allclose(starts, 0.5 * np.arange(9), atol=1e-12)
    assert abs(track.t_final - 4.4) < 1e-12
    assert [p.mode for p in track.phases] == ["stance", "flight"] * 4 + ["stance"]
    for p in track.phases:
        assert np.max(np.abs(p.states["xb"] - (-1 + 2 * p.t / 4.4))) < 0.1
    # the bob follows the reference's phase: the body is higher mid-flight than mid-stance
    mid = [np.interp(p.t[0] + 0.25, p.t, p.states["zb"]) for p in track.phases[:8]]
    assert all(mid[i + 1] > mid[i] + 0.2 for i in range(0, 8, 2))
    assert track.summary["verification"]["ok"], track.summary["verification"]["message"]


@pytest.mark.unit
def test_bench_baseline_is_the_same_nlp():
    """scripts/bench_hopper.py's hand-written CasADi NLP equals hybridopt's with ``invariants:
    knots`` (every row, the 87 dependent ones included), row for row: same bounds, start point,
    and the same cost and constraint values at points near it; the default (algebraic) NLP has
    the same variables and bounds and 87 rows fewer."""
    import importlib.util

    import casadi as ca

    spec = importlib.util.spec_from_file_location(
        "bench_hopper", CONFIG.parent.parent / "scripts" / "bench_hopper.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    problem = hybridopt.load(CONFIG)
    default = problem.transcribe()
    problem.invariants = "knots"
    tr = problem.transcribe()
    hw = bench.handwritten_nlp(20)
    assert np.array_equal(default.lbw, hw["lbw"]) and np.array_equal(default.ubw, hw["ubw"])
    assert hw["lbg"].size - default.lbg.size == 87
    for key in ("lbw", "ubw", "lbg", "ubg"):
        ours = getattr(tr, key)
        assert ours.shape == hw[key].shape and np.array_equal(ours, hw[key]), key
    w0 = tr.linear_guess()
    assert np.allclose(w0, np.clip(bench.linear_guess(20), hw["lbw"], hw["ubw"]), atol=1e-12)
    fg_ours = ca.Function("a", [tr.w], [tr.f, tr.g])
    fg_hw = ca.Function("b", [hw["w"]], [hw["f"], hw["g"]])
    rng = np.random.default_rng(0)
    for _ in range(3):
        w = w0 + 0.05 * rng.standard_normal(w0.size)
        (fa, ga), (fb, gb) = fg_ours(w), fg_hw(w)
        assert abs(float(fa) - float(fb)) < 1e-9 * max(1.0, abs(float(fa)))
        assert np.max(np.abs(np.asarray(ga) - np.asarray(gb))) < 1e-10
