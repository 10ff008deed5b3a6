"""Tracking through impacts: hybrid TVLQR with saltation matrices, reference extensions, the CLI."""

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

import hybridopt
from hybridopt.cli import main
from hybridopt.control import hybrid_tracking as ht
from hybridopt.control import tracking as track
from hybridopt.control.lqr import StateLayout
from hybridopt.control.reference import input_weights
from hybridopt.output import files
from hybridopt.simulation.plans import Plan
from hybridopt.spec.problem_file import ConfigError

pytestmark = pytest.mark.solve

ROOT = Path(__file__).resolve().parents[1]
HOPPER = ROOT / "configs" / "hopper_track_lqr.yaml"
DRIBBLE = ROOT / "configs" / "ball_dribble_track.yaml"


def body_error(errors: dict) -> float:
    return float(np.hypot(errors["xb"], errors["zb"]))


@pytest.fixture(scope="module")
def hopper_result():
    problem = hybridopt.load(HOPPER)
    plan = Plan.from_solution(problem.solve(verify=False))
    return ht.run_hybrid_tracking(problem, problem.sections["tracking"], plan)


def test_hopper_from_a_perturbed_start_saltation_beats_naive_beats_open_loop(hopper_result):
    """Body 2 cm high and 0.1 m/s fast. Measured: saltation ends 3.1 mm from the planned final
    body position (cost 0.1232), naive 4.5 mm (0.1266), open loop 10.3 m off."""
    s = hopper_result.summary()
    assert s["jump_update"] == "saltation"
    assert s["initial_error"]["zb"] == pytest.approx(0.02) and s["initial_error"]["vxb"] == pytest.approx(0.1)
    assert s["mode_sequence_as_planned"] and s["mode_sequence"] == s["planned_modes"]
    assert s["max_switch_time_error"] < 0.005
    salt, naive, open_loop = body_error(s["final_error"]), body_error(s["naive"]["final_error"]), \
        body_error(s["open_loop"]["final_error"])
    assert salt < 0.01
    assert open_loop > 50 * salt
    assert naive > 1.2 * salt  # the naive jump Jacobian places the body measurably worse ...
    assert s["naive"]["tracking_cost"] > s["tracking_cost"]  # ... at a higher LQR cost
    assert s["naive"]["final_error"]["xf"] > s["final_error"]["xf"]  # ... and misplaces the foot
    assert s["saturation_time"] == 0.0


def test_hopper_tracking_outputs(hopper_result, tmp_path):
    paths = track.write_outputs(hopper_result, tmp_path, {"name": "hopper_track_lqr"})
    assert [p.name for p in paths] == ["tracking.csv", "tracking.png", "summary.json"]
    table = files.read_csv(tmp_path / "tracking.csv", text_columns=("mode", "open_loop.mode"))
    for col in ("t", "mode", "phase", "xb", "F", "error.xb", "ref.zf", "ref.tau", "open_loop.mode",
                "open_loop.xb"):
        assert col in table.columns
    run = hopper_result.closed
    k = 80
    assert table.columns["error.xb"][k] == pytest.approx(run.X[k, 0] - run.Xref[k, 0], rel=1e-9)
    # the followed phase changes at the plant's switches, not the plan's
    modes = table.columns["mode"]
    assert list(dict.fromkeys(zip(table.columns["phase"].tolist(), modes))) == \
        [(float(i), m) for i, m in enumerate(hopper_result.plan.modes)]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["tracking"]["controller"] == "hybrid-tvlqr"
    assert "final_attitude_error_deg" not in summary["tracking"]  # the hopper declares no quaternion
    assert (tmp_path / "tracking.png").stat().st_size > 20_000


@pytest.fixture(scope="module")
def dribble():
    problem = hybridopt.load(DRIBBLE)
    plan = Plan.from_solution(problem.solve(verify=False))
    spec = problem.sections["tracking"]
    model = problem.model
    layout = StateLayout(tuple(model.state_names))
    ctrl = ht.design(model, plan, layout, spec.Q, input_weights(spec.R, model.input_names), dt=spec.dt,
                     hold=spec.duration - (plan.t1 - plan.t0))
    lo, hi = np.array([-20.0]), np.array([20.0])
    x0 = plan.x0 + np.array([-0.05, 0.0])  # 5 cm toward the ground
    return problem, plan, ctrl, x0, lo, hi


def test_early_impact_without_an_input_spike(dribble):
    """5 cm low: the plant bounces 6.8 ms early. Following the reference extension of the plant's
    mode the push changes at that switch by 6.81 (the plan's own step is 6.86); following the
    plan's clock it feeds back the pre-impact error against the post-impact state: 24.8 (saturating)."""
    problem, plan, ctrl, x0, lo, hi = dribble
    duration = 3.2
    run = ht.simulate(problem.model, ctrl, x0, duration, 0.01, lo, hi)
    first = ht.match_switches(ctrl.switches, run)[0]
    assert first["time_error"] < -0.005  # early by more than half a control period
    assert run.mode_sequence == plan.modes
    ph = plan.phases
    planned_step = max(abs(b.points_U[0, 0] - a.points_U[0, -1]) for a, b in zip(ph, ph[1:]))
    steps = ht.input_steps_at_switches(run, ctrl.switches)
    assert max(steps) < planned_step + 0.5
    clock = ht.simulate(problem.model, ctrl, x0, duration, 0.01, lo, hi, reference_by="clock")
    assert max(ht.input_steps_at_switches(clock, ctrl.switches)) > 3 * planned_step
    assert np.abs(run.X[-1] - plan.phases[-1].points_X[:, -1]).max() < 1e-3


def test_dribble_from_the_command_line(tmp_path):
    """`hybridopt track` on a multi-phase file (shortened to the first two bounces), then the same
    plan read back from its files and tracked with `saltation: false`."""
    data = yaml.safe_load(DRIBBLE.read_text())
    data["tracking"]["duration"] = 1.4
    short = tmp_path / "short.yaml"
    short.write_text(yaml.safe_dump(data))
    out = tmp_path / "drib"
    assert main(["track", str(short), "--out", str(out), "--quiet"]) == 0
    tr = json.loads((out / "summary.json").read_text())["tracking"]
    assert tr["mode_sequence"] == ["flight"] * 3 and tr["jump_update"] == "saltation"
    assert [m["actual_t"] is not None for m in tr["switches"]] == [True, True, False]
    assert tr["switches"][0]["time_error"] < -0.005
    assert tr["final_error"]["z"] < 0.005 < tr["open_loop"]["final_error"]["z"]  # 2.1 mm and 6.6 cm
    assert (out / "tracking.png").exists() and (out / "solution.csv").exists()
    data["tracking"]["saltation"] = False
    naive_file = tmp_path / "naive.yaml"
    naive_file.write_text(yaml.safe_dump(data))
    again = tmp_path / "again"
    assert main(["track", str(naive_file), "--out", str(again), "--solution", str(out / "solution.csv"),
                 "--quiet"]) == 0
    assert not (again / "solution.csv").exists()  # no solve
    tn = json.loads((again / "summary.json").read_text())["tracking"]
    assert tn["jump_update"] == "naive" and "saltation" in tn
    # the plan read back (collocation.csv) is the solved one: the same runs, roles swapped
    assert tn["saltation"]["final_error"]["z"] == pytest.approx(tr["final_error"]["z"], rel=1e-6)
    assert tn["final_error"]["z"] == pytest.approx(tr["naive"]["final_error"]["z"], rel=1e-6)


def test_saltation_option_is_checked(tmp_path):
    data = yaml.safe_load(DRIBBLE.read_text())
    data["tracking"]["saltation"] = "yes"
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as err:
        hybridopt.load(path)
    assert "tracking.saltation" in "\n".join(err.value.messages)


def test_single_phase_model_without_position_or_quaternion_prints_no_nan(tmp_path, capsys):
    """An acrobot-like model (states q, dq): per-state errors, no 'nan m, nan deg'."""
    path = tmp_path / "swing.yaml"
    path.write_text(yaml.safe_dump({
        "name": "swing",
        "model": {"states": ["q", "dq"], "inputs": {"tau": [-20, 20]}, "params": {"g": 9.81},
                  "modes": {"swing": {"dynamics": {"q": "dq", "dq": "tau - g*sin(q)"}}}},
        "sequence": [{"mode": "swing", "knots": 20, "duration": 1.0}],
        "initial": {"q": 0, "dq": 0}, "final": {"q": 1, "dq": 0},
        "cost": {"running": "tau^2"},
        "tracking": {"perturb": {"q": 0.1}, "duration": 2.0},
    }))
    assert main(["track", str(path), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "nan" not in text and "start error" in text and "q 0.1" in text
    tr = json.loads((tmp_path / "o" / "summary.json").read_text())["tracking"]
    assert "final_attitude_error_deg" not in tr and "final_position_error" not in tr
    assert tr["initial_error"]["q"] == pytest.approx(0.1)
    assert tr["final_error"]["q"] < 0.2 * tr["initial_error"]["q"]
    assert (tmp_path / "o" / "tracking.png").exists()


@pytest.fixture(scope="module")
def gait():
    problem = hybridopt.load(ROOT / "configs" / "hopper_gait_track.yaml")
    return problem, Plan.from_solution(problem.solve(verify=False))


def test_periodic_gait_repeated_four_times_is_tracked_over_every_hop(gait):
    """configs/hopper_gait_track.yaml: one periodic hop solved, repeated 4×, tracked from 2 cm high
    and 0.1 m/s fast. Measured: 8 phases as planned, body 4.6 mm off at 1.78 s (naive 4.0 mm, cost
    0.1149 vs 0.1153); open loop lands a fifth time early and ends 3.1 m off."""
    problem, cycle = gait
    result = ht.run_hybrid_tracking(problem, problem.sections["tracking"], cycle)
    plan = result.plan
    assert plan.modes == ["stance", "flight"] * 4
    T = cycle.t1 - cycle.t0
    assert plan.t1 == pytest.approx(4 * T)
    # copies are shifted by the periodic offsets: the last landing is 2 m ahead of the first foothold
    assert plan.phases[-1].points_X[2, -1] == pytest.approx(cycle.phases[-1].points_X[2, -1] + 1.5, abs=1e-9)
    guarded = [sw for sw in result.controller.switches if sw.guard == "foot"]
    assert len(guarded) == 3 and all(sw.guard_rate < 0 for sw in guarded)
    s = result.summary()
    assert s["mode_sequence_as_planned"] and s["cycles"] == 4
    assert body_error(s["final_error"]) < 0.01
    assert body_error(s["open_loop"]["final_error"]) > 1.0


def test_compass_gait_walk_closed_through_the_heel_strikes_with_saltation(tmp_path):
    """configs/compass_gait_track.yaml, shortened to 6 steps: the one-step walk (long-form
    periodic, free stride, closed through the strike's jump and leg swap) repeated and tracked on
    the hip torque from w1 +0.1 rad/s, th2 -0.05 rad. Measured: saltation strikes at
    -95, +23, -50, -15, -5 ms from the plan and ends within 2e-2 rad; the naive jump Jacobian
    loses the walk (a strike missed, legs 8 rad off); open loop keeps walking on the gait's own
    orbital stability but lags, -36 ms at the fifth strike."""
    problem = hybridopt.load(ROOT / "configs" / "compass_gait_track.yaml")
    cycle = Plan.from_solution(problem.solve(verify=False))
    stride = cycle.summary["periodic_offsets"]["xs"]
    assert stride == pytest.approx(0.3 * (cycle.t1 - cycle.t0), rel=1e-2)  # the speed penalty holds
    spec = problem.sections["tracking"]
    spec.cycles, spec.duration = 6, 6 * (cycle.t1 - cycle.t0) - 0.03
    result = ht.run_hybrid_tracking(problem, spec, cycle)
    assert result.plan.modes == ["step"] * 6
    # each copy starts where the strike of the one before leaves the walker: one stride further on
    assert result.plan.phases[5].points_X[0, 0] == pytest.approx(5 * stride, abs=1e-9)
    s = result.summary()
    assert s["mode_sequence_as_planned"] and len(s["switches"]) == 5
    salt = [abs(sw["time_error"]) for sw in s["switches"]]
    assert salt[-1] < 0.01 and salt[-1] < salt[0] / 5
    assert max(s["final_error"]["th1"], s["final_error"]["th2"]) < 0.02
    assert not s["naive"]["mode_sequence_as_planned"]
    assert s["naive"]["tracking_cost"] > 100 * s["tracking_cost"]
    opened = s["open_loop"]
    assert abs(opened["switch_time_errors"][4]) > 3 * salt[-1]


def test_long_form_cycle_offsets_are_the_solved_stride_and_the_fixed_zeros():
    """`periodic: {states: all, offset: {xs: free}, jump: true}`: the repeat shifts xs by the
    solved stride and the other states by their (zero) offsets; no solved value, no repeat."""
    problem = hybridopt.load(ROOT / "configs" / "compass_gait_track.yaml")
    cycle = Plan.from_solution(problem.solve(verify=False))
    offsets = ht.cycle_offsets(problem, cycle)
    assert set(offsets) == set(problem.model.state_names)  # periodic: {states: all}
    assert offsets["xs"] == cycle.summary["periodic_offsets"]["xs"]
    assert all(offsets[n] == 0.0 for n in ("th1", "th2", "w1", "w2"))
    del cycle.summary["periodic_offsets"]
    with pytest.raises(track.TrackingError, match="offset of 'xs' is free"):
        ht.cycle_offsets(problem, cycle)


def test_cycles_need_a_plan_that_repeats(gait, hopper_result):
    problem, cycle = gait
    with pytest.raises(track.TrackingError, match="no `periodic:`"):
        ht.repeat_plan(problem.model, cycle, 2, {})
    with pytest.raises(track.TrackingError, match=r"does not repeat.*xb by 0\.1"):
        ht.repeat_plan(problem.model, cycle, 2, {"xb": 0.4, "xf": 0.4, "zb": 0, "vxb": 0, "vzb": 0})
    rest_to_rest = hopper_result.plan  # configs/hopper_track_lqr.yaml: stance ... stance
    with pytest.raises(track.TrackingError, match="no transition stance -> stance"):
        ht.repeat_plan(problem.model, rest_to_rest, 2, {"xb": 1.5, "xf": 1.5})


def _tumbling_ball():
    """A spinning ball that bounces: z, attitude quaternion q, vz, body rates w; push f, torques τ."""
    import casadi as ca

    from hybridopt.control import quaternion as qt
    from hybridopt.models import HybridModel

    m = HybridModel("tumbler")
    z = m.state("z")
    q = ca.vertcat(*[m.state(n) for n in ("qw", "qx", "qy", "qz")])
    vz = m.state("vz")
    w = ca.vertcat(*[m.state(n) for n in ("wx", "wy", "wz")])
    f = m.input("f", (-20, 20))
    tau = ca.vertcat(*[m.input(n, (-5, 5)) for n in ("tx", "ty", "tz")])
    m.add_mode("flight", ca.vertcat(vz, qt.kinematics(q, w), f - 9.81, tau))
    m.add_guard("ground", z)
    m.add_transition("flight", "flight", guard="ground", jump={"vz": -0.8 * vz})
    m.quaternions = {"attitude": ("qw", "qx", "qy", "qz")}
    return m.bind()


def test_quaternion_layout_through_an_impact():
    """Reduced (quaternion) coordinates keep working across a switch: a spinning ball dropped from
    1 m bounces once; from 10° roll and 3 cm high, hybrid TVLQR ends 0.02° and 1e-6 m off."""
    from hybridopt.control.metrics import attitude_error_deg
    from hybridopt.simulation.events import ConstantInput, SimOptions, simulate_hybrid
    from hybridopt.simulation.plans import PlannedPhase

    m = _tumbling_ball()
    u = np.array([2.0, 0.3, -0.2, 0.1])
    x0 = np.array([1.0, 1, 0, 0, 0, 0.0, 0.5, 0.2, -0.3])
    traj = simulate_hybrid(m, x0, "flight", 1.0, ConstantInput(u),
                           options=SimOptions(output_dt=0.005, rtol=1e-11, atol=1e-13))
    assert len(traj.events) == 1
    phases = []
    for p in (0, 1):
        rows = traj.phases == p
        P = int(rows.sum())
        phases.append(PlannedPhase(p, "flight", traj.t[rows], traj.x[rows].T, np.tile(u[:, None], (1, P))))
    plan = Plan(list(m.state_names), list(m.input_names), "trapezoidal", phases)
    layout = StateLayout.from_model(m)
    assert layout.nr == 8
    Q = {"z": 100, "attitude": 100}
    ctrl = ht.design(m, plan, layout, Q, 0.01 * np.eye(4), dt=0.01, hold=0.2)
    sw = ctrl.switches[0]
    # (1 + e) a / vz⁻ with a = f − g, the ball's closed form with the push
    assert sw.saltation.shape == (9, 9)
    assert sw.saltation[5, 0] == pytest.approx(1.8 * (2.0 - 9.81) / sw.x_minus[5], rel=1e-10)
    start = ht.apply_values(layout, plan.x0, {"z": 0.03, "attitude": {"roll": 10}}, absolute=False)
    lo, hi = np.array([-20, -5, -5, -5.0]), np.array([20, 5, 5, 5.0])
    run = ht.simulate(m, ctrl, start, 1.2, 0.01, lo, hi)  # the next bounce would be at 1.32 s
    assert run.mode_sequence == ["flight", "flight"]
    att = attitude_error_deg(layout, run.X, run.Xref)
    assert att[0] == pytest.approx(10.0, rel=1e-9)
    assert att[-1] < 0.1 and abs(run.X[-1, 0] - run.Xref[-1, 0]) < 1e-4
    assert np.allclose(np.linalg.norm(run.X[:, 1:5], axis=1), 1.0, atol=1e-8)
