"""scripts/bench_fatrop.py's stage form is hybridopt's NLP re-laid out: the same cost, a vector
mapping that inverts, rows that hybridopt's optimum satisfies, and fatrop's answer on it."""

import importlib.util
import json
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import hybridopt
from hybridopt.solve.guess import initial_point

ROOT = Path(__file__).resolve().parent.parent
RECORDED = json.loads((ROOT / "tests" / "data" / "recorded_optima.json").read_text())


def _bench():
    if "bench_fatrop" in sys.modules:
        return sys.modules["bench_fatrop"]
    spec = importlib.util.spec_from_file_location("bench_fatrop", ROOT / "scripts" / "bench_fatrop.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["bench_fatrop"] = mod  # its dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.unit
@pytest.mark.parametrize("config", ["hopper", "compass_gait", "acrobot"])
def test_stage_form_has_the_same_cost_and_inverts(config):
    """At points around the linear guess, the stage cost equals hybridopt's cost, the mapping
    back is the inverse, and the stage sizes add up to the variables and rows (free durations,
    periodic offsets and Radau points included)."""
    bench = _bench()
    tr = hybridopt.load(ROOT / "configs" / f"{config}.yaml").transcribe()
    sn = bench.StageNLP(tr)
    assert sum(sn.nxs) + sum(sn.nus) == sn.w.numel()
    assert sum(sn.ngs) + sum(sn.nxs[1:]) == sn.g.numel()
    f_h = ca.Function("fh", [tr.w], [tr.f])
    f_s = ca.Function("fs", [sn.w], [sn.f])
    rng = np.random.default_rng(1)
    w0 = tr.linear_guess()
    for _ in range(3):
        w = w0 + 0.01 * rng.standard_normal(w0.size)
        ws = sn.from_hybrid(w)
        assert np.allclose(sn.to_hybrid(ws), w, rtol=0, atol=1e-14)
        fh, fs = float(f_h(w)), float(f_s(ws))
        assert abs(fh - fs) <= 1e-11 * max(1.0, abs(fh)), (fh, fs)


@pytest.mark.solve
def test_hybridopt_optimum_is_feasible_in_the_stage_form():
    """The hopper's Ipopt optimum, mapped into stage form, satisfies every stage row and bound
    and has the recorded objective there."""
    bench = _bench()
    problem = hybridopt.load(ROOT / "configs" / "hopper.yaml")
    tr = problem.transcribe()
    r = bench.solve("ipopt", tr.nlp().as_dict(), bench.IPOPT, initial_point(problem, tr), tr.lbw, tr.ubw,
                    tr.lbg, tr.ubg)
    assert r["success"]
    sn = bench.StageNLP(tr)
    ws = sn.from_hybrid(r["w"])
    g = np.asarray(ca.Function("g", [sn.w], [sn.g])(ws)).ravel()
    assert np.all(g >= sn.lbg - 1e-7) and np.all(g <= sn.ubg + 1e-7)
    assert np.all(ws >= sn.lbw - 1e-7) and np.all(ws <= sn.ubw + 1e-7)
    f = float(ca.Function("f", [sn.w], [sn.f])(ws))
    recorded = RECORDED["configs/hopper.yaml"]["objective"]
    assert abs(f - recorded) <= 1e-9 * recorded


@pytest.mark.solve
def test_fatrop_reaches_the_recorded_optimum_of_the_ball():
    """fatrop with the manual stage structure solves the 3-phase ball (free flight times,
    Hermite–Simpson) to the objective Ipopt records for it."""
    bench = _bench()
    problem = hybridopt.load(ROOT / "configs" / "ball.yaml")
    tr = problem.transcribe()
    sn = bench.StageNLP(tr)
    ws0 = sn.from_hybrid(initial_point(problem, tr))
    r = bench.solve("fatrop", sn.nlp(), bench.fatrop_opts(sn), ws0, sn.lbw, sn.ubw, sn.lbg, sn.ubg)
    assert r["success"], r
    recorded = RECORDED["configs/ball.yaml"]["objective"]
    assert abs(bench.objective(tr, sn.to_hybrid(r["w"])) - recorded) <= 1e-8 * recorded
    assert bench.violation(tr, sn.to_hybrid(r["w"])) < 1e-7
