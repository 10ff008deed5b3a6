"""Replay checks: good solutions pass, corrupted ones fail loudly; the simulate/verify commands."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import converged

import hybridopt
from hybridopt.cli import main
from hybridopt.simulation.plans import Plan, PlanInput, PlannedPhase
from hybridopt.simulation.verify import attach_verification, verify_solution

ROOT = Path(__file__).resolve().parents[1]
BALL = ROOT / "configs" / "ball.yaml"
HOPPER = ROOT / "configs" / "hopper.yaml"


@pytest.fixture(scope="module")
def ball_solution():
    return converged(hybridopt.load(BALL).solve())


@pytest.fixture(scope="module")
def hopper_solution():
    return converged(hybridopt.load(HOPPER).solve())


# -- input interpolation -----------------------------------------------------------------------


def _plan(scheme: str, stride: int, u_of_t) -> Plan:
    t = np.linspace(0.0, 1.0, 4 * stride + 1)
    return Plan(["x"], ["u"], scheme,
                [PlannedPhase(0, "m", t, np.zeros((1, t.size)), u_of_t(t)[None, :], stride)])


@pytest.mark.unit
def test_inputs_follow_the_scheme():
    ts = np.linspace(0, 1, 97)
    quad = lambda t: 3 * t**2 - 2 * t + 0.5  # noqa: E731
    hs = PlanInput(_plan("hermite-simpson", 2, quad))
    assert np.max(np.abs([hs(t)[0] - quad(t) for t in ts])) < 1e-13  # quadratic: exact
    lin = PlanInput(_plan("trapezoidal", 1, quad))
    # piecewise linear through knots 0, .25, .5, .75, 1: at t = 0.125 the chord, not the parabola
    chord = 0.5 * (quad(0.0) + quad(0.25))
    assert lin(0.125)[0] == pytest.approx(chord, abs=1e-14)
    assert abs(chord - quad(0.125)) > 1e-2
    # Radau degree 3: the quadratic through the three collocation points, not the interval start
    radau_t = np.array([0.0, 0.155051025721682, 0.644948974278318, 1.0])
    t = np.concatenate([k * 0.25 + 0.25 * radau_t[:-1] for k in range(4)] + [[1.0]])
    u = quad(t)
    u[0] = 1e3  # the Radau start point is not used by the interpolant of the first interval
    pl = Plan(["x"], ["u"], "radau", [PlannedPhase(0, "m", t, np.zeros((1, t.size)), u[None, :], 3)])
    rd = PlanInput(pl)
    assert np.max(np.abs([rd(s)[0] - quad(s) for s in ts[1:]])) < 1e-12


# -- verification of solved problems ---------------------------------------------------------


@pytest.mark.solve
def test_ball_solution_verifies(ball_solution):
    block = ball_solution.summary["verification"]
    assert block["ok"], block["message"]
    assert block["found_sequence"] == block["planned_sequence"] == ["flight"] * 3
    assert all(s["kind"] == "guard" and abs(s["error"]) < 1e-8 for s in block["switches"])
    # Hermite–Simpson is exact on the ball's quadratic flights: only the NLP tolerance remains
    assert block["max_state_deviation"] < 1e-6


@pytest.mark.solve
def test_corrupted_ball_solution_fails(ball_solution):
    sol = _copy(ball_solution)
    vz = sol.state_names.index("vz")
    sol.phases[0].points_X[vz, 0] *= 1.1  # start 10 % faster upwards than the plan
    block = verify_solution(sol)
    assert not block["ok"]
    assert block["max_state_deviation"] > 0.05
    assert block["first_exceeded"] is not None
    assert 0 < block["first_exceeded"]["t"] <= ball_solution.t_final
    assert "diverges" in block["message"]
    # the impacts found move later (a higher first arc), by far more than the good replay's 1e-10
    assert all(s["error"] > 1e-2 for s in block["switches"])


@pytest.mark.solve
def test_hopper_solution_verifies(hopper_solution):
    block = hopper_solution.summary["verification"]
    assert block["sequence_matches"], block["message"]
    assert block["found_sequence"] == [p.mode for p in hopper_solution.phases]
    for s in block["switches"]:
        assert s["found_t"] is not None and abs(s["error"]) <= s["tolerance"], s
        if s["kind"] == "scheduled":  # lift-off is a decision: released at its planned time
            assert s["error"] == 0.0
    guarded = [s for s in block["switches"] if s["kind"] == "guard"]
    assert len(guarded) == 3
    # trapezoidal with 20 knots a phase: the replay is off by the scheme's O(h^2) error only
    assert block["max_state_deviation"] < 0.1
    assert block["ok"], block["message"]


@pytest.mark.solve
def test_corrupted_hopper_solution_fails(hopper_solution):
    good = hopper_solution.summary["verification"]["max_state_deviation"]
    sol = _copy(hopper_solution)
    for ph in sol.phases:
        ph.points_U *= 1.1  # inputs scaled by 10 %
    block = verify_solution(sol)
    assert not block["ok"]
    assert block["max_state_deviation"] > 0.5 > 5 * good
    assert block["first_exceeded"] is not None
    assert "diverges" in block["message"]


@pytest.mark.solve
def test_verification_never_breaks_a_solve(ball_solution):
    sol = _copy(ball_solution)
    sol.phases[1].mode = "nonexistent"  # the plan is now inconsistent with the model
    block = attach_verification(sol)
    assert block["ok"] is False and "error" in block
    assert sol.summary["verification"] is block


def _copy(sol):
    import copy

    out = copy.copy(sol)
    out.summary = dict(sol.summary)
    out.phases = [copy.copy(p) for p in sol.phases]
    for p in out.phases:
        p.points_X = p.points_X.copy()
        p.points_U = p.points_U.copy()
    return out


# -- the commands ------------------------------------------------------------------------------


@pytest.mark.solve
def test_cli_verify_directory(tmp_path, capsys):
    out = tmp_path / "ball"
    assert main(["solve", str(BALL), "--out", str(out), "--quiet"]) == 0, capsys.readouterr().err
    assert main(["verify", str(out)]) == 0
    assert "verification ok" in capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["verification"]["ok"] is True
    # corrupt the first knot's vz in both CSVs (they stay consistent): the replay fails, exit 3
    bad = tmp_path / "bad"
    shutil.copytree(out, bad)
    for name in ("collocation.csv", "solution.csv"):
        lines = (bad / name).read_text().splitlines()
        header = lines[0].split(",")
        j = header.index("vz")
        first = lines[1].split(",")
        first[j] = repr(float(first[j]) * 1.1)
        lines[1] = ",".join(first)
        (bad / name).write_text("\n".join(lines) + "\n")
    assert main(["verify", str(bad)]) == 3  # converged, and fails its verification: as `solve`
    assert "diverges" in capsys.readouterr().out
    summary = json.loads((bad / "summary.json").read_text())
    assert summary["verification"]["ok"] is False
    manifest = json.loads((bad / ".hybridopt.json").read_text())
    assert manifest["state"] == "complete" and "solution.csv" in manifest["files"]  # journaled, kept
    summary["success"] = False  # a solve that did not converge: a failed check is exit 1
    (bad / "summary.json").write_text(json.dumps(summary))
    assert main(["verify", str(bad)]) == 1


@pytest.mark.unit
def test_cli_simulate_ball_drop(tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["simulate", str(BALL), "--duration", "6", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    g, e = 9.81, 0.8
    t1, v1 = math.sqrt(2 / g), math.sqrt(2 * g)
    events = summary["events"]
    assert events[0]["t"] == pytest.approx(t1, abs=1e-10)
    assert events[1]["t"] == pytest.approx(t1 + 2 * e * v1 / g, abs=1e-10)
    assert all(ev["guard"] == "ground" and ev["from"] == ev["to"] == "flight" for ev in events)
    t_inf = t1 + 2 * v1 * e / (g * (1 - e))
    assert t_inf - 4e-3 <= summary["settled"] <= t_inf
    text = (out / "simulation.csv").read_text().splitlines()
    assert text[0] == "t,mode,x,z,vx,vz"
    # one row before and one after every event: pairs of equal times
    ts = [float(r.split(",")[0]) for r in text[1:]]
    assert sum(1 for a, b in zip(ts, ts[1:]) if a == b) == len(events)
    assert "settled at t = " in capsys.readouterr().out


@pytest.mark.solve
def test_cli_simulate_with_solution_inputs(tmp_path, ball_solution):
    ball_solution.write(tmp_path / "res", plot=False)
    out = tmp_path / "sim"
    assert main(["simulate", str(BALL), "--inputs", str(tmp_path / "res" / "solution.csv"),
                 "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    planned = [p.t[-1] for p in ball_solution.phases[:-1]]
    found = [e["t"] for e in summary["events"]][:2]
    assert np.allclose(found, planned, atol=1e-8)
    assert summary["t_end"] == pytest.approx(ball_solution.t_final)


@pytest.mark.unit
def test_cli_simulate_brick_time_stepping(tmp_path):
    cfg = tmp_path / "brick.yaml"
    cfg.write_text("name: brick_slide\nmodel: brick\nmethod: contact-implicit\n"
                   "horizon: {knots: 100, duration: 1.0}\ninitial: {x: 0, y: 0, vx: 3, vy: 0}\n")
    out = tmp_path / "sim"
    assert main(["simulate", str(cfg), "--method", "time-stepping", "--out", str(out)]) == 0
    rows = (out / "simulation.csv").read_text().splitlines()
    header = rows[0].split(",")
    last = dict(zip(header, rows[-1].split(",")))
    h, mu, g, v0 = 0.01, 0.5, 9.81, 3.0
    a = mu * g * h
    n = math.floor(v0 / a)
    assert float(last["x"]) == pytest.approx(h * (n * v0 - a * n * (n + 1) / 2), abs=1e-9)
    first = dict(zip(header, rows[1].split(",")))
    assert float(first["ground.normal"]) == pytest.approx(1.0 * g, abs=1e-9)  # m g (m = 1)
    # a constant push fx = 10 N beats friction: v_n = v0 + n a h, a = fx/m - mu g
    assert main(["simulate", str(cfg), "--input", "fx=10", "--duration", "0.5", "--out", str(out)]) == 0
    last = dict(zip(header, (out / "simulation.csv").read_text().splitlines()[-1].split(",")))
    a, n = 10.0 - mu * g, 50
    assert float(last["vx"]) == pytest.approx(v0 + n * a * h, abs=1e-9)
    assert float(last["x"]) == pytest.approx(h * (n * v0 + a * h * n * (n + 1) / 2), abs=1e-9)


@pytest.mark.unit
@pytest.mark.parametrize("argv, text", [
    (["simulate", str(BALL), "--initial", "nope=1"],
     "--initial: unknown state(s) nope; the states are: x, z, vx, vz"),
    (["simulate", str(BALL), "--initial", "z"], "--initial 'z': expected NAME=NUMBER"),
    (["simulate", str(BALL), "--method", "time-stepping"],
     "--method: model ball is a hybrid model (modes, guards); time stepping needs a contact model"),
    (["simulate", str(BALL), "--duration", "-1"],
     "--duration must be a positive finite number of seconds, found -1.0"),
    (["simulate", str(BALL), "--inputs", "/nonexistent/solution.csv"],
     "/nonexistent/solution.csv: no such file (expected a results directory or a solution CSV)"),
    (["simulate", str(BALL), "--input", "u=1"], "--input: unknown input(s) u; the inputs are: (none)"),
    (["verify", "/nonexistent/dir"], "/nonexistent/dir: not a directory"),
])
def test_cli_bad_input_exits_2(argv, text, tmp_path, capsys):
    argv = [*argv, "--out", str(tmp_path / "o")] if argv[0] == "simulate" else argv
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert text in err and "Traceback" not in err


# -- contact-implicit solutions: replay through the (implicit) QP time stepper ----------------


def _contact_solution(name: str):
    return converged(hybridopt.load(ROOT / "configs" / f"{name}.yaml").solve())


@pytest.mark.solve
def test_contact_implicit_brick_drop_replays_exactly():
    sol = _contact_solution("brick_drop")
    block = sol.summary["verification"]
    assert block["ok"], block["message"]
    assert block["found_sequence"] == block["planned_sequence"] == ["free", "contact"]
    # the NLP step and the QP step are the same equations: agreement to solver precision
    assert block["max_state_deviation"] < 1e-8
    assert block["max_normal_force_deviation"]["ground.normal"] < 1e-6


@pytest.mark.solve
def test_contact_replay_with_qrqp_is_the_qpoases_replay(monkeypatch):
    """The replay's QP solver (qrqp, CasADi's own) gives the states, impulses and local errors
    qpOASES gives, to round-off; and where it fails, the replay falls back to qpOASES and says
    so."""
    from hybridopt.simulation import verify as V

    sol = _contact_solution("brick_drop")
    block = verify_solution(sol)
    assert block["ok"] and block["simulator"]["qp"] == "qrqp" and "qp_fallback" not in block["simulator"]
    monkeypatch.setattr(V, "REPLAY_QP", ("qpoases",))
    ref = verify_solution(sol)
    assert ref["simulator"]["qp"] == "qpoases"
    assert block["max_state_deviation"] == pytest.approx(ref["max_state_deviation"], abs=1e-14)
    assert block["max_normal_force_deviation"]["ground.normal"] == pytest.approx(
        ref["max_normal_force_deviation"]["ground.normal"], abs=1e-11)
    assert block["local"]["max_local_error"] == pytest.approx(ref["local"]["max_local_error"], abs=1e-14)
    assert block["found_sequence"] == ref["found_sequence"]

    real = V._stepper

    def failing_first(model, h, solver="qrqp"):
        if solver != "failing":
            return real(model, h, solver)

        class Failing:

            def run_steps(self, *args, **kwargs):
                raise RuntimeError("Error in Function::call for 'first_step'\nconic process failed")

        return Failing()

    monkeypatch.setattr(V, "REPLAY_QP", ("failing", "qpoases"))
    monkeypatch.setattr(V, "_stepper", failing_first)
    fell = verify_solution(sol)
    assert fell["ok"] and fell["simulator"]["qp"] == "qpoases"
    assert fell["simulator"]["qp_fallback"].startswith("failing failed (Error in Function::call")
    assert fell["max_state_deviation"] == ref["max_state_deviation"]


@pytest.mark.solve
def test_contact_implicit_corrupted_inputs_fail():
    sol = _contact_solution("brick_push")
    assert sol.summary["verification"]["ok"], sol.summary["verification"]["message"]
    bad = _copy(sol)
    bad.phases[0].inputs = {k: v * 1.1 for k, v in sol.phases[0].inputs.items()}
    block = verify_solution(bad)
    assert not block["ok"] and "diverges" in block["message"]
    assert block["max_state_deviation"] > 0.02
    # each step from its own knot: the QP step agrees with the NLP's to solver precision on the
    # plan, and not with the scaled inputs
    assert sol.summary["verification"]["local"]["max_local_error"] < 1e-6
    assert not block["local"]["ok"] and block["local"]["max_local_error"] > 1e-2


@pytest.mark.solve
def test_replay_deviation_converges_at_the_scheme_order(tmp_path):
    """Hermite–Simpson is 4th order: the replay deviation falls ~16x when the knots double —
    only if the inputs are replayed quadratically through the midpoints (linear: ~4x, far larger)."""
    from hybridopt.simulation.verify import verify_plan

    text = HOPPER.read_text().replace("scheme: trapezoidal", "scheme: hermite-simpson")
    text = text.replace("output: {animate: true}", "output: {animate: false, plot: false}")
    devs, linear = [], []
    for knots in (10, 20):
        cfg = tmp_path / f"hop{knots}.yaml"
        cfg.write_text(text.replace("knots: 20", f"knots: {knots}"))
        problem = hybridopt.load(cfg)
        sol = converged(problem.solve(verify=False))
        plan = Plan.from_solution(sol)
        assert plan.scheme == "hermite-simpson" and plan.phases[0].stride == 2
        devs.append(verify_plan(problem.model, plan)["max_state_deviation"])
        knots_only = Plan(plan.state_names, plan.input_names, "knots", [
            PlannedPhase(p.index, p.mode, p.points_t[::2], p.points_X[:, ::2], p.points_U[:, ::2], 1)
            for p in plan.phases])
        linear.append(verify_plan(problem.model, knots_only)["max_state_deviation"])
    assert devs[1] < 1e-4
    assert 10 < devs[0] / devs[1] < 25
    assert 3 < linear[0] / linear[1] < 5.5
    assert linear[1] > 100 * devs[1]


# -- reliability round 2 (issue 11): verify checks the files against each other --------------------


@pytest.fixture(scope="module")
def ball_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("verify") / "ball"
    assert main(["solve", str(BALL), "--out", str(out), "--quiet"]) == 0
    return out


def _copy_dir(ball_dir, tmp_path) -> Path:
    bad = tmp_path / "bad"
    shutil.copytree(ball_dir, bad)
    return bad


def _scale_column(path: Path, column: str, factor: float) -> None:
    lines = path.read_text().splitlines()
    j = lines[0].split(",").index(column)
    for i in range(1, len(lines)):
        cells = lines[i].split(",")
        cells[j] = repr(float(cells[j]) * factor)
        lines[i] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.solve
def test_a_tampered_solution_csv_does_not_verify(ball_dir, tmp_path, capsys):
    bad = _copy_dir(ball_dir, tmp_path)
    _scale_column(bad / "solution.csv", "vx", 2.0)
    assert main(["verify", str(bad)]) == 1
    err = capsys.readouterr().err
    assert "solution.csv" in err and "collocation.csv" in err and "vx" in err


@pytest.mark.solve
def test_a_summary_that_disagrees_with_the_csv_does_not_verify(ball_dir, tmp_path, capsys):
    bad = _copy_dir(ball_dir, tmp_path)
    summary = json.loads((bad / "summary.json").read_text())
    summary["total_duration"] *= 2
    (bad / "summary.json").write_text(json.dumps(summary))
    assert main(["verify", str(bad)]) == 1
    assert "total_duration" in capsys.readouterr().err


@pytest.mark.parametrize("flag", ["--atol", "--rtol"])
@pytest.mark.solve
def test_a_nan_tolerance_is_exit_2(ball_dir, tmp_path, capsys, flag):
    bad = _copy_dir(ball_dir, tmp_path)
    _scale_column(bad / "solution.csv", "vx", 2.0)
    _scale_column(bad / "collocation.csv", "vx", 2.0)
    assert main(["verify", str(bad), flag, "nan"]) == 2
    assert flag in capsys.readouterr().err


@pytest.mark.solve
def test_verify_never_runs_model_code_named_inside_the_results(ball_dir, tmp_path, capsys):
    marker = tmp_path / "RAN"
    (tmp_path / "evil.py").write_text(f"open({str(marker)!r}, 'w').write('x')\n"
                                      "from problems.ball import build\n")
    (tmp_path / "evil.yaml").write_text(BALL.read_text().replace(
        BALL.read_text()[BALL.read_text().index("model:"):BALL.read_text().index("sequence:")],
        "model: evil.py\n"))
    bad = _copy_dir(ball_dir, tmp_path)
    summary = json.loads((bad / "summary.json").read_text())
    summary["source"] = str(tmp_path / "evil.yaml")
    (bad / "summary.json").write_text(json.dumps(summary))
    assert main(["verify", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "--problem" in err and "Python code" in err
    assert not marker.exists()


@pytest.mark.parametrize("damage, words", [
    ("no point column", "point"),
    ("header only", "no rows"),
    ("one row", "row"),
    ("summary is a list", "mapping"),
])
@pytest.mark.solve
def test_a_damaged_result_is_exit_2(ball_dir, tmp_path, capsys, damage, words):
    bad = _copy_dir(ball_dir, tmp_path)
    col = bad / "collocation.csv"
    lines = col.read_text().splitlines()
    if damage == "no point column":
        j = lines[0].split(",").index("point")
        col.write_text("\n".join(",".join(c for i, c in enumerate(ln.split(",")) if i != j)
                                 for ln in lines) + "\n")
    elif damage == "header only":
        for name in ("collocation.csv", "solution.csv"):
            (bad / name).write_text((bad / name).read_text().splitlines()[0] + "\n")
    elif damage == "one row":
        for name in ("collocation.csv", "solution.csv"):
            (bad / name).write_text("\n".join((bad / name).read_text().splitlines()[:2]) + "\n")
        (bad / "summary.json").write_text(json.dumps({"source": str(BALL)}))
    else:
        (bad / "summary.json").write_text("[1, 2]\n")
    assert main(["verify", str(bad), "--problem", str(BALL)]) == 2
    err = capsys.readouterr().err
    assert words in err and "internal failure" not in err


@pytest.mark.parametrize("args, words", [
    (["--duration", "inf"], "finite"),
    (["--duration", "nan"], "finite"),
    (["--duration", "1e308"], "longer than"),
    (["--step", "1e-9", "--integrator", "rk4"], "RK4 steps"),
])
@pytest.mark.solve
def test_simulate_duration_and_step_are_bounded(tmp_path, capsys, args, words):
    assert main(["simulate", str(BALL), *args, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert words in err and "internal failure" not in err and "NaN to integer" not in err


@pytest.mark.solve
def test_simulate_time_stepping_step_count_is_bounded(tmp_path, capsys):
    cfg = ROOT / "configs" / "brick_drop.yaml"
    assert main(["simulate", str(cfg), "--duration", "1000", "--out", str(tmp_path / "o")]) == 2
    assert "time steps" in capsys.readouterr().err


@pytest.mark.solve
def test_simulate_inputs_from_a_header_only_csv_is_exit_2(ball_dir, tmp_path, capsys):
    csv = tmp_path / "solution.csv"
    csv.write_text((ball_dir / "solution.csv").read_text().splitlines()[0] + "\n")
    assert main(["simulate", str(BALL), "--inputs", str(csv), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "row" in err and "internal failure" not in err


# -- the global replay's bookkeeping ------------------------------------------------------------


def _stretch_reference(traj, times):
    """_stretch_states stretch by stretch, as first written (one array a stretch)."""
    t, X, phases = traj.t, traj.x, traj.phases
    keep = np.ones(len(t), dtype=bool)
    keep[:-1] = (t[1:] > t[:-1]) | (phases[1:] != phases[:-1])
    bounds = np.searchsorted(phases, np.arange(len(times) + 1))
    out = []
    for p, tq in enumerate(times):
        lo, hi = bounds[p], bounds[p + 1]
        if lo == hi:
            k_all = np.r_[np.diff(t) > 0, True]
            tt, Xs = t[k_all], X[k_all]
        else:
            tt, Xs = t[lo:hi][keep[lo:hi]], X[lo:hi][keep[lo:hi]]
        k = np.minimum(np.searchsorted(tt, tq), len(tt) - 1)
        row = Xs[k]
        miss = tt[k] != tq
        for j in range(Xs.shape[1]):
            row[miss, j] = np.interp(tq[miss], tt, Xs[:, j])
        out.append(row)
    return np.vstack(out)


@pytest.mark.unit
def test_stretch_states_gathered_at_once_are_stretch_by_stretch():
    """The stacked states of every stretch (one gather, interpolation where a planned time is
    not a recorded row, the last row at an event's duplicate time, a stretch never reached
    compared by time, times beyond a stretch held at its end) are those stretch by stretch."""
    from hybridopt.simulation.records import Trajectory
    from hybridopt.simulation.verify import _stretch_states

    t = np.array([0.0, 0.1, 0.2, 0.3, 0.3, 0.4, 0.5, 0.6, 0.6, 0.7])
    phases = np.array([0, 0, 0, 0, 1, 1, 1, 1, 2, 2])
    X = np.column_stack([np.sin(3 * t), t**2, np.arange(10.0)])
    traj = Trajectory(["a", "b", "c"], [], t, ["m"] * 10, phases, X, np.zeros((10, 0)), [])
    times = [np.array([0.0, 0.1, 0.15, 0.3]), np.array([0.3, 0.45, 0.5, 0.62]),
             np.array([0.6, 0.65, 0.7, 0.8]), np.array([0.25, 0.35])]  # stretch 3: never reached
    got = _stretch_states(traj, times)
    assert got.shape == (14, 3) and np.array_equal(got, _stretch_reference(traj, times))
    assert got[3, 2] == 3.0 and got[4, 2] == 4.0  # each side of the event at 0.3: its own stretch's row


@pytest.mark.unit
def test_recorded_source_is_the_resolved_path(tmp_path, monkeypatch):
    """The problem file's path in the summary is Path.resolve()'s, relative to the directory
    the solution is verified from (resolved once a path and directory)."""
    from types import SimpleNamespace

    from hybridopt.simulation.verify import record_source

    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "p.yaml").write_text("name: p\n")
    (tmp_path / "link").symlink_to(tmp_path / "sub")
    monkeypatch.chdir(tmp_path)
    for source in ("link/p.yaml", Path("sub/../sub/p.yaml"), tmp_path / "link" / "p.yaml"):
        sol = SimpleNamespace(problem=SimpleNamespace(source=source), summary={})
        record_source(sol)
        target = (tmp_path / "sub" / "p.yaml").resolve()
        assert sol.summary["source"] == str(Path(source).resolve()) == str(target)
    sol = SimpleNamespace(problem=SimpleNamespace(source="sub/p.yaml"), summary={"source": "kept"})
    record_source(sol)
    assert sol.summary["source"] == "kept"
